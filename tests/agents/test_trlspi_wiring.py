"""TrLSPI end to end (issue 15): what LSPI is fit on, how the source is subsampled, that
every transfer option reaches the mapping, and that a real mapping beats a broken one.

Each test here was checked against a bug planted by hand (docs/testing.md lists them):
LSPI fit on χ's random target pool, subsampling with replacement, an option dropped on
its way to ``mapping.transfer``.
"""

from __future__ import annotations

import re
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer import Transitions, collect_transitions
from gym_transfer.agents import LSPI, NotFittedError, PolynomialBasis, TrLSPI, evaluate
from gym_transfer.mapping import HandCodedMapping, InterTaskMapping
from gym_transfer.mapping.transfer import TransferOptions

pytestmark = pytest.mark.filterwarnings("ignore::gym_transfer.agents.ConvergenceWarning")

BASIS = PolynomialBasis(4, 2, low=[-3, -2, -0.35, -2], high=[3, 2, 0.35, 2])
SMALL = {"basis": BASIS, "max_iter": 15}


@pytest.fixture(scope="module")
def setup():
    source_env = gym.make("gym_transfer/MountainCar-v0")
    env = gym.make("PoleSwingUp-v0")
    with warnings.catch_warnings():  # a deliberately tiny fit: its solvers stop at their caps
        warnings.simplefilter("ignore")
        mapping = InterTaskMapping(n_atoms=12, n_pseudo_inputs=15, gp_max_iter=10, sc_max_iter=5,
                                   random_state=0, verbose=0).fit(
            collect_transitions(source_env, 300, seed=0, states="uniform"),
            collect_transitions(env, 200, seed=0, states="uniform"),
        )
    source = collect_transitions(source_env, 400, seed=1, states="uniform")
    return env, mapping, source


