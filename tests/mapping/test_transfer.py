"""gym_transfer.mapping.transfer: TransferOptions and the pure steps of Alg. 5's transfer."""

import dataclasses
import math
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer import Transitions, collect_transitions
from gym_transfer.agents import PolynomialBasis, TrLSPI
from gym_transfer.exceptions import ParameterTypeError
from gym_transfer.mapping import InterTaskMapping
from gym_transfer.mapping.base import Mapping
from gym_transfer.mapping.transfer import (
    TransferOptions,
    balanced_actions,
    check_mode,
    confident_mask,
    nearest_action,
    nearest_in_pool,
    sample_posterior,
    simulate,
    transfer_predictions,
    uncertainty,
)

pytestmark = [  # tiny budgets: convergence notes expected
    pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning"),
    pytest.mark.filterwarnings("ignore::gym_transfer.agents.ConvergenceWarning"),
]

SMALL = dict(n_atoms=20, n_pseudo_inputs=15, gp_max_iter=15, sc_max_iter=5, verbose=0)
LSPI_SMALL = {"basis": PolynomialBasis(4, 2, low=[-3, -2, -0.35, -2], high=[3, 2, 0.35, 2]), "max_iter": 5}


@pytest.fixture(scope="module")
def mc_psu():
    src = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 300, seed=0, states="uniform")
    env = gym.make("PoleSwingUp-v0")
    tgt = collect_transitions(env, 200, seed=0, states="uniform")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small budgets: convergence notes expected
        chi = InterTaskMapping(random_state=0, **SMALL).fit(src, tgt)
    return src, tgt, env, chi


# ------------------------------------------------------------------ the options
def test_options_are_frozen_and_normalised():
    opts = TransferOptions(balance_actions=np.bool_(True), k_nearest=np.int64(3), std_quantile=1)
    assert opts.balance_actions is True and type(opts.k_nearest) is int and type(opts.std_quantile) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.replace = False  # type: ignore[misc]
    assert TransferOptions() == TransferOptions.from_kwargs("x") != opts


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(actions="some"), ValueError, r"'actions' parameter of TransferOptions must be one of 'decoded', 'all'"),
        (dict(actions="all", balance_actions=True), ValueError, r"'balance_actions' .* False when actions='all'"),
        (dict(replace=0), TypeError, r"'replace' .* must be a bool"),
        (dict(k_nearest=1.0), TypeError, r"'k_nearest' .* an int >= 1"),
        (dict(k_nearest=2, replace=False), ValueError, r"'k_nearest' .* 1 when replace=False"),
        (dict(std_quantile=0.5, max_std=1.0), ValueError, r"'max_std' .* None when std_quantile"),
        (dict(max_std=0.0), ValueError, r"'max_std' .* in \(0.0, inf\)"),
        (dict(posterior="median"), ValueError, r"'posterior' .* one of 'mean', 'sample'"),
        (dict(posterior_scale=-1.0, posterior="sample"), ValueError, r"'posterior_scale' .* in \[0.0, inf\)"),
        (dict(posterior_scale=2.0), ValueError, r"'posterior_scale' .* left at 1.0 when posterior='mean'"),
    ],
)
def test_option_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        TransferOptions(**kwargs)
    # from_kwargs names its caller instead
    with pytest.raises(exc, match=match.replace("TransferOptions", "Caller")):
        TransferOptions.from_kwargs("Caller", **kwargs)


def test_mode_rules():
    check_mode(TransferOptions(actions="all"), "simulate", "X")
    check_mode(TransferOptions(replace=False), "nearest", "X")
    with pytest.raises(ValueError, match=r"'mode' parameter of X must be one of 'nearest', 'simulate'"):
        check_mode(TransferOptions(), "teleport", "X")
    with pytest.raises(ValueError, match=r"'actions' parameter of X must be 'decoded' when mode='nearest'"):
        check_mode(TransferOptions(actions="all"), "nearest", "X")
    with pytest.raises(ValueError, match=r"'k_nearest' parameter of X must be left at its default"):
        check_mode(TransferOptions(k_nearest=4), "simulate", "X")
    with pytest.raises(TypeError, match=r"^X got unexpected transfer option\(s\): mix_fraction\.$"):
        TransferOptions.from_kwargs("X", mix_fraction=0.5)
    with pytest.raises(TypeError, match=r"^X got unexpected transfer option\(s\): mix, zeta\.$"):  # sorted, ", "
        TransferOptions.from_kwargs("X", zeta=1, mix=0.5)


