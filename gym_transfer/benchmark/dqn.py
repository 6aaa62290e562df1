"""The SB3 DQN arm of the benchmark: plain DQN against DQN whose replay buffer starts with
samples transferred by χ (:mod:`gym_transfer.sb3`).

DQN is online: the raw count ``n`` of a row is its budget of environment steps on the
target task, and it runs in the episodic regime only (``reset()``/``step()``). Two arms:

- ``online`` (baseline): DQN with an empty buffer, ``n`` env steps; charged ``n``.
- ``prefill:<χ>`` (transfer): the buffer starts with ``dqn_prefill`` π*_s source samples
  mapped by χ in "nearest" mode (so each is a real target transition of χ's pool, the
  random-policy episodes χ is fitted on), then DQN takes ``n`` env steps with
  ``learning_starts=0`` (SB3 counts env steps, not buffer size: with the baseline's
  value the prefilled samples would sit unused); charged ``n`` plus χ's pool.

Both arms of a ``(pair, seed, n)`` share their DQN seed (the same network
initialisation and random draws up to where the buffers differ): the paired comparison
of the metrics then sees the prefill, not the initialisation. A run stops after exactly
``n`` env steps (SB3 itself collects ``train_freq`` steps at a time and would overshoot;
the ``n``-th step is taken but, as SB3 stops before storing it, not stored).

SB3 seeds and draws from the process-global RNGs (``random``, ``numpy.random``,
``torch``): a run holds a process-wide lock (two threads of one process never train
at once, so rows do not depend on the backend) and restores the global states after it.
"""

from __future__ import annotations

import contextlib
import inspect
import json
import math
import random
import threading
import time
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from gym_transfer._validation import param_error
from gym_transfer.benchmark.pairs import get_pair
from gym_transfer.env_protocol import action_values
from gym_transfer.experiments.seeding import derive_seed
from gym_transfer.sb3 import prefill_replay_buffer
from gym_transfer.transitions import Transitions

if TYPE_CHECKING:
    from gym_transfer.benchmark.config import BenchmarkConfig, RunSpec

__all__ = ["DQN_DEFAULTS", "check_dqn_kwargs", "check_dqn_target", "dqn_kwargs", "train_dqn"]

#: rl-baselines3-zoo's ``hyperparams/dqn.yml`` for CartPole-v1, except the network: SB3's
#: default MlpPolicy ``[64, 64]`` instead of the zoo's ``[256, 256]`` (8 against 15 CPU-s
#: per 10,000 steps on one thread; 141 against 175 control steps after 10,000 steps, one seed).
DQN_DEFAULTS: dict[str, Any] = {
    "learning_rate": 2.3e-3,
    "batch_size": 64,
    "buffer_size": 100_000,
    "learning_starts": 1000,
    "gamma": 0.99,
    "target_update_interval": 10,
    "train_freq": 256,
    "gradient_steps": 128,
    "exploration_fraction": 0.16,
    "exploration_final_eps": 0.04,
    "policy_kwargs": {"net_arch": [64, 64]},
}
#: DQN arguments the benchmark sets itself.
_RESERVED = frozenset({
    "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model",
    "replay_buffer_class", "replay_buffer_kwargs", "optimize_memory_usage",
})
# SB3 draws from the process-global RNGs: one DQN run at a time per process.
_SB3_LOCK = threading.Lock()


def dqn_kwargs(config: BenchmarkConfig) -> dict[str, Any]:
    """:data:`DQN_DEFAULTS` updated with ``config.dqn_kwargs`` (a fresh copy)."""
    return json.loads(json.dumps({**DQN_DEFAULTS, **config.dqn_kwargs}))


def check_dqn_kwargs(kwargs: Mapping[str, Any], owner: str, n_prefill: int) -> None:
    """Refuse DQN options that are not JSON, not ``DQN`` arguments, set by the benchmark
    itself, or leave no room for the prefilled samples.

    Raises
    ------
    ValueError, TypeError
        Naming ``dqn_kwargs`` (or ``dqn_prefill``).
    """
    try:
        merged = json.loads(json.dumps({**DQN_DEFAULTS, **kwargs}))
    except (TypeError, ValueError) as exc:
        raise param_error("dqn_kwargs", owner, "a JSON-serialisable dict", repr(kwargs)[:200], TypeError) from exc
    known = set(inspect.signature(DQN.__init__).parameters) - {"self"} - _RESERVED
    bad = sorted(set(kwargs) - known)
    if bad:
        raise param_error("dqn_kwargs", owner, f"keys among SB3 DQN's arguments {sorted(known)} "
                          "(the benchmark sets policy, env, seed, device and the buffer itself)", bad)
    if not isinstance(merged["buffer_size"], int) or merged["buffer_size"] < n_prefill:
        raise param_error("dqn_prefill", owner, f"at most dqn_kwargs['buffer_size'] = {merged['buffer_size']} "
                          "(the prefilled samples must fit in the replay buffer)", n_prefill)


def check_dqn_target(env: gym.Env, pair_id: str) -> None:
    """DQN (SB3's MlpPolicy) needs a ``Discrete`` action space and a 1-D ``Box``
    observation space; a clear ``ValueError`` otherwise."""
    if not isinstance(env.action_space, gym.spaces.Discrete):
        raise ValueError(f"The learner 'dqn' needs a Discrete action space; the target of {pair_id!r} "
                         f"({env.spec.id if env.spec else env}) has {env.action_space}.")
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"The learner 'dqn' needs a 1-D Box observation space; the target of {pair_id!r} "
                         f"({env.spec.id if env.spec else env}) has {space}.")