def _row_index(rows: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Index in ``table`` of each row of ``rows`` (every row must occur; first match)."""
    eq = (rows[:, None, :] == table[None, :, :]).all(axis=2)
    assert eq.any(axis=1).all(), "a row is not in the table"
    return eq.argmax(axis=1)


# ------------------------------------------------------------------ what LSPI sees
def test_lspi_is_fit_on_exactly_the_transferred_set(setup):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=250, random_state=0, **SMALL).learn()
    # LSPI.fit is deterministic given the samples: refitting on transferred_ must give
    # the agent's weights bit for bit, and fitting on anything else (e.g. χ's random
    # target pool, a planted bug no other test caught) must not.
    ref = LSPI(env, basis=BASIS, gamma=agent.gamma, max_iter=15).fit(agent.transferred_)
    np.testing.assert_array_equal(agent.weights_, ref.weights_)
    assert agent.n_iter_ == ref.n_iter_
    pool_fit = LSPI(env, basis=BASIS, gamma=agent.gamma, max_iter=15).fit(mapping.target_)
    assert not np.allclose(agent.weights_, pool_fit.weights_)  # the check above can tell them apart
    # and transferred_ is what the mapping gives for the source samples used
    assert agent.transferred_ == mapping.transfer(agent.source_used_)


def test_source_is_subsampled_without_replacement(setup):
    env, mapping, source = setup
    # 350 of 400: drawn with replacement, about 130 would repeat (birthday bound), so
    # an all-distinct draw is the without-replacement one.
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=350, random_state=3, **SMALL).learn()
    idx = _row_index(agent.source_used_.triplets(), source.triplets())
    assert len(agent.source_used_) == 350 and len(np.unique(idx)) == 350
    # a different seed draws a different subset (the draw is seeded, not a fixed prefix)
    other = TrLSPI(env, mapping, source_samples=source, n_transfer=350, random_state=4, **SMALL).learn()
    assert set(_row_index(other.source_used_.triplets(), source.triplets())) != set(idx)
    assert set(idx) != set(range(350))


def test_a_smaller_source_is_used_whole(setup):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source[:120], n_transfer=300, random_state=0, **SMALL).learn()
    assert agent.source_used_ == source[:120] and len(agent.transferred_) == 120


# ------------------------------------------------------------- options reach χ
# TrLSPI(option=v).transferred_ must equal mapping.transfer(source_used_, option=v), and
# differ from the default transfer (so a dropped option cannot pass). The options below
# are deterministic given the source samples (no draw in "nearest" with k_nearest=1,
# batch dynamics in "simulate"), so no seed has to be matched.
DETERMINISTIC_OPTIONS = [
    ({"mode": "simulate"}, {"mode": "simulate"}),
    ({"balance_actions": True}, {"balance_actions": True}),
    ({"replace": False}, {"replace": False}),
    ({"std_quantile": 0.5}, {"std_quantile": 0.5}),
    ({"mode": "simulate", "std_quantile": 0.3}, {"mode": "simulate", "std_quantile": 0.3}),
    ({"mode": "simulate", "balance_actions": True}, {"mode": "simulate", "balance_actions": True}),
    # posterior="sample" with scale 0 is the mean without consuming random numbers:
    # equal to the default only if posterior_scale arrives as given
    ({"posterior": "sample", "posterior_scale": 0.0}, {}),
]


@pytest.mark.parametrize(("trlspi_kwargs", "transfer_kwargs"), DETERMINISTIC_OPTIONS)
def test_each_option_reaches_the_mapping(setup, trlspi_kwargs, transfer_kwargs):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=200, random_state=0,
                   **trlspi_kwargs, **SMALL).learn()
    expected = mapping.transfer(agent.source_used_, env=env, **transfer_kwargs)
    assert agent.transferred_ == expected
    if transfer_kwargs:
        assert expected != mapping.transfer(agent.source_used_), "the option changes nothing on this data"


def test_actions_all_reaches_the_mapping(setup):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=201, mode="simulate", actions="all",
                   random_state=0, **SMALL).learn()
    assert len(agent.source_used_) == 101
    full = mapping.transfer(agent.source_used_, mode="simulate", env=env, actions="all")
    assert len(full) == 202 and agent.transferred_ == full[:201]
    # every action at every mapped state, state by state
    np.testing.assert_array_equal(agent.transferred_.actions, np.tile([0, 1], 101)[:201])
    np.testing.assert_array_equal(agent.transferred_.obs[0::2][:100], agent.transferred_.obs[1::2][:100])


def test_posterior_sample_reaches_the_mapping(setup):
    env, mapping, source = setup
    mean = TrLSPI(env, mapping, source_samples=source, n_transfer=200, mode="simulate",
                  random_state=0, **SMALL).learn()
    draw = TrLSPI(env, mapping, source_samples=source, n_transfer=200, mode="simulate", posterior="sample",
                  posterior_scale=2.0, random_state=0, **SMALL).learn()
    assert draw.source_used_ == mean.source_used_  # same subsample: only the draw differs
    # the mean prediction, clipped: a draw at scale 2 moves almost every state off it
    moved = np.abs(draw.transferred_.obs - mean.transferred_.obs).max(axis=1) > 1e-9
    assert moved.mean() > 0.9
    # the draws' spread grows with posterior_scale (so the scale reached the mapping)
    small = TrLSPI(env, mapping, source_samples=source, n_transfer=200, mode="simulate", posterior="sample",
                   posterior_scale=0.5, random_state=0, **SMALL).learn()
    spread = [np.abs(a.transferred_.obs - mean.transferred_.obs).mean() for a in (small, draw)]
    assert spread[1] > 2 * spread[0], spread


def test_k_nearest_reaches_the_mapping(setup):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=200, k_nearest=3,
                   random_state=0, **SMALL).learn()
    pool = mapping.target_
    P = (pool.triplets() - mapping.target_mean_) / mapping.target_scale_
    Y = (mapping.predict(agent.source_used_.triplets()) - mapping.target_mean_) / mapping.target_scale_
    d = ((Y[:, None, :] - P[None, :, :]) ** 2).sum(axis=2)
    rank = np.argsort(np.argsort(d, axis=1, kind="stable"), axis=1, kind="stable")
    chosen = _row_index(agent.transferred_.triplets(), pool.triplets())  # uniform pool rows are distinct
    r = rank[np.arange(len(chosen)), chosen]
    assert r.max() <= 2  # always among the 3 nearest
    # uniform among them: each rank about a third (binomial sd ~ 6.7 of 200)
    counts = np.bincount(r, minlength=3)
    assert counts.min() >= 40, counts


# ------------------------------------------------------------------ quality
@pytest.mark.slow
def test_a_real_mapping_beats_an_untrained_and_a_shuffled_one():
    """TrLSPI from PoleSwingUp to itself with three hand-coded mappings on the same
    source samples: the identity (the true correspondence), an untrained one (every
    state to the pool's mean state and every action to one, the collapse towards the
    mean triplet of an untrained SPGP) and a shuffled
    one (the state variables permuted, x ↔ θ and ẋ ↔ θ̇).

    Measured (seeds 0-2: 4,000 uniform source samples, a pool of 4,000, default RBF
    basis, 5 greedy episodes capped at 1,000 steps; ~20 s): median control steps
    identity 1000 / 1000 / 465, untrained 11 / 12 / 12, shuffled 41 / 101 / 45. With 2,000 samples the identity's per-seed outcome is bimodal
    (17 ... 3000 over 8 seeds), hence 4,000.
    """
    env = gym.make("PoleSwingUp-v0")
    results: dict[str, list[float]] = {"identity": [], "untrained": [], "shuffled": []}
    for seed in range(3):
        source = collect_transitions(env, 4000, seed=100 + seed, states="uniform")
        pool = collect_transitions(env, 4000, seed=200 + seed, states="uniform")
        mappings = {
            "identity": HandCodedMapping.identity(env),
            "untrained": HandCodedMapping(np.zeros((4, 4)), [0, 0], source=env, target=env,
                                          state_offset=pool.obs.mean(axis=0)),
            "shuffled": HandCodedMapping(np.eye(4)[[2, 3, 0, 1]], [0, 1], source=env, target=env),
        }
        for name, chi in mappings.items():
            agent = TrLSPI(env, chi.fit(source, pool), n_transfer=4000, random_state=seed).learn()
            lengths = evaluate(agent, env, n_episodes=5, seed=seed, max_steps=1000).lengths
            results[name].append(float(np.median(lengths)))
    ident = np.array(results["identity"])
    broken = np.maximum(results["untrained"], results["shuffled"])
    # Margins: the identity's median over seeds was the 1,000 cap and its worst seed 465;
    # the broken mappings' best seed was 101. The bars (median >= 800, each seed >= 3x the
    # better broken mapping, broken <= 200) leave about a factor of two each way.
    assert np.median(ident) >= 800, results
    assert np.all(ident >= 3 * broken), results
    assert broken.max() <= 200, results


def test_acting_delegates_to_the_fitted_lspi(setup):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=150, random_state=0, **SMALL).learn()
    x = np.random.default_rng(0).uniform([-3, -2, -0.35, -2], [3, 2, 0.35, 2], size=(30, 4))
    q = agent.q_values(x)
    np.testing.assert_array_equal(q, agent.lspi_.q_values(x))
    assert q.shape == (30, 2) and np.ptp(q) > 0
    np.testing.assert_array_equal(agent.predict(x)[0], q.argmax(axis=1))
    np.testing.assert_allclose(agent.q_values(x[0]), q[0], rtol=1e-12)  # one row: (2,), not (1, 2)
    assert agent.predict(x[0])[0] == q[0].argmax() and agent.predict(x)[1] is None


# ---------------------------------------- what learn records (from mutmut's survivors)
def _same(a, b) -> bool:
    """Equal, NaN equal to NaN (the diagnostics' missing entries)."""
    if isinstance(a, float) and isinstance(b, float):
        return (np.isnan(a) and np.isnan(b)) or a == b
    return bool(np.array_equal(a, b)) if not isinstance(a, dict) else a.keys() == b.keys() and all(
        _same(a[k], b[k]) for k in a)


def test_learn_records_its_diagnostics_times_and_convergence(setup):
    from gym_transfer.env_protocol import sampling_bounds
    from gym_transfer.mapping.diagnostics import diagnostics

    env, mapping, source = setup
    t0 = time.perf_counter()
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=200, random_state=0, **SMALL).learn()
    wall = time.perf_counter() - t0
    expected = {**diagnostics(mapping, agent.transferred_, source=agent.source_used_, bounds=sampling_bounds(env)),
                "n_mixed": 0}
    assert _same(agent.diagnostics_, expected)
    assert np.isfinite(agent.diagnostics_["box_spread_mean"])  # the env's bounds were passed
    assert agent.n_mixed_ == 0
    assert (agent.n_iter_, agent.converged_) == (agent.lspi_.n_iter_, agent.lspi_.converged_)
    assert 0 < agent.transfer_time_ and 0 < agent.lspi_time_ and agent.transfer_time_ + agent.lspi_time_ <= wall


def test_too_few_source_samples_warn_once_with_the_counts(setup):
    env, mapping, source = setup
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        TrLSPI(env, mapping, source_samples=source[:120], n_transfer=300, random_state=0, **SMALL).learn()
    mine = [w for w in caught if "TrLSPI:" in str(w.message)]
    assert len(mine) == 1 and mine[0].category is UserWarning and mine[0].filename == __file__
    assert str(mine[0].message) == (
        "TrLSPI: n_transfer=300 needs 300 source samples but only 120 were given, so LSPI learns from 120 "
        "samples, not 300. Pass more source samples or set n_transfer <= 120.")
    # with mix_fraction the count includes the mixed samples; with exactly enough: no warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        TrLSPI(env, mapping, source_samples=source[:100], n_transfer=200, mix_fraction=0.25, random_state=0,
               **SMALL).learn()
        exact = TrLSPI(env, mapping, source_samples=source[:150], n_transfer=200, mix_fraction=0.25,
                       random_state=0, **SMALL).learn()
    mine = [str(w.message) for w in caught if "TrLSPI:" in str(w.message)]
    assert mine == ["TrLSPI: n_transfer=200 needs 150 source samples but only 100 were given, so LSPI learns "
                    "from 150 samples, not 200. Pass more source samples or set n_transfer <= 150."]
    assert exact.source_used_ == source[:150] and len(exact.transferred_) == 200