# ------------------------------------------------------------ the pure steps
def test_action_decoding_by_hand():
    av = np.array([-1.0, 0.0, 1.0])
    assert nearest_action(np.array([-0.6, -0.4, 0.49, 0.51, 7.0]), av).tolist() == [0, 1, 1, 2, 2]
    # 7 values, 3 actions: by rank -3, -2, 0 | 0.1, 0.2 | 5, 9 (groups of 3, 2, 2),
    # the lowest values getting the lowest action value
    values = np.array([5.0, -3.0, 0.1, 0.2, -2.0, 9.0, 0.0])
    assert balanced_actions(values, av).tolist() == [2, 0, 1, 1, 0, 2, 0]
    # action values given out of order: the group of lowest values still gets -1
    assert balanced_actions(np.array([0.0, 1.0]), np.array([1.0, -1.0])).tolist() == [1, 0]


def test_uncertainty_filter_by_hand():
    std = np.array([[1.0, 1.0], [2.0, 4.0], [0.5, 0.5], [3.0, 3.0]])
    u = uncertainty(std, np.array([1.0, 2.0]))
    np.testing.assert_allclose(u, [0.75, 2.0, 0.375, 2.25])
    assert confident_mask(u, TransferOptions(), "X").all()
    assert confident_mask(u, TransferOptions(std_quantile=0.5), "X").tolist() == [True, False, True, False]
    assert confident_mask(u, TransferOptions(max_std=2.0), "X").tolist() == [True, True, True, False]
    with pytest.raises(ValueError, match=r"X: no sample has a χ uncertainty <= max_std=0.1 \(smallest 0.375\)"):
        confident_mask(u, TransferOptions(max_std=0.1), "X")


def test_posterior_draw_in_standardised_units():
    mean, std = np.array([[1.0, 10.0]]), np.array([[0.5, 2.0]])
    z = np.random.default_rng(4).standard_normal((1, 2))
    plain = sample_posterior(mean, std, 2.0, np.random.default_rng(4))
    np.testing.assert_array_equal(plain, mean + 2.0 * std * z)
    scaled = sample_posterior(mean, std, 2.0, np.random.default_rng(4), (np.array([1.0, 5.0]), np.array([2.0, 4.0])))
    np.testing.assert_allclose(scaled, plain, rtol=1e-14)


def _pool(obs, actions, next_obs):
    obs, next_obs = np.asarray(obs, float), np.asarray(next_obs, float)
    n = len(obs)
    return Transitions(obs=obs, actions=np.asarray(actions), rewards=np.arange(n, dtype=float), next_obs=next_obs,
                       terminated=np.zeros(n, bool), truncated=np.zeros(n, bool), action_values=np.array([-1.0, 1.0]))


def test_nearest_in_pool_uses_the_standardisation():
    # 1-D states: triplets [s, a, s']; pool rows 0 and 1 differ in s by 1 and in a by 2
    pool = _pool([[0.0], [1.0]], [1, 0], [[0.0], [1.0]])
    query = np.array([[0.9, 1.0, 0.9]])  # near row 1 in s, s'; near row 0 in a
    plain = nearest_in_pool(query, pool, TransferOptions(), np.random.default_rng(0))
    assert plain.rewards.tolist() == [0.0]  # distances² 1.62 (row 0) vs 4.02 (row 1)
    # with the action column scaled down by 100 it hardly counts: row 1
    std = (np.zeros(3), np.array([1.0, 100.0, 1.0]))
    assert nearest_in_pool(query, pool, TransferOptions(), np.random.default_rng(0), std).rewards.tolist() == [1.0]
    unique = nearest_in_pool(np.repeat(query, 2, 0), pool, TransferOptions(replace=False), np.random.default_rng(0), std)
    assert sorted(unique.rewards.tolist()) == [0.0, 1.0]


class _NoDynamics(gym.Wrapper):
    """The env without its batch dynamics: simulate falls back to reset/step."""

    @property
    def unwrapped(self):
        return self


