"""3-D Mountain Car's frame, built here from its description, pixel for pixel.

The picture (``MountainCar3DEnv.render``): a 600 x 400 canvas, white, with the map of the
track in the centred 400 x 400 square, seen from above with y pointing up. The map is the
height ``sin 3x + sin 3y`` on a 400 x 400 grid over ``[min_position, max_position]²`` in grey
levels from 90 (lowest) to 220 (highest); the goal corner ``x, y >= goal_position`` is
outlined in yellow (204, 204, 0), 3 px wide, inside its square; the car is a black disc of
radius 8 px (anti-aliased edge) at its (x, y). Away from the car every pixel must equal the
picture built here from that description; near it the disc must be black, and nothing
beyond its edge is touched.

From the mutation triage of ``envs/mountain_car_3d`` (issue 15, session 7).
"""

from __future__ import annotations

import numpy as np
import pytest

from gym_transfer.envs import MountainCar3DEnv

YELLOW = (204, 204, 0)


def expected_picture(lo: float, hi: float, goal: float) -> np.ndarray:
    """The frame without the car, as (row, column, RGB), row 0 at the top."""
    frame = np.full((400, 600, 3), 255, dtype=np.int64)
    g = np.linspace(lo, hi, 400)  # grid point k of either axis is pixel k of the map
    height = np.sin(3 * g)[None, :] + np.sin(3 * g)[:, None]  # [j (y), i (x)]
    grey = (90 + 130 * (height - height.min()) / (height.max() - height.min())).astype(np.uint8)
    up = grey[::-1, :]  # y up: map row j is frame row 399 - j
    frame[:, 100:500, :] = up[:, :, None]
    # the goal square: map pixels i, j >= g0, outlined 3 px wide on its inner side
    g0 = int((goal - lo) * 400 / (hi - lo))
    j, i = np.mgrid[0:400, 0:400]
    square = (i >= g0) & (j >= g0)
    outline = square & ((i < g0 + 3) | (i > 399 - 3) | (j < g0 + 3) | (j > 399 - 3))
    frame[:, 100:500][outline[::-1, :]] = YELLOW
    return frame


def car_pixel(x: float, y: float, lo: float, hi: float) -> tuple[int, int]:
    """(row, column) of the car's centre."""
    scale = 400 / (hi - lo)
    return 399 - int((y - lo) * scale), 100 + int((x - lo) * scale)


def check_frame(frame: np.ndarray, x: float, y: float, lo: float, hi: float, goal: float) -> None:
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    f = frame.astype(np.int64)
    want = expected_picture(lo, hi, goal)
    r0, c0 = car_pixel(x, y, lo, hi)
    rows, cols = np.mgrid[0:400, 0:600]
    d = np.hypot(rows - r0, cols - c0)
    away = d > 9
    np.testing.assert_array_equal(f[away], want[away])          # nothing beyond the disc's edge is touched
    np.testing.assert_array_equal(f[d <= 8], 0)                 # the disc: black, radius 8
    edge = (d > 8) & (d <= 9)
    assert (f[edge] == f[edge][:, :1]).all()                    # its anti-aliased edge: black on grey, grey
    assert (f[edge] <= want[edge]).all() and (f[edge] < want[edge]).any()
    assert not (f[d > 8.5] == 0).all(axis=1).any()              # and no black beyond 8.5 px


STATES = [(-0.31, 0.07), (0.2, -0.9), (-1.0, 0.4), (0.45, 0.52)]


@pytest.mark.parametrize(("x", "y"), STATES)
def test_the_frame_is_the_described_picture(x: float, y: float) -> None:
    env = MountainCar3DEnv(render_mode="rgb_array")
    env.reset(options={"state": [x, y, 0.01, -0.02]})
    check_frame(env.render(), x, y, -1.2, 0.6, 0.5)
    env.close()


def test_a_custom_track_moves_the_map_the_goal_and_the_car() -> None:
    track = {"min_position": -1.0, "max_position": 0.9, "goal_position": 0.3}
    env = MountainCar3DEnv(render_mode="rgb_array", **track)
    for x, y in [(-0.5, 0.1), (0.6, 0.2)]:
        env.reset(options={"state": [x, y, 0.0, 0.0]})
        check_frame(env.render(), x, y, -1.0, 0.9, 0.3)
    env.close()


def test_the_frame_follows_step() -> None:
    env = MountainCar3DEnv(render_mode="rgb_array")
    obs, _ = env.reset(options={"state": [-0.5, -0.3, 0.03, -0.04]})
    for action in (2, 4, 4, 1, 0):
        obs, *_ = env.step(action)
    check_frame(env.render(), obs[0], obs[1], -1.2, 0.6, 0.5)
    env.close()


def test_human_mode_runs_headless() -> None:
    env = MountainCar3DEnv(render_mode="human")
    env.reset(seed=0)
    env.step(2)
    assert env.render() is None
    env.close()
    assert env.screen is None and env.clock is None


def test_before_the_first_reset_the_frame_shows_the_car_at_the_origin() -> None:
    # As the 2-D env: `state` is None until the first reset, and a frame drawn before it shows
    # the car at the internal state's initial x = y = 0 (the map's point (0, 0), not a corner).
    env = MountainCar3DEnv(render_mode="rgb_array")
    assert env.state is None
    frame = env.render()
    check_frame(frame, 0.0, 0.0, -1.2, 0.6, 0.5)
    assert car_pixel(0.0, 0.0, -1.2, 0.6) == (133, 366)  # 399 - int(1.2 · 400/1.8), 100 + int(266.67)
    assert (frame[133, 366] == 0).all()
    env.close()
