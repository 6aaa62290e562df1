"""``register_envs`` fills in every id that is missing, with its entry point, kwargs and cap.

``import gym_transfer`` has already registered everything before any test runs, so calling
``register_envs()`` again only exercises the "already registered" branch. Here the ids are taken
out of Gymnasium's registry first (monkeypatch puts the original specs back afterwards), all but
the first, so that a registered id met on the way must not end the loop either.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest

from gym_transfer.envs import ENV_IDS, register_envs

# id -> (entry point, kwargs, max_episode_steps), as documented in envs/__init__.py's table
EXPECTED = {
    "gym_transfer/MountainCar-v0": ("gym_transfer.envs.mountain_car:MountainCarEnv", {}, 1000),
    "PoleSwingUp-v0": ("gym_transfer.envs.pole_swing_up:PoleSwingUpEnv", {}, 3000),
    "gym_transfer/PoleSwingUp-v0": ("gym_transfer.envs.pole_swing_up:PoleSwingUpEnv", {}, 3000),
    "gym_transfer/PoleSwingUpFull-v0": ("gym_transfer.envs.pole_swing_up:PoleSwingUpEnv", {"swing_up": True}, 1000),
    "gym_transfer/InvertedPendulum-v0": ("gym_transfer.envs.inverted_pendulum:InvertedPendulumEnv", {}, 3000),
    "gym_transfer/MountainCar3D-v0": ("gym_transfer.envs.mountain_car_3d:MountainCar3DEnv", {}, 1000),
}


def test_register_envs_registers_each_missing_id_with_its_spec(monkeypatch: pytest.MonkeyPatch) -> None:
    assert list(ENV_IDS) == list(EXPECTED)
    kept = gym.registry[ENV_IDS[0]]
    for env_id in ENV_IDS[1:]:
        monkeypatch.delitem(gym.registry, env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registering the kept id would warn
        register_envs()
    assert gym.registry[ENV_IDS[0]] is kept
    for env_id, (entry_point, kwargs, max_steps) in EXPECTED.items():
        spec = gym.registry[env_id]
        assert (spec.id, spec.entry_point, spec.kwargs, spec.max_episode_steps) == (env_id, entry_point, kwargs, max_steps)
    full = gym.make("gym_transfer/PoleSwingUpFull-v0")
    assert full.unwrapped.swing_up is True and full.spec.max_episode_steps == 1000