def test_simulate_batch_equals_reset_step():
    env = gym.make("PoleSwingUp-v0")
    rng = np.random.default_rng(0)
    states = rng.uniform([-1, -1, -0.2, -1], [1, 1, 0.2, 1], size=(6, 4))
    actions = np.array([0, 1, 1, 0, 1, 0])
    batch = simulate(states, actions, env, np.random.default_rng(1), "X")
    slow = simulate(states, actions, _NoDynamics(gym.make("PoleSwingUp-v0")), np.random.default_rng(1), "X")
    np.testing.assert_allclose(slow.next_obs, batch.next_obs, atol=1e-6)  # float32 observations
    np.testing.assert_array_equal(slow.terminated, batch.terminated)
    np.testing.assert_array_equal(batch.truncated, ~batch.terminated)
    expected = env.unwrapped.dynamics(states, actions)[0]
    np.testing.assert_array_equal(batch.next_obs, expected)


def test_transfer_predictions_for_a_deterministic_mapping():
    """A mapping without std (a hand-coded one) can use every step but the std ones."""
    env = gym.make("PoleSwingUp-v0")
    pool = collect_transitions(env, 50, seed=1, states="uniform")
    predicted = pool.triplets()[[3, 3, 7]]
    out = transfer_predictions(predicted, None, mode="nearest", options=TransferOptions(),
                               target_action_values=pool.action_values, rng=np.random.default_rng(0),
                               target_pool=pool)
    assert out == pool[[3, 3, 7]]
    sim = transfer_predictions(predicted, None, mode="simulate", options=TransferOptions(actions="all"),
                               target_action_values=pool.action_values, rng=np.random.default_rng(0), env=env)
    assert sim.actions.tolist() == [0, 1] * 3 and np.array_equal(sim.obs[::2], pool.obs[[3, 3, 7]])
    with pytest.raises(ValueError, match=r"'std' parameter of transfer_predictions must be the predictive std"):
        transfer_predictions(predicted, None, mode="nearest", options=TransferOptions(posterior="sample"),
                             target_action_values=pool.action_values, rng=np.random.default_rng(0), target_pool=pool)
    with pytest.raises(ValueError, match=r"'env' parameter of transfer_predictions must be a target gymnasium.Env"):
        transfer_predictions(predicted, None, mode="simulate", options=TransferOptions(),
                             target_action_values=pool.action_values, rng=np.random.default_rng(0))


# ---------------------------------------------------- InterTaskMapping and TrLSPI
def test_inter_task_mapping_satisfies_the_protocol(mc_psu):
    src, tgt, _, chi = mc_psu
    assert isinstance(chi, Mapping)
    assert not isinstance(InterTaskMapping(), Mapping)  # unfitted: no fitted attributes
    np.testing.assert_array_equal(chi.source_action_values_, src.action_values)
    np.testing.assert_array_equal(chi.target_action_values_, tgt.action_values)


@pytest.mark.parametrize(
    "mode, kwargs",
    [("nearest", dict(replace=False)), ("nearest", dict(k_nearest=3, posterior="sample")),
     ("simulate", dict(actions="all", std_quantile=0.5)), ("simulate", dict(balance_actions=True))],
)
def test_options_object_equals_keywords(mc_psu, mode, kwargs):
    src, _, env, chi = mc_psu
    by_kw = chi.transfer(src[:60], mode=mode, env=env, random_state=2, **kwargs)
    by_obj = chi.transfer(src[:60], mode=mode, env=env, random_state=2, options=TransferOptions(**kwargs))
    assert by_kw == by_obj
    assert by_kw != chi.transfer(src[:60], mode=mode, env=env, random_state=2)
    a = TrLSPI(env, chi, n_transfer=80, mode=mode, random_state=1, **LSPI_SMALL, **kwargs).learn()
    b = TrLSPI(env, chi, n_transfer=80, mode=mode, random_state=1, transfer_options=TransferOptions(**kwargs),
               **LSPI_SMALL).learn()
    assert a.transfer_options == b.transfer_options == TransferOptions(**kwargs)
    assert a.transferred_ == b.transferred_
    np.testing.assert_array_equal(a.weights_, b.weights_)


def test_options_object_errors(mc_psu):
    src, _, env, chi = mc_psu
    with pytest.raises(ValueError, match=r"'options' parameter of InterTaskMapping.transfer must be None when"):
        chi.transfer(src[:5], options=TransferOptions(replace=False), k_nearest=2)
    with pytest.raises(TypeError, match=r"'options' parameter of InterTaskMapping.transfer must be None or a"):
        chi.transfer(src[:5], options={"replace": False})
    with pytest.raises(ValueError, match=r"'actions' parameter of InterTaskMapping.transfer must be 'decoded' when"):
        chi.transfer(src[:5], options=TransferOptions(actions="all"))
    with pytest.raises(ValueError, match=r"'transfer_options' parameter of TrLSPI must be None when"):
        TrLSPI(env, chi, transfer_options=TransferOptions(), replace=False)
    with pytest.raises(ValueError, match=r"'k_nearest' parameter of TrLSPI must be left at its default"):
        TrLSPI(env, chi, mode="simulate", transfer_options=TransferOptions(k_nearest=2))


