"""The left wall and the action checks of Mountain Car, on both paths (``step`` and the batch).

The paper's reward is -1 on the step the car *hits* the left wall. Sutton & Barto's and
Gymnasium's rule (``if position == min_position and velocity < 0: velocity = 0``) makes a hit
a car that arrives at ``x = -1.2`` moving left; a car already at rest there that stays at rest
has hit nothing. On the default track that case never arises (the slope at x = -1.2 pushes
the car right, whatever the throttle), so the track here is flat (``gravity=0``), where the
update is exact in floats: ``v' = v + 0.001·a``, ``x' = clip(x + v', [-1.2, 0.6])``.
"""

from __future__ import annotations

import numpy as np
import pytest

from gym_transfer.envs import MountainCarEnv, mountain_car_dynamics
from gym_transfer.exceptions import ParameterValueError

WALL = -1.2


def flat_reference(x: float, v: float, a: int) -> tuple[list[float], float]:
    """One step on a flat track (gravity 0, force 0.001), Gymnasium's order, the paper's reward."""
    v = min(max(v + 0.001 * (a - 1), -0.07), 0.07)
    x = min(max(x + v, WALL), 0.6)
    hit = x == WALL and v < 0
    return [x, 0.0 if hit else v], (-1.0 if hit else 0.0)


@pytest.mark.parametrize(
    ("action", "expected_state", "expected_reward"),
    [
        (1, [WALL, 0.0], 0.0),  # coasting at rest against the wall: no hit
        (0, [WALL, 0.0], -1.0),  # pushing into the wall from rest: v' = -0.001 < 0, a hit, stopped
        (2, [WALL + 0.001, 0.001], 0.0),  # driving away from it
    ],
)
def test_at_rest_against_the_wall_only_a_push_into_it_is_a_hit(
    action: int, expected_state: list[float], expected_reward: float
) -> None:
    assert flat_reference(WALL, 0.0, action) == (expected_state, expected_reward)
    env = MountainCarEnv(gravity=0.0)
    env.reset(options={"state": [WALL, 0.0]})
    obs, reward, terminated, truncated, _ = env.step(action)
    assert obs.tolist() == expected_state and reward == expected_reward
    assert not terminated and not truncated
    nxt, rewards, term = mountain_car_dynamics(np.array([[WALL, 0.0]]), np.array([action]), gravity=0.0)
    assert nxt.tolist() == [expected_state] and rewards.tolist() == [expected_reward] and term.tolist() == [False]


def test_a_car_parked_at_the_wall_collects_no_wall_penalty() -> None:
    # 50 steps of coasting at the wall on a flat track: the return is 0, not -50.
    env = MountainCarEnv(gravity=0.0)
    env.reset(options={"state": [WALL, 0.0]})
    rewards = [env.step(1)[1] for _ in range(50)]
    assert rewards == [0.0] * 50 and env.state is not None and env.state.tolist() == [WALL, 0.0]
    # The batch path on a mixed batch: at rest (no hit), arriving from the right (hit), pushing (hit).
    states = np.array([[WALL, 0.0], [WALL + 0.0005, -0.001], [WALL, 0.0]])
    actions = np.array([1, 1, 0])
    nxt, rewards_b, _ = mountain_car_dynamics(states, actions, gravity=0.0)
    expected = [flat_reference(x, v, a) for (x, v), a in zip(states.tolist(), actions.tolist(), strict=True)]
    assert nxt.tolist() == [s for s, _ in expected] == [[WALL, 0.0]] * 3
    assert rewards_b.tolist() == [r for _, r in expected] == [0.0, -1.0, -1.0]


def test_action_three_is_refused_by_every_entry_point() -> None:
    states, actions = np.array([[-0.5, 0.0], [-0.5, 0.0]]), np.array([0, 3])
    with pytest.raises(ParameterValueError) as info:
        mountain_car_dynamics(states, actions)
    assert str(info.value) == (
        "The 'actions' parameter of mountain_car_dynamics must be action indices in [0, 3). "
        "Got 'values in [0, 3]' instead."
    )
    env = MountainCarEnv()
    with pytest.raises(ParameterValueError) as info:
        env.dynamics(states, actions)
    assert str(info.value) == (
        "The 'actions' parameter of MountainCarEnv.dynamics must be action indices in [0, 3). "
        "Got 'values in [0, 3]' instead."
    )
    env.reset(seed=0)
    with pytest.raises(ParameterValueError) as info:
        env.step(3)
    assert str(info.value) == "The 'action' parameter of MountainCarEnv.step must be an integer in [0, 3). Got 3 instead."
