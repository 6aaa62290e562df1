"""PoleSwingUp's frames against Gymnasium's own ``CartPoleEnv.render``, pixel for pixel.

The drawing is Gymnasium CartPole's (black cart 50x30 px, brown pole 10 px wide and
``scale · 2l`` long, blue axle, black track line; 600 px wide) with three documented
changes: the world shown is the track plus a 1 m margin (``2 x_threshold + 1`` m, so
Gymnasium's env with ``x_threshold + 0.5`` has the same scale), the track line is at mid
height (y = 200 instead of 100, room below for the hanging pole) and the two track ends
``x = ±x_threshold`` are marked by red vertical lines 40 px tall, centred on the track.

So the reference is Gymnasium's frame of a 300 px tall canvas (its y = 100 is our y = 200
after the vertical flip: both are row 199), put on top of 100 white rows, with the two red
lines written in by hand here. Every pixel of every frame must agree.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from gym_transfer.envs import PoleSwingUpEnv

WHITE, RED = (255, 255, 255), (200, 0, 0)

STATES = [
    [0.0, 0.0, 0.0, 0.0],  # upright in the middle
    [1.2, -0.5, 0.3, 1.0],  # leaning right
    [-0.7, 0.5, -0.33, -1.0],  # leaning left
    [2.95, 0.0, 0.1, 0.0],  # the cart over the right track end
    [-2.9, 0.0, -0.2, 0.0],  # and over the left one
]
SWING_STATES = [
    [0.0, 0.0, math.pi, 0.0],  # hanging straight down
    [0.4, 0.0, 2.2, 0.0],  # below the track, to the right
    [-1.5, 0.0, -1.9, 0.0],  # below the track, to the left
    [0.9, 0.0, 1.5707963267948966, 0.0],  # horizontal
]


def expected_frame(state: list[float], x_threshold: float = 3.0, length: float = 0.5) -> np.ndarray:
    ref = CartPoleEnv(render_mode="rgb_array")
    ref.screen_height = 300  # its track line y = 100 lands on row 199, as ours at y = 200 of 400
    ref.x_threshold = x_threshold + 0.5  # 2·(x_threshold + 0.5) m shown = our track plus 1 m
    ref.length = length
    ref.reset(seed=0)
    ref.state = np.array(state)
    top = ref.render()
    ref.close()
    assert isinstance(top, np.ndarray) and top.shape == (300, 600, 3)
    frame = np.full((400, 600, 3), 255, dtype=np.uint8)
    frame[:300] = top
    scale = 600 / (2 * x_threshold + 1.0)  # pixels per metre
    for end in (-x_threshold, x_threshold):
        column = int(end * scale + 300.0)
        frame[399 - 220 : 399 - 180 + 1, column] = RED  # y from 180 to 220 inclusive, flipped
    return frame


def check_frames(env: PoleSwingUpEnv, states: list[list[float]], **geometry: float) -> list[np.ndarray]:
    frames = []
    for state in states:
        env.reset(options={"state": state})
        frame = env.render()
        assert isinstance(frame, np.ndarray) and frame.shape == (400, 600, 3) and frame.dtype == np.uint8
        expected = expected_frame(state, **geometry)
        assert (frame != expected).any(axis=2).sum() == 0, state
        frames.append(frame)
    return frames


def colour_count(frame: np.ndarray, colour: tuple[int, int, int]) -> int:
    return int((frame == np.array(colour, dtype=np.uint8)).all(axis=2).sum())


def test_paper_setting_frames_are_cartpoles_pixel_for_pixel() -> None:
    env = PoleSwingUpEnv(render_mode="rgb_array")
    frames = check_frames(env, STATES)
    env.close()
    # The reference is not a blank canvas: cart, pole, axle, track and its ends are all there.
    for frame in frames:
        for colour in [(0, 0, 0), (202, 152, 101), (129, 132, 203), RED]:
            assert colour_count(frame, colour) > 20, colour
    assert all(not np.array_equal(frames[0], f) for f in frames[1:])
    # The red ends sit at x = ±3 m: columns 300 ± 3·600/7 = 42 and 557, nowhere else.
    red_columns = np.unique(np.argwhere((frames[0] == RED).all(axis=2))[:, 1])
    assert red_columns.tolist() == [42, 557]


def test_hanging_poles_are_drawn_below_the_track() -> None:
    env = PoleSwingUpEnv(swing_up=True, render_mode="rgb_array")
    frames = check_frames(env, SWING_STATES)
    env.close()
    pole = (frames[0] == np.array((202, 152, 101), dtype=np.uint8)).all(axis=2)
    rows = np.argwhere(pole)[:, 0]
    # Its far end is 2l·scale − 5 px below the axle (y = 207.5): y = 207.5 − (600/7 − 5) ≈ 126.8, row ≈ 272.
    tip_row = 399 - (207.5 - (600 / 7 - 5))
    assert abs(rows.max() - tip_row) <= 1.5 and rows.min() >= 399 - 213


def test_custom_track_and_pole_length_change_the_scale() -> None:
    # 2·2.5 + 1 = 6 m over 600 px: 100 px a metre, the pole 2·0.4 m = 80 px long.
    geometry = {"x_threshold": 2.5, "length": 0.4}
    env = PoleSwingUpEnv(swing_up=True, render_mode="rgb_array", **geometry)
    frames = check_frames(env, [[0.0, 0.0, 0.0, 0.0], [2.45, 0.0, 0.8, 0.0], [-1.0, 0.0, 2.5, 0.0]], **geometry)
    env.close()
    red_columns = np.unique(np.argwhere((frames[0] == RED).all(axis=2))[:, 1])
    assert red_columns.tolist() == [50, 550]


def test_the_frame_follows_step() -> None:
    env = PoleSwingUpEnv(render_mode="rgb_array")
    env.reset(options={"state": [0.5, 1.0, 0.1, -0.5]})
    for action in (1, 1, 0):
        obs, *_ = env.step(action)
        np.testing.assert_array_equal(env.render(), expected_frame(obs.tolist()))
    env.close()


def test_close_releases_the_screen_and_a_later_render_opens_a_new_one() -> None:
    env = PoleSwingUpEnv(render_mode="rgb_array")
    env.reset(options={"state": [0.0, 0.0, 0.2, 0.0]})
    first = env.render()
    assert env.screen is not None and env.clock is not None
    env.close()
    assert env.screen is None and env.clock is None
    np.testing.assert_array_equal(env.render(), first)
    env.close()


def test_before_the_first_reset_the_frame_is_the_cart_at_rest_upright() -> None:
    # no state yet (Gymnasium's convention: state is None), and the frame shows x = 0, θ = 0
    env = PoleSwingUpEnv(render_mode="rgb_array")
    assert env.state is None
    np.testing.assert_array_equal(env.render(), expected_frame([0.0, 0.0, 0.0, 0.0]))
    env.close()
