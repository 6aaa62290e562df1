"""prefill_replay_buffer's refusals and drop warnings, each message exact, and the transfer
store's time-limit flags and room (from session 4's mutmut survivors of ``_prefill_replay_buffer``)."""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env

from gym_transfer import Transitions, collect_transitions
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError
from gym_transfer.sb3 import TransferReplayBuffer, prefill_replay_buffer


@pytest.fixture(scope="module")
def samples() -> Transitions:
    return collect_transitions(gym.make("CartPole-v1"), 120, seed=0)  # episodes end by termination


def _dqn(env=None, **kw):
    kw = {"learning_starts": 0, "buffer_size": 200, "policy_kwargs": {"net_arch": [8]}, "seed": 0, "device": "cpu",
          **kw}
    return DQN("MlpPolicy", gym.make("CartPole-v1") if env is None else env, **kw)


def _exactly(text: str) -> str:
    return "^" + re.escape(text) + "$"


def test_argument_errors_are_exact(samples):
    with pytest.raises(ParameterTypeError, match=_exactly(
            "The 'transitions' parameter of prefill_replay_buffer must be a gym_transfer.Transitions. "
            "Got 'dict' instead.")):
        prefill_replay_buffer(_dqn(), samples.to_dict())  # type: ignore[arg-type]
    with pytest.raises(ParameterValueError, match=_exactly(
            "The 'remainder' parameter of prefill_replay_buffer must be one of 'error', 'drop'. Got 'pad' instead.")):
        prefill_replay_buffer(_dqn(), samples, remainder="pad")  # type: ignore[arg-type]


def test_unsuitable_buffers_are_refused_exactly(samples):
    with pytest.raises(TypeError, match=_exactly(
            "prefill_replay_buffer writes single transitions, which an NStepReplayBuffer (n_steps=3) would chain "
            "into n-step returns across unrelated samples. Use n_steps=1 (e.g. DQN(..., n_steps=1)) instead.")):
        prefill_replay_buffer(_dqn(n_steps=3), samples)
    lean = _dqn(optimize_memory_usage=True, replay_buffer_kwargs={"handle_timeout_termination": False})
    with pytest.raises(ValueError, match=_exactly(
            "prefill_replay_buffer cannot write into a replay buffer with optimize_memory_usage=True: it stores "
            "each next_obs as the following row's obs, which holds only for trajectories. Create the model with "
            "optimize_memory_usage=False.")):
        prefill_replay_buffer(lean, samples)


def test_room_and_row_errors_give_whole_counts(samples):
    # n_envs = 4: counts are rows x n_envs (a division would print 2.5 or 0.5)
    four = _dqn(make_vec_env("CartPole-v1", n_envs=4, seed=0), buffer_size=40)
    with pytest.raises(ValueError, match=_exactly(
            "10 transitions do not fill whole rows of a replay buffer with n_envs=4 (2 left over): "
            "ReplayBuffer.add takes exactly n_envs at a time. Pass remainder='drop' to write the first 8, "
            "or give a multiple of 4.")):
        prefill_replay_buffer(four, samples[:10])
    with pytest.raises(ValueError, match=_exactly(
            "The model's replay buffer holds at most 40 transitions (buffer_size // n_envs = 10 rows x n_envs = 4); "
            "got 80. Raise buffer_size or pass fewer transitions (the FIFO would overwrite the first ones), or pass "
            "remainder='drop' to write the first 40.")):
        prefill_replay_buffer(four, samples[:80])
    assert prefill_replay_buffer(four, samples[:24]) == 24
    with pytest.raises(ValueError, match=_exactly(
            "The model's replay buffer already holds 24 of at most 40 transitions; writing 20 more would overwrite "
            "the oldest 4 of them (the FIFO wraps). Raise buffer_size, pass fewer transitions, or pass "
            "remainder='drop' to write the first 16.")):
        prefill_replay_buffer(four, samples[24:44])


def test_drop_warns_only_when_something_is_dropped_and_says_why(samples):
    four = _dqn(make_vec_env("CartPole-v1", n_envs=4, seed=0), buffer_size=40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert prefill_replay_buffer(four, samples[:8], remainder="drop") == 8  # everything fits: silent
    with pytest.warns(UserWarning) as rec:
        assert prefill_replay_buffer(four, samples[8:18], remainder="drop") == 8
    assert [str(w.message) for w in rec] == [
        "prefill_replay_buffer: dropped the last 2 of 10 transitions (not a multiple of n_envs=4)."]


def test_the_transfer_store_gets_the_time_limit_cuts_and_fills_exactly(samples):
    env = gym.make("CartPole-v1")
    t = collect_transitions(gym.make("CartPole-v1", max_episode_steps=7), 40, seed=1)  # cut every 7 steps
    cuts = t.truncated & ~t.terminated
    assert cuts.any()
    model = _dqn(env, replay_buffer_class=TransferReplayBuffer,
                 replay_buffer_kwargs={"transfer_size": 40, "random_state": 0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the other env id (max_episode_steps keeps the id)
        assert prefill_replay_buffer(model, t) == 40  # exactly transfer_size: fits
    buf = model.replay_buffer
    np.testing.assert_array_equal(buf.transfer_timeouts, cuts.astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_dones, t.terminated.astype(np.float32))
