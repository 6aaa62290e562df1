"""``MountainCarEnv.reset``: the seeded start distribution, exact start states, the option checks.

The expected start positions are drawn here from ``np.random.default_rng(seed)``, which is
what Gymnasium's ``reset(seed=...)`` seeds (``gymnasium.utils.seeding.np_random``: a
``Generator(PCG64(SeedSequence(seed)))``), so ``x0 = U(start_low, start_high)`` is checked
value for value, not only for its range.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gym_transfer.envs import MountainCarEnv
from gym_transfer.exceptions import ParameterValueError

OWNER = "MountainCarEnv.reset"


@pytest.mark.parametrize(("low", "high"), [(-0.6, -0.4), (-1.1, 0.2)])
def test_seeded_starts_are_uniform_draws_from_the_generator_gymnasium_seeds(low: float, high: float) -> None:
    env = MountainCarEnv(start_low=low, start_high=high)
    for seed in (0, 7, 123):
        obs, info = env.reset(seed=seed)
        expected = np.random.default_rng(seed).uniform(low, high)
        assert obs.tolist() == [expected, 0.0] and info == {}
        # the next unseeded reset continues the same stream
        nxt, _ = env.reset()
        rng = np.random.default_rng(seed)
        rng.uniform(low, high)
        assert nxt.tolist() == [rng.uniform(low, high), 0.0]


@pytest.mark.parametrize("options", [None, {}])
def test_no_state_option_means_the_start_distribution(options: dict[str, Any] | None) -> None:
    env = MountainCarEnv()
    obs, _ = env.reset(seed=5, options=options)
    assert obs.tolist() == [np.random.default_rng(5).uniform(-0.6, -0.4), 0.0]


@pytest.mark.parametrize(
    "state", [[-1.2, -0.07], [-1.2, 0.07], [np.nextafter(0.5, 0.0), 0.07], [-0.3, 0.0], [0, 0]]
)
def test_an_exact_start_state_is_the_state_the_next_step_starts_from(state: list[float]) -> None:
    env = MountainCarEnv()
    obs, info = env.reset(seed=0, options={"state": state})
    assert obs.dtype == np.float64 and obs.tolist() == [float(s) for s in state] and info == {}
    obs[0] = 99.0  # the caller's copy: the env's state is untouched
    assert env.state is not None and env.state.tolist() == [float(s) for s in state]
    x, v = map(float, state)
    # Sutton & Barto's update, coasting (a = 0)
    v2 = min(max(v - 0.0025 * np.cos(3 * x), -0.07), 0.07)
    x2 = min(max(x + v2, -1.2), 0.6)
    if x2 == -1.2 and v2 < 0:
        v2 = 0.0
    nxt, *_ = env.step(1)
    np.testing.assert_allclose(nxt, [x2, v2], rtol=0, atol=1e-15)


def test_reset_after_termination_allows_stepping_again() -> None:
    env = MountainCarEnv()
    env.reset(options={"state": [0.49, 0.07]})
    assert env.step(2)[2] is True
    with pytest.raises(RuntimeError):
        env.step(1)
    env.reset(options={"state": [0.49, 0.07]})
    assert env.step(0)[2] is True  # 0.49 + (0.07 - 0.001 - 0.0025·cos 1.47) ≥ 0.5


@pytest.mark.parametrize(("goal", "state"), [(0.5, [0.5, 0.0]), (0.5, [0.6, -0.07]), (0.3, [0.3, 0.01])])
def test_a_terminal_start_state_is_refused(goal: float, state: list[float]) -> None:
    env = MountainCarEnv(goal_position=goal)
    with pytest.raises(ParameterValueError) as info:
        env.reset(options={"state": state})
    assert str(info.value) == (
        f"The 'options['state']' parameter of {OWNER} must be a non-terminal state (x < {goal}). Got {state!r} instead."
    )


def test_a_state_outside_the_observation_space_names_the_bounds() -> None:
    env = MountainCarEnv(max_speed=0.05)
    with pytest.raises(ParameterValueError) as info:
        env.reset(options={"state": [0.0, 0.06]})
    assert str(info.value) == (
        f"The 'options['state']' parameter of {OWNER} must be inside the observation space "
        "[[-1.2, -0.05], [0.6, 0.05]]. Got [0.0, 0.06] instead."
    )


@pytest.mark.parametrize(
    "options", [{"state": [-0.5, 0.0], "low": -0.1}, {"seed": 1}, ["state"], "state", (("state", [-0.5, 0.0]),)]
)
def test_other_options_are_refused_with_the_options_shown(options: Any) -> None:
    env = MountainCarEnv()
    with pytest.raises(ParameterValueError) as info:
        env.reset(options=options)
    assert str(info.value) == (
        f"The 'options' parameter of {OWNER} must be None or a dict whose only key is 'state'. Got {options!r} instead."
    )


@pytest.mark.parametrize(("mode", "calls"), [("human", 1), ("rgb_array", 0), (None, 0)])
def test_human_mode_draws_on_reset_and_on_each_step(monkeypatch: pytest.MonkeyPatch, mode: str | None, calls: int) -> None:
    # Gymnasium's convention: in "human" mode the env renders itself on reset and on step.
    env = MountainCarEnv(render_mode=mode)
    drawn: list[list[float]] = []
    monkeypatch.setattr(env, "render", lambda: drawn.append(env.state.tolist()))  # type: ignore[union-attr]
    env.reset(options={"state": [-0.5, 0.0]})
    assert len(drawn) == calls
    obs, *_ = env.step(2)
    assert len(drawn) == 2 * calls
    if calls:
        assert drawn == [[-0.5, 0.0], obs.tolist()]  # each frame shows the state just set
