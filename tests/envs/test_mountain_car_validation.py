"""MountainCarEnv's constructor checks: every parameter's exact message, and every boundary.

The intervals are those of the class docstring's table read as physics: the track has
positive length (``max_position > min_position``), the flag lies on it but not at the wall
(``min_position < goal_position <= max_position``), the speed limit is positive, the two
gains are non-negative, the rewards are any finite numbers, and the start interval lies in
``[min_position, goal_position)`` with ``start_low <= start_high``. The messages are written
out here in the project's format ("The 'p' parameter of Owner must be ... Got ... instead.")
rather than rebuilt from the code's own pieces, so a check with the wrong name, owner or
open/closed end fails.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gym_transfer.envs import MountainCarEnv
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

OWNER = "MountainCarEnv"

#: (keyword arguments, the parameter named, its interval as the message prints it, the value printed)
REJECTED: list[tuple[dict[str, Any], str, str, str]] = [
    ({"min_position": float("nan")}, "min_position", "[-inf, inf]", "nan"),
    ({"min_position": float("-inf")}, "min_position", "[-inf, inf]", "-inf"),
    # the track must have positive length: max_position == min_position is refused (open end)
    ({"max_position": -1.2}, "max_position", "(-1.2, inf]", "-1.2"),
    ({"min_position": 0.0, "max_position": -0.5}, "max_position", "(0.0, inf]", "-0.5"),
    # the flag may not sit at the wall (open end) nor beyond the track's right end
    ({"goal_position": -1.2}, "goal_position", "(-1.2, 0.6]", "-1.2"),
    ({"goal_position": 0.7}, "goal_position", "(-1.2, 0.6]", "0.7"),
    # a speed limit of 0 would freeze the car: refused (open end)
    ({"max_speed": 0.0}, "max_speed", "(0.0, inf]", "0.0"),
    ({"max_speed": float("inf")}, "max_speed", "(0.0, inf]", "inf"),
    ({"force": -0.001}, "force", "[0.0, inf]", "-0.001"),
    ({"force": float("nan")}, "force", "[0.0, inf]", "nan"),
    ({"gravity": -0.0025}, "gravity", "[0.0, inf]", "-0.0025"),
    ({"gravity": float("inf")}, "gravity", "[0.0, inf]", "inf"),
    ({"goal_reward": float("inf")}, "goal_reward", "[-inf, inf]", "inf"),
    ({"goal_reward": float("nan")}, "goal_reward", "[-inf, inf]", "nan"),
    ({"wall_reward": float("-inf")}, "wall_reward", "[-inf, inf]", "-inf"),
    ({"wall_reward": float("nan")}, "wall_reward", "[-inf, inf]", "nan"),
    # starts are non-terminal: start_low = goal_position is refused (open end), the wall is allowed
    ({"start_low": 0.5}, "start_low", "[-1.2, 0.5)", "0.5"),
    ({"start_low": -1.3}, "start_low", "[-1.2, 0.5)", "-1.3"),
    ({"start_high": 0.5}, "start_high", "[-0.6, 0.5)", "0.5"),
    ({"start_high": -0.7}, "start_high", "[-0.6, 0.5)", "-0.7"),
]


@pytest.mark.parametrize(("kwargs", "param", "interval", "got"), REJECTED)
def test_each_out_of_range_argument_is_refused_with_its_name_and_interval(
    kwargs: dict[str, Any], param: str, interval: str, got: str
) -> None:
    with pytest.raises(ParameterValueError) as info:
        MountainCarEnv(**kwargs)
    assert str(info.value) == f"The '{param}' parameter of {OWNER} must be in {interval}. Got {got} instead."


@pytest.mark.parametrize(
    "param",
    ["min_position", "max_position", "max_speed", "goal_position", "force", "gravity",
     "goal_reward", "wall_reward", "start_low", "start_high"],
)
@pytest.mark.parametrize("bad", ["0.5", True, None])
def test_each_non_number_is_refused_as_a_type_error_naming_it(param: str, bad: Any) -> None:
    with pytest.raises(ParameterTypeError) as info:
        MountainCarEnv(**{param: bad})
    assert str(info.value) == f"The '{param}' parameter of {OWNER} must be a real number. Got {bad!r} instead."


def test_render_mode_message() -> None:
    with pytest.raises(ParameterValueError) as info:
        MountainCarEnv(render_mode="ansi")
    assert str(info.value) == (
        "The 'render_mode' parameter of MountainCarEnv must be None or one of ['human', 'rgb_array']. "
        "Got 'ansi' instead."
    )


def test_the_closed_ends_are_accepted_and_stored_as_floats() -> None:
    # goal at the track's right end, zero gains, the start interval a single point at the wall
    env = MountainCarEnv(
        min_position=-1, max_position=np.float32(0.5), goal_position=0.5, max_speed=np.int64(1),
        force=0, gravity=0.0, goal_reward=-3, wall_reward=2, start_low=-1.0, start_high=-1,
    )
    for name, value in [("min_position", -1.0), ("max_position", 0.5), ("goal_position", 0.5),
                        ("max_speed", 1.0), ("force", 0.0), ("gravity", 0.0), ("goal_reward", -3.0),
                        ("wall_reward", 2.0), ("start_low", -1.0), ("start_high", -1.0)]:
        assert type(getattr(env, name)) is float and getattr(env, name) == value, name
    obs, _ = env.reset(seed=0)
    assert obs.tolist() == [-1.0, 0.0]  # U(-1, -1) is the wall itself
    np.testing.assert_array_equal(env.observation_space.low, [-1.0, -1.0])
    np.testing.assert_array_equal(env.observation_space.high, [0.5, 1.0])


def test_open_ends_just_inside_are_accepted() -> None:
    tiny = 5e-324  # the smallest positive float: the open ends exclude only the end itself
    env = MountainCarEnv(max_position=np.nextafter(-1.2, 0.0), goal_position=np.nextafter(-1.2, 0.0),
                         max_speed=tiny, start_low=-1.2, start_high=-1.2)
    assert env.max_position == env.goal_position == np.nextafter(-1.2, 0.0)
    assert env.max_speed == tiny
    start = MountainCarEnv(start_low=np.nextafter(0.5, 0.0), start_high=np.nextafter(0.5, 0.0))
    assert start.reset(seed=1)[0].tolist() == [np.nextafter(0.5, 0.0), 0.0]