def test_trlspi_max_std_through_the_options_object(mc_psu):
    src, _, env, chi = mc_psu
    _, sd = chi.predict(src.triplets(), return_std=True)
    thr = float(np.median(chi.uncertainty(sd)))
    agent = TrLSPI(env, chi, n_transfer=300, mode="simulate", random_state=0,
                   transfer_options=TransferOptions(max_std=thr), **LSPI_SMALL).learn()
    assert len(agent.transferred_) == int(np.sum(chi.uncertainty(sd) <= thr)) < 300


def test_trlspi_passes_its_options_to_another_mapping():
    """TrLSPI hands one TransferOptions to any Mapping: the hand-coded mirror of PoleSwingUp."""
    from gym_transfer.mapping import HandCodedMapping

    env = gym.make("PoleSwingUp-v0")
    av = np.array([-1.0, 1.0])
    src = collect_transitions(env, 120, seed=3, states="uniform")
    pool = collect_transitions(env, 100, seed=4, states="uniform")
    chi = HandCodedMapping(-np.eye(4), [1, 0], source=av, target=av).fit(src, pool)
    for kwargs in (dict(), dict(replace=False), dict(k_nearest=3)):
        agent = TrLSPI(env, chi, n_transfer=120, random_state=5, **LSPI_SMALL, **kwargs).learn()
        # len(src) == n_transfer: no subsample, the first draw seeds the transfer
        seed = int(np.random.default_rng(5).integers(2**31 - 1))
        assert agent.transferred_ == chi.transfer(src, random_state=seed, **kwargs)
        if kwargs.get("replace") is False:  # 120 samples, pool of 100: each pool sample once or twice
            counts = np.unique(agent.transferred_.obs[:, 0], return_counts=True)[1]
            assert counts.max() <= 2 and len(counts) == 100
    with pytest.raises(ValueError, match=r"'options' parameter of HandCodedMapping.transfer must be without std_quantile"):
        chi.transfer(src, options=TransferOptions(posterior="sample"))


def test_trlspi_takes_any_mapping_through_the_protocol():
    """No fit, no source_/target_: the protocol attributes are enough for "simulate"."""
    from gym_transfer.mapping import HandCodedMapping

    env = gym.make("PoleSwingUp-v0")
    av = np.array([-1.0, 1.0])
    chi = HandCodedMapping(-np.eye(4), [1, 0], source=av, target=av)
    assert isinstance(chi, Mapping) and getattr(chi, "source_", None) is None
    src = collect_transitions(env, 90, seed=3, states="uniform")
    agent = TrLSPI(env, chi, source_samples=src, n_transfer=90, mode="simulate", random_state=0, **LSPI_SMALL).learn()
    np.testing.assert_array_equal(agent.transferred_.obs, np.clip(-src.obs, *env.unwrapped.sampling_bounds))
    np.testing.assert_array_equal(agent.transferred_.actions, 1 - src.actions)
    with pytest.raises(ValueError, match=r"'source_samples' parameter of TrLSPI must be given when the mapping keeps"):
        TrLSPI(env, chi, mode="simulate")


def test_transfer_predictions_pool_errors_name_the_caller():
    """The look-up refuses a pool that is not Transitions, is empty or has another
    triplet width, naming the caller passed as ``owner``, before any look-up."""
    env = gym.make("PoleSwingUp-v0")
    pool = collect_transitions(env, 20, seed=2, states="uniform")
    predicted = pool.triplets()[:4]

    def run(target_pool, owner="Caller.transfer"):
        return transfer_predictions(predicted, None, mode="nearest", options=TransferOptions(),
                                    target_action_values=pool.action_values, rng=np.random.default_rng(0),
                                    target_pool=target_pool, owner=owner)

    msg = "The 'target_pool' parameter of Caller.transfer must be a gym_transfer.Transitions. Got 'ndarray' instead."
    with pytest.raises(TypeError, match=re.escape(msg)):
        run(pool.triplets())
    with pytest.raises(TypeError, match=re.escape(msg.replace("'ndarray'", "'NoneType'"))):
        run(None)
    msg = ("The 'target_pool' parameter of Caller.transfer must be a Transitions with at least 1 samples. "
           "Got '0 samples' instead.")
    with pytest.raises(ValueError, match=re.escape(msg)):
        run(pool[:0])
    narrow = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 5, seed=0)
    msg = "The 'target_pool' parameter of Caller.transfer must be of triplet width 9. Got 'width 5' instead."
    with pytest.raises(ValueError, match=re.escape(msg)):
        run(narrow)
    assert run(pool) == pool[:4]  # the same call with a valid pool: each row is its own nearest


