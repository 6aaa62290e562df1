"""A prefill counts what the replay buffer holds already (issue 12.4)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN

from gym_transfer import collect_transitions
from gym_transfer.sb3 import TransferPrefillCallback, TransferReplayBuffer, prefill_replay_buffer


@pytest.fixture(scope="module")
def batches():
    env = gym.make("CartPole-v1")
    return collect_transitions(env, 100, seed=0), collect_transitions(env, 100, seed=1)


def _dqn(**kw):
    return DQN("MlpPolicy", gym.make("CartPole-v1"), learning_starts=0, policy_kwargs={"net_arch": [8]},
               seed=0, device="cpu", **kw)


def test_a_second_prefill_that_would_overwrite_the_first_is_refused(batches):
    # before: two prefills of 100 into buffer_size=150 were both accepted, 50 of the first lost
    first, second = batches
    model = _dqn(buffer_size=150)
    assert prefill_replay_buffer(model, first) == 100
    before = model.replay_buffer.observations.copy()
    with pytest.raises(ValueError, match="already holds 100 of at most 150 transitions.*overwrite the oldest 50"):
        prefill_replay_buffer(model, second)
    np.testing.assert_array_equal(model.replay_buffer.observations, before)  # nothing written
    assert model.replay_buffer.size() == 100


def test_drop_writes_what_fits_and_says_what_was_dropped(batches):
    first, second = batches
    model = _dqn(buffer_size=150)
    prefill_replay_buffer(model, first)
    with pytest.warns(UserWarning, match=r"dropped the last 50 of 100 transitions \(the replay buffer had room for 50: it held 100 of 150\)") as rec:
        assert prefill_replay_buffer(model, second, remainder="drop") == 50
    assert [w.filename for w in rec] == [__file__]  # the user's line, not the package's
    buf = model.replay_buffer
    assert buf.size() == 150 and buf.full
    np.testing.assert_array_equal(buf.observations[:100, 0], first.obs)  # the first prefill kept
    np.testing.assert_array_equal(buf.observations[100:, 0], second.obs[:50])


def test_two_prefills_that_fit_are_both_kept(batches):
    first, second = batches
    model = _dqn(buffer_size=200)
    assert prefill_replay_buffer(model, first) + prefill_replay_buffer(model, second) == 200
    np.testing.assert_array_equal(model.replay_buffer.observations[100:, 0], second.obs)


def test_transfer_store_drop_under_the_same_rule(batches):
    first, second = batches
    model = _dqn(buffer_size=500, replay_buffer_class=TransferReplayBuffer,
                 replay_buffer_kwargs={"transfer_size": 150})
    prefill_replay_buffer(model, first)
    with pytest.raises(ValueError, match="transfer_size=150 samples \\(100 stored\\).*remainder='drop'"):
        prefill_replay_buffer(model, second)
    with pytest.warns(UserWarning, match="dropped the last 50 of 100 transitions: the transfer store had room for 50"):
        assert prefill_replay_buffer(model, second, remainder="drop") == 50
    assert model.replay_buffer.n_transferred == 150


def test_callback_refuses_a_bad_remainder_at_construction(batches):
    with pytest.raises(ValueError, match="'remainder' parameter of TransferPrefillCallback must be one of 'error', 'drop'"):
        TransferPrefillCallback(batches[0], remainder="pad")  # type: ignore[arg-type]
