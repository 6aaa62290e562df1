"""SARSA(λ): learns the paper's near-optimal Mountain Car policy; API and errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.agents import SarsaLambda, evaluate


@pytest.mark.slow
def test_reaches_the_120_step_bar_on_mountain_car():
    """Measured: 600 episodes (71k steps, ~2 s), mean 105.1 steps (longest 200) to the
    goal over 100 start states of the standard distribution. Over seeds 0-5 (another 100
    start states) the means were 99.3-101.3. Gymnasium's threshold of -110 return is
    about 110 steps; the bar is 120."""
    env = gym.make("gym_transfer/MountainCar-v0")
    agent = SarsaLambda(env, random_state=0).learn(total_episodes=600)
    result = evaluate(agent, env, n_episodes=100, seed=12345)
    assert result.terminated.all()
    assert result.mean_length <= 120


def test_learn_budget_seeding_and_shapes():
    env = gym.make("gym_transfer/MountainCar-v0")
    a = SarsaLambda(env, random_state=0).learn(total_timesteps=1500)
    b = SarsaLambda(env, random_state=0).learn(total_timesteps=1500)
    assert a.n_timesteps_ == 1500 and sum(a.episode_lengths_) == 1500
    np.testing.assert_array_equal(a.weights_, b.weights_)
    assert a.predict(np.array([-0.5, 0.0]))[0].shape == ()
    assert a.predict(np.zeros((3, 2)))[0].shape == (3,)
    assert a.q_values(np.zeros((3, 2))).shape == (3, 3)
    c = SarsaLambda(env, random_state=1).learn(total_episodes=2)
    assert c.n_episodes_ == 2 and len(c.episode_lengths_) == 2


def test_save_load_round_trip(tmp_path):
    env = gym.make("gym_transfer/MountainCar-v0")
    agent = SarsaLambda(env, random_state=0, tiles_per_dim=[6, 7]).learn(total_timesteps=500)
    again = SarsaLambda.load(agent.save(tmp_path / "sarsa"), env)
    x = np.random.default_rng(0).uniform([-1.2, -0.07], [0.5, 0.07], size=(20, 2))
    np.testing.assert_array_equal(again.q_values(x), agent.q_values(x))
    with pytest.raises(ValueError, match="'env' parameter of SarsaLambda.load must be like the saved one"):
        SarsaLambda.load(agent.save(tmp_path / "s2"), gym.make("PoleSwingUp-v0"))
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a valid gym_transfer.SarsaLambda file"):
        SarsaLambda.load(tmp_path / "bad.npz", env)


def test_errors():
    env = gym.make("gym_transfer/MountainCar-v0")
    with pytest.raises(TypeError, match="SarsaLambda needs a Discrete action space"):
        SarsaLambda(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match=r"The 'lambda_' parameter of SarsaLambda must be in \[0.0, 1.0\]"):
        SarsaLambda(env, lambda_=1.5)
    with pytest.raises(ValueError, match="'total_episodes' parameter of SarsaLambda.learn must be given"):
        SarsaLambda(env).learn()
    with pytest.raises(ValueError, match="not fitted yet"):
        SarsaLambda(env).predict(np.zeros(2))
