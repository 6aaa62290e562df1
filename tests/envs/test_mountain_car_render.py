"""Mountain Car's frames against Gymnasium's own ``MountainCarEnv.render``, pixel for pixel.

The drawing is Gymnasium's (track, car body, wheels, flag; 600x400 pixels), so Gymnasium's
env in the same state is an independent reference: every pixel of every frame must agree.
The states include the wall, the valley, both slopes (the car tilted either way) and the
flag's neighbourhood; the custom track moves the wall, the end and the flag, which
Gymnasium's env takes as plain attributes.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv as GymMountainCar

from gym_transfer.envs import MountainCarEnv

STATES = [[-0.5, 0.0], [-1.2, 0.0], [-0.9, -0.03], [0.2, 0.01], [0.45, 0.05], [-0.5236, 0.0]]
CUSTOM_STATES = [[-0.5, 0.0], [-1.0, 0.0], [-0.9, -0.03], [0.1, 0.01], [0.25, 0.05], [-0.5236, 0.0]]


def gym_frame(state: list[float], **track: float) -> np.ndarray:
    ref = GymMountainCar(render_mode="rgb_array")
    for name, value in track.items():
        setattr(ref, name, value)
    ref.reset(seed=0)
    ref.state = np.array(state)  # type: ignore[assignment]
    frame = ref.render()
    ref.close()
    assert isinstance(frame, np.ndarray)
    return frame


@pytest.mark.parametrize(
    ("track", "states"),
    [({}, STATES), ({"min_position": -1.0, "max_position": 0.9, "goal_position": 0.3}, CUSTOM_STATES)],
    ids=["defaults", "custom-track"],
)
def test_every_frame_is_gymnasiums_pixel_for_pixel(track: dict[str, float], states: list[list[float]]) -> None:
    env = MountainCarEnv(render_mode="rgb_array", **track)
    frames = []
    for state in states:
        env.reset(options={"state": state})
        frame = env.render()
        assert isinstance(frame, np.ndarray) and frame.shape == (400, 600, 3) and frame.dtype == np.uint8
        expected = gym_frame(state, **track)
        assert (frame != expected).any(axis=2).sum() == 0, state
        frames.append(frame)
    env.close()
    # the reference is not a blank canvas, and the car moves between the states
    colours = [np.unique(f.astype(np.int64) @ np.array([65536, 256, 1])) for f in frames]
    assert all(len(c) > 10 for c in colours)
    assert all(not np.array_equal(frames[0], f) for f in frames[1:])


def test_the_frame_follows_step() -> None:
    env = MountainCarEnv(render_mode="rgb_array")
    env.reset(options={"state": [-0.5, 0.0]})
    for action in (2, 2, 0):
        obs, *_ = env.step(action)
        np.testing.assert_array_equal(env.render(), gym_frame(obs.tolist()))
    env.close()


def test_before_the_first_reset_there_is_no_state_and_the_frame_shows_the_car_at_zero() -> None:
    # As Gymnasium's env, `state` is None until the first reset. Gymnasium's render then fails
    # (it reads state[0]); this one draws the car at the internal position's initial x = 0, v = 0.
    env = MountainCarEnv(render_mode="rgb_array")
    assert env.state is None
    np.testing.assert_array_equal(env.render(), gym_frame([0.0, 0.0]))
    env.close()
