"""When the prefill warns about learning_starts: the steps taken count, the boundary is strict,
and an empty prefill never warns (from session 4's mutmut survivors of ``_warn_learning_starts``)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest
from stable_baselines3 import DQN

from gym_transfer import collect_transitions
from gym_transfer.sb3 import prefill_replay_buffer


@pytest.fixture(scope="module")
def samples():
    return collect_transitions(gym.make("CartPole-v1"), 20, seed=0)


def _dqn(learning_starts):
    return DQN("MlpPolicy", gym.make("CartPole-v1"), learning_starts=learning_starts, buffer_size=500,
               policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")


def _warnings_of(model, t):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        prefill_replay_buffer(model, t)
    return [str(w.message) for w in rec if "learning_starts" in str(w.message)]


def test_the_steps_already_taken_count(samples):
    # learning_starts=50 after 40 steps: 10 more random steps, fewer than the 20 prefilled
    # samples, so no warning (a count that ignored num_timesteps would warn: 50 > 20)
    model = _dqn(50)
    model.learn(40)
    assert model.num_timesteps == 40
    assert _warnings_of(model, samples) == []
    model = _dqn(61)  # 61 > 40 + 20: it warns, with the steps taken in the text
    model.learn(40)
    (msg,) = _warnings_of(model, samples)
    assert msg == ("prefill_replay_buffer: the model's learning_starts=61 exceeds the 20 prefilled samples plus the "
                   "40 steps it has taken. SB3 counts learning_starts in environment steps, not buffer samples: it "
                   "will take 21 more random-action steps before its first gradient step, and the prefilled samples "
                   "sit unused until then. Create the model with a small learning_starts (e.g. learning_starts=0) "
                   "to learn from them at once.")


def test_the_boundary_is_strict(samples):
    # learning_starts = n + 1 on a fresh model warns; learning_starts = n does not
    (msg,) = _warnings_of(_dqn(21), samples)
    assert "learning_starts=21 exceeds the 20 prefilled samples plus the 0 steps" in msg
    assert _warnings_of(_dqn(20), samples) == []


def test_an_empty_prefill_does_not_warn_but_one_sample_does(samples):
    assert _warnings_of(_dqn(1_000), samples[:0]) == []
    (msg,) = _warnings_of(_dqn(5), samples[:1])
    assert msg.startswith("prefill_replay_buffer: the model's learning_starts=5 exceeds the 1 prefilled samples")
