"""TransferReplayBuffer's store: the shapes add_transferred accepts, the dtypes it keeps
whatever comes in, and the SB3 settings it passes on (from session 4's mutmut survivors)."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from gym_transfer.sb3 import TransferReplayBuffer

K, D = 6, 4


def _rows(rng: np.random.Generator) -> dict[str, np.ndarray]:
    obs = rng.uniform(-1, 1, size=(K, D))
    return {"obs": obs, "next_obs": obs + 1.0, "action": np.arange(K) % 2, "reward": rng.normal(size=K),
            "done": (np.arange(K) % 3 == 0).astype(np.float64)}


def _buffer(**kw) -> TransferReplayBuffer:
    env = gym.make("CartPole-v1")
    kw = {"device": "cpu", "random_state": 0, **kw}
    return TransferReplayBuffer(32, env.observation_space, env.action_space, **kw)


def _infos(n: int, cut_every: int = 4) -> list[dict[str, bool]]:
    return [{"TimeLimit.truncated": i % cut_every == 1} for i in range(n)]


def test_flat_and_column_inputs_are_stored_as_rows():
    # obs / next_obs given flat (k * d,), reward / done as columns (k, 1): the docstring's
    # shapes up to a reshape; each is stored row by row
    r = _rows(np.random.default_rng(0))
    buf = _buffer()
    buf.add_transferred(r["obs"].ravel(), r["next_obs"].ravel(), r["action"][:, None], r["reward"][:, None],
                        r["done"][:, None], _infos(K))
    np.testing.assert_array_equal(buf.transfer_observations, r["obs"].astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_next_observations, r["next_obs"].astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_rewards, r["reward"].astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_dones, r["done"].astype(np.float32))
    assert buf.transfer_observations.shape == (K, D) and buf.transfer_rewards.shape == (K,)


@pytest.mark.parametrize("handle_timeout_termination", [True, False])
def test_float64_flags_are_stored_and_sampled_as_float32(handle_timeout_termination):
    # done as float64 (not bool), and no cut flags at all: the store stays float32, so the
    # dones of a sampled batch are float32 tensors like SB3's own
    r = _rows(np.random.default_rng(1))
    buf = _buffer(handle_timeout_termination=handle_timeout_termination, transfer_fraction=1.0)
    buf.add_transferred(r["obs"], r["next_obs"], r["action"], r["reward"], r["done"], _infos(K))
    assert buf.transfer_dones.dtype == buf.transfer_timeouts.dtype == buf.transfer_rewards.dtype == np.float32
    batch = buf.sample(8)
    assert batch.dones.dtype == batch.rewards.dtype == th.float32 and batch.dones.shape == (8, 1)
    expected_timeouts = [float(i % 4 == 1) for i in range(K)] if handle_timeout_termination else [0.0] * K
    assert buf.transfer_timeouts.tolist() == expected_timeouts


def test_rows_that_disagree_with_the_infos_are_refused_naming_the_argument():
    r = _rows(np.random.default_rng(2))
    buf = _buffer()
    owner = "TransferReplayBuffer.add_transferred"
    cases = {
        "obs": (np.vstack([r["obs"], r["obs"][:1]]), f"{K} rows of shape (4,), one per info. Got 'shape (7, 4)'"),
        "next_obs": (r["next_obs"][:, :3], f"{K} rows of shape (4,), one per info. Got 'shape (6, 3)'"),
        "action": (r["action"][:5], f"{K} rows of shape (1,), one per info. Got 'shape (5,)'"),
        "reward": (np.append(r["reward"], 0.0), f"{K} values, one per info. Got 'shape (7,)'"),
        "done": (r["done"][:5], f"{K} values, one per info. Got 'shape (5,)'"),
    }
    for name, (bad, expected) in cases.items():
        args = {**r, name: bad}
        with pytest.raises(ValueError, match="^" + re.escape(f"The '{name}' parameter of {owner} must be {expected} instead.") + "$"):
            buf.add_transferred(args["obs"], args["next_obs"], args["action"], args["reward"], args["done"], _infos(K))
        assert buf.n_transferred == 0 and buf.transfer_observations.shape == (0, D)  # nothing half-written


def test_sb3_settings_reach_the_replay_buffer():
    # optimize_memory_usage (SB3 then keeps no next_observations array: the next row's obs) and the device
    env = gym.make("CartPole-v1")
    lean = TransferReplayBuffer(32, env.observation_space, env.action_space, device="cpu",
                                optimize_memory_usage=True, handle_timeout_termination=False)
    assert lean.optimize_memory_usage is True and not hasattr(lean, "next_observations")
    assert _buffer().optimize_memory_usage is False and _buffer().next_observations.shape == (32, 1, D)
    # "meta" is a torch device on every machine, unlike "cuda": the buffer's device is the one passed
    assert _buffer(device="meta").device == th.device("meta")