_MSG = "The '{}' parameter of Owner.transfer must be {}. Got {} instead."


@pytest.mark.parametrize(
    ("mode", "kwargs", "exc", "param", "expected", "got"),
    [
        ("teleport", {}, ValueError, "mode", "one of 'nearest', 'simulate'", "'teleport'"),
        ("nearest", dict(actions="some"), ValueError, "actions", "one of 'decoded', 'all'", "'some'"),
        ("nearest", dict(actions="all"), ValueError, "actions",
         "'decoded' when mode='nearest' (a pool sample has one action)", "'all'"),
        ("simulate", dict(actions="all", balance_actions=True), ValueError, "balance_actions",
         "False when actions='all' (already balanced)", "True"),
        ("nearest", dict(balance_actions=1), TypeError, "balance_actions", "a bool", "1"),
        ("nearest", dict(replace="no"), TypeError, "replace", "a bool", "'no'"),
        ("nearest", dict(k_nearest=0), ValueError, "k_nearest", "an int >= 1", "0"),
        ("nearest", dict(k_nearest=2, replace=False), ValueError, "k_nearest", "1 when replace=False", "2"),
        ("simulate", dict(replace=False), ValueError, "replace",
         "left at its default when mode='simulate' (no pool look-up)", "False"),
        ("simulate", dict(k_nearest=2), ValueError, "k_nearest",
         "left at its default when mode='simulate' (no pool look-up)", "2"),
        ("nearest", dict(std_quantile=0.5, max_std=2.0), ValueError, "max_std", "None when std_quantile is given", "2.0"),
        ("nearest", dict(std_quantile=0.0), ValueError, "std_quantile", "in (0.0, 1.0]", "0.0"),
        ("nearest", dict(max_std=math.inf), ValueError, "max_std", "in (0.0, inf)", "inf"),
        ("nearest", dict(posterior="mode"), ValueError, "posterior", "one of 'mean', 'sample'", "'mode'"),
        ("nearest", dict(posterior="sample", posterior_scale=-0.5), ValueError, "posterior_scale", "in [0.0, inf)",
         "-0.5"),
        ("nearest", dict(posterior_scale=0.5), ValueError, "posterior_scale", "left at 1.0 when posterior='mean'",
         "0.5"),
    ],
)
def test_every_option_error_is_exact(mode, kwargs, exc, param, expected, got):
    with pytest.raises(exc, match="^" + re.escape(_MSG.format(param, expected, got)) + "$"):
        TransferOptions.from_kwargs("Owner.transfer", mode, **kwargs)


def test_options_at_their_boundaries_are_accepted_and_normalised():
    opts = TransferOptions.from_kwargs("X", "nearest", std_quantile=1, balance_actions=np.bool_(False),
                                       replace=np.bool_(False), k_nearest=np.int64(1))
    assert opts.std_quantile == 1.0 and type(opts.std_quantile) is float
    assert opts.balance_actions is False and opts.replace is False and type(opts.k_nearest) is int
    zero = TransferOptions.from_kwargs("X", "simulate", actions="all", posterior="sample", posterior_scale=0)
    assert zero.posterior_scale == 0.0 and type(zero.posterior_scale) is float and zero.actions == "all"
    assert TransferOptions.from_kwargs("X", None, max_std=1e-9).max_std == 1e-9
    assert TransferOptions.from_kwargs("X", "simulate").as_dict() == {
        "actions": "decoded", "balance_actions": False, "replace": True, "k_nearest": 1, "std_quantile": None,
        "max_std": None, "posterior": "mean", "posterior_scale": 1.0}


