"""SARSA(λ)'s contract beyond its update rule (issue 15, from the mutation survivors): the
tile coder's active tiles against a reference written out here, the default tile box,
the Generator's use (the first reset's seed, the order of the draws), the progress bar,
predict, and every refusal's exact message (parameter, owner, expected, got)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the envs)
import gym_transfer.agents.sarsa as sarsa_module
from gym_transfer.agents import SarsaLambda
from gym_transfer.exceptions import NotFittedError

from .test_sarsa_logic import PARAMS, POS, SCRIPT_NEXT, SCRIPT_REWARD, ScriptedChain


class BoxEnv(gym.Env):
    """A do-nothing env with a chosen Box (possibly unbounded) and optional sampling bounds."""

    def __init__(self, low, high, sampling=None, n_actions=3):
        self.observation_space = gym.spaces.Box(np.asarray(low, float), np.asarray(high, float), dtype=np.float64)
        self.action_space = gym.spaces.Discrete(n_actions)
        if sampling is not None:
            self.sampling_bounds = (np.asarray(sampling[0], float), np.asarray(sampling[1], float))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape), 0.0, True, False, {}


def _message(excinfo) -> str:
    return str(excinfo.value)


# --------------------------------------------------------------- defaults
def test_defaults_are_the_documented_ones():
    """Sutton & Barto's Mountain Car setting (8 tilings of 8×8, α = 0.5 for the whole
    estimate, λ = 0.9, γ = 1, step cost 1, Q₀ = 0, no ε), silent. (The docstring check in
    tests/test_documented_defaults.py reads the signature; this one what the agent uses.)"""
    agent = SarsaLambda(gym.make("gym_transfer/MountainCar-v0"))
    assert (agent.alpha, agent.lambda_, agent.gamma, agent.epsilon, agent.step_cost, agent.q_init) == \
        (0.5, 0.9, 1.0, 0.0, 1.0, 0.0)
    assert agent.verbose == 0 and agent.random_state is None
    assert agent.tiles.n_tilings == 8 and agent.tiles.tiles_per_dim.tolist() == [8, 8]
    assert agent.tiles.offsets == "asymmetric"


# --------------------------------------------------------------- the tile box
def test_default_tile_box_is_the_finite_observation_space_not_the_sampling_bounds():
    # MountainCar's observation space reaches x = 0.6, its sampling box only 0.5: SARSA
    # tiles the whole observation space (the docstring's default)
    agent = SarsaLambda(gym.make("gym_transfer/MountainCar-v0"), random_state=0)
    np.testing.assert_array_equal(agent.tiles.low, [-1.2, -0.07])
    np.testing.assert_array_equal(agent.tiles.high, [0.6, 0.07])
    env = BoxEnv([0.0, 0.0], [1.0, 2.0], sampling=([0.2, 0.5], [0.8, 1.5]))
    agent = SarsaLambda(env, random_state=0)
    np.testing.assert_array_equal(agent.tiles.low, [0.0, 0.0])
    np.testing.assert_array_equal(agent.tiles.high, [1.0, 2.0])


@pytest.mark.parametrize(("low", "high"), [([0.0, 0.0], [1.0, np.inf]), ([-np.inf, 0.0], [1.0, 1.0])],
                         ids=["high unbounded", "low unbounded"])
def test_a_partly_unbounded_space_is_tiled_over_the_sampling_bounds(low, high):
    env = BoxEnv(low, high, sampling=([0.0, -3.0], [1.0, 3.0]))
    agent = SarsaLambda(env, random_state=0)
    np.testing.assert_array_equal(agent.tiles.low, [0.0, -3.0])
    np.testing.assert_array_equal(agent.tiles.high, [1.0, 3.0])


def test_given_tile_bounds_win_over_the_space():
    env = BoxEnv([0.0, 0.0], [1.0, 2.0], sampling=([0.2, 0.5], [0.8, 1.5]))
    agent = SarsaLambda(env, tile_bounds=([0.1, 0.2], [0.9, 1.8]), random_state=0)
    np.testing.assert_array_equal(agent.tiles.low, [0.1, 0.2])
    np.testing.assert_array_equal(agent.tiles.high, [0.9, 1.8])


def test_unbounded_space_without_sampling_bounds_is_refused_exactly():
    with pytest.raises(ValueError) as ei:
        SarsaLambda(BoxEnv([-np.inf], [np.inf]))
    assert _message(ei) == ("The 'tile_bounds' parameter of SarsaLambda must be given for an env with an "
                            "unbounded observation space. Got None instead.")


# --------------------------------------------------------------- tiles and Q
def reference_tiles(x, low, high, tiles, offsets):
    """Active tile of each tiling, written out: clip into the box, scale to tiles, shift
    tiling t by offsets[t] tiles, floor, cap at T (a T+1 grid per tiling), row-major."""
    x = np.clip(np.asarray(x, float), low, high)
    n_t, d = offsets.shape
    per = int(np.prod(np.asarray(tiles) + 1))
    out = []
    for t in range(n_t):
        flat = 0
        for i in range(d):
            c = int(np.floor((x[i] - low[i]) / (high[i] - low[i]) * tiles[i] + offsets[t, i]))
            flat = flat * (tiles[i] + 1) + min(c, tiles[i])
        out.append(t * per + flat)
    return out


def _random_points(rng, n):
    # some outside the tiled box (clipped), and its corners
    pts = rng.uniform([-1.1, -0.6], [1.1, 5.6], size=(n, 2))
    return np.vstack([pts, [[-0.8, 0.5], [0.6, 4.0], [-0.8, 4.0], [0.6, 0.5]]])


@pytest.mark.parametrize("offsets", ["asymmetric", "random"])
def test_q_values_and_greedy_actions_match_the_reference_tiles(offsets):
    env = BoxEnv([-1.0, -0.5], [1.0, 5.5])
    low, high, tiles, n_t = np.array([-0.8, 0.5]), np.array([0.6, 4.0]), [5, 7], 4
    agent = SarsaLambda(env, n_tilings=n_t, tiles_per_dim=tiles, tile_bounds=(low, high), offsets=offsets,
                        random_state=5)
    if offsets == "asymmetric":  # Miller & Glanz: tiling t shifted by t(2i+1)/n tiles along dimension i
        expected = np.array([[(t * (2 * i + 1) / n_t) % 1.0 for i in range(2)] for t in range(n_t)])
    else:  # drawn first from the agent's Generator
        expected = np.random.default_rng(5).random((n_t, 2))
    np.testing.assert_array_equal(agent.tiles.offsets_, expected)
    assert agent.tiles.n_features == n_t * 6 * 8
    rng = np.random.default_rng(0)
    agent.weights_ = rng.normal(size=(3, agent.tiles.n_features))
    x = _random_points(rng, 300)
    want = np.array([[agent.weights_[a, reference_tiles(p, low, high, tiles, expected)].sum() for a in range(3)]
                     for p in x])
    q = agent.q_values(x)
    assert q.shape == (len(x), 3)
    np.testing.assert_allclose(q, want, rtol=0, atol=1e-12)
    q1 = agent.q_values(x[7])
    assert q1.shape == (3,)
    np.testing.assert_allclose(q1, want[7], rtol=0, atol=1e-12)
    a, state = agent.predict(x)
    assert state is None and a.shape == (len(x),) and a.dtype == np.int64
    np.testing.assert_array_equal(a, want.argmax(axis=1))
    a1, _ = agent.predict(x[7])
    assert a1.shape == () and int(a1) == want[7].argmax()


def test_initial_q_is_q_init_everywhere():
    env = ScriptedChain()
    agent = SarsaLambda(env, n_tilings=8, tile_bounds=([0.0], [1.0]), q_init=2.5, random_state=0)
    agent.learn(total_timesteps=1)  # one step updates only s0's tiles
    q = agent.q_values(np.linspace(0.3, 1.0, 20)[:, None])
    np.testing.assert_allclose(q, 2.5, rtol=0, atol=1e-12)


# --------------------------------------------------------------- predict
def _fixed_agent(epsilon, random_state=0):
    env = BoxEnv([-1.0, -0.5], [1.0, 5.5])
    agent = SarsaLambda(env, n_tilings=4, tiles_per_dim=[5, 7], epsilon=epsilon, random_state=random_state)
    agent.weights_ = np.random.default_rng(1).normal(size=(3, agent.tiles.n_features))
    return agent


def test_predict_is_greedy_by_default_even_with_full_exploration():
    agent = _fixed_agent(epsilon=1.0)
    x = _random_points(np.random.default_rng(2), 500)
    np.testing.assert_array_equal(agent.predict(x)[0], agent.q_values(x).argmax(axis=1))
    np.testing.assert_array_equal(agent.predict(x, deterministic=True)[0], agent.q_values(x).argmax(axis=1))


def test_stochastic_predict_explores_at_rate_epsilon_uniformly():
    agent = _fixed_agent(epsilon=0.4)
    x = _random_points(np.random.default_rng(3), 3000)
    greedy = agent.q_values(x).argmax(axis=1)
    a, _ = agent.predict(x, deterministic=False)
    assert a.shape == greedy.shape and a.dtype == np.int64
    off = a != greedy
    # an exploring choice is uniform over 3 actions: off-greedy at rate 0.4 * 2/3 = 0.267;
    # 3,004 choices: standard error 0.008, ±0.04 is 5 of them
    assert abs(off.mean() - 0.4 * 2 / 3) < 0.04, off.mean()
    # each action is drawn by ε/3 of the choices, so it is off-greedy at rate ε/3 where it is
    # not greedy (about 200-310 choices each here, Poisson-like sd 14-18; ±5 sd): not one
    # exploring action drawn once for all
    counts = np.bincount(a[off], minlength=3)
    expected = 0.4 / 3 * np.array([(greedy != k).sum() for k in range(3)])
    assert np.all(np.abs(counts - expected) < 5 * np.sqrt(expected)), (counts, expected)
    for p in x[:30]:  # one observation in, one action out
        a1, _ = agent.predict(p, deterministic=False)
        assert a1.shape == () and 0 <= int(a1) < 3


def test_greedy_agent_stochastic_predict_draws_nothing():
    g = np.random.default_rng(0)
    agent = _fixed_agent(epsilon=0.0, random_state=g)
    x = _random_points(np.random.default_rng(4), 50)
    before = g.bit_generator.state
    np.testing.assert_array_equal(agent.predict(x, deterministic=False)[0], agent.q_values(x).argmax(axis=1))
    assert g.bit_generator.state == before  # ε = 0: the agent's future is unchanged
    _fixed_agent(epsilon=0.5, random_state=g).predict(x, deterministic=False)
    assert g.bit_generator.state != before  # (the check can fail: ε > 0 draws from it)


# --------------------------------------------------------------- the Generator
class SeedLog(ScriptedChain):
    def __init__(self, n_actions=2):
        super().__init__(n_actions)
        self.seeds: list = []

    def reset(self, *, seed=None, options=None):
        self.seeds.append(seed)
        return super().reset(seed=seed, options=options)


def test_the_env_is_seeded_once_from_the_generator():
    env = SeedLog()
    agent = SarsaLambda(env, tile_bounds=([0.0], [1.0]), random_state=11)
    assert agent.random_state == 11  # kept as given (scikit-learn convention)
    agent.learn(total_episodes=3)
    agent.learn(total_episodes=2)  # calls accumulate: no second seeding
    first = int(np.random.default_rng(11).integers(2**31 - 1))
    assert env.seeds == [first, None, None, None, None]


def reference_run(seed, n_episodes, n_actions, *, alpha, lambda_, gamma, step_cost, q_init, epsilon):
    """Tabular SARSA(λ) on the scripted chain that picks its own actions with a Generator of
    the same seed, in the documented order: one draw for the first reset's seed
    (``integers(2**31 - 1)``), then per choice ``random() < ε`` only when ε > 0 (and then
    ``integers(n_actions)``), else a draw only to break an exact tie among the best."""
    rng = np.random.default_rng(seed)
    reset_seed = int(rng.integers(2**31 - 1))
    Q = np.full((3, n_actions), float(q_init))
    log = []

    def choose(q):
        if epsilon > 0 and rng.random() < epsilon:
            return int(rng.integers(n_actions))
        best = [i for i in range(n_actions) if q[i] == q.max()]
        return best[0] if len(best) == 1 else best[int(rng.integers(len(best)))]

    for _ in range(n_episodes):
        e = np.zeros_like(Q)
        s, t = 0, 0
        q_s = Q[s].copy()
        a = choose(q_s)
        while True:
            log.append((s, a))
            r = SCRIPT_REWARD[t] + 0.25 * a - step_cost
            nxt = SCRIPT_NEXT[t]
            t += 1
            delta = r - q_s[a]
            e[s, :] = 0.0
            e[s, a] = 1.0
            if nxt is None:
                Q += alpha * delta * e
                break
            q_next = Q[nxt].copy()
            a_next = choose(q_next)
            Q += alpha * (delta + gamma * q_next[a_next]) * e
            e *= gamma * lambda_
            q_s = Q[nxt].copy()
            s, a = nxt, a_next
    return reset_seed, log, Q


@pytest.mark.parametrize(("seed", "epsilon", "n_actions"), [(0, 0.0, 2), (1, 0.0, 3), (2, 0.3, 3), (3, 0.6, 2)])
def test_actions_follow_the_generator_in_the_documented_order(seed, epsilon, n_actions):
    """Same seed, same run, across versions: the agent takes exactly the reference's
    actions (ties and exploration included) and ends with its Q."""
    env = SeedLog(n_actions)
    p = {**PARAMS, "epsilon": epsilon}
    agent = SarsaLambda(env, n_tilings=8, tiles_per_dim=8, tile_bounds=([0.0], [1.0]), random_state=seed, **p)
    agent.learn(total_episodes=12)
    reset_seed, log, Q = reference_run(seed, 12, n_actions, **p)
    assert env.seeds[0] == reset_seed
    assert env.log == log
    np.testing.assert_allclose(agent.q_values(POS[:, None]), Q, rtol=0, atol=1e-12)


# --------------------------------------------------------------- budgets and progress
def test_both_budgets_stop_at_whichever_comes_first():
    env = ScriptedChain()
    agent = SarsaLambda(env, tile_bounds=([0.0], [1.0]), random_state=0)
    agent.learn(total_episodes=1, total_timesteps=100)
    assert agent.episode_lengths_ == [4] and agent.n_timesteps_ == 4 and agent.n_episodes_ == 1
    agent.learn(total_episodes=3, total_timesteps=6)
    assert agent.episode_lengths_ == [4, 4, 2] and agent.n_timesteps_ == 10 and agent.n_episodes_ == 3
    assert len(env.log) == 10


class RecordingBar:
    """Stands in for tqdm: records its arguments, updates and closing."""

    made: list[RecordingBar] = []

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs, self.updates, self.closed = args, kwargs, [], False
        RecordingBar.made.append(self)

    def update(self, n=1):
        self.updates.append(n)

    def close(self):
        self.closed = True


@pytest.mark.parametrize(("verbose", "budget", "total", "updates"), [
    (0, dict(total_episodes=3), 3, [1, 1, 1]),
    (1, dict(total_timesteps=6), None, [1, 1]),
    (2, dict(total_episodes=2, total_timesteps=100), 2, [1, 1]),
])
def test_progress_bar_counts_episodes(monkeypatch, verbose, budget, total, updates):
    RecordingBar.made = []
    monkeypatch.setattr(sarsa_module, "tqdm", RecordingBar)
    SarsaLambda(ScriptedChain(), tile_bounds=([0.0], [1.0]), random_state=0, verbose=verbose).learn(**budget)
    (bar,) = RecordingBar.made
    assert bar.args == ()
    assert bar.kwargs == {"total": total, "desc": "SARSA(λ)", "disable": verbose <= 0}
    assert bar.updates == updates and bar.closed


# --------------------------------------------------------------- refusals, exactly
MC = "gym_transfer/MountainCar-v0"
CONSTRUCTOR_ERRORS: list[tuple[dict, type, str]] = [
    (dict(alpha=0.0), ValueError, "The 'alpha' parameter of SarsaLambda must be in (0.0, inf]. Got 0.0 instead."),
    (dict(alpha="a"), TypeError, "The 'alpha' parameter of SarsaLambda must be a real number. Got 'a' instead."),
    (dict(lambda_=-0.1), ValueError, "The 'lambda_' parameter of SarsaLambda must be in [0.0, 1.0]. Got -0.1 instead."),
    (dict(gamma=1.5), ValueError, "The 'gamma' parameter of SarsaLambda must be in [0.0, 1.0]. Got 1.5 instead."),
    (dict(epsilon=1.5), ValueError, "The 'epsilon' parameter of SarsaLambda must be in [0.0, 1.0]. Got 1.5 instead."),
    (dict(step_cost=np.nan), ValueError,
     "The 'step_cost' parameter of SarsaLambda must be in [-inf, inf]. Got nan instead."),
    (dict(q_init=np.inf), ValueError, "The 'q_init' parameter of SarsaLambda must be in [-inf, inf]. Got inf instead."),
    (dict(random_state="x"), TypeError,
     "The 'random_state' parameter of SarsaLambda must be None, a non-negative int or a numpy Generator. "
     "Got 'x' instead."),
    (dict(tile_bounds=([0.0], [1.0])), ValueError,
     "The 'tile_bounds' parameter of SarsaLambda must be of width 2. Got 'width 1' instead."),
]


@pytest.mark.parametrize(("kw", "cls", "message"), CONSTRUCTOR_ERRORS, ids=[next(iter(c[0])) for c in CONSTRUCTOR_ERRORS])
def test_constructor_refusals_name_parameter_owner_and_value(kw, cls, message):
    with pytest.raises(cls) as ei:
        SarsaLambda(gym.make(MC), **kw)
    assert _message(ei) == message


def test_accepted_edges():
    env = gym.make(MC)
    agent = SarsaLambda(env, alpha=1e-9, lambda_=0.0, gamma=1.0, epsilon=1.0, step_cost=-3.0, q_init=-2.0)
    assert (agent.alpha, agent.lambda_, agent.gamma, agent.epsilon, agent.step_cost, agent.q_init) == \
        (1e-9, 0.0, 1.0, 1.0, -3.0, -2.0)
    SarsaLambda(env, gamma=0.0, epsilon=0.0, lambda_=1.0)


LEARN_ERRORS = [
    (dict(), ValueError, "The 'total_episodes' parameter of SarsaLambda.learn must be given (or total_timesteps). "
                         "Got None instead."),
    (dict(total_episodes=0), ValueError,
     "The 'total_episodes' parameter of SarsaLambda.learn must be an int >= 1. Got 0 instead."),
    (dict(total_timesteps=0), ValueError,
     "The 'total_timesteps' parameter of SarsaLambda.learn must be an int >= 1. Got 0 instead."),
    (dict(total_episodes=5, total_timesteps=2.5), TypeError,
     "The 'total_timesteps' parameter of SarsaLambda.learn must be an int >= 1. Got 2.5 instead."),
]


@pytest.mark.parametrize(("kw", "cls", "message"), LEARN_ERRORS, ids=["none", "episodes 0", "timesteps 0", "float"])
def test_learn_refusals_are_exact(kw, cls, message):
    agent = SarsaLambda(gym.make(MC), random_state=0)
    with pytest.raises(cls) as ei:
        agent.learn(**kw)
    assert _message(ei) == message
    assert agent.weights_ is None and agent.n_timesteps_ == 0  # nothing half-done


def test_unfitted_and_bad_observation_refusals_are_exact(tmp_path):
    agent = SarsaLambda(gym.make(MC), random_state=0)
    unfitted = "This SarsaLambda instance is not fitted yet. Call 'fit' or 'learn' first."
    for call in (lambda: agent.q_values(np.zeros(2)), lambda: agent.predict(np.zeros(2)),
                 lambda: agent.save(tmp_path / "a")):
        with pytest.raises(NotFittedError) as ei:
            call()
        assert _message(ei) == unfitted
    assert not list(tmp_path.iterdir())
    agent.learn(total_timesteps=5)
    with pytest.raises(ValueError) as ei:
        agent.q_values(np.zeros(3))
    assert _message(ei) == ("The 'obs' parameter of SarsaLambda.q_values must be of shape (2,) or (n, 2). "
                            "Got 'shape (3,)' instead.")
