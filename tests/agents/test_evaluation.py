"""evaluate: the lockstep path equals the step-by-step path; API and errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer import collect_transitions
from gym_transfer.agents import LSPI, EvalResult, evaluate


@pytest.fixture(scope="module")
def psu_agent():
    env = gym.make("PoleSwingUp-v0")
    return env, LSPI(env).fit(collect_transitions(env, 3000, seed=0, states="uniform"))


def test_lockstep_equals_step_path_on_pole_swing_up(psu_agent):
    env, agent = psu_agent
    fast = evaluate(agent, env, n_episodes=6, seed=3)
    slow = evaluate(agent, env, n_episodes=6, seed=3, vectorized=False)
    assert fast.vectorized and not slow.vectorized
    np.testing.assert_array_equal(fast.start_states, slow.start_states)
    np.testing.assert_array_equal(fast.lengths, slow.lengths)
    np.testing.assert_array_equal(fast.returns, slow.returns)
    np.testing.assert_array_equal(fast.terminated, slow.terminated)
    assert len(set(fast.lengths.tolist())) > 1  # episodes of different lengths: a real check


def test_lockstep_honours_the_time_limit_and_max_steps():
    env = gym.make("PoleSwingUp-v0", max_episode_steps=40)
    env2 = gym.make("gym_transfer/MountainCar-v0")
    # Pushing right forever never reaches the Mountain Car goal from the valley.
    for e, cap in ((env, 40), (env2, 1000)):
        fast = evaluate(lambda obs: 1, e, 3, seed=0, vectorized=True)
        slow = evaluate(lambda obs: 1, e, 3, seed=0, vectorized=False)
        assert fast.lengths.max() <= cap
        np.testing.assert_array_equal(fast.lengths, slow.lengths)
        np.testing.assert_array_equal(fast.returns, slow.returns)
    assert evaluate(lambda obs: 1, env2, 2, seed=0).lengths.tolist() == [1000, 1000]
    assert evaluate(lambda obs: 1, env2, 2, seed=0, max_steps=7).lengths.tolist() == [7, 7]


def test_callable_policy_and_result_fields(psu_agent):
    env, agent = psu_agent
    res = evaluate(lambda obs: int(agent.predict(obs)[0]), env, 3, seed=1)
    assert isinstance(res, EvalResult) and res.returns.shape == res.lengths.shape == (3,)
    assert res.mean_length == pytest.approx(res.lengths.mean())
    np.testing.assert_array_equal(res.lengths, evaluate(agent, env, 3, seed=1).lengths)


def test_wrapped_env_goes_down_the_step_path():
    env = gym.wrappers.TransformReward(gym.make("PoleSwingUp-v0", max_episode_steps=20), lambda r: 2 * r)
    res = evaluate(lambda obs: 0, env, 2, seed=0)
    assert not res.vectorized


def test_errors():
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match="'vectorized' parameter of evaluate must be False"):
        evaluate(lambda o: 0, env, vectorized=True)
    with pytest.raises(TypeError, match="'agent_or_policy' parameter of evaluate"):
        evaluate(42, env)
    with pytest.raises(ValueError, match="'n_episodes' parameter of evaluate must be an int >= 1"):
        evaluate(lambda o: 0, env, n_episodes=0)