def test_simulate_mode_clips_into_the_sampling_box_and_decodes_actions():
    env = gym.make("PoleSwingUp-v0")
    lo, hi = env.unwrapped.sampling_bounds
    rng = np.random.default_rng(3)
    d = 4
    predicted = np.zeros((6, 2 * d + 1))
    predicted[:, :d] = rng.uniform(-3, 3, size=(6, d)) * (hi - lo)  # mostly outside the box
    predicted[:, d] = [-5.0, -0.2, 0.1, 0.9, 3.0, 0.0]  # action values to decode (ties -> index 0)
    out = transfer_predictions(predicted, None, mode="simulate", options=TransferOptions(),
                               target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0), env=env)
    np.testing.assert_array_equal(out.obs, np.clip(predicted[:, :d], lo, hi))
    assert ((out.obs == lo) | (out.obs == hi)).any(axis=1).sum() >= 4  # the clip did act
    assert out.actions.tolist() == [0, 0, 1, 1, 1, 0]
    nxt, rew, term = env.unwrapped.dynamics(out.obs, out.actions)
    np.testing.assert_array_equal(out.next_obs, nxt)
    np.testing.assert_array_equal(out.rewards, rew)
    np.testing.assert_array_equal(out.terminated, term)
    np.testing.assert_array_equal(out.truncated, ~term)
    # actions="all": every action at every clipped state, state by state
    every = transfer_predictions(predicted, None, mode="simulate", options=TransferOptions(actions="all"),
                                 target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0), env=env)
    assert every.actions.tolist() == [0, 1] * 6
    np.testing.assert_array_equal(every.obs, np.repeat(out.obs, 2, axis=0))
    msg = ("The 'env' parameter of Caller must be an env with a Box observation space of shape (4,). Got "
           f"{gym.make('gym_transfer/MountainCar-v0').observation_space!r} instead.")
    with pytest.raises(TypeError, match="^" + re.escape(msg) + "$"):
        transfer_predictions(predicted, None, mode="simulate", options=TransferOptions(), owner="Caller",
                             target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0),
                             env=gym.make("gym_transfer/MountainCar-v0"))


# ---------------------------------------------------- session 5: simulate without the envs' extras
class _PlainEnv(gym.Env):
    """An env with neither batch dynamics nor sampling bounds: reset takes a state, step
    moves it by ±0.1 plus ``noise`` from the env's own seeded RNG, terminating past 4."""

    observation_space = gym.spaces.Box(-5.0, 5.0, (2,), dtype=np.float64)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, noise: float = 0.0, shift: float = 0.0):
        self.noise, self.shift, self.s = noise, shift, np.zeros(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = np.asarray(options["state"], float) + self.shift if options else np.zeros(2)
        return self.s.copy(), {}

    def step(self, action):
        self.s = self.s + (0.1 if action == 1 else -0.1) + self.noise * self.np_random.normal(size=2)
        return self.s.copy(), float(self.s[0]), bool(self.s[0] > 4.0), False, {}


def test_simulate_mode_of_a_plain_env_clips_into_its_observation_space_and_steps_each_sample():
    predicted = np.array([[7.0, -9.0, 0.8, 0.0, 0.0],  # outside the space: clipped to (5, -5)
                          [3.95, 0.5, -0.3, 0.0, 0.0],  # action value -0.3: action 0
                          [4.0, 1.0, 2.0, 0.0, 0.0]])
    out = transfer_predictions(predicted, None, mode="simulate", options=TransferOptions(),
                               target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0),
                               env=_PlainEnv())
    np.testing.assert_array_equal(out.obs, [[5.0, -5.0], [3.95, 0.5], [4.0, 1.0]])
    assert out.actions.tolist() == [1, 0, 1] and out.action_values.tolist() == [0.0, 1.0]
    np.testing.assert_allclose(out.next_obs, [[5.1, -4.9], [3.85, 0.4], [4.1, 1.1]], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out.rewards, out.next_obs[:, 0])
    assert out.terminated.tolist() == [True, False, True] and out.truncated.tolist() == [False, True, False]


def test_simulate_seeds_a_stochastic_env_from_the_generator():
    states, actions = np.zeros((3, 2)), np.array([0, 1, 1])
    runs = [simulate(states, actions, _PlainEnv(noise=0.1), np.random.default_rng(k), "X") for k in (5, 5, 6)]
    assert runs[0] == runs[1] and runs[0] != runs[2]
    # the reset seed is drawn from a wide range: 40 generators, 40 different first steps
    firsts = {simulate(states[:1], actions[:1], _PlainEnv(noise=0.1), np.random.default_rng(k), "X").next_obs[0, 0]
              for k in range(40)}
    assert len(firsts) == 40