class _WrongTask:
    """A mapping that passes TrLSPI's checks but transfers into the wrong task: samples of
    another observation width, of other action values, or no Transitions at all."""

    def __init__(self, inner, how):
        self._inner, self._how = inner, how

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def transfer(self, source, *args, **kwargs):
        t = self._inner.target_[: len(source)]
        if self._how == "array":
            return t.triplets()
        fields = {k: getattr(t, k) for k in ("obs", "actions", "rewards", "next_obs", "terminated", "truncated")}
        if self._how == "width":
            fields["obs"], fields["next_obs"] = t.obs[:, :2], t.next_obs[:, :2]
            return Transitions(**fields, action_values=t.action_values)
        return Transitions(**fields, action_values=t.action_values * 2)


@pytest.mark.parametrize("how", ["width", "actions", "array"])
def test_a_transfer_into_another_task_is_refused(setup, how):
    env, mapping, source = setup
    agent = TrLSPI(env, _WrongTask(mapping, how), source_samples=source, n_transfer=50, random_state=0, **SMALL)
    with pytest.raises(RuntimeError, match=r"^mapping\.transfer did not return Transitions of the target env\.$"):
        agent.learn()
    assert agent.lspi_ is None


class _NoSource(_WrongTask):
    """The fitted mapping without its source_ (not part of the Mapping protocol)."""

    def __getattr__(self, name):
        if name == "source_":
            raise AttributeError(name)
        return getattr(self._inner, name)


