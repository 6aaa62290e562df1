"""Tests of gym_transfer.sb3: prefilling SB3 replay buffers with transferred samples."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from _scripts import load_script
from stable_baselines3 import DQN, PPO, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import KVWriter, Logger

from gym_transfer import Transitions, collect_transitions
from gym_transfer.sb3 import TransferPrefillCallback, TransferReplayBuffer, prefill_replay_buffer


def small_net() -> dict:
    return {"net_arch": [16]}  # a fresh dict each time: SB3 adds keys to policy_kwargs in place


def cartpole(max_episode_steps: int = 15) -> gym.Env:
    # A short time limit so the samples hold truncations as well as terminations.
    return gym.make("CartPole-v1", max_episode_steps=max_episode_steps)


@pytest.fixture(scope="module")
def samples() -> Transitions:
    t = collect_transitions(cartpole(), 120, seed=0)
    assert t.terminated.any() and t.truncated.any()  # the fixture covers both kinds of end
    return t


def with_term_and_trunc(t: Transitions) -> Transitions:
    """A copy whose row 0 is both terminated and truncated (Gymnasium allows it)."""
    term, trunc = t.terminated.copy(), t.truncated.copy()
    term[0] = trunc[0] = True
    return Transitions(t.obs, t.actions, t.rewards, t.next_obs, term, trunc, t.action_values)


def dqn(env, **kw) -> DQN:
    kw.setdefault("buffer_size", 500)
    return DQN("MlpPolicy", env, learning_starts=0, policy_kwargs=small_net(), seed=0, device="cpu", **kw)


def assert_untouched(buffer) -> None:
    assert buffer.pos == 0 and not buffer.full
    assert not buffer.observations.any() and not buffer.rewards.any()
    if isinstance(buffer, TransferReplayBuffer):
        assert buffer.n_transferred == 0


# ------------------------------------------------------------------ contents
@pytest.mark.parametrize("handle_timeout", [True, False])
def test_prefill_single_env_holds_exactly_the_transitions(samples, handle_timeout):
    t = with_term_and_trunc(samples)
    model = dqn(cartpole(), replay_buffer_kwargs={"handle_timeout_termination": handle_timeout})
    assert prefill_replay_buffer(model, t) == len(t)
    buf = model.replay_buffer
    n = len(t)
    assert buf.size() == n and buf.pos == n
    np.testing.assert_array_equal(buf.observations[:n, 0], t.obs.astype(np.float32))
    np.testing.assert_array_equal(buf.next_observations[:n, 0], t.next_obs.astype(np.float32))
    np.testing.assert_array_equal(buf.actions[:n, 0, 0], t.actions)
    np.testing.assert_array_equal(buf.rewards[:n, 0], t.rewards.astype(np.float32))
    np.testing.assert_array_equal(buf.dones[:n, 0], t.terminated)
    # A step that terminated is not a time-limit cut (SB3's VecEnvs: truncated and not terminated).
    expected_timeouts = (t.truncated & ~t.terminated) if handle_timeout else np.zeros(n, bool)
    np.testing.assert_array_equal(buf.timeouts[:n, 0], expected_timeouts)
    # What the TD target sees: an end exactly at terminations.
    np.testing.assert_array_equal(buf.dones[:n, 0] * (1 - buf.timeouts[:n, 0]), t.terminated)
    assert not buf.observations[n:].any()


def test_prefill_vec_env_groups_n_envs_per_add(samples):
    n_envs = 3
    env = make_vec_env("CartPole-v1", n_envs=n_envs, seed=0)
    model = dqn(env, buffer_size=600)
    assert model.replay_buffer.n_envs == n_envs
    assert prefill_replay_buffer(model, samples) == len(samples)  # 120 = 40 rows of 3
    buf = model.replay_buffer
    rows = len(samples) // n_envs
    assert buf.pos == rows
    # transition i is in row i // n_envs, env column i % n_envs
    np.testing.assert_array_equal(buf.observations[:rows].reshape(-1, 4), samples.obs.astype(np.float32))
    np.testing.assert_array_equal(buf.next_observations[:rows].reshape(-1, 4), samples.next_obs.astype(np.float32))
    np.testing.assert_array_equal(buf.actions[:rows].reshape(-1), samples.actions)
    np.testing.assert_array_equal(buf.rewards[:rows].reshape(-1), samples.rewards.astype(np.float32))
    np.testing.assert_array_equal(buf.dones[:rows].reshape(-1), samples.terminated)
    np.testing.assert_array_equal(buf.timeouts[:rows].reshape(-1), samples.truncated & ~samples.terminated)
    env.close()


def test_prefill_vec_env_remainder(samples):
    env = make_vec_env("CartPole-v1", n_envs=4, seed=0)
    t = samples[:10]  # 2 full rows of 4 and 2 left over
    model = dqn(env)
    with pytest.raises(ValueError, match=r"2 left over.*remainder='drop'"):
        prefill_replay_buffer(model, t)
    assert_untouched(model.replay_buffer)
    with pytest.warns(UserWarning, match="dropped the last 2 of 10"):
        assert prefill_replay_buffer(model, t, remainder="drop") == 8
    buf = model.replay_buffer
    assert buf.pos == 2
    np.testing.assert_array_equal(buf.observations[:2].reshape(-1, 4), t.obs[:8].astype(np.float32))
    env.close()


# ------------------------------------------------------------------ training
def test_dqn_trains_on_prefilled_buffer(samples):
    model = dqn(cartpole(), train_freq=1, gradient_steps=1, batch_size=16)
    prefill_replay_buffer(model, samples)
    before = [p.detach().clone() for p in model.q_net.parameters()]
    model.learn(20)
    assert model._n_updates > 0  # learning_starts=0: training started with the first steps
    assert any(not th.equal(a, b) for a, b in zip(before, model.q_net.parameters(), strict=True))
    assert model.replay_buffer.size() == len(samples) + model.num_timesteps


def test_qrdqn_trains_on_prefilled_buffer(samples):
    sb3_contrib = pytest.importorskip("sb3_contrib", reason="sb3-contrib is not installed (pip install gym-transfer[contrib])")
    model = sb3_contrib.QRDQN(
        "MlpPolicy", cartpole(), learning_starts=0, buffer_size=500, batch_size=16,
        policy_kwargs={"net_arch": [16], "n_quantiles": 5}, seed=0, device="cpu",
    )
    assert prefill_replay_buffer(model, samples) == len(samples)
    np.testing.assert_array_equal(model.replay_buffer.observations[: len(samples), 0], samples.obs.astype(np.float32))
    model.learn(20)
    assert model._n_updates > 0


class _Capture(KVWriter):
    def __init__(self) -> None:
        self.records: list[dict] = []

    def write(self, key_values, key_excluded, step=0) -> None:
        self.records.append(dict(key_values))


def test_callback_prefills_at_training_start_once_and_logs(samples):
    model = dqn(cartpole(), batch_size=16)
    capture = _Capture()
    model.set_logger(Logger(folder=None, output_formats=[capture]))
    callback = TransferPrefillCallback(samples)
    assert callback.n_prefilled_ is None
    model.learn(10, callback=callback, log_interval=1)
    assert callback.n_prefilled_ == len(samples)
    assert any(r.get("transfer/prefilled") == len(samples) for r in capture.records)
    np.testing.assert_array_equal(model.replay_buffer.observations[: len(samples), 0], samples.obs.astype(np.float32))
    model.learn(10, callback=callback, reset_num_timesteps=False)  # a second learn does not prefill again
    assert model.replay_buffer.size() == len(samples) + model.num_timesteps


def test_callback_error_surfaces_at_learn(samples):
    model = dqn(make_vec_env("CartPole-v1", n_envs=7, seed=0))
    with pytest.raises(ValueError, match="left over"):
        model.learn(10, callback=TransferPrefillCallback(samples))


# --------------------------------------------------------------- keep-apart
def make_transfer_buffer(fraction: float, seed: int = 0, **kw) -> TransferReplayBuffer:
    env = cartpole()
    return TransferReplayBuffer(
        50, env.observation_space, env.action_space, device="cpu",
        transfer_fraction=fraction, random_state=seed, **kw,
    )


def fill_fifo(buf: TransferReplayBuffer, n: int) -> None:
    """Own-experience rows with reward 0 (the transferred ones get reward 1)."""
    for i in range(n):
        buf.add(np.full((1, 4), i, np.float32), np.zeros((1, 4)), np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{}])


def marked(t: Transitions) -> Transitions:
    return Transitions(t.obs, t.actions, np.ones(len(t)), t.next_obs, t.terminated, t.truncated, t.action_values)


@pytest.mark.parametrize(("fraction", "batch", "expected"), [(0.25, 64, 16), (0.3, 10, 3), (0.0, 32, 0), (1.0, 32, 32)])
def test_transfer_buffer_samples_the_set_fraction(samples, fraction, batch, expected):
    buf = make_transfer_buffer(fraction)
    fill_fifo(buf, 200)  # 4x its capacity: the FIFO wraps around
    buf.add_transferred(samples.obs, samples.next_obs, samples.actions, np.ones(len(samples)),
                        samples.terminated, [{} for _ in range(len(samples))])
    assert buf.n_transfer_in_batch(batch) == expected
    for _ in range(5):
        batch_samples = buf.sample(batch)
        assert batch_samples.rewards.shape == (batch, 1)
        assert int(batch_samples.rewards.sum()) == expected  # exact count each time, not on average
    assert buf.n_transferred == len(samples)


def test_transfer_buffer_survives_fifo(samples):
    t = marked(samples)
    model = dqn(cartpole(), buffer_size=30, replay_buffer_class=TransferReplayBuffer,
                replay_buffer_kwargs={"transfer_fraction": 0.5, "random_state": 3})
    assert prefill_replay_buffer(model, t) == len(t)  # more than buffer_size: the store is apart
    buf = model.replay_buffer
    assert buf.size() == 0 and buf.n_transferred == len(t)
    model.learn(80)  # the FIFO fills and wraps around
    assert buf.full and buf.n_transferred == len(t)
    np.testing.assert_array_equal(buf.transfer_observations, t.obs.astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_next_observations, t.next_obs.astype(np.float32))
    np.testing.assert_array_equal(buf.transfer_actions[:, 0], t.actions)
    np.testing.assert_array_equal(buf.transfer_dones * (1 - buf.transfer_timeouts), t.terminated)


def test_transfer_buffer_is_seeded(samples):
    def draw(seed: int) -> th.Tensor:
        buf = make_transfer_buffer(0.5, seed=seed)
        buf.add_transferred(samples.obs, samples.next_obs, samples.actions, samples.rewards,
                            samples.terminated, [{} for _ in range(len(samples))])
        return buf.sample(16).observations  # the FIFO is empty: all 16 from the store

    assert th.equal(draw(1), draw(1))
    assert not th.equal(draw(1), draw(2))


def test_transfer_buffer_one_part_empty(samples):
    buf = make_transfer_buffer(0.25)
    buf.add_transferred(samples.obs, samples.next_obs, samples.actions, np.ones(len(samples)),
                        samples.terminated, [{} for _ in range(len(samples))])
    assert int(buf.sample(20).rewards.sum()) == 20  # no own experience yet: all transferred
    buf2 = make_transfer_buffer(0.25)
    fill_fifo(buf2, 5)
    assert int(buf2.sample(20).rewards.sum()) == 0  # nothing transferred: all own experience


def test_transfer_buffer_capacity_and_params(samples):
    model = dqn(cartpole(), replay_buffer_class=TransferReplayBuffer, replay_buffer_kwargs={"transfer_size": 100})
    with pytest.raises(ValueError, match="transfer_size=100"):
        prefill_replay_buffer(model, samples)
    assert_untouched(model.replay_buffer)
    with pytest.raises(ValueError, match="'transfer_fraction' parameter of TransferReplayBuffer"):
        make_transfer_buffer(1.5)
    with pytest.raises(TypeError, match="'transfer_size' parameter"):
        make_transfer_buffer(0.5, transfer_size=2.5)


# ------------------------------------------------------------------- errors
def other_task(n_actions: int, obs_dim: int, value: float = 0.0) -> Transitions:
    return Transitions(
        obs=np.full((8, obs_dim), value), actions=np.arange(8) % n_actions, rewards=np.zeros(8),
        next_obs=np.full((8, obs_dim), value), terminated=np.zeros(8, bool), truncated=np.zeros(8, bool),
        action_values=np.arange(n_actions, dtype=float),
    )


@pytest.mark.parametrize(
    ("make_t", "kind", "match"),
    [
        (lambda s: other_task(3, 2), ValueError, r"2 dimensions but the model's observation_space"),
        (lambda s: other_task(3, 4), ValueError, r"3 actions .* action_space is Discrete\(2\)"),
        (lambda s: other_task(2, 4, value=10.0), ValueError, r"8 of the transitions' obs lie outside .* dimension 0"),
        (lambda s: s.to_dict(), TypeError, "'transitions' parameter of prefill_replay_buffer must be a gym_transfer.Transitions"),
    ],
)
def test_mismatched_transitions_rejected_buffer_untouched(samples, make_t, kind, match):
    for model in (dqn(cartpole()), dqn(cartpole(), replay_buffer_class=TransferReplayBuffer)):
        with pytest.raises(kind, match=match):
            prefill_replay_buffer(model, make_t(samples))
        assert_untouched(model.replay_buffer)


def test_box_action_model_rejected():
    env = gym.make("Pendulum-v1")
    model = SAC("MlpPolicy", env, buffer_size=100, policy_kwargs=small_net(), device="cpu", seed=0)
    t = Transitions(np.zeros((4, 3)), [0, 1, 0, 1], np.zeros(4), np.zeros((4, 3)), [False] * 4, [False] * 4, [-1.0, 1.0])
    with pytest.raises(TypeError, match=r"Discrete action space .* Got SAC with action_space=Box"):
        prefill_replay_buffer(model, t)
    assert_untouched(model.replay_buffer)


def test_on_policy_model_rejected(samples):
    model = PPO("MlpPolicy", cartpole(), n_steps=32, batch_size=32, policy_kwargs=small_net(), device="cpu", seed=0)
    with pytest.raises(TypeError, match="off-policy model with a replay buffer .* Got PPO, an on-policy"):
        prefill_replay_buffer(model, samples)
    assert model.rollout_buffer.pos == 0 and not model.rollout_buffer.full
    with pytest.raises(TypeError, match="Got PPO"):
        model.learn(10, callback=TransferPrefillCallback(samples))


@pytest.mark.parametrize(
    ("kwargs", "kind", "match"),
    [
        ({"buffer_size": 100}, ValueError, r"holds at most 100 transitions .* got 120"),
        ({"n_steps": 3}, TypeError, r"NStepReplayBuffer \(n_steps=3\)"),
        (
            {"optimize_memory_usage": True, "replay_buffer_kwargs": {"handle_timeout_termination": False}},
            ValueError,
            "optimize_memory_usage=True",
        ),
    ],
)
def test_unsuitable_buffer_rejected_untouched(samples, kwargs, kind, match):
    model = dqn(cartpole(), **kwargs)
    with pytest.raises(kind, match=match):
        prefill_replay_buffer(model, samples)
    assert_untouched(model.replay_buffer)


def test_bad_remainder_value(samples):
    with pytest.raises(ValueError, match="'remainder' parameter of prefill_replay_buffer must be one of"):
        prefill_replay_buffer(dqn(cartpole()), samples, remainder="pad")  # type: ignore[arg-type]


def test_transfer_buffer_with_vec_env_takes_any_count(samples):
    env = make_vec_env("CartPole-v1", n_envs=3, seed=0)
    model = dqn(env, replay_buffer_class=TransferReplayBuffer, replay_buffer_kwargs={"random_state": 0})
    t = samples[:119]  # not a multiple of n_envs: the transfer store has no n_envs axis
    assert prefill_replay_buffer(model, t) == 119
    assert model.replay_buffer.n_transferred == 119 and model.replay_buffer.size() == 0
    model.learn(30)
    assert model._n_updates > 0
    env.close()


# ------------------------------------------------------- the package's tasks
def test_pole_swing_up_samples_and_foreign_task():
    target = gym.make("PoleSwingUp-v0")
    # Uniform states mark every non-terminal sample truncated; terminal states (|θ| up to
    # 2π/9) must pass the bounds check, since the observation space is twice the limits.
    t = collect_transitions(target, 200, seed=0, states="uniform") + collect_transitions(target, 200, seed=1)
    assert t.terminated.any() and t.truncated.any()
    model = dqn(target)
    assert prefill_replay_buffer(model, t) == 400
    buf = model.replay_buffer
    np.testing.assert_array_equal(buf.next_observations[:400, 0], t.next_obs)  # float64 space: no rounding
    np.testing.assert_array_equal(buf.dones[:400, 0] * (1 - buf.timeouts[:400, 0]), t.terminated)
    mountain_car = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 50, seed=0)
    other = dqn(target)
    with pytest.raises(ValueError, match=r"2 dimensions but the model's observation_space .* has 4"):
        prefill_replay_buffer(other, mountain_car)  # untransferred source samples
    assert_untouched(other.replay_buffer)


def test_docstring_examples():
    import doctest

    import gym_transfer.sb3

    result = doctest.testmod(gym_transfer.sb3, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 5 and result.failed == 0


# ------------------------------------------------------------ example, bench
def _load_script(path: str):
    return load_script(path)


TINY_MAPPING = ["--n-source", "300", "--n-target", "200", "--n-transfer", "200", "--sarsa-episodes", "3"]


@pytest.mark.filterwarnings("ignore::UserWarning")  # χ's ConvergenceWarning on so few samples
def test_example_runs_as_written(tmp_path, capsys):
    example = _load_script("examples/sb3_prefill.py")
    saved = tmp_path / "chi"
    example.main([*TINY_MAPPING, "--timesteps", "300", "--eval-episodes", "2", "--save-mapping", str(saved)])
    out = capsys.readouterr().out
    assert "prefilled the replay buffer with 200 transferred samples" in out
    assert "DQN + 200 transferred samples: mean control steps" in out
    assert "DQN alone (baseline: same settings and seed): mean control steps" in out
    example.main(["--mapping", f"{saved}.npz", "--n-transfer", "100", "--sarsa-episodes", "3", "--timesteps", "100",
                  "--eval-episodes", "1"])
    assert "prefilled the replay buffer with 100 transferred samples" in capsys.readouterr().out


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_benchmark_smoke_and_resume(tmp_path):
    bench = _load_script("benchmarks/bench_sb3_dqn.py")
    common = [*TINY_MAPPING, "--timesteps", "200", "--seeds", "1", "--eval-freq", "100", "--eval-episodes", "2",
              "--out", str(tmp_path)]
    bench.main(["--arms", "dqn", *common])
    bench.main(["--arms", "dqn,transfer,pool,keep-apart", "--resume", *common])
    rows = (tmp_path / "sb3_dqn.csv").read_text().splitlines()
    assert [r.split(",")[:3] for r in rows[1:]] == [
        ["dqn", "0", "0"], ["transfer", "0", "200"], ["pool", "0", "200"], ["keep-apart", "0", "200"]]
    table = (tmp_path / "sb3_dqn.md").read_text()
    assert "| transfer | 200 |" in table and "transferred: 200 samples" in table
    assert len((tmp_path / "sb3_dqn_curves.csv").read_text().splitlines()) == 1 + 4 * 2


def test_model_checks_are_exact(samples):
    import re
    from types import SimpleNamespace

    from stable_baselines3.common.buffers import ReplayBuffer

    def refused(model, kind, msg):
        with pytest.raises(kind, match="^" + re.escape(msg) + "$"):
            prefill_replay_buffer(model, samples)

    pre = "The '{}' parameter of prefill_replay_buffer must be "
    refused(object(), TypeError, pre.format("model") + "an SB3 off-policy algorithm (DQN, QR-DQN). Got 'object' instead.")
    refused(SimpleNamespace(replay_buffer=None), ValueError, pre.format("model")
            + "a model whose replay buffer is set up. Got 'SimpleNamespace with replay_buffer=None' instead.")
    refused(SimpleNamespace(replay_buffer=[]), TypeError, pre.format("model.replay_buffer")
            + "a ReplayBuffer for Box observations. Got 'list' instead.")
    image = gym.spaces.Box(0.0, 1.0, shape=(2, 2))
    buf = ReplayBuffer(10, image, gym.spaces.Discrete(2), device="cpu")
    refused(SimpleNamespace(replay_buffer=buf, action_space=gym.spaces.Discrete(2), observation_space=image), TypeError,
            f"prefill_replay_buffer needs a model with a 1-D Box observation space. Got observation_space={image} "
            "instead.")
    model = PPO("MlpPolicy", cartpole(), n_steps=32, batch_size=32, policy_kwargs=small_net(), device="cpu", seed=0)
    refused(model, TypeError, "prefill_replay_buffer needs an off-policy model with a replay buffer (e.g. DQN, "
            "QR-DQN). Got PPO, an on-policy algorithm whose rollout buffer is discarded after each update, instead.")