def test_simulate_seeds_the_env_once_with_the_generators_draw_below_2_31_minus_1():
    # the per-sample path seeds the env's reset with int(rng.integers(2**31 - 1)), the same draw
    # as LSPI.learn and collect_transitions: a seeded transfer stays reproducible across versions
    class Recording(_PlainEnv):
        def reset(self, *, seed=None, options=None):
            self.seeds = [*getattr(self, "seeds", []), seed]
            return super().reset(seed=seed, options=options)

    for k in (0, 1, 2, 3):
        env = Recording()
        simulate(np.zeros((2, 2)), np.array([0, 1]), env, np.random.default_rng(k), "X")
        assert env.seeds == [int(np.random.default_rng(k).integers(2**31 - 1)), None, None]


def test_simulate_refuses_an_env_that_does_not_take_the_state_exactly():
    msg = ("The 'env' parameter of X must be an env whose reset(options={'state': s}) sets the state exactly, "
           "for mode='simulate' (else use mode='nearest'). Got '_PlainEnv' instead.")
    with pytest.raises(ParameterTypeError, match="^" + re.escape(msg) + "$"):
        simulate(np.zeros((2, 2)), np.array([0, 1]), _PlainEnv(shift=1e-5), np.random.default_rng(0), "X")
    # within atol=1e-6 it is taken
    assert len(simulate(np.zeros((2, 2)), np.array([0, 1]), _PlainEnv(shift=5e-7), np.random.default_rng(0), "X")) == 2


def test_simulate_takes_batch_dynamics_that_return_integer_flags():
    # the dynamics' outputs are converted before use: ~ of 0/1 integer flags would be bitwise
    class ListDynamics(_PlainEnv):
        def dynamics(self, states, actions):
            nxt = states + np.where(np.asarray(actions) == 1, 0.1, -0.1)[:, None]
            return nxt, nxt[:, 0], (nxt[:, 0] > 4.0).astype(np.int64)  # 0/1 flags as integers

    states, actions = np.array([[4.0, 0.0], [1.0, 2.0]]), np.array([1, 0])
    out = simulate(states, actions, ListDynamics(), np.random.default_rng(0), "X")
    assert out.terminated.tolist() == [True, False] and out.truncated.tolist() == [False, True]
    np.testing.assert_allclose(out.next_obs, [[4.1, 0.1], [0.9, 1.9]], rtol=0, atol=1e-12)
    assert out.rewards.tolist() == out.next_obs[:, 0].tolist()


def test_confident_mask_is_a_boolean_mask_inclusive_at_its_threshold():
    u = np.array([0.75, 2.0, 0.375, 2.25])
    none = confident_mask(u, TransferOptions(), "X")
    assert none.dtype == np.bool_ and none.shape == (4,) and none.all()
    assert confident_mask(u, TransferOptions(std_quantile=1.0), "X").all()  # the quantile 1 is the largest u
    assert confident_mask(u, TransferOptions(max_std=0.375), "X").tolist() == [False, False, True, False]
    with pytest.raises(ValueError, match="^" + re.escape(
            "X: no sample has a χ uncertainty <= max_std=0.1 (smallest 0.375); raise max_std.") + "$"):
        confident_mask(u, TransferOptions(max_std=0.1), "X")