def test_mapping_checks_are_exact(setup):
    env, mapping, source = setup
    with pytest.raises(NotFittedError, match="^" + re.escape(
            "The mapping given to TrLSPI is not fitted yet. Call mapping.fit(source, target) first.") + "$"):
        TrLSPI(env, InterTaskMapping(), source_samples=source, **SMALL).learn()  # checked at learn: fit later
    with pytest.raises(ValueError, match="^" + re.escape(
            "The 'mapping' parameter of TrLSPI must be fit for this target env (triplet width 9, action values "
            "[0.0, 1.0]). Got 'a mapping fit for triplet width 9, action values [-1.0, 1.0]' instead.") + "$"):
        TrLSPI(gym.make("CartPole-v1"), mapping, source_samples=source, basis=BASIS)
    with pytest.raises(ValueError, match="^" + re.escape(
            "The 'source_samples' parameter of TrLSPI must be given when the mapping keeps no source_. Got None "
            "instead.") + "$"):
        TrLSPI(env, _NoSource(mapping, "width"), **SMALL)
    assert TrLSPI(env, _NoSource(mapping, "width"), source_samples=source, **SMALL).source_samples is source
    with pytest.raises(ValueError, match="^" + re.escape(
            "The 'source_samples' parameter of TrLSPI must be from the mapping's source task (triplet width 5, "
            "action values [-1.0, 0.0, 1.0]). Got 'triplet width 9, action values [-1.0, 1.0]' instead.") + "$"):
        TrLSPI(env, mapping, source_samples=mapping.target_, **SMALL)
    # same widths and action values, another task: a warning naming both ids
    full = gym.make("gym_transfer/PoleSwingUpFull-v0")
    with pytest.warns(UserWarning) as rec:
        TrLSPI(full, mapping, source_samples=source, **SMALL)
    assert [str(w.message) for w in rec] == [
        "TrLSPI: the mapping was fit on target samples of 'PoleSwingUp-v0', but this agent's env is "
        "'gym_transfer/PoleSwingUpFull-v0'. χ maps into the task it was fit on; fit one for "
        "'gym_transfer/PoleSwingUpFull-v0' unless the two are meant to be the same task."]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same task under its other registered name: no warning
        TrLSPI(gym.make("gym_transfer/PoleSwingUp-v0"), mapping, source_samples=source, **SMALL)


