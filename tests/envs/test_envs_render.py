"""Rendering (headless: tests/conftest.py sets SDL_VIDEODRIVER=dummy) and the lazy import."""

from __future__ import annotations

import builtins

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer.envs import ENV_IDS, PoleSwingUpEnv


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_array_frames_change_with_the_state(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (400, 600, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 2  # something is drawn
    low, high = env.unwrapped.sampling_bounds
    env.reset(options={"state": low + 0.1 * (high - low)})
    assert not np.array_equal(first, env.render())
    env.close()


@pytest.mark.parametrize("env_id", ["gym_transfer/MountainCar-v0", "PoleSwingUp-v0"])
def test_human_mode_runs_headless(env_id: str) -> None:
    env = gym.make(env_id, render_mode="human")
    env.reset(seed=0)
    _, *_ = env.step(1)
    assert env.render() is None
    env.close()


def test_render_without_mode_warns() -> None:
    env = PoleSwingUpEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert env.render() is None


def test_missing_pygame_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def no_pygame(name, *args, **kwargs):  # noqa: ANN001, ANN202
        if name == "pygame" or name.startswith("pygame."):
            raise ImportError("No module named 'pygame'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pygame)
    env = PoleSwingUpEnv(render_mode="rgb_array")
    env.reset(seed=0)  # creating and resetting never needs pygame
    with pytest.raises(ImportError, match=r'pip install "gym-transfer\[render\]"'):
        env.render()
