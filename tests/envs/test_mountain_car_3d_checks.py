"""3-D Mountain Car's refusals, each with its whole message, and the ends of every interval.

Every constructor parameter names itself, its owner and its documented interval (open or
closed at each end) and is accepted right at a closed end; ``reset`` names its owner for
each bad option or state and accepts any state off the goal corner (x >= 0.5 alone, y >= 0.5
alone); both batch entry points name themselves and refuse action 5.

From the mutation triage of ``envs/mountain_car_3d`` (issue 15, session 7).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from gym_transfer.envs import MountainCar3DEnv, mountain_car_3d_dynamics
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

OWNER = "MountainCar3DEnv"


def exact(text: str) -> str:
    return "^" + re.escape(text) + "$"


def msg(param: str, owner: str, expected: str, got: Any) -> str:
    return f"The '{param}' parameter of {owner} must be {expected}. Got {got!r} instead."


@pytest.mark.parametrize(
    ("param", "kwargs", "expected", "got"),
    [
        ("min_position", {"min_position": float("nan")}, "in [-inf, inf]", float("nan")),
        ("min_position", {"min_position": float("-inf")}, "in [-inf, inf]", float("-inf")),
        ("max_position", {"max_position": -1.2}, "in (-1.2, inf]", -1.2),            # open at the left wall
        ("max_position", {"max_position": float("inf")}, "in (-1.2, inf]", float("inf")),
        ("goal_position", {"goal_position": -1.2}, "in (-1.2, 0.6]", -1.2),           # open at the wall
        ("goal_position", {"goal_position": 0.61}, "in (-1.2, 0.6]", 0.61),
        ("max_speed", {"max_speed": 0.0}, "in (0.0, inf]", 0.0),                  # open at 0
        ("force", {"force": -0.001}, "in [0.0, inf]", -0.001),
        ("gravity", {"gravity": -1e-9}, "in [0.0, inf]", -1e-9),
        ("goal_reward", {"goal_reward": float("inf")}, "in [-inf, inf]", float("inf")),
        ("wall_reward", {"wall_reward": float("nan")}, "in [-inf, inf]", float("nan")),
        ("start_low", {"start_low": -1.21}, "in [-1.2, 0.5)", -1.21),
        ("start_low", {"start_low": 0.5, "start_high": 0.5}, "in [-1.2, 0.5)", 0.5),   # open at the goal
        ("start_high", {"start_high": 0.5}, "in [-0.6, 0.5)", 0.5),                     # open at the goal
        ("start_high", {"start_high": -0.61}, "in [-0.6, 0.5)", -0.61),                 # below start_low
        ("start_high", {"goal_position": 0.3, "start_high": 0.3}, "in [-0.6, 0.3)", 0.3),
        ("start_low", {"min_position": -1.0, "start_low": -1.1}, "in [-1.0, 0.5)", -1.1),
    ],
)
def test_each_constructor_argument_is_refused_with_its_name_and_interval(
    param: str, kwargs: dict[str, float], expected: str, got: float
) -> None:
    with pytest.raises(ParameterValueError, match=exact(msg(param, OWNER, expected, got))):
        MountainCar3DEnv(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"goal_position": 0.6},                       # closed at the right end
        {"force": 0.0}, {"gravity": 0.0},             # closed at 0
        {"start_low": -1.2},                          # closed at the wall
        {"start_low": -0.5, "start_high": -0.5},      # start_high closed at start_low
        {"goal_reward": -3.0, "wall_reward": 2.0},
        {"min_position": -2.0, "max_position": -1.9, "goal_position": -1.95, "start_low": -2.0, "start_high": -1.96},
    ],
)
def test_the_closed_ends_are_accepted(kwargs: dict[str, float]) -> None:
    env = MountainCar3DEnv(**kwargs)
    for name, value in kwargs.items():
        assert getattr(env, name) == value
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_a_non_number_is_a_type_error_naming_the_argument() -> None:
    with pytest.raises(ParameterTypeError, match=exact(msg("force", OWNER, "a real number", "0.001"))):
        MountainCar3DEnv(force="0.001")  # type: ignore[arg-type]
    with pytest.raises(ParameterTypeError, match=exact(msg("goal_reward", OWNER, "a real number", True))):
        MountainCar3DEnv(goal_reward=True)


def test_an_unknown_render_mode_is_refused() -> None:
    with pytest.raises(ParameterValueError, match=exact(
            msg("render_mode", OWNER, "None or one of ['human', 'rgb_array']", "ansi"))):
        MountainCar3DEnv(render_mode="ansi")
    assert MountainCar3DEnv(render_mode="rgb_array").render_mode == "rgb_array"
    assert MountainCar3DEnv().render_mode is None


# ---------------------------------------------------------------------------------- reset
RESET = f"{OWNER}.reset"
SPACE = "inside the observation space [[-1.2, -1.2, -0.07, -0.07], [0.6, 0.6, 0.07, 0.07]]"


@pytest.mark.parametrize(
    ("options", "param", "expected", "got"),
    [
        ({"low": -0.1}, "options", "None or a dict whose only key is 'state'", {"low": -0.1}),
        ({"state": [0.0, 0.0, 0.0, 0.0], "seed": 1}, "options", "None or a dict whose only key is 'state'",
         {"state": [0.0, 0.0, 0.0, 0.0], "seed": 1}),
        ([("state", [0.0, 0.0, 0.0, 0.0])], "options", "None or a dict whose only key is 'state'",
         [("state", [0.0, 0.0, 0.0, 0.0])]),
        ({"state": [0.0, 0.0]}, "options['state']", "of shape (4,)", "shape (2,)"),
        ({"state": [0.0, 0.0, 0.1, 0.0]}, "options['state']", SPACE, [0.0, 0.0, 0.1, 0.0]),
        ({"state": [-1.3, 0.0, 0.0, 0.0]}, "options['state']", SPACE, [-1.3, 0.0, 0.0, 0.0]),
        ({"state": [0.5, 0.5, 0.0, 0.0]}, "options['state']", "a non-terminal state (x < 0.5 or y < 0.5)",
         [0.5, 0.5, 0.0, 0.0]),
        ({"state": [0.6, 0.55, -0.07, 0.07]}, "options['state']", "a non-terminal state (x < 0.5 or y < 0.5)",
         [0.6, 0.55, -0.07, 0.07]),
    ],
)
def test_each_bad_reset_is_refused_naming_reset(options: Any, param: str, expected: str, got: Any) -> None:
    env = MountainCar3DEnv()
    with pytest.raises(ParameterValueError, match=exact(msg(param, RESET, expected, got))):
        env.reset(options=options)


def test_a_non_numeric_reset_state_is_a_type_error_naming_reset() -> None:
    with pytest.raises(ParameterTypeError, match=exact(msg("options['state']", RESET, "an array of real numbers",
                                                          "dtype <U1"))):
        MountainCar3DEnv().reset(options={"state": ["a", "b", "c", "d"]})


@pytest.mark.parametrize(
    "state",
    [
        [0.55, -0.5, 0.0, 0.0],            # past the flag on x only
        [-0.5, 0.55, 0.0, 0.0],            # on y only
        [0.6, np.nextafter(0.5, 0.0), 0.07, -0.07],
        [np.nextafter(0.5, 0.0), 0.6, -0.07, 0.07],
        [-1.2, -1.2, -0.07, -0.07],
    ],
)
def test_any_state_off_the_goal_corner_is_a_start(state: list[float]) -> None:
    obs, info = MountainCar3DEnv().reset(options={"state": state})
    assert obs.tolist() == [float(s) for s in state] and obs.dtype == np.float64 and info == {}


def test_the_goal_corner_of_a_custom_env_is_refused_with_its_goal() -> None:
    env = MountainCar3DEnv(goal_position=0.3)
    with pytest.raises(ParameterValueError, match=exact(msg(
            "options['state']", RESET, "a non-terminal state (x < 0.3 or y < 0.3)", [0.3, 0.3, 0.0, 0.0]))):
        env.reset(options={"state": [0.3, 0.3, 0.0, 0.0]})
    assert env.reset(options={"state": [0.3, 0.29, 0.0, 0.0]})[0].tolist() == [0.3, 0.29, 0.0, 0.0]


def test_empty_or_no_options_give_the_seeded_start() -> None:
    env = MountainCar3DEnv()
    a = env.reset(seed=4)[0]
    b = env.reset(seed=4, options={})[0]
    c = env.reset(seed=4, options=None)[0]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert np.all((a[:2] >= -0.6) & (a[:2] < -0.4)) and a[2:].tolist() == [0.0, 0.0]


# ------------------------------------------------------------------------------ batches
@pytest.mark.parametrize("owner", ["mountain_car_3d_dynamics", "MountainCar3DEnv.dynamics"])
def test_both_batch_entry_points_name_themselves(owner: str) -> None:
    fn = mountain_car_3d_dynamics if owner == "mountain_car_3d_dynamics" else MountainCar3DEnv().dynamics
    with pytest.raises(ParameterValueError, match=exact(msg("states", owner, "of shape (n, 4)", "shape (3,)"))):
        fn(np.zeros(3), np.array([0]))
    with pytest.raises(ParameterValueError, match=exact(msg("states", owner, "of shape (n, 4)", "shape (2, 5)"))):
        fn(np.zeros((2, 5)), np.array([0, 0]))
    with pytest.raises(ParameterValueError, match=exact(msg("actions", owner, "action indices in [0, 5)",
                                                            "values in [0, 5]"))):
        fn(np.zeros((2, 4)), np.array([0, 5]))
    with pytest.raises(ParameterValueError, match=exact(msg("actions", owner, "action indices in [0, 5)",
                                                            "values in [-1, 4]"))):
        fn(np.zeros((2, 4)), np.array([-1, 4]))
    with pytest.raises(ParameterValueError, match=exact(msg("states", owner, "finite (no NaN or inf)",
                                                            "1 non-finite values"))):
        fn(np.array([[0.0, np.nan, 0.0, 0.0]]), np.array([0]))
    with pytest.raises(ParameterValueError, match=exact(msg("actions", owner, "of shape (2,) like states",
                                                            "shape (1,)"))):
        fn(np.zeros((2, 4)), np.array([0]))
    with pytest.raises(ParameterTypeError, match=exact(msg("actions", owner, "integer action indices",
                                                           "dtype float64"))):
        fn(np.zeros((1, 4)), np.array([0.0]))
    # all five actions are valid, and an empty batch is empty
    nxt, rew, term = fn(np.zeros((5, 4)), np.arange(5))
    assert nxt.shape == (5, 4) and rew.shape == (5,) and term.shape == (5,)
    nxt, rew, term = fn(np.zeros((0, 4)), np.zeros(0, dtype=np.int64))
    assert nxt.shape == (0, 4) and rew.shape == (0,) and term.shape == (0,)


def test_state_is_none_until_reset_then_a_copy_of_each_observation() -> None:
    env = MountainCar3DEnv()
    assert env.state is None  # typed `ndarray | None`: None means not reset yet
    obs, _ = env.reset(options={"state": [-0.5, 0.1, 0.0, 0.01]})
    assert env.state is not None and env.state.tolist() == obs.tolist() and env.state is not obs
    obs, *_ = env.step(4)
    assert env.state.tolist() == obs.tolist() and env.state is not obs