def test_save_load_keeps_the_policy_and_the_transfer_settings(setup, tmp_path):
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=120, mix_fraction=0.25, gamma=0.9,
                   random_state=0, **SMALL).learn()
    back = TrLSPI.load(agent.save(tmp_path / "tr"), env=env)
    assert (back.mode, back.n_transfer, back.mix_fraction, back.gamma) == ("nearest", 120, 0.25, 0.9)
    assert (back.n_iter_, back.converged_) == (agent.n_iter_, agent.converged_)
    assert back.mapping is None and back.source_samples is None and back.env is env
    x = np.random.default_rng(2).uniform(-0.5, 0.5, size=(30, 4))
    np.testing.assert_array_equal(back.q_values(x), agent.q_values(x))
    np.testing.assert_array_equal(back.predict(x)[0], agent.predict(x)[0])
    np.testing.assert_array_equal(back.weights_, agent.weights_)
    plain = LSPI(env, basis=BASIS, max_iter=3, random_state=0).fit(mapping.target_).save(tmp_path / "plain")
    with pytest.raises(ValueError, match="^" + re.escape(
            f"{str(plain)!r} holds a plain LSPI policy, not a TrLSPI one: load it with LSPI.load.") + "$"):
        TrLSPI.load(plain)
    with pytest.raises(NotFittedError):
        TrLSPI(env, mapping, source_samples=source, **SMALL).save(tmp_path / "unfitted")


class _HalfFitted(_WrongTask):
    """The fitted mapping with one of its two fitted attributes reading None (a custom
    Mapping set up half-way)."""

    def __getattr__(self, name):
        return None if name == self._how else getattr(self._inner, name)


@pytest.mark.parametrize("missing", ["n_outputs_", "target_action_values_"])
def test_a_mapping_missing_either_fitted_attribute_is_not_fitted(setup, missing):
    # (mutmut: `n_out is None or target_av is None` -> `and` survived; the half-fitted
    # mapping then met int(None) or a width check reading "action values None")
    env, mapping, source = setup
    with pytest.raises(NotFittedError, match=r"^The mapping given to TrLSPI is not fitted yet\. Call mapping\.fit"):
        TrLSPI(env, _HalfFitted(mapping, missing), source_samples=source, **SMALL).learn()


class _NoTarget(_WrongTask):
    """The fitted mapping without target_ (like source_, not part of the Mapping protocol)."""

    def __getattr__(self, name):
        if name == "target_":
            raise AttributeError(name)
        return getattr(self._inner, name)

    def transfer(self, *args, **kwargs):
        return self._inner.transfer(*args, **kwargs)


def test_optional_attributes_may_be_missing(setup):
    # (mutmut: getattr(m, "target_") without its default, and `spec.id` read when the env
    # has no spec, survived) a mapping without target_, and an env made without gym.make
    # (spec None), skip the other-task check: no error, no warning
    from gym_transfer.envs.pole_swing_up import PoleSwingUpEnv

    env, mapping, source = setup
    bare = PoleSwingUpEnv()
    assert bare.spec is None
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", message="LSPI did not converge")  # max_iter=15 is a cap here
        for e, m in ((env, _NoTarget(mapping, "")), (bare, mapping), (bare, _NoTarget(mapping, ""))):
            agent = TrLSPI(e, m, source_samples=source, n_transfer=60, random_state=0, **SMALL).learn()
            assert len(agent.transferred_) == 60


@pytest.mark.parametrize("which", ["width", "action values"])
def test_source_samples_from_another_task_are_refused_by_either_difference(setup, which):
    # (mutmut: the source check's `or` -> `and` survived: the test refused a source that
    # differed in both at once)
    env, mapping, source = setup
    if which == "width":  # same action values [-1, 0, 1], 3-D states
        wrong = Transitions(np.c_[source.obs, source.obs[:, :1]], source.actions, source.rewards,
                            np.c_[source.next_obs, source.next_obs[:, :1]], source.terminated, source.truncated,
                            source.action_values)
        got = "triplet width 7, action values [-1.0, 0.0, 1.0]"
    else:  # same width 5, other action values
        wrong = Transitions(source.obs, source.actions, source.rewards, source.next_obs, source.terminated,
                            source.truncated, [-2.0, 0.0, 2.0])
        got = "triplet width 5, action values [-2.0, 0.0, 2.0]"
    with pytest.raises(ValueError, match="^" + re.escape(
            "The 'source_samples' parameter of TrLSPI must be from the mapping's source task (triplet width 5, "
            f"action values [-1.0, 0.0, 1.0]). Got '{got}' instead.") + "$"):
        TrLSPI(env, mapping, source_samples=wrong, **SMALL)


def test_too_few_source_samples_with_actions_all_count_every_action(setup):
    # (mutmut: the warning's count without the n_actions factor of actions="all" survived)
    env, mapping, source = setup
    with pytest.warns(UserWarning, match="TrLSPI:") as rec:
        agent = TrLSPI(env, mapping, source_samples=source[:50], n_transfer=200, mode="simulate", actions="all",
                       random_state=0, **SMALL).learn()
    assert [str(w.message) for w in rec if "TrLSPI:" in str(w.message)] == [
        "TrLSPI: n_transfer=200 needs 100 source samples but only 50 were given, so LSPI learns from 100 "
        "samples, not 200. Pass more source samples or set n_transfer <= 100."]
    assert len(agent.transferred_) == 100  # what the warning says is what happened