def test_nearest_in_pool_standardises_both_sides_and_draws_among_the_k_nearest():
    rng = np.random.default_rng(8)
    obs, nxt = rng.normal(size=(30, 1)) * 3 + 5, rng.normal(size=(30, 1)) * 3 + 5
    pool = _pool(obs, rng.integers(2, size=30), nxt)
    loc, sc = np.array([5.0, 0.0, 5.0]), np.array([3.0, 0.5, 0.1])  # a shift as well as a scale
    query = pool.triplets()[:12] + rng.normal(size=(12, 3)) * 0.3
    d2 = ((((query - loc) / sc)[:, None, :] - ((pool.triplets() - loc) / sc)[None]) ** 2).sum(-1)
    got = nearest_in_pool(query, pool, TransferOptions(), np.random.default_rng(0), (loc, sc))
    assert got.rewards.tolist() == d2.argmin(axis=1).astype(float).tolist()
    # k_nearest=3: each draw is one of the 3 nearest, from the generator given (same seed, same draws)
    opts = TransferOptions(k_nearest=3)
    many = np.repeat(query, 20, axis=0)
    a = nearest_in_pool(many, pool, opts, np.random.default_rng(1), (loc, sc)).rewards.astype(int)
    b = nearest_in_pool(many, pool, opts, np.random.default_rng(1), (loc, sc)).rewards.astype(int)
    top3 = np.argsort(d2, axis=1, kind="stable")[:, :3]
    assert np.array_equal(a, b) and all(r in top3[i // 20] for i, r in enumerate(a))
    assert {len(set(a[i * 20:(i + 1) * 20])) for i in range(12)} == {3}  # all three drawn for every query


def test_balanced_actions_split_a_tied_block_in_sample_order():
    # ten 0.0, ten 1.0, ten 0.5: the 0.5 block straddles the halfway rank, and the stable order
    # gives its first five samples (20-24) the lower action, its last five (25-29) the upper
    values = np.repeat([0.0, 1.0, 0.5], 10)
    got = balanced_actions(values, np.array([-1.0, 1.0]))
    assert got.dtype == np.int64
    assert got.tolist() == [0] * 10 + [1] * 10 + [0] * 5 + [1] * 5


def test_uncertainty_without_a_scale_is_the_row_mean():
    std = np.array([[1.0, 3.0], [0.5, 0.5]])
    np.testing.assert_array_equal(uncertainty(std), [2.0, 0.5])


def test_transfer_predictions_checks_the_mode_rules_and_names_its_owner():
    # transfer_predictions is the one path every mapping's transfer takes: its own checks must
    # apply the mode's rules and name the caller (transfer survivors 4, 5, 12, 38, 47, 70)
    Y = np.array([[0.0, 0.0, 1.0, 0.1, 0.0], [1.0, 1.0, -1.0, 1.1, 1.0]])
    sd = np.array([[0.1] * 5, [0.2] * 5])
    kw = dict(target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"^The 'actions' parameter of Own must be 'decoded' when mode='nearest'"):
        transfer_predictions(Y, sd, mode="nearest", options=TransferOptions(actions="all"), owner="Own", **kw)
    with pytest.raises(ValueError, match=r"^The 'mode' parameter of Own must be one of 'nearest', 'simulate'"):
        transfer_predictions(Y, sd, mode="teleport", options=TransferOptions(), owner="Own", **kw)
    for opts in (TransferOptions(std_quantile=0.5), TransferOptions(max_std=1.0)):  # either filter alone needs std
        with pytest.raises(ValueError, match=r"^The 'std' parameter of Own must be the predictive std"):
            transfer_predictions(Y, None, mode="simulate", options=opts, env=_PlainEnv(), owner="Own", **kw)
    with pytest.raises(ValueError, match=r"^Own: no sample has a χ uncertainty <= max_std=0.01 \(smallest 0.1\)"):
        transfer_predictions(Y, sd, mode="simulate", options=TransferOptions(max_std=0.01), env=_PlainEnv(),
                             owner="Own", **kw)
    # without a standardisation the filter works in target units: the row of std 0.1 is kept
    out = transfer_predictions(Y, sd, mode="simulate", options=TransferOptions(max_std=0.15), env=_PlainEnv(),
                               owner="Own", **kw)
    np.testing.assert_array_equal(out.obs, [[0.0, 0.0]])
    with pytest.raises(ParameterTypeError, match=r"^The 'env' parameter of Own must be an env whose reset"):
        transfer_predictions(Y, None, mode="simulate", options=TransferOptions(), env=_PlainEnv(shift=1e-5),
                             owner="Own", **kw)


def test_a_target_pool_of_one_sample_is_enough_for_nearest():
    # at least 1 sample, as the message says (transfer survivors 108, 109: one sample refused)
    pool = Transitions(obs=[[0.5, 0.5]], actions=[1], rewards=[2.0], next_obs=[[0.6, 0.6]], terminated=[False],
                       truncated=[True], action_values=[-1.0, 1.0])
    Y = np.array([[0.0, 0.0, 1.0, 0.1, 0.0], [1.0, 1.0, -1.0, 1.1, 1.0]])
    out = transfer_predictions(Y, None, mode="nearest", options=TransferOptions(), target_pool=pool,
                               target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0))
    assert len(out) == 2 and np.array_equal(out.obs, [[0.5, 0.5], [0.5, 0.5]]) and out.rewards.tolist() == [2.0, 2.0]
    with pytest.raises(ValueError, match=r"^The 'target_pool' parameter of transfer_predictions must be a "
                                         r"Transitions with at least 1 samples. Got '0 samples' instead.$"):
        transfer_predictions(Y, None, mode="nearest", options=TransferOptions(), target_pool=pool[:0],
                             target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(0))
