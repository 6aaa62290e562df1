"""InvertedPendulum-v0's contract beyond its default step: every constant, the exact errors,
the boundaries of termination and of the start states, the start distribution's stream.

The reference step is Lagoudakis & Parr's equation (JMLR 2003, §9.1) written out here with
Python floats, with an Euler step in which the angle moves with the old velocity:
``θ̈ = (g sin θ − α m l θ̇² sin(2θ)/2 − α cos θ u) / (4l/3 − α m l cos² θ)``, α = 1/(m + M),
u = −F, 0, +F for actions 0, 1, 2; the pole has fallen (reward −1, end) when |θ'| >= the
threshold.

From mutmut's survivors of ``envs/inverted_pendulum`` (session 7).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from gymnasium import spaces

from gym_transfer.envs import InvertedPendulumEnv, inverted_pendulum_dynamics

OWNER = "InvertedPendulumEnv"
DEFAULTS = {"gravity": 9.8, "masspole": 2.0, "masscart": 8.0, "length": 0.5, "force_mag": 50.0, "tau": 0.1,
            "theta_threshold": math.pi / 2}


def lp_step(theta: float, theta_dot: float, action: int, *, gravity: float, masspole: float, masscart: float,
            length: float, force_mag: float, tau: float, theta_threshold: float,
            fall_reward: float = -1.0) -> tuple[float, float, float, bool]:
    u = (-force_mag, 0.0, force_mag)[action]
    alpha = 1.0 / (masspole + masscart)
    acc = (gravity * math.sin(theta) - alpha * masspole * length * theta_dot**2 * math.sin(2 * theta) / 2
           - alpha * math.cos(theta) * u) / (4 * length / 3 - alpha * masspole * length * math.cos(theta) ** 2)
    theta2, theta_dot2 = theta + tau * theta_dot, theta_dot + tau * acc
    fallen = abs(theta2) >= theta_threshold
    return theta2, theta_dot2, (fall_reward if fallen else 0.0), fallen


def exact(message: str) -> str:
    return "^" + re.escape(message) + "$"


# ------------------------------------------------------------------ constants and spaces
OTHER = {"gravity": 3.7, "masspole": 0.5, "masscart": 1.5, "length": 1.25, "force_mag": 7.0, "tau": 0.05,
         "theta_threshold": 1.2}
STATES = [(0.3, -0.7), (-0.9, 2.1), (1.18, 0.9), (-1.15, -1.5), (-0.05, -3.0)]


def test_every_constant_reaches_the_env_and_the_batch_function() -> None:
    env = InvertedPendulumEnv(**OTHER)
    states = np.array([s for s in STATES for _ in range(3)])
    actions = np.array([0, 1, 2] * len(STATES))
    expected = [lp_step(*s, int(a), **OTHER) for s, a in zip(states, actions, strict=True)]
    want_next = np.array([e[:2] for e in expected])
    want_r = np.array([e[2] for e in expected])
    want_t = np.array([e[3] for e in expected])
    assert want_t.any() and not want_t.all()  # both kinds of step are in the batch
    for nxt, r, t in (env.dynamics(states, actions), inverted_pendulum_dynamics(states, actions, **OTHER)):
        np.testing.assert_allclose(nxt, want_next, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(r, want_r)
        np.testing.assert_array_equal(t, want_t)
        assert nxt.dtype == r.dtype == np.float64 and t.dtype == bool
    for (theta, theta_dot), a, e in zip(states, actions, expected, strict=True):
        env.reset(options={"state": [theta, theta_dot]})
        obs, r, term, trunc, info = env.step(int(a))
        np.testing.assert_allclose(obs, e[:2], rtol=1e-12, atol=1e-15)
        assert (r, term, trunc, info) == (e[2], e[3], False, {})


def test_the_fall_reward_is_a_parameter_of_the_batch_function() -> None:
    s = np.array([[1.5, 2.0], [0.0, 0.0]])
    _, r, t = inverted_pendulum_dynamics(s, np.array([1, 1]), fall_reward=-7.5)
    assert r.tolist() == [-7.5, 0.0] and t.tolist() == [True, False]


def test_spaces_follow_the_threshold() -> None:
    for threshold in (math.pi / 2, 1.0):
        env = InvertedPendulumEnv(theta_threshold=threshold)
        assert env.action_space == spaces.Discrete(3)
        box = env.observation_space
        assert isinstance(box, spaces.Box) and box.dtype == np.float64 and box.shape == (2,)
        np.testing.assert_array_equal(box.low, [-2 * threshold, -np.inf])
        np.testing.assert_array_equal(box.high, [2 * threshold, np.inf])
        np.testing.assert_array_equal(env.sampling_bounds[0], [-threshold, -3.0])
        np.testing.assert_array_equal(env.sampling_bounds[1], [threshold, 3.0])
    env = InvertedPendulumEnv(sample_theta_dot=0.5)
    np.testing.assert_array_equal(env.sampling_bounds[1], [math.pi / 2, 0.5])
    assert env.state is None  # nothing before the first reset


@pytest.mark.parametrize(
    ("param", "bad", "interval", "good"),
    [
        ("gravity", math.inf, "[-inf, inf]", [-9.8, 0.0]),
        ("masspole", 0.0, "(0.0, inf]", [1e-9]),
        ("masscart", 0.0, "(0.0, inf]", [1e-9]),
        ("length", 0.0, "(0.0, inf]", [1e-9]),
        ("force_mag", -1e-9, "[0.0, inf]", [0.0]),
        ("tau", 0.0, "(0.0, inf]", [1e-9]),
        ("theta_threshold", 0.0, f"(0.0, {math.pi / 2}]", [0.06, math.pi / 2]),
        ("theta_threshold", math.nextafter(math.pi / 2, 4.0), f"(0.0, {math.pi / 2}]", []),
        ("reset_noise", math.pi / 2, f"[0.0, {math.pi / 2})", [0.0, math.nextafter(math.pi / 2, 0.0)]),
        ("reset_noise", -1e-9, f"[0.0, {math.pi / 2})", []),
        ("sample_theta_dot", -1e-9, "[0.0, inf]", [0.0]),
    ],
)
def test_each_constructor_bound_is_checked_exactly(param: str, bad: float, interval: str, good: list[float]) -> None:
    with pytest.raises(ValueError, match=exact(f"The '{param}' parameter of {OWNER} must be in {interval}. "
                                               f"Got {bad!r} instead.")):
        InvertedPendulumEnv(**{param: bad})
    for value in good:
        assert getattr(InvertedPendulumEnv(**{param: value}), param) == value


def test_reset_noise_bound_follows_the_threshold() -> None:
    with pytest.raises(ValueError, match=exact(f"The 'reset_noise' parameter of {OWNER} must be in [0.0, 0.5). "
                                               "Got 0.5 instead.")):
        InvertedPendulumEnv(theta_threshold=0.5, reset_noise=0.5)


def test_render_mode_is_checked_exactly() -> None:
    with pytest.raises(ValueError, match=exact(f"The 'render_mode' parameter of {OWNER} must be None or one of "
                                               "['human', 'rgb_array']. Got 'ansi' instead.")):
        InvertedPendulumEnv(render_mode="ansi")


# ------------------------------------------------------------------ start states
def test_start_states_are_the_seeded_uniform_draws_in_order() -> None:
    env = InvertedPendulumEnv(reset_noise=0.2)
    rng = np.random.default_rng(5)  # Gymnasium's np_random(5) is PCG64 of SeedSequence(5)
    first = env.reset(seed=5)[0]
    second = env.reset()[0]
    third = env.reset(options={})[0]
    np.testing.assert_array_equal(first, rng.uniform(-0.2, 0.2, size=2))
    np.testing.assert_array_equal(second, rng.uniform(-0.2, 0.2, size=2))
    np.testing.assert_array_equal(third, rng.uniform(-0.2, 0.2, size=2))
    assert first.dtype == np.float64
    np.testing.assert_array_equal(env.state, third)


def test_reset_state_boundaries_exactly() -> None:
    env = InvertedPendulumEnv()
    limit = (math.pi / 2) / 0.1  # |θ̇| for which one step stays inside |θ| <= π
    below = math.nextafter(math.pi / 2, 0.0)
    for state in ([below, 0.0], [-below, 0.0], [0.0, limit], [0.0, -limit]):
        obs, info = env.reset(options={"state": state})
        assert obs.tolist() == state and info == {}
    for theta in (math.pi / 2, -math.pi / 2):
        with pytest.raises(ValueError, match=exact(
                f"The 'options['state']' parameter of {OWNER}.reset must be a non-terminal state "
                f"(|theta| < theta_threshold). Got {[theta, 0.0]!r} instead.")):
            env.reset(options={"state": [theta, 0.0]})
    with pytest.raises(ValueError, match=exact(
            f"The 'options['state']' parameter of {OWNER}.reset must be inside the observation space "
            f"[[{-math.pi}, -inf], [{math.pi}, inf]]. Got [3.5, 0.0] instead.")):
        env.reset(options={"state": [3.5, 0.0]})
    over = math.nextafter(limit, 100.0)
    for theta_dot in (over, -over):
        with pytest.raises(ValueError, match=exact(
                f"The 'options['state']' parameter of {OWNER}.reset must be a state with "
                f"|theta_dot| <= {limit:g}. Got {[0.0, theta_dot]!r} instead.")):
            env.reset(options={"state": [0.0, theta_dot]})


def test_reset_velocity_bound_is_threshold_over_tau() -> None:
    env = InvertedPendulumEnv(theta_threshold=1.0, tau=0.25)  # 4 rad/s
    assert env.reset(options={"state": [0.0, 4.0]})[0].tolist() == [0.0, 4.0]
    with pytest.raises(ValueError, match=re.escape("must be a state with |theta_dot| <= 4. Got [0.0, 4.5]")):
        env.reset(options={"state": [0.0, 4.5]})


@pytest.mark.parametrize("options", [{"low": -0.1}, {"state": [0.0, 0.0], "low": 0.0}, ["state"]])
def test_unknown_reset_options_are_refused_exactly(options: object) -> None:
    with pytest.raises(ValueError, match=exact(
            f"The 'options' parameter of {OWNER}.reset must be None or a dict whose only key is 'state'. "
            f"Got {options!r} instead.")):
        InvertedPendulumEnv().reset(options=options)  # type: ignore[arg-type]


# ------------------------------------------------------------------ termination
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_pole_has_fallen_at_the_threshold_exactly(sign: float) -> None:
    for threshold in (math.pi / 2, 0.8):
        at, below = sign * threshold, sign * math.nextafter(threshold, 0.0)
        # θ̇ = 0: θ' = θ exactly
        nxt, r, t = inverted_pendulum_dynamics(np.array([[at, 0.0], [below, 0.0]]), np.array([1, 1]),
                                               theta_threshold=threshold)
        assert nxt[:, 0].tolist() == [at, below]
        assert t.tolist() == [True, False] and r.tolist() == [-1.0, 0.0]


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_fall_to_either_side_ends_the_episode_and_step_refuses_until_reset(sign: float) -> None:
    env = InvertedPendulumEnv()
    env.reset(options={"state": [sign * 1.5, 0.0]})
    rewards = []
    for _ in range(10):
        obs, r, term, trunc, _ = env.step(1)
        rewards.append(r)
        if term:
            break
    assert term and not trunc and sign * obs[0] >= math.pi / 2
    assert rewards[-1] == -1.0 and set(rewards[:-1]) == {0.0}
    with pytest.raises(RuntimeError, match="after the episode terminated"):
        env.step(1)
    env.reset(seed=0)
    env.step(1)  # allowed again


def test_returned_observations_are_copies_of_the_state() -> None:
    env = InvertedPendulumEnv()
    obs, _ = env.reset(options={"state": [0.2, 0.1]})
    obs[:] = 99.0
    assert env.state.tolist() == [0.2, 0.1]
    nxt, *_ = env.step(1)
    want = lp_step(0.2, 0.1, 1, **DEFAULTS)
    np.testing.assert_allclose(env.state, want[:2], rtol=1e-12)
    nxt[:] = -99.0
    np.testing.assert_allclose(env.state, want[:2], rtol=1e-12)


def test_dynamics_errors_name_the_env_method() -> None:
    env = InvertedPendulumEnv()
    with pytest.raises(ValueError, match=exact(
            f"The 'actions' parameter of {OWNER}.dynamics must be action indices in [0, 3). Got 'values in [0, 3]' "
            "instead.")):
        env.dynamics(np.zeros((2, 2)), np.array([0, 3]))
    with pytest.raises(ValueError, match=exact(
            f"The 'states' parameter of {OWNER}.dynamics must be of shape (n, 2). Got 'shape (1, 3)' instead.")):
        env.dynamics(np.zeros((1, 3)), np.array([0]))
    with pytest.raises(ValueError, match=exact(
            "The 'states' parameter of inverted_pendulum_dynamics must be of shape (n, 2). Got 'shape (1, 3)' "
            "instead.")):
        inverted_pendulum_dynamics(np.zeros((1, 3)), np.array([0]))
