"""Every env's ``render()`` without a render mode: Gymnasium's warning, naming that env's registered id.

One test for the four envs (each passes its own id to ``_common.render_frame``, whose message this is).
"""

from __future__ import annotations

import pytest

from gym_transfer.envs import InvertedPendulumEnv, MountainCar3DEnv, MountainCarEnv, PoleSwingUpEnv

ENVS = [(MountainCarEnv, "gym_transfer/MountainCar-v0"), (MountainCar3DEnv, "gym_transfer/MountainCar3D-v0"),
        (PoleSwingUpEnv, "PoleSwingUp-v0"), (InvertedPendulumEnv, "gym_transfer/InvertedPendulum-v0")]


@pytest.mark.parametrize(("cls", "env_id"), ENVS, ids=[env_id for _, env_id in ENVS])
def test_render_without_a_mode_warns_once_with_the_registered_id(cls: type, env_id: str) -> None:
    env = cls()
    env.reset(seed=0)
    with pytest.warns(UserWarning) as record:
        assert env.render() is None
    # Gymnasium's logger wraps the text in colour codes: the sentence itself is checked
    assert len(record) == 1
    assert (
        "You are calling render method without specifying any render mode, "
        f'e.g. gym.make("{env_id}", render_mode="rgb_array").'
    ) in str(record[0].message)