@pytest.mark.parametrize("option", [{"k_nearest": 3}, {"posterior": "sample"}])
def test_a_transfer_that_draws_is_seeded_by_random_state(setup, option):
    # (mutmut: the transfer's random_state dropped or None survived: with the default
    # options the nearest-neighbour transfer draws nothing, so every run looked seeded)
    env, mapping, source = setup
    kw = {"source_samples": source, "n_transfer": 150, **option, **SMALL}
    a, b = (TrLSPI(env, mapping, random_state=5, **kw).learn() for _ in range(2))
    assert a.source_used_ == b.source_used_ and a.transferred_ == b.transferred_
    # with the same source samples, another seed gives another transfer: it does draw
    d = TrLSPI(env, mapping, random_state=6, **{**kw, "n_transfer": len(source)}).learn()
    e = TrLSPI(env, mapping, random_state=5, **{**kw, "n_transfer": len(source)}).learn()
    assert d.source_used_ == e.source_used_ and d.transferred_ != e.transferred_


class _Spy(_WrongTask):
    """The fitted mapping, recording the random_state of each transfer."""

    def transfer(self, source, *args, **kwargs):
        self.seeds.append(kwargs["random_state"])
        return self._inner.target_[: len(source)]


def test_one_mixed_sample_and_the_mixed_part_seeded(setup):
    # (mutmut: `n_mix > 0` -> `> 1`, the mixed part's seed None or dropped, and the seed
    # bounds 2**31 - 1 -> 2 * 31 - 1 survived)
    env, mapping, source = setup
    one = TrLSPI(env, mapping, source_samples=source, n_transfer=100, mix_fraction=0.01, random_state=0,
                 **SMALL).learn()
    assert one.n_mixed_ == 1 and len(one.transferred_) == 100  # round(0.01 * 100) = 1 mixed sample
    spy = _Spy(mapping, "")
    spy.seeds = []
    runs = [TrLSPI(env, spy, source_samples=source, n_transfer=20, mix_fraction=0.5, random_state=s, basis=BASIS,
                   max_iter=2).learn() for s in [7, 7, *range(40)]]
    assert runs[0].transferred_ == runs[1].transferred_  # same seed, same mixed samples
    # each seed gives the transfer and the mixed part their own seeds: 40 distinct of 40
    # (a range of 61 seeds would repeat one with probability 1 - 1e-7)
    assert len(set(spy.seeds[2:])) == 40 and all(isinstance(s, int) for s in spy.seeds)
    assert len({r.transferred_.obs[10].tobytes() for r in runs[2:]}) == 40


# ------------------------------------ from session 4's mutmut run (main 1273a61)
def test_transfer_diagnostics_passes_the_mapping_and_the_source(setup):
    # (mutmut: the mapping or the source dropped or None survived: then the pool-relative
    # entries and chi_std_mean are NaN)
    from gym_transfer.agents.trlspi import transfer_diagnostics
    from gym_transfer.mapping.diagnostics import diagnostics

    env, mapping, source = setup
    used = source[:80]
    transferred = mapping.transfer(used, random_state=0)
    got = transfer_diagnostics(transferred, mapping, source=used)
    assert _same(got, diagnostics(mapping, transferred, source=used))
    assert np.isfinite([got["chi_std_mean"], got["spread_ratio_mean"], got["coverage"]]).all()
    alone = transfer_diagnostics(transferred)  # no pool, no source: those entries NaN
    assert np.isnan([alone["chi_std_mean"], alone["spread_ratio_mean"], alone["coverage"]]).all()


def test_an_unfitted_agent_refuses_to_act_or_save_naming_itself(setup, tmp_path):
    # (mutmut: the owner of check_fitted's message None or "NoneType" survived)
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, **SMALL)
    msg = "^" + re.escape("This TrLSPI instance is not fitted yet. Call 'fit' or 'learn' first.") + "$"
    for act in (lambda: agent.q_values(np.zeros(4)), lambda: agent.predict(np.zeros(4)),
                lambda: agent.save(tmp_path / "x")):
        with pytest.raises(NotFittedError, match=msg):
            act()
    assert not list(tmp_path.iterdir())


@pytest.fixture(scope="module")
def simulate_agent(setup):
    env, mapping, source = setup
    return TrLSPI(env, mapping, source_samples=source, n_transfer=90, mode="simulate", random_state=1,
                  **SMALL).learn()


