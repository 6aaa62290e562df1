"""TransferReplayBuffer.sample row by row (issue 15): every transferred row it draws is
one stored row, all five fields together, and every stored row can be drawn."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer.sb3 import TransferReplayBuffer

K = 12  # stored transferred rows



def _store(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """K rows with a unique observation each (the key), distinct next_obs, actions of
    both values, rewards of both signs, terminations and time-limit cuts."""
    obs = rng.uniform(-1, 1, size=(K, 4)).astype(np.float32)
    return {
        "obs": obs,
        "next_obs": (obs + rng.uniform(0.5, 1.0, size=(K, 4))).astype(np.float32),
        "action": np.arange(K) % 2,
        "reward": rng.normal(size=K).astype(np.float32),
        "done": np.arange(K) % 3 == 0,
        "timeout": np.arange(K) % 4 == 1,  # row 9 is both terminated and cut
    }


def _buffer(seed: int = 0, fraction: float = 0.5) -> TransferReplayBuffer:
    env = gym.make("CartPole-v1")
    return TransferReplayBuffer(64, env.observation_space, env.action_space, device="cpu",
                                transfer_fraction=fraction, random_state=seed)


def _match(drawn_obs: np.ndarray, stored_obs: np.ndarray) -> np.ndarray:
    """Stored row index of each drawn row (by its observation), -1 where none matches."""
    eq = (drawn_obs[:, None, :] == stored_obs[None, :, :]).all(axis=2)
    return np.where(eq.any(axis=1), eq.argmax(axis=1), -1)


@pytest.mark.parametrize("fifo_rows", [0, 30])
def test_every_drawn_transferred_row_is_one_stored_row(fifo_rows):
    rng = np.random.default_rng(0)
    st = _store(rng)
    buf = _buffer()
    infos = [{"TimeLimit.truncated": bool(t)} for t in st["timeout"]]
    buf.add_transferred(st["obs"], st["next_obs"], st["action"], st["reward"], st["done"], infos)
    for i in range(fifo_rows):  # own experience: observations far from the stored ones
        o = np.full((1, 4), 10.0 + i, np.float32)
        buf.add(o, o + 1, np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{}])
    batch, n_tr = 16, buf.n_transfer_in_batch(16)
    assert n_tr == (16 if fifo_rows == 0 else 8)
    seen = np.zeros(K, dtype=int)
    for _ in range(60):
        s = buf.sample(batch)
        tr = slice(batch - n_tr, batch)  # the transferred rows come last
        obs = s.observations.numpy()[tr]
        idx = _match(obs, st["obs"])
        assert np.all(idx >= 0), "a drawn observation is not a stored one"
        np.testing.assert_array_equal(s.next_observations.numpy()[tr], st["next_obs"][idx])
        np.testing.assert_array_equal(s.actions.numpy()[tr, 0], st["action"][idx])
        np.testing.assert_array_equal(s.rewards.numpy()[tr, 0], st["reward"][idx])
        # SB3's rule: a time-limit cut is not an end (done masked by the timeout)
        expected_done = (st["done"] & ~st["timeout"]).astype(np.float32)[idx]
        np.testing.assert_array_equal(s.dones.numpy()[tr, 0], expected_done)
        if fifo_rows:  # and the FIFO part holds own experience only
            assert np.all(s.observations.numpy()[: batch - n_tr] >= 10.0)
        np.add.at(seen, idx, 1)
    # every index reachable, the first and the last included; 60*n_tr draws of 12 rows:
    # each row expected 40-80 times, P(a row never drawn) < 1e-17
    assert np.all(seen > 0), seen
    assert seen[0] > 0 and seen[-1] > 0
    # uniform: no row far from its expected count (binomial sd ~ 6-8.5)
    expected = 60 * n_tr / K
    assert np.all(np.abs(seen - expected) < 5 * np.sqrt(expected)), seen


def test_a_late_batch_reaches_the_last_rows_added():
    """Rows added in a second add_transferred call are drawn too (the store grows)."""
    rng = np.random.default_rng(1)
    st = _store(rng)
    buf = _buffer(seed=2, fraction=1.0)
    infos = [{} for _ in range(K)]
    buf.add_transferred(st["obs"][:10], st["next_obs"][:10], st["action"][:10], st["reward"][:10],
                        st["done"][:10], infos[:10])
    buf.add_transferred(st["obs"][10:], st["next_obs"][10:], st["action"][10:], st["reward"][10:],
                        st["done"][10:], infos[10:])
    assert buf.n_transferred == K
    idx = np.concatenate([_match(buf.sample(32).observations.numpy(), st["obs"]) for _ in range(20)])
    assert np.all(idx >= 0) and set(idx.tolist()) == set(range(K))


def test_vec_normalize_applies_to_the_transferred_rows():
    """With ``env=VecNormalize`` (as SB3 passes it) the transferred observations, next
    observations and rewards come back normalised by that env, like the FIFO's."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")]), training=False)
    venv.obs_rms.mean = np.array([0.5, -0.2, 0.1, 0.0])
    venv.obs_rms.var = np.array([4.0, 0.25, 1.0, 9.0])
    venv.ret_rms.var = np.array(6.25)
    st = _store(np.random.default_rng(3))
    buf = _buffer(seed=1, fraction=1.0)
    buf.add_transferred(st["obs"], st["next_obs"], st["action"], st["reward"], st["done"], [{} for _ in range(K)])
    norm_obs = venv.normalize_obs(st["obs"].astype(np.float64)).astype(np.float32)
    norm_next = venv.normalize_obs(st["next_obs"].astype(np.float64)).astype(np.float32)
    norm_rew = venv.normalize_reward(st["reward"].astype(np.float64)).astype(np.float32)
    assert not np.allclose(norm_obs, st["obs"]) and not np.allclose(norm_rew, st["reward"])
    s = buf.sample(64, env=venv)
    obs = s.observations.numpy()
    eq = np.isclose(obs[:, None, :], norm_obs[None, :, :], rtol=1e-6, atol=1e-6).all(axis=2)
    assert eq.any(axis=1).all(), "a drawn observation is not a normalised stored one"
    idx = eq.argmax(axis=1)
    np.testing.assert_allclose(s.next_observations.numpy(), norm_next[idx], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(s.rewards.numpy()[:, 0], norm_rew[idx], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize(("fraction", "batch"), [(0.75, 4), (0.25, 4)])  # one FIFO row / one transferred row
def test_a_part_of_one_row_is_still_drawn(fraction, batch):
    st = _store(np.random.default_rng(4))
    buf = _buffer(seed=0, fraction=fraction)
    buf.add_transferred(st["obs"], st["next_obs"], st["action"], st["reward"], st["done"], [{} for _ in range(K)])
    for i in range(5):
        o = np.full((1, 4), 10.0 + i, np.float32)
        buf.add(o, o + 1, np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{}])
    n_tr = buf.n_transfer_in_batch(batch)
    assert min(n_tr, batch - n_tr) == 1
    s = buf.sample(batch)
    assert s.observations.shape == (batch, 4) and s.rewards.shape == (batch, 1)
    obs = s.observations.numpy()
    assert np.all(obs[: batch - n_tr] >= 10.0) and np.all(_match(obs[batch - n_tr:], st["obs"]) >= 0)


def test_vec_normalize_applies_to_the_fifo_part_too():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")]), training=False)
    venv.obs_rms.mean = np.full(4, 10.0)
    venv.obs_rms.var = np.full(4, 4.0)
    buf = _buffer(seed=0, fraction=0.0)  # the whole batch from the FIFO
    st = _store(np.random.default_rng(5))
    buf.add_transferred(st["obs"], st["next_obs"], st["action"], st["reward"], st["done"], [{} for _ in range(K)])
    o = np.full((1, 4), 12.0, np.float32)
    buf.add(o, o + 2, np.zeros((1, 1)), np.ones(1), np.zeros(1), [{}])
    s = buf.sample(8, env=venv)
    np.testing.assert_allclose(s.observations.numpy(), 1.0, rtol=1e-5)  # (12 - 10) / 2
    np.testing.assert_allclose(s.next_observations.numpy(), 2.0, rtol=1e-5)


# ------------------------------------- the transfer store (from mutmut's survivors)
def _add(buf: TransferReplayBuffer, st: dict[str, np.ndarray], rows: slice, infos=None) -> None:
    if infos is None:
        infos = [{"TimeLimit.truncated": bool(t)} for t in st["timeout"][rows]]
    buf.add_transferred(st["obs"][rows], st["next_obs"][rows], st["action"][rows], st["reward"][rows],
                        st["done"][rows], infos)


def test_the_store_fills_to_exactly_transfer_size_and_refuses_more_untouched():
    st = _store(np.random.default_rng(1))
    env = gym.make("CartPole-v1")
    buf = TransferReplayBuffer(64, env.observation_space, env.action_space, device="cpu", transfer_size=K,
                               random_state=0)
    _add(buf, st, slice(0, 7))
    _add(buf, st, slice(7, K))  # 7 + 5 = transfer_size: allowed
    assert buf.n_transferred == K
    np.testing.assert_array_equal(buf.transfer_observations, st["obs"])
    msg = ("The 'obs' parameter of TransferReplayBuffer.add_transferred must be at most 0 more samples "
           f"(transfer_size={K}, {K} stored). Got '1 samples' instead.")
    with pytest.raises(ValueError, match=re.escape(msg)):
        _add(buf, st, slice(0, 1))
    assert buf.n_transferred == K and all(
        len(getattr(buf, f"transfer_{name}")) == K
        for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
    )
    small = TransferReplayBuffer(64, env.observation_space, env.action_space, device="cpu", transfer_size=5)
    _add(small, st, slice(0, 3))
    msg = ("The 'obs' parameter of TransferReplayBuffer.add_transferred must be at most 2 more samples "
           "(transfer_size=5, 3 stored). Got '3 samples' instead.")
    with pytest.raises(ValueError, match=re.escape(msg)):
        _add(small, st, slice(3, 6))


def test_the_store_keeps_dtypes_and_the_time_limit_flags():
    st = _store(np.random.default_rng(2))
    env = gym.make("CartPole-v1")
    buf = _buffer()
    # float64 / int64 / bool inputs are stored in the buffer's own dtypes
    buf.add_transferred(st["obs"].astype(np.float64), st["next_obs"].astype(np.float64),
                        st["action"].astype(np.int64), st["reward"].astype(np.float64), st["done"],
                        [{"TimeLimit.truncated": bool(t)} for t in st["timeout"]])
    assert buf.transfer_observations.dtype == buf.transfer_next_observations.dtype == env.observation_space.dtype
    assert buf.transfer_actions.dtype == buf.actions.dtype and buf.transfer_actions.shape == (K, 1)
    assert buf.transfer_rewards.dtype == buf.transfer_dones.dtype == buf.transfer_timeouts.dtype == np.float32
    np.testing.assert_array_equal(buf.transfer_timeouts, st["timeout"].astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_dones, st["done"].astype(np.float32))
    # an info without the key is no time-limit cut
    _add(buf, st, slice(0, 2), infos=[{}, {"TimeLimit.truncated": True}])
    assert buf.transfer_timeouts[K:].tolist() == [0.0, 1.0]
    # handle_timeout_termination=False (SB3's meaning): no cut is recorded at all
    off = TransferReplayBuffer(64, env.observation_space, env.action_space, device="cpu",
                               handle_timeout_termination=False)
    _add(off, st, slice(0, K))
    assert st["timeout"].any() and not off.transfer_timeouts.any() and off.transfer_timeouts.shape == (K,)


def test_default_device_and_parameter_errors():
    from stable_baselines3.common.utils import get_device

    env = gym.make("CartPole-v1")
    buf = TransferReplayBuffer(16, env.observation_space, env.action_space)
    assert buf.device == get_device("auto") and buf.transfer_fraction == 0.25 and buf.transfer_size is None
    assert buf.n_transferred == 0 and buf.transfer_observations.shape == (0, 4)

    def make(**kw):
        return TransferReplayBuffer(16, env.observation_space, env.action_space, device="cpu", **kw)

    with pytest.raises(ValueError, match=re.escape(
            "The 'transfer_fraction' parameter of TransferReplayBuffer must be in [0.0, 1.0]. Got 1.5 instead.")):
        make(transfer_fraction=1.5)
    with pytest.raises(ValueError, match=re.escape("The 'transfer_size' parameter of TransferReplayBuffer must be")):
        make(transfer_size=0)
    with pytest.raises(TypeError, match=re.escape("The 'random_state' parameter of TransferReplayBuffer must be")):
        make(random_state="seed")
    assert make(transfer_fraction=0.0).transfer_fraction == 0.0 and make(transfer_fraction=1.0).transfer_fraction == 1.0
