"""``MountainCarEnv.dynamics`` and ``mountain_car_dynamics`` on batches, against Sutton & Barto's rule.

The reference is the update of Sutton & Barto (2018, §10.1) with Gymnasium's constants and
the paper's reward, written out one row at a time with ``math``:

    v' = clip(v + force·a − gravity·cos 3x, ±max_speed),   a = action − 1
    x' = clip(x + v', [min_position, max_position])
    a hit: x' = min_position and v' < 0  →  v' = 0, reward = wall_reward
    x' ≥ goal_position  →  terminated, reward = goal_reward;   otherwise reward 0.

The batch path uses ``np.cos`` and the reference ``math.cos``, which may differ in the last
bit, so positions and velocities are compared to 1e-12 and the flags exactly (the states
are drawn away from the goal and wall boundaries by more than that, or exactly on them).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gym_transfer.envs import MountainCarEnv, mountain_car_dynamics

DEFAULTS = dict(
    min_position=-1.2, max_position=0.6, max_speed=0.07, goal_position=0.5,
    force=0.001, gravity=0.0025, goal_reward=1.0, wall_reward=-1.0,
)
#: every constant changed, so a constant that does not reach the batch path shows
CUSTOM = dict(
    min_position=-1.0, max_position=0.7, max_speed=0.09, goal_position=0.45,
    force=0.0015, gravity=0.003, goal_reward=5.0, wall_reward=-2.5,
)


def reference(x: float, v: float, action: int, c: dict[str, float]) -> tuple[float, float, float, bool]:
    v = min(max(v + c["force"] * (action - 1) - c["gravity"] * math.cos(3 * x), -c["max_speed"]), c["max_speed"])
    x = min(max(x + v, c["min_position"]), c["max_position"])
    hit = x == c["min_position"] and v < 0
    if hit:
        v = 0.0
    done = x >= c["goal_position"]
    reward = c["goal_reward"] if done else c["wall_reward"] if hit else 0.0
    return x, v, reward, done


def batch(c: dict[str, float], n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Uniform states over the sampling bounds, plus rows that reach the goal and hit the wall."""
    rng = np.random.default_rng(11)
    x = rng.uniform(c["min_position"], c["goal_position"], n)
    v = rng.uniform(-c["max_speed"], c["max_speed"], n)
    extra_x = [c["goal_position"] - 0.01, c["goal_position"] - 0.03, c["min_position"] + 0.01, c["min_position"]]
    extra_v = [c["max_speed"], c["max_speed"], -c["max_speed"], -c["max_speed"]]
    states = np.column_stack([np.r_[x, extra_x], np.r_[v, extra_v]])
    actions = np.r_[rng.integers(0, 3, n), [2, 2, 0, 0]]
    return states, actions


@pytest.mark.parametrize("consts", [DEFAULTS, CUSTOM], ids=["defaults", "custom"])
def test_env_dynamics_is_the_rule_row_by_row(consts: dict[str, float]) -> None:
    env = MountainCarEnv(**consts)
    states, actions = batch(consts)
    expected = [reference(x, v, int(a), consts) for (x, v), a in zip(states.tolist(), actions, strict=True)]
    exp_states = np.array([[x, v] for x, v, _, _ in expected])
    exp_rewards = [r for _, _, r, _ in expected]
    exp_done = [d for _, _, _, d in expected]
    # the batch must contain each case, or the flags below test nothing
    assert 0 < sum(exp_done) < len(exp_done) and consts["wall_reward"] in exp_rewards and 0.0 in exp_rewards
    for result in (env.dynamics(states, actions), mountain_car_dynamics(states, actions, **consts)):
        nxt, rewards, terminated = result
        assert nxt.shape == (len(states), 2) and nxt.dtype == np.float64
        np.testing.assert_allclose(nxt, exp_states, rtol=0, atol=1e-12)
        assert rewards.shape == (len(states),) and rewards.dtype == np.float64
        assert rewards.tolist() == exp_rewards
        assert terminated.shape == (len(states),) and terminated.dtype == np.bool_
        assert terminated.tolist() == exp_done
        # the flags work as a mask (a 0-d or integer array would not pick the rows)
        assert len(nxt[terminated]) == sum(exp_done) and np.all(nxt[terminated][:, 0] >= consts["goal_position"])


def test_env_dynamics_agrees_with_step_and_leaves_the_env_alone() -> None:
    env = MountainCarEnv(**CUSTOM)
    states, actions = batch(CUSTOM, n=20)
    env.reset(seed=0)
    before = (env.state.copy(), env._x, env._v)  # type: ignore[union-attr]
    nxt, rewards, terminated = env.dynamics(states, actions)
    assert before[0].tolist() == env.state.tolist() and (env._x, env._v) == before[1:]  # type: ignore[union-attr]
    for i, (s, a) in enumerate(zip(states, actions, strict=True)):
        probe = MountainCarEnv(**CUSTOM)
        probe.reset(options={"state": s})
        obs, r, term, _, _ = probe.step(int(a))
        np.testing.assert_allclose(obs, nxt[i], rtol=0, atol=1e-12)
        assert (r, term) == (rewards[i], terminated[i])
