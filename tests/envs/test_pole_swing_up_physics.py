"""PoleSwingUp's physics with every constant changed, on all three entry points
(``pole_swing_up_dynamics``, ``PoleSwingUpEnv.dynamics`` and ``step``), against the
cart-pole equations of motion solved here as a 2x2 linear system:

    (M + m) ẍ + m l cos θ · θ̈ = F + m l θ̇² sin θ
    cos θ · ẍ + (4/3) l θ̈      = g sin θ

(Gymnasium CartPole's model, Florian 2007; l is half the pole's length), then one Euler
step that moves x and θ with the old velocities. Termination at ``|x'| >= x_threshold``
(reward ``boundary_reward``) or ``|θ'| >= theta_threshold``; the swing-up has no angle
limit and wraps θ' to [-π, π] (here with ``math.remainder``).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gym_transfer.envs import PoleSwingUpEnv, pole_swing_up_dynamics

DEFAULTS = {"gravity": 9.8, "masscart": 1.0, "masspole": 0.1, "length": 0.5, "force_mag": 10.0, "tau": 0.02}
CHANGED = {"gravity": 3.0, "masscart": 2.5, "masspole": 0.4, "length": 0.8, "force_mag": 4.0, "tau": 0.05}


def reference(state: np.ndarray, action: int, *, gravity: float, masscart: float, masspole: float, length: float,
              force_mag: float, tau: float, x_threshold: float = 3.0, theta_threshold: float | None = math.pi / 9,
              wrap: bool = False, boundary_reward: float = -1.0) -> tuple[np.ndarray, float, bool]:
    x, x_dot, th, th_dot = (float(v) for v in state)
    force = force_mag if action == 1 else -force_mag
    ml = masspole * length
    lhs = np.array([[masscart + masspole, ml * math.cos(th)], [math.cos(th), 4.0 / 3.0 * length]])
    rhs = np.array([force + ml * th_dot**2 * math.sin(th), gravity * math.sin(th)])
    x_acc, th_acc = np.linalg.solve(lhs, rhs)
    x2, th2 = x + tau * x_dot, th + tau * th_dot
    if wrap:
        th2 = math.remainder(th2, 2 * math.pi)
    nxt = np.array([x2, x_dot + tau * x_acc, th2, th_dot + tau * th_acc])
    out = abs(x2) >= x_threshold
    terminated = out or (theta_threshold is not None and abs(th2) >= theta_threshold)
    return nxt, (boundary_reward if out else math.cos(th2)), terminated


def random_states(n: int, seed: int, theta_scale: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([-2.0, -2.0, -theta_scale, -2.0], [2.0, 2.0, theta_scale, 2.0], size=(n, 4))


def check_all_entry_points(states: np.ndarray, actions: np.ndarray, swing_up: bool = False, **kw: float) -> None:
    env = PoleSwingUpEnv(swing_up=swing_up, **kw)
    ref_kw = {**DEFAULTS, **{k: v for k, v in kw.items() if k in DEFAULTS}}
    extra = {"x_threshold": kw.get("x_threshold", 3.0), "boundary_reward": kw.get("boundary_reward", -1.0),
             "theta_threshold": None if swing_up else kw.get("theta_threshold", math.pi / 9), "wrap": swing_up}
    expected = [reference(s, int(a), **ref_kw, **extra) for s, a in zip(states, actions, strict=True)]
    exp_s = np.array([e[0] for e in expected])
    exp_r = np.array([e[1] for e in expected])
    exp_t = np.array([e[2] for e in expected])
    batches = [pole_swing_up_dynamics(states, actions, **kw, wrap=swing_up,
                                      **({"theta_threshold": None} if swing_up else {})),
               env.dynamics(states, actions)]
    for nxt, rew, term in batches:
        assert nxt.shape == states.shape and nxt.dtype == np.float64
        assert rew.shape == (len(states),) and rew.dtype == np.float64
        assert term.dtype == np.bool_ and term.shape == (len(states),)
        np.testing.assert_allclose(nxt, exp_s, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rew, exp_r, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(term, exp_t)
    for s, a, e_s, e_r, e_t in zip(states, actions, exp_s, exp_r, exp_t, strict=True):
        env.reset(options={"state": s})
        obs, r, t, _, _ = env.step(int(a))
        np.testing.assert_allclose(obs, e_s, rtol=1e-12, atol=1e-12)
        assert r == pytest.approx(e_r, rel=1e-12, abs=1e-12) and t is bool(e_t)


@pytest.mark.parametrize("name", CHANGED)
def test_each_constant_reaches_the_physics(name: str) -> None:
    states = random_states(12, seed=1)
    actions = np.arange(12) % 2
    check_all_entry_points(states, actions, **{name: CHANGED[name]})


def test_all_constants_changed_at_once_on_the_swing_up() -> None:
    states = random_states(16, seed=2, theta_scale=3.0)
    states[:, 3] *= 5.0
    check_all_entry_points(states, np.arange(16) % 2, swing_up=True, **CHANGED)


def test_a_custom_track_end_and_boundary_reward() -> None:
    # x_threshold = 1.5: the cart at 1.45 m moving at 4 m/s reaches 1.53 m in 0.02 s
    states = np.array([[1.45, 4.0, 0.0, 0.0], [-1.45, -4.0, 0.1, 0.0], [1.45, 1.0, 0.0, 0.0], [0.0, 0.0, 0.1, 0.0]])
    actions = np.array([1, 0, 1, 0])
    check_all_entry_points(states, actions, x_threshold=1.5, boundary_reward=-5.0)
    nxt, rew, term = PoleSwingUpEnv(x_threshold=1.5, boundary_reward=-5.0).dynamics(states, actions)
    assert term.tolist() == [True, True, False, False]
    assert rew[:2].tolist() == [-5.0, -5.0] and rew[2] == pytest.approx(1.0)


def test_a_custom_angle_limit() -> None:
    # θ' = θ + 0.02 θ̇: 0.19 + 0.02 = 0.21 >= 0.2 falls, 0.19 - 0.02 = 0.17 does not
    states = np.array([[0.0, 0.0, 0.19, 1.0], [0.0, 0.0, 0.19, -1.0], [0.0, 0.0, -0.19, -1.0]])
    actions = np.array([0, 1, 1])
    check_all_entry_points(states, actions, theta_threshold=0.2)
    _, rew, term = pole_swing_up_dynamics(states, actions, theta_threshold=0.2)
    assert term.tolist() == [True, False, True]
    np.testing.assert_allclose(rew, np.cos([0.21, 0.17, -0.21]), rtol=1e-12)  # a fallen pole keeps cos θ


def test_the_swing_up_wraps_and_ends_only_at_the_track() -> None:
    # θ' = 3.1 ± 0.02·10 passes π either way; the paper setting would have ended on the angle
    states = np.array([[0.0, 0.0, 3.1, 10.0], [0.0, 0.0, -3.1, -10.0], [2.98, 2.0, 0.5, 0.0], [0.0, 0.0, 1.0, 0.0]])
    actions = np.array([1, 0, 1, 1])
    check_all_entry_points(states, actions, swing_up=True)
    nxt, _, term = PoleSwingUpEnv(swing_up=True).dynamics(states, actions)
    np.testing.assert_allclose(nxt[:2, 2], [3.3 - 2 * math.pi, 2 * math.pi - 3.3], rtol=1e-12)
    assert term.tolist() == [False, False, True, False]


def test_the_functions_defaults_are_the_paper_setting() -> None:
    # θ' = 0.34 + 0.02 = 0.36 >= π/9 ends the episode; θ' = 3.3 stays unwrapped
    states = np.array([[0.0, 0.0, 0.34, 1.0], [0.0, 0.0, 3.1, 10.0], [2.99, 1.0, 0.0, 0.0]])
    nxt, rew, term = pole_swing_up_dynamics(states, np.array([1, 1, 1]))
    assert term.tolist() == [True, True, True]
    assert nxt[1, 2] == pytest.approx(3.3, abs=1e-12) and rew[2] == -1.0
    expected = [reference(s, 1, **DEFAULTS)[0] for s in states]
    np.testing.assert_allclose(nxt, expected, rtol=1e-12, atol=1e-12)


def test_action_zero_pushes_left_and_one_right_with_any_integer_dtype() -> None:
    s = np.zeros((2, 4))
    for dtype in (np.int8, np.int32, np.uint16, np.int64):
        nxt, _, _ = pole_swing_up_dynamics(s, np.array([0, 1], dtype=dtype))
        # at rest, upright, the 2x2 system gives ẍ = F / (M + m) / (1 - (3/4) m / (M + m))
        x_acc = 10.0 / 1.1 / (1.0 - 0.75 * 0.1 / 1.1)
        np.testing.assert_allclose(nxt[:, 1], [-0.02 * x_acc, 0.02 * x_acc], rtol=1e-12)


def test_empty_batches_and_the_env_left_untouched() -> None:
    nxt, rew, term = pole_swing_up_dynamics(np.zeros((0, 4)), np.zeros(0, dtype=np.int64))
    assert nxt.shape == (0, 4) and rew.shape == (0,) and term.shape == (0,) and term.dtype == np.bool_
    env = PoleSwingUpEnv()
    env.reset(options={"state": [0.1, 0.2, 0.05, -0.1]})
    env.dynamics(random_states(5, seed=3), np.ones(5, dtype=np.int64))
    obs, *_ = env.step(0)  # the step continues from the reset state, not from the batch
    expected, *_ = reference(np.array([0.1, 0.2, 0.05, -0.1]), 0, **DEFAULTS)
    np.testing.assert_allclose(obs, expected, rtol=1e-12)


@pytest.mark.parametrize("owner", ["pole_swing_up_dynamics", "PoleSwingUpEnv.dynamics"])
def test_batch_refusals_name_their_function_exactly(owner: str) -> None:
    # the env is built in the test, not at collection (run_mutants.py --collect-once needs that)
    fn = pole_swing_up_dynamics if owner == "pole_swing_up_dynamics" else PoleSwingUpEnv().dynamics

    def msg(param: str, expected: str, got: str) -> str:
        return "^" + re.escape(f"The '{param}' parameter of {owner} must be {expected}. Got {got!r} instead.") + "$"

    with pytest.raises(ValueError, match=msg("actions", "action indices in [0, 2)", "values in [0, 2]")):
        fn(np.zeros((2, 4)), np.array([0, 2]))
    with pytest.raises(ValueError, match=msg("actions", "action indices in [0, 2)", "values in [-1, 1]")):
        fn(np.zeros((2, 4)), np.array([-1, 1]))
    with pytest.raises(ValueError, match=msg("states", "of shape (n, 4)", "shape (2, 5)")):
        fn(np.zeros((2, 5)), np.array([0, 1]))
    with pytest.raises(ValueError, match=msg("states", "of shape (n, 4)", "shape (2, 3)")):
        fn(np.zeros((2, 3)), np.array([0, 1]))