def test_save_load_keeps_simulate_mode_and_the_basis(setup, simulate_agent, tmp_path):
    # (mutmut: "mode" saved under another key, or the loaded mode always "nearest", and
    # the loaded basis None survived: the round-trip test used mode="nearest" only)
    env, _, _ = setup
    agent = simulate_agent
    back = TrLSPI.load(agent.save(tmp_path / "sim"), env=env)
    assert (back.mode, back.n_transfer, back.mix_fraction) == ("simulate", 90, 0.0)
    x = np.random.default_rng(3).uniform([-3, -2, -0.35, -2], [3, 2, 0.35, 2], size=(25, 4))
    assert back.basis is back.lspi_.basis
    np.testing.assert_array_equal(back.basis.phi(x), agent.basis.phi(x))
    np.testing.assert_array_equal(back.q_values(x), agent.q_values(x))


def _rewrite_meta(src, dst, **changes):
    """A copy of the .npz file ``src`` with its JSON metadata changed."""
    import json

    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = {**json.loads(str(arrays["__meta__"])), **changes}
    meta = {k: v for k, v in meta.items() if v is not None}
    arrays["__meta__"] = np.array(json.dumps(meta))
    np.savez(dst, **arrays)
    return dst


def test_load_refuses_foreign_newer_and_half_marked_files(setup, simulate_agent, tmp_path):
    # (mutmut: read_npz's name "TrLSPI" replaced, its max_version 1 -> 2, and the class
    # check's `or` -> `and` survived)
    env, mapping, _ = setup
    saved = simulate_agent.save(tmp_path / "sim")
    foreign = mapping.save(tmp_path / "chi")
    with pytest.raises(ValueError, match="^" + re.escape(
            f"{str(foreign)!r} is not a valid TrLSPI file: its format is 'gym_transfer.InterTaskMapping', "
            "not 'gym_transfer.LSPI'") + "$"):
        TrLSPI.load(foreign)
    newer = _rewrite_meta(saved, tmp_path / "newer.npz", version=2)
    with pytest.raises(ValueError, match="^" + re.escape(
            f"{str(newer)!r} is not a valid TrLSPI file: its format version 2 is newer than 1; upgrade "
            "gym-transfer") + "$"):
        TrLSPI.load(newer)
    # marked as TrLSPI's but without its settings: not read as a TrLSPI
    half = _rewrite_meta(saved, tmp_path / "half.npz", trlspi=None)
    with pytest.raises(ValueError, match="^" + re.escape(
            f"{str(half)!r} holds a plain LSPI policy, not a TrLSPI one: load it with LSPI.load.") + "$"):
        TrLSPI.load(half)


def test_load_checks_the_env_against_the_file(simulate_agent, tmp_path):
    # (mutmut: env not passed on to LSPI.load survived: no test loaded with a wrong env)
    saved = simulate_agent.save(tmp_path / "sim")
    with pytest.raises(ValueError, match=r"^The 'env' parameter of LSPI\.load must be like the saved one "
                                         r"\(obs_dim=4, "):
        TrLSPI.load(saved, env=gym.make("CartPole-v1"))
    assert TrLSPI.load(saved).env is None


class _FitOn(_WrongTask):
    """The fitted mapping, its target_ relabelled with another env id."""

    def __getattr__(self, name):
        if name == "target_":
            import dataclasses

            return dataclasses.replace(self._inner.target_, env_id=self._how)
        return getattr(self._inner, name)


def test_a_mapping_fit_on_an_unregistered_task_warns(setup):
    # (mutmut: an id gymnasium does not know counted as the same task survived)
    env, mapping, source = setup
    with pytest.warns(UserWarning) as rec:
        TrLSPI(env, _FitOn(mapping, "NotRegistered-v3"), source_samples=source, **SMALL)
    assert [str(w.message) for w in rec] == [
        "TrLSPI: the mapping was fit on target samples of 'NotRegistered-v3', but this agent's env is "
        "'PoleSwingUp-v0'. χ maps into the task it was fit on; fit one for 'PoleSwingUp-v0' unless the two "
        "are meant to be the same task."]


class _TransferOnly:
    """Has ``transfer`` but not ``predict``: not a Mapping."""

    def transfer(self, *args, **kwargs):  # pragma: no cover - never called
        raise AssertionError


def _exact(text: str) -> str:
    return "^" + re.escape(text) + "$"


