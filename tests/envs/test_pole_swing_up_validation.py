"""PoleSwingUpEnv's constructor: every parameter's exact refusal, each interval end open or
closed as documented, what is stored, and the spaces and bounds derived from it.

The intervals are the physics': masses, the half-length, the time step and the track
half-width must be positive (0 is refused), the force and the three sampling/noise widths
may be 0 (no push, an exact start, a degenerate sampling box), the angle limit is in
(0, π/2], gravity and the boundary reward are any finite real (a negative gravity is a pole
pulled upwards). Messages are ``gym_transfer._validation.param_error``'s, written out here.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gym_transfer.envs import PoleSwingUpEnv
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

INF = math.inf
HALF_PI = math.pi / 2

#: parameter -> (interval as printed, values refused, values accepted at or near the ends)
INTERVALS = {
    "gravity": ("[-inf, inf]", [INF, -INF, math.nan], [-9.8, 0.0, 1e300]),
    "masscart": ("(0.0, inf]", [0.0, -1.0, INF], [5e-324, 2.0]),
    "masspole": ("(0.0, inf]", [0.0, -0.1, INF], [5e-324, 0.3]),
    "length": ("(0.0, inf]", [0.0, -0.5, INF], [5e-324, 0.8]),
    "force_mag": ("[0.0, inf]", [-5e-324, -10.0, INF], [0.0, 20.0]),
    "tau": ("(0.0, inf]", [0.0, -0.02, INF], [5e-324, 0.05]),
    "x_threshold": ("(0.0, inf]", [0.0, -3.0, INF], [5e-324, 2.4]),
    "theta_threshold": ("(0.0, 1.5707963267948966]", [0.0, np.nextafter(HALF_PI, 4.0), -0.1, INF],
                        [5e-324, HALF_PI, 0.2]),
    "boundary_reward": ("[-inf, inf]", [INF, -INF], [-1e300, 0.0, 5.0]),
    "reset_noise": ("[0.0, inf]", [-5e-324, -0.05, INF], [0.0, 0.1]),
    "sample_x_dot": ("[0.0, inf]", [-5e-324, INF], [0.0, 1.5]),
    "sample_theta_dot": ("[0.0, inf]", [-5e-324, INF], [0.0, 3.0]),
}


def message(param: str, expected: str, got: object) -> str:
    return "^" + re.escape(f"The '{param}' parameter of PoleSwingUpEnv must be {expected}. Got {got!r} instead.") + "$"


@pytest.mark.parametrize("param", INTERVALS)
def test_each_parameter_is_refused_outside_its_interval_exactly(param: str) -> None:
    interval, refused, _ = INTERVALS[param]
    for value in refused:
        with pytest.raises(ParameterValueError, match=message(param, f"in {interval}", value)):
            PoleSwingUpEnv(**{param: value})
    for bad in ("1.0", None, True):
        with pytest.raises(ParameterTypeError, match=message(param, "a real number", bad)):
            PoleSwingUpEnv(**{param: bad})


@pytest.mark.parametrize("param", INTERVALS)
def test_each_parameter_is_accepted_at_its_closed_ends_and_stored_as_float(param: str) -> None:
    attribute = "theta_threshold_radians" if param == "theta_threshold" else param
    for value in INTERVALS[param][2]:
        env = PoleSwingUpEnv(**{param: value})
        stored = getattr(env, attribute)
        assert type(stored) is float and stored == value
    # integers and NumPy scalars are real numbers too
    assert type(getattr(PoleSwingUpEnv(**{param: np.float32(0.25)}), attribute)) is float
    assert getattr(PoleSwingUpEnv(**{param: 1}), attribute) == 1.0


def test_swing_up_takes_python_and_numpy_bools_only() -> None:
    for bad in ("yes", 1, 0, None):
        with pytest.raises(ParameterTypeError, match=message("swing_up", "a bool", bad)):
            PoleSwingUpEnv(swing_up=bad)  # type: ignore[arg-type]
    env = PoleSwingUpEnv(swing_up=np.True_)
    assert env.swing_up is True
    assert PoleSwingUpEnv(swing_up=np.False_).swing_up is False


def test_render_mode_is_none_or_one_of_the_two() -> None:
    for bad in ("rgb", "ansi", "", 1):
        with pytest.raises(
            ParameterValueError, match=message("render_mode", "None or one of ['human', 'rgb_array']", bad)
        ):
            PoleSwingUpEnv(render_mode=bad)  # type: ignore[arg-type]
    assert PoleSwingUpEnv(render_mode="rgb_array").render_mode == "rgb_array"
    assert PoleSwingUpEnv(render_mode="human").render_mode == "human"
    assert PoleSwingUpEnv().render_mode is None
    assert PoleSwingUpEnv.metadata == {"render_modes": ["human", "rgb_array"], "render_fps": 50}


def test_the_defaults_are_gymnasium_cartpoles_on_a_wider_track() -> None:
    env = PoleSwingUpEnv()
    assert env.swing_up is False
    # CartPole-v1's constants; the ±3 m track, the π/9 limit and the -1 of the paper's setting
    assert (env.gravity, env.masscart, env.masspole, env.length, env.force_mag, env.tau) == (
        9.8, 1.0, 0.1, 0.5, 10.0, 0.02)
    assert (env.x_threshold, env.theta_threshold_radians, env.boundary_reward) == (3.0, math.pi / 9, -1.0)
    assert (env.reset_noise, env.sample_x_dot, env.sample_theta_dot) == (0.05, 2.0, 2.0)
    assert env.action_values.tolist() == [-1.0, 1.0] and env.action_space.n == 2


@pytest.mark.parametrize("swing_up", [False, True])
def test_spaces_and_sampling_bounds_follow_the_constants(swing_up: bool) -> None:
    env = PoleSwingUpEnv(swing_up=swing_up, x_threshold=2.0, theta_threshold=0.5, sample_x_dot=1.5,
                         sample_theta_dot=3.0)
    # the observation box is twice the thresholds (θ: ±π when wrapped), the sampling box the thresholds
    theta_box, theta_sample = (math.pi, math.pi) if swing_up else (1.0, 0.5)
    high = [4.0, INF, theta_box, INF]
    np.testing.assert_array_equal(env.observation_space.high, high)
    np.testing.assert_array_equal(env.observation_space.low, [-h for h in high])
    assert env.observation_space.dtype == np.float64 and env.observation_space.shape == (4,)
    low_s, high_s = env.sampling_bounds
    np.testing.assert_array_equal(high_s, [2.0, 1.5, theta_sample, 3.0])
    np.testing.assert_array_equal(low_s, [-2.0, -1.5, -theta_sample, -3.0])
    # the angle limit is what the equations read only in the paper setting; the swing-up wraps
    assert env.theta_threshold == (None if swing_up else 0.5)
    assert env.theta_threshold_radians == 0.5
    assert env.wrap is swing_up