class _StopAt(BaseCallback):
    """Stop ``learn`` after exactly ``n`` env steps."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.n = n

    def _on_step(self) -> bool:
        return self.num_timesteps < self.n


@contextlib.contextmanager
def _global_rngs_restored() -> Iterator[None]:
    """Hold the process's DQN lock; restore ``random``, ``numpy.random`` and ``torch``'s
    global states afterwards (SB3's ``seed`` reseeds all three)."""
    with _SB3_LOCK:
        py, np_state, torch_state = random.getstate(), np.random.get_state(), th.random.get_rng_state()  # noqa: NPY002
        try:
            yield
        finally:
            random.setstate(py)
            np.random.set_state(np_state)  # noqa: NPY002
            th.random.set_rng_state(torch_state)


def _buffer_transitions(model: Any, env: gym.Env) -> Transitions:
    """What the replay buffer holds at the end (prefilled first, then DQN's own steps)."""
    buf = model.replay_buffer
    n = int(buf.size()) * int(buf.n_envs)
    dim = buf.observations.shape[-1]
    timeouts = buf.timeouts[: buf.size()].reshape(n).astype(bool)
    dones = buf.dones[: buf.size()].reshape(n).astype(bool)
    return Transitions(
        obs=buf.observations[: buf.size()].reshape(n, dim), actions=buf.actions[: buf.size()].reshape(n),
        rewards=buf.rewards[: buf.size()].reshape(n), next_obs=buf.next_observations[: buf.size()].reshape(n, dim),
        terminated=dones & ~timeouts, truncated=timeouts, action_values=action_values(env),
    )


def train_dqn(config: BenchmarkConfig, out_dir: str, spec: RunSpec, row: dict[str, Any]) -> tuple[Any, Transitions]:
    """One DQN run of the benchmark: fill ``row`` (kind, algorithm, charged count, times,
    gradient steps as ``n_iter``) and return the trained model and the buffer's content.

    Parameters
    ----------
    config : BenchmarkConfig
    out_dir : str
        Where χ of the seed is saved / loaded (:func:`~gym_transfer.benchmark.runs.build_mapping`).
    spec : RunSpec
        ``(pair, "episodic", "dqn", arm, n, seed)`` with arm ``"online"`` or ``"prefill:<χ>"``.
    row : dict
        The run's row, updated in place.

    Returns
    -------
    model : stable_baselines3.DQN
    train : Transitions
        The replay buffer's ``dqn_prefill`` (prefill arm) plus ``n − 1`` transitions.
    """
    from gym_transfer.benchmark.config import LEARNERS
    from gym_transfer.benchmark.runs import _RUN, _crc, build_mapping, source_pool

    pair_id, regime, learner, arm, n, seed = spec
    if learner != "dqn" or regime != "episodic" or not (arm == "online" or arm.startswith("prefill:")):
        raise ValueError(f"train_dqn runs ('<pair>', 'episodic', 'dqn', 'online' | 'prefill:<χ>', n, seed); got {spec}.")
    pair = get_pair(pair_id)
    env = gym.make(pair.target_env_id)
    check_dqn_target(env, pair_id)
    base_name, tr_name = LEARNERS["dqn"]
    # one stream per (pair, regime, seed, n), the arm left out: both arms share the DQN seed
    rng = np.random.default_rng(derive_seed(config.base_seed, _RUN, _crc(pair_id, regime, learner), seed, n))
    dqn_seed, transfer_seed = int(rng.integers(2**31 - 1)), int(rng.integers(2**31 - 1))
    kwargs = dqn_kwargs(config)
    transferred = None
    t0 = time.perf_counter()
    if arm == "online":
        row.update(kind="baseline", algorithm=base_name, charged_samples=int(n))
    else:
        mapping_kind = arm.split(":", 1)[1]
        chi, fit_time = build_mapping(config, out_dir, pair_id, regime, mapping_kind, seed)
        source = source_pool(pair_id, config.base_seed, seed, config.dqn_prefill)
        transferred = chi.transfer(source, mode="nearest", env=env, random_state=transfer_seed)
        kwargs["learning_starts"] = 0
        row.update(kind="transfer", algorithm=tr_name, charged_samples=int(n) + len(chi.target_),
                   chi_fit_time_s=fit_time)
    sample_time = time.perf_counter() - t0
    with _global_rngs_restored():
        model = DQN("MlpPolicy", env, seed=dqn_seed, device="cpu", verbose=0, **kwargs)
        if transferred is not None:
            prefill_replay_buffer(model, transferred)
        t1 = time.perf_counter()
        model.learn(int(n), callback=_StopAt(int(n)))
        learn_time = time.perf_counter() - t1
    if model.num_timesteps != n:  # pragma: no cover - SB3's loop contract
        raise RuntimeError(f"DQN took {model.num_timesteps} env steps, not the budget {n}.")
    row.update(learn_time_s=learn_time, sample_time_s=sample_time if transferred is not None else math.nan,
               n_iter=int(model._n_updates))
    return model, _buffer_transitions(model, env)
