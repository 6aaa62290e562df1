"""Property tests: observations stay in the observation space under any action sequence."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gym_transfer.envs import ENV_IDS

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(
    env_id=st.sampled_from(ENV_IDS),
    seed=st.integers(0, 2**31 - 1),
    actions=st.lists(st.integers(0, 2), min_size=1, max_size=400),
)
def test_observations_stay_in_the_observation_space(env_id: str, seed: int, actions: list[int]) -> None:
    env = gym.make(env_id)
    space = env.observation_space
    obs, _ = env.reset(seed=seed)
    assert space.contains(obs)
    n = env.action_space.n
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a % n)
        assert space.contains(obs), obs
        assert np.isfinite(reward) and -1.0 <= reward <= 1.0
        if terminated or truncated:
            obs, _ = env.reset()
            assert space.contains(obs)


@SETTINGS
@given(
    env_id=st.sampled_from(ENV_IDS),
    u=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
    action=st.integers(0, 2),
)
def test_a_step_from_any_sampling_state_stays_in_the_space(env_id: str, u: list[float], action: int) -> None:
    env = gym.make(env_id).unwrapped
    low, high = env.sampling_bounds
    d = low.size
    state = low + np.array(u[:d]) * (high - low)
    # The closed upper bound of sampling_bounds may itself be terminal (x = 0.5, |x| = 3).
    state = np.minimum(state, np.nextafter(high, low))
    state = np.maximum(state, np.nextafter(low, high))
    obs, _ = env.reset(options={"state": state})
    nxt, *_ = env.step(action % env.action_space.n)
    assert env.observation_space.contains(obs) and env.observation_space.contains(nxt)
