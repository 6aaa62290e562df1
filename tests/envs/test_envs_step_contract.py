"""What every env's ``step`` promises beyond its dynamics: the exact errors for a step
before ``reset`` and for each out-of-range action, and Gymnasium's ``"human"`` rule (one
frame drawn per ``reset`` and per ``step``, none in the other modes).

From mutmut's survivors of ``MountainCarEnv.step`` (session 4): the error texts, the
action count 3 -> 4 (action 3 then met an IndexError instead of the parameter error) and
the ``"human"`` comparison survived; the same code is in each env.
"""

from __future__ import annotations

import re

import pytest

from gym_transfer.envs import InvertedPendulumEnv, MountainCar3DEnv, MountainCarEnv, PoleSwingUpEnv

#: class -> number of actions
ENVS = {MountainCarEnv: 3, PoleSwingUpEnv: 2, InvertedPendulumEnv: 3, MountainCar3DEnv: 5}


@pytest.mark.parametrize("cls", ENVS, ids=lambda c: c.__name__)
def test_step_before_reset_is_refused_exactly(cls) -> None:  # noqa: ANN001
    with pytest.raises(RuntimeError, match="^" + re.escape(
            f"{cls.__name__}.step was called before reset() or after the episode terminated; call reset() "
            "first.") + "$"):
        cls().step(0)


@pytest.mark.parametrize("cls", ENVS, ids=lambda c: c.__name__)
def test_each_out_of_range_action_is_refused_exactly(cls) -> None:  # noqa: ANN001
    n = ENVS[cls]
    env = cls()
    env.reset(seed=0)
    for bad in (n, -1):
        with pytest.raises(ValueError, match="^" + re.escape(
                f"The 'action' parameter of {cls.__name__}.step must be an integer in [0, {n}). Got {bad} "
                "instead.") + "$"):
            env.step(bad)
    env.step(n - 1)  # the last action is valid


@pytest.mark.parametrize("cls", ENVS, ids=lambda c: c.__name__)
@pytest.mark.parametrize(("mode", "frames"), [("human", [1, 2, 3]), ("rgb_array", [0, 0, 0]), (None, [0, 0, 0])])
def test_human_mode_draws_a_frame_per_reset_and_step(cls, mode, frames, monkeypatch) -> None:  # noqa: ANN001
    env = cls(render_mode=mode)
    drawn = []
    monkeypatch.setattr(env, "render", lambda: drawn.append(1))
    seen = []
    env.reset(seed=0)
    seen.append(len(drawn))
    for _ in range(2):
        env.step(0)
        seen.append(len(drawn))
    assert seen == frames