@pytest.mark.parametrize(("make", "exc", "message"), [
    (lambda env, m, s: TrLSPI(env, _TransferOnly(), source_samples=s, **SMALL), TypeError,
     "The 'mapping' parameter of TrLSPI must be an InterTaskMapping or another gym_transfer.mapping.base.Mapping. "
     "Got '_TransferOnly' instead."),
    (lambda env, m, s: TrLSPI(env, m, source_samples=s.triplets(), **SMALL), TypeError,
     "The 'source_samples' parameter of TrLSPI must be None or a Transitions. Got 'ndarray' instead."),
    (lambda env, m, s: TrLSPI(env, m, source_samples=s, n_transfer=0, **SMALL), ValueError,
     "The 'n_transfer' parameter of TrLSPI must be an int >= 1. Got 0 instead."),
    (lambda env, m, s: TrLSPI(env, m, source_samples=s, transfer_options={"replace": False}, **SMALL), TypeError,
     "The 'transfer_options' parameter of TrLSPI must be None or a TransferOptions. Got 'dict' instead."),
    (lambda env, m, s: TrLSPI(env, m, source_samples=s, transfer_options=TransferOptions(k_nearest=2),
                              replace=False, **SMALL), ValueError,
     "The 'transfer_options' parameter of TrLSPI must be None when transfer options are also given as keywords. "
     "Got TransferOptions(actions='decoded', balance_actions=False, replace=True, k_nearest=2, std_quantile=None, "
     "max_std=None, posterior='mean', posterior_scale=1.0) instead."),
    (lambda env, m, s: TrLSPI(env, m, source_samples=s, transfer_options=TransferOptions(actions="all"), **SMALL),
     ValueError, "The 'actions' parameter of TrLSPI must be 'decoded' when mode='nearest' (a pool sample has one "
     "action). Got 'all' instead."),
    (lambda env, m, s: TrLSPI(gym.make("Pendulum-v1"), m, source_samples=s, **SMALL), TypeError,
     "TrLSPI needs a Discrete action space (it picks among a finite set of actions). Got Box(-2.0, 2.0, (1,), "
     "float32) instead; discretise a Box action space first."),
    (lambda env, m, s: TrLSPI(gym.make("CartPole-v1"), m, source_samples=s, mix_fraction=0.5, **SMALL), ValueError,
     "The 'env' parameter of TrLSPI must be an env with sampling_bounds when mix_fraction > 0. Got 'CartPoleEnv' "
     "instead."),
    (lambda env, m, s: TrLSPI(env, m, source_samples=s, random_state="abc", **SMALL), TypeError,
     "The 'random_state' parameter of TrLSPI must be None, a non-negative int or a numpy Generator. Got 'abc' "
     "instead."),
], ids=["mapping", "source_samples", "n_transfer", "options_type", "options_and_keywords", "options_mode", "env",
        "mix_without_bounds", "random_state"])
def test_constructor_errors_are_exact(setup, make, exc, message):
    # (mutmut: every part of these messages — owner, parameter, expected, got, the
    # exception class — and the mapping check's `and` -> `or` survived; the old tests
    # matched a prefix of some and none of the others)
    env, mapping, source = setup
    with pytest.raises(exc, match=_exact(message)):
        make(env, mapping, source)


def test_transfer_options_object_is_used_as_given(setup):
    # the other side of the options checks: a TransferOptions alone is accepted and kept;
    # the constructor stores its parameters as given (scikit-learn's convention)
    env, mapping, source = setup
    assert TrLSPI(env, mapping, source_samples=source, random_state=5, **SMALL).random_state == 5
    opts = TransferOptions(replace=False)
    agent = TrLSPI(env, mapping, source_samples=source, transfer_options=opts, **SMALL)
    assert agent.transfer_options is opts
    simulate = TransferOptions(actions="all")
    assert TrLSPI(env, mapping, source_samples=source, mode="simulate", transfer_options=simulate,
                  **SMALL).transfer_options is simulate


def test_lspi_options_are_checked_at_construction(setup):
    # (mutmut: the LSPI options left out of the constructor's template LSPI survived: a
    # bad option then surfaced only after the transfer, in learn)
    env, mapping, source = setup
    with pytest.raises(ValueError, match=_exact("The 'max_iter' parameter of LSPI must be an int >= 1. Got -1 instead.")):
        TrLSPI(env, mapping, source_samples=source, basis=BASIS, max_iter=-1)
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'n_iterations'"):
        TrLSPI(env, mapping, source_samples=source, basis=BASIS, n_iterations=3)


def test_a_new_agent_has_learned_nothing(setup):
    # (mutmut: each of these initial values replaced survived: an agent that has not
    # learned must not report iterations, convergence, samples or times)
    env, mapping, source = setup
    agent = TrLSPI(env, mapping, source_samples=source, **SMALL)
    assert (agent.lspi_, agent.transferred_, agent.source_used_, agent.diagnostics_, agent.weights_) == (None,) * 5
    assert (agent.n_mixed_, agent.n_iter_, agent.converged_) == (0, 0, False)
    assert type(agent.n_mixed_) is int and type(agent.n_iter_) is int and agent.converged_ is False
    assert np.isnan(agent.transfer_time_) and np.isnan(agent.lspi_time_)
