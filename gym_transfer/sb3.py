"""Seed Stable-Baselines3 replay buffers with transferred samples.

The last stage of the package's data flow: transitions transferred into the target task
by :meth:`~gym_transfer.InterTaskMapping.transfer` (or any :class:`Transitions`) go into
the replay buffer of an SB3 off-policy algorithm (DQN, sb3-contrib's QR-DQN) whose env
has a ``Box`` observation space and a ``Discrete`` action space.

Three ways in, from the simplest:

* :func:`prefill_replay_buffer` writes the transitions into ``model.replay_buffer``
  through ``ReplayBuffer.add`` (never into the buffer's arrays) and returns the count.
* :class:`TransferPrefillCallback` does the same at the start of ``model.learn`` (after
  SB3 has set up its env and logger) and logs the count as ``transfer/prefilled``.
* :class:`TransferReplayBuffer` (``replay_buffer_class=TransferReplayBuffer``) keeps
  the transferred samples in a store of their own that the FIFO never overwrites and
  mixes a fixed fraction of them into every batch (in the spirit of SQIL's buffer,
  Reddy et al. 2020). :func:`prefill_replay_buffer` detects it and writes there.

.. warning::
   ``learning_starts`` counts **environment steps taken**, not samples in the buffer
   (SB3 2.9 ``OffPolicyAlgorithm.learn``: training starts once
   ``num_timesteps > learning_starts``; before that, actions are uniformly random). A
   prefilled model should therefore use a small value, e.g. ``learning_starts=0``:
   with the default 100 the transferred samples sit unused for 100 random steps.

Example
-------
>>> import gymnasium as gym
>>> from stable_baselines3 import DQN
>>> from gym_transfer import collect_transitions
>>> from gym_transfer.sb3 import prefill_replay_buffer
>>> env = gym.make("CartPole-v1")
>>> samples = collect_transitions(env, 200, seed=0)
>>> model = DQN("MlpPolicy", env, learning_starts=0, buffer_size=1_000, seed=0)
>>> prefill_replay_buffer(model, samples)
200
>>> model.replay_buffer.size()
200
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer._warnings import warn
from gym_transfer.transitions import Transitions, check_action_values, warn_other_env

__all__ = ["prefill_replay_buffer", "TransferPrefillCallback", "TransferReplayBuffer"]

Remainder = Literal["error", "drop"]


# ----------------------------------------------------------------------- buffer
class TransferReplayBuffer(ReplayBuffer):
    """A replay buffer that keeps transferred samples apart from the FIFO.

    The ordinary FIFO part is SB3's :class:`~stable_baselines3.common.buffers.ReplayBuffer`
    unchanged (the agent's own transitions). Transferred samples live in a separate
    *transfer store*, filled through :meth:`add_transferred`, that the FIFO never
    overwrites, so they stay available for the whole run. Each :meth:`sample` draws
    exactly ``round(transfer_fraction * batch_size)`` samples (uniformly, with
    replacement, from this buffer's own seeded generator) from the transfer store and
    the rest from the FIFO, the way SQIL (Reddy, Dragan and Levine 2020) mixes
    demonstrations and agent experience at a fixed ratio. While either part is empty,
    the whole batch comes from the other.

    Use it through an SB3 algorithm::

        model = DQN("MlpPolicy", env, learning_starts=0,
                    replay_buffer_class=TransferReplayBuffer,
                    replay_buffer_kwargs={"transfer_fraction": 0.25, "random_state": 0})
        prefill_replay_buffer(model, transferred)   # goes to the transfer store

    Parameters
    ----------
    buffer_size, observation_space, action_space, device, n_envs, optimize_memory_usage, handle_timeout_termination
        As for :class:`~stable_baselines3.common.buffers.ReplayBuffer` (SB3 passes them).
    transfer_fraction : float, default=0.25
        Share of every batch taken from the transfer store, in [0, 1]. 0 ignores the
        transferred samples; 1 trains on them alone.
    transfer_size : int, optional
        Capacity of the transfer store. ``None`` (default) means unbounded. Unlike the
        FIFO, a full transfer store refuses more samples rather than overwriting.
    random_state : None, int or numpy.random.Generator
        Seeds the choice of transferred samples in each batch. (The FIFO part uses SB3's
        own sampling, i.e. NumPy's global RNG, which SB3 seeds from the model's ``seed``.)

    Attributes
    ----------
    n_transferred : int
        Number of samples in the transfer store.

    Notes
    -----
    ``reset()`` (SB3's) empties the FIFO only. ``model.save`` stores no replay buffer;
    ``model.save_replay_buffer`` (SB3's pickle) stores the transfer store with the FIFO.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        *,
        transfer_fraction: float = 0.25,
        transfer_size: int | None = None,
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        owner = "TransferReplayBuffer"
        self.transfer_fraction = check_in_range(transfer_fraction, "transfer_fraction", owner, 0.0, 1.0)
        self.transfer_size = None if transfer_size is None else check_positive_int(transfer_size, "transfer_size", owner)
        self._rng = check_random_state(random_state, "random_state", owner)
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        # The transfer store is flat (no n_envs axis): transferred samples come from no env.
        self.transfer_observations = np.zeros((0, *self.obs_shape), dtype=observation_space.dtype)
        self.transfer_next_observations = np.zeros((0, *self.obs_shape), dtype=observation_space.dtype)
        self.transfer_actions = np.zeros((0, self.action_dim), dtype=self._maybe_cast_dtype(action_space.dtype))
        self.transfer_rewards = np.zeros(0, dtype=np.float32)
        self.transfer_dones = np.zeros(0, dtype=np.float32)
        self.transfer_timeouts = np.zeros(0, dtype=np.float32)

    @property
    def n_transferred(self) -> int:
        """Number of samples in the transfer store."""
        return int(self.transfer_rewards.shape[0])

    def add_transferred(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Append a batch of ``k`` samples to the transfer store.

        The arguments mean what they mean for ``ReplayBuffer.add``, but the leading
        axis is the batch of ``k`` transferred samples (any ``k``), not ``n_envs``.

        Parameters
        ----------
        obs, next_obs : ndarray of shape (k, obs_dim)
        action : ndarray of shape (k,) or (k, action_dim)
        reward, done : ndarray of shape (k,)
            ``done`` is the termination flag.
        infos : list of k dicts
            ``infos[i]["TimeLimit.truncated"]`` marks a time-limit cut, as in SB3
            (used only when ``handle_timeout_termination``).

        Raises
        ------
        ValueError
            If the shapes disagree or the store would exceed ``transfer_size``.
        """
        owner = "TransferReplayBuffer.add_transferred"
        k = len(infos)

        def rows(value: Any, name: str, shape: tuple[int, ...], dtype: Any = None) -> np.ndarray:
            # any layout of k rows of `shape` (flat, a column), nothing else: a mismatch
            # with the infos would misalign the store's arrays
            a = np.asarray(value, dtype=dtype)
            if a.size != k * math.prod(shape) or (a.ndim > 1 and a.shape[0] != k):
                what = f"{k} values" if shape == () else f"{k} rows of shape {shape}"
                raise param_error(name, owner, f"{what}, one per info", f"shape {a.shape}")
            return a.reshape((k, *shape))

        obs_a = rows(obs, "obs", self.obs_shape)
        next_a = rows(next_obs, "next_obs", self.obs_shape)
        act_a = rows(action, "action", (self.action_dim,))
        rew_a = rows(reward, "reward", (), np.float32)
        done_a = rows(done, "done", (), np.float32)
        if self.transfer_size is not None and self.n_transferred + k > self.transfer_size:
            raise param_error(
                "obs", owner, f"at most {self.transfer_size - self.n_transferred} more samples "
                f"(transfer_size={self.transfer_size}, {self.n_transferred} stored)", f"{k} samples",
            )
        if self.handle_timeout_termination:
            tmo = np.array([info.get("TimeLimit.truncated", False) for info in infos], dtype=np.float32)
        else:
            tmo = np.zeros(k, dtype=np.float32)
        self.transfer_observations = np.concatenate([self.transfer_observations, obs_a.astype(self.transfer_observations.dtype)])
        self.transfer_next_observations = np.concatenate(
            [self.transfer_next_observations, next_a.astype(self.transfer_next_observations.dtype)]
        )
        self.transfer_actions = np.concatenate([self.transfer_actions, act_a.astype(self.transfer_actions.dtype)])
        self.transfer_rewards = np.concatenate([self.transfer_rewards, rew_a])
        self.transfer_dones = np.concatenate([self.transfer_dones, done_a])
        self.transfer_timeouts = np.concatenate([self.transfer_timeouts, tmo])

    def n_transfer_in_batch(self, batch_size: int) -> int:
        """How many of a batch of ``batch_size`` :meth:`sample` takes from the transfer store."""
        if self.n_transferred == 0:
            return 0
        if self.size() == 0:
            return batch_size
        return int(round(self.transfer_fraction * batch_size))

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """A batch of FIFO samples followed by the transferred ones (exact counts).

        Returns
        -------
        ReplayBufferSamples
            Tensors with ``batch_size`` rows: the first
            ``batch_size - n_transfer_in_batch(batch_size)`` from the FIFO, the rest
            from the transfer store. ``dones`` are termination flags (time-limit cuts
            masked out, as in SB3).
        """
        n_tr = self.n_transfer_in_batch(batch_size)
        n_fifo = batch_size - n_tr
        parts = []
        if n_fifo > 0:
            parts.append(super().sample(n_fifo, env=env))
        if n_tr > 0:
            parts.append(self._transfer_samples(self._rng.integers(0, self.n_transferred, size=n_tr), env))
        if len(parts) == 1:
            return parts[0]
        fifo, tr = parts
        return ReplayBufferSamples(*(th.cat([a, b]) for a, b in zip(fifo[:5], tr[:5], strict=True)))

    def _transfer_samples(self, inds: np.ndarray, env: VecNormalize | None) -> ReplayBufferSamples:
        data = (
            self._normalize_obs(self.transfer_observations[inds], env),
            self.transfer_actions[inds],
            self._normalize_obs(self.transfer_next_observations[inds], env),
            # Same rule as ReplayBuffer._get_samples: a time-limit cut is not an end.
            (self.transfer_dones[inds] * (1 - self.transfer_timeouts[inds])).reshape(-1, 1),
            self._normalize_reward(self.transfer_rewards[inds].reshape(-1, 1), env),
        )
        return ReplayBufferSamples(*(self.to_torch(d) for d in data))  # type: ignore[arg-type]


# ---------------------------------------------------------------------- prefill
def _check_model(model: Any, owner: str) -> ReplayBuffer:
    """The model's replay buffer, after checking it is one we can write into."""
    name = type(model).__name__
    if not hasattr(model, "replay_buffer"):
        if hasattr(model, "rollout_buffer"):
            raise TypeError(
                f"{owner} needs an off-policy model with a replay buffer (e.g. DQN, QR-DQN). "
                f"Got {name}, an on-policy algorithm whose rollout buffer is discarded after each "
                "update, instead."
            )
        raise param_error("model", owner, "an SB3 off-policy algorithm (DQN, QR-DQN)", name, TypeError)
    buffer = model.replay_buffer
    if buffer is None:
        raise param_error("model", owner, "a model whose replay buffer is set up", f"{name} with replay_buffer=None")
    if isinstance(buffer, DictReplayBuffer) or not isinstance(buffer, ReplayBuffer):
        raise param_error("model.replay_buffer", owner, "a ReplayBuffer for Box observations",
                          type(buffer).__name__, TypeError)
    if isinstance(buffer, NStepReplayBuffer):
        # n-step returns chain consecutive buffer rows; transferred samples are single
        # transitions, not trajectories, so the chained returns would be meaningless.
        raise TypeError(
            f"{owner} writes single transitions, which an NStepReplayBuffer (n_steps="
            f"{buffer.n_steps}) would chain into n-step returns across unrelated samples. "
            "Use n_steps=1 (e.g. DQN(..., n_steps=1)) instead."
        )
    if not isinstance(model.action_space, spaces.Discrete):
        raise TypeError(
            f"{owner} needs a model with a Discrete action space (DQN, QR-DQN). Got {name} with "
            f"action_space={model.action_space} instead."
        )
    if not isinstance(model.observation_space, spaces.Box) or len(model.observation_space.shape) != 1:
        raise TypeError(
            f"{owner} needs a model with a 1-D Box observation space. Got "
            f"observation_space={model.observation_space} instead."
        )
    return buffer


def _model_action_values(model: Any) -> np.ndarray | None:
    """The ``action_values`` the model's (first) env declares, or None."""
    env = model.get_env()
    if env is None:
        return None
    try:
        values = env.get_attr("action_values", indices=[0])[0]
    except AttributeError:
        return None
    return np.asarray(values, dtype=np.float64).ravel()


def _check_transitions(model: Any, t: Transitions, owner: str) -> None:
    """Spaces of the model against the transitions (ValueError that says what differs)."""
    obs_space: spaces.Box = model.observation_space
    act_space: spaces.Discrete = model.action_space
    (d,) = obs_space.shape
    if t.obs_dim != d:
        raise ValueError(
            f"The transitions' observations have {t.obs_dim} dimensions but the model's "
            f"observation_space {obs_space} has {d}; they come from another task (transfer "
            "them into the model's task first)."
        )
    if int(act_space.start) != 0:
        raise param_error("model.action_space", owner, "a Discrete space starting at 0", act_space)
    if t.n_actions != int(act_space.n):
        raise ValueError(
            f"The transitions have {t.n_actions} actions (action_values "
            f"{t.action_values.tolist()}) but the model's action_space is {act_space}."
        )
    env = model.get_env()
    spec = env.get_attr("spec", indices=[0])[0] if env is not None else None
    warn_other_env(t, getattr(spec, "id", None), "the transitions", owner, "the model's env")
    declared = _model_action_values(model)
    if declared is not None:
        # the env says what each action is: a different value table is another task
        check_action_values(t, declared, "transitions", owner, "the model's env")
    elif not np.array_equal(t.action_values, np.arange(t.n_actions)):
        warn(
            f"{owner}: the model's env declares no action_values (its actions are 0..{t.n_actions - 1}); "
            f"the transitions' are {t.action_values.tolist()}. Check that action i means the same in both.",
        )
    # Compare in the space's dtype, as Box.contains does (float64 -> float32 rounding).
    low, high = obs_space.low, obs_space.high
    for name in ("obs", "next_obs"):
        arr = getattr(t, name).astype(obs_space.dtype)
        bad = ~np.isfinite(arr) | (arr < low) | (arr > high)
        if bad.any():
            rows, cols = np.nonzero(bad)
            j = int(cols[0])
            raise ValueError(
                f"{int(bad.any(axis=1).sum())} of the transitions' {name} lie outside the model's "
                f"observation_space (first: row {int(rows[0])}, dimension {j} = "
                f"{getattr(t, name)[rows[0], j]!s} not in [{low[j]!s}, {high[j]!s}])."  # str: 4.8, not np.float32(4.8)
            )


def _warn_learning_starts(model: Any, n: int, owner: str) -> None:
    """Warn when ``learning_starts`` would leave the prefilled samples unused for long.

    SB3 trains only once ``num_timesteps > learning_starts`` and acts at random until
    then; the buffer's content does not count. A ``learning_starts`` beyond the prefilled
    samples plus the steps already taken is the usual sign of reading it as a buffer
    size ("start once 50,000 samples are in"): the prefilled samples then sit unused.
    """
    starts = int(getattr(model, "learning_starts", 0) or 0)
    taken = int(getattr(model, "num_timesteps", 0) or 0)
    if n > 0 and starts > taken + n:
        warn(
            f"{owner}: the model's learning_starts={starts} exceeds the {n} prefilled samples plus the "
            f"{taken} steps it has taken. SB3 counts learning_starts in environment steps, not buffer "
            f"samples: it will take {starts - taken} more random-action steps before its first gradient "
            "step, and the prefilled samples sit unused until then. Create the model with a small "
            "learning_starts (e.g. learning_starts=0) to learn from them at once.",
        )


@deterministic_threads()
def prefill_replay_buffer(
    model: Any,
    transitions: Transitions,
    *,
    remainder: Remainder = "error",
) -> int:
    """Write ``transitions`` into ``model.replay_buffer`` and return how many were written.

    Works for any SB3 off-policy algorithm (DQN, sb3-contrib's QR-DQN) whose env has a
    1-D ``Box`` observation space and a ``Discrete`` action space. Everything is checked
    first; on any error nothing is written.

    The samples go in through ``ReplayBuffer.add`` only, ``n_envs`` transitions per call
    (the buffer's ``(n_envs, ...)`` leading axis): transition ``i`` lands in row
    ``i // n_envs``, env column ``i % n_envs``. ``done`` is ``terminated``, and
    ``infos[j]["TimeLimit.truncated"]`` is ``truncated and not terminated`` (as SB3's
    VecEnvs set it). So whatever ``handle_timeout_termination`` is, the TD target
    bootstraps through time-limit cuts and stops at terminations. With a
    :class:`TransferReplayBuffer` the samples go to its transfer store instead, through
    :meth:`TransferReplayBuffer.add_transferred`, all in one call.

    Parameters
    ----------
    model : stable_baselines3.common.off_policy_algorithm.OffPolicyAlgorithm
        E.g. ``DQN`` or ``sb3_contrib.QRDQN``, with its replay buffer set up.
    transitions : Transitions
        In the model's task: ``obs_dim`` equal to the observation space's dimension,
        ``n_actions`` equal to ``action_space.n``, every ``obs`` and ``next_obs`` inside
        the observation space's bounds. Raw (unnormalised) observations, as SB3 stores.
    remainder : {"error", "drop"}, default="error"
        What to do with transitions that cannot all be written: when ``len(transitions)``
        is not a multiple of ``n_envs`` (the FIFO buffer takes exactly ``n_envs`` per
        ``add``), or when they do not fit in the room the buffer has left (what it holds
        already — an earlier prefill, the agent's own steps — counts: the FIFO would
        overwrite it). ``"error"`` raises and writes nothing; ``"drop"`` writes the first
        ones that fit and warns with the count dropped.

    Returns
    -------
    int
        The number of transitions written.

    Raises
    ------
    TypeError
        If ``transitions`` is not a :class:`Transitions`; if the model is on-policy (PPO,
        A2C: no replay buffer), has a non-``Discrete`` action space (SAC, TD3), a non-Box
        observation space, or an n-step / Dict replay buffer.
    ValueError
        If the observation dimension, the number of actions or the observation bounds
        differ; with ``remainder="error"``, if the transitions do not fit in the room
        the buffer has left (``buffer_size`` less what it holds, or a
        :class:`TransferReplayBuffer`'s ``transfer_size``); if the buffer uses
        ``optimize_memory_usage`` (it stores ``next_obs`` as the following row's ``obs``,
        which only holds for trajectories); on a remainder with ``remainder="error"``.

    Notes
    -----
    ``learning_starts`` counts environment steps taken, not buffer size: a prefilled
    model should use a small value such as ``learning_starts=0``, or its first
    ``learning_starts`` steps ignore the prefilled samples (and act at random).

    The FIFO buffer overwrites the prefilled samples once the agent has added
    ``buffer_size - len(transitions)`` of its own; use :class:`TransferReplayBuffer`
    to keep them for the whole run.
    """
    return _prefill_replay_buffer(model, transitions, remainder)


def _prefill_replay_buffer(model: Any, transitions: Transitions, remainder: Remainder) -> int:
    owner = "prefill_replay_buffer"
    if not isinstance(transitions, Transitions):
        raise param_error("transitions", owner, "a gym_transfer.Transitions", type(transitions).__name__, TypeError)
    if remainder not in ("error", "drop"):
        raise param_error("remainder", owner, "one of 'error', 'drop'", remainder)
    buffer = _check_model(model, owner)
    _check_transitions(model, transitions, owner)

    n = len(transitions)
    _warn_learning_starts(model, n, owner)
    # TimeLimit.truncated as SB3's VecEnvs set it: a step that terminated is not a cut.
    timeouts = transitions.truncated & ~transitions.terminated
    dones = transitions.terminated.astype(np.float32)

    if isinstance(buffer, TransferReplayBuffer):
        if buffer.transfer_size is not None and buffer.n_transferred + n > buffer.transfer_size:
            room = buffer.transfer_size - buffer.n_transferred
            if remainder == "error":
                raise ValueError(
                    f"The transfer store of the model's TransferReplayBuffer holds at most "
                    f"transfer_size={buffer.transfer_size} samples ({buffer.n_transferred} stored); "
                    f"got {n} transitions. Pass remainder='drop' to write the first {room}."
                )
            warn(
                f"{owner}: dropped the last {n - room} of {n} transitions: the transfer store had room "
                f"for {room} (it held {buffer.n_transferred} of transfer_size={buffer.transfer_size}).",
            )
            transitions, n = transitions[:room], room
            timeouts, dones = timeouts[:room], dones[:room]
        if n:
            buffer.add_transferred(
                transitions.obs, transitions.next_obs, transitions.actions, transitions.rewards,
                dones, [{"TimeLimit.truncated": bool(x)} for x in timeouts],
            )
        return n

    if buffer.optimize_memory_usage:
        raise ValueError(
            f"{owner} cannot write into a replay buffer with optimize_memory_usage=True: it "
            "stores each next_obs as the following row's obs, which holds only for "
            "trajectories. Create the model with optimize_memory_usage=False."
        )
    n_envs = int(buffer.n_envs)
    capacity = int(buffer.buffer_size) * n_envs
    n_rows, rest = divmod(n, n_envs)
    if rest and remainder == "error":
        raise ValueError(
            f"{n} transitions do not fill whole rows of a replay buffer with n_envs={n_envs} "
            f"({rest} left over): ReplayBuffer.add takes exactly n_envs at a time. Pass "
            f"remainder='drop' to write the first {n_rows * n_envs}, or give a multiple of {n_envs}."
        )
    # a second prefill, or one after learn(): what the FIFO holds already counts
    held_rows = int(buffer.size())
    free_rows = int(buffer.buffer_size) - held_rows
    if n_rows > free_rows:
        if remainder == "error":
            if held_rows == 0:
                raise ValueError(
                    f"The model's replay buffer holds at most {capacity} transitions "
                    f"(buffer_size // n_envs = {buffer.buffer_size} rows x n_envs = {n_envs}); got "
                    f"{n_rows * n_envs}. Raise buffer_size or pass fewer transitions (the FIFO would "
                    "overwrite the first ones), or pass remainder='drop' to write the first "
                    f"{capacity}."
                )
            raise ValueError(
                f"The model's replay buffer already holds {held_rows * n_envs} of at most {capacity} "
                f"transitions; writing {n_rows * n_envs} more would overwrite the oldest "
                f"{(n_rows - free_rows) * n_envs} of them (the FIFO wraps). Raise buffer_size, pass "
                f"fewer transitions, or pass remainder='drop' to write the first {free_rows * n_envs}."
            )
        n_rows = free_rows
    n_written = n_rows * n_envs
    if n_written < n:
        why = f"not a multiple of n_envs={n_envs}" if n_written + rest == n else (
            f"the replay buffer had room for {free_rows * n_envs}: it held {held_rows * n_envs} of {capacity}"
        )
        warn(f"{owner}: dropped the last {n - n_written} of {n} transitions ({why}).")

    for k in range(n_rows):
        sl = slice(k * n_envs, (k + 1) * n_envs)
        buffer.add(
            transitions.obs[sl],
            transitions.next_obs[sl],
            transitions.actions[sl].reshape(n_envs, 1),
            transitions.rewards[sl],
            dones[sl],
            [{"TimeLimit.truncated": bool(x)} for x in timeouts[sl]],
        )
    return n_rows * n_envs


# --------------------------------------------------------------------- callback
class TransferPrefillCallback(BaseCallback):
    """Prefill the model's replay buffer when ``model.learn`` starts.

    It runs :func:`prefill_replay_buffer` in ``_on_training_start`` (SB3 has set up the
    env, the replay buffer and the logger by then), once per callback object even if
    ``learn`` is called again, and records the count as ``transfer/prefilled``.

    Parameters
    ----------
    transitions : Transitions
        The samples, in the model's task.
    remainder : {"error", "drop"}, default="error"
        Passed to :func:`prefill_replay_buffer`.
    verbose : int, default=0
        1 prints the count.

    Attributes
    ----------
    n_prefilled_ : int or None
        How many were written; ``None`` before training starts.

    Examples
    --------
    >>> import gymnasium as gym
    >>> from stable_baselines3 import DQN
    >>> from gym_transfer import collect_transitions
    >>> env = gym.make("CartPole-v1")
    >>> callback = TransferPrefillCallback(collect_transitions(env, 100, seed=0))
    >>> model = DQN("MlpPolicy", env, learning_starts=0, seed=0)  # not 100: see the module notes
    >>> _ = model.learn(10, callback=callback)
    >>> callback.n_prefilled_
    100
    """

    def __init__(self, transitions: Transitions, *, remainder: Remainder = "error", verbose: int = 0) -> None:
        super().__init__(verbose=verbose)
        if not isinstance(transitions, Transitions):
            raise param_error("transitions", "TransferPrefillCallback", "a gym_transfer.Transitions",
                              type(transitions).__name__, TypeError)
        if remainder not in ("error", "drop"):  # refused now, not when learn() starts
            raise param_error("remainder", "TransferPrefillCallback", "one of 'error', 'drop'", remainder)
        self.transitions = transitions
        self.remainder: Remainder = remainder
        self.n_prefilled_: int | None = None

    def _on_training_start(self) -> None:
        if self.n_prefilled_ is not None:
            return
        self.n_prefilled_ = prefill_replay_buffer(self.model, self.transitions, remainder=self.remainder)
        self.logger.record("transfer/prefilled", self.n_prefilled_)
        if self.verbose >= 1:
            print(f"TransferPrefillCallback: wrote {self.n_prefilled_} transitions into the replay buffer")

    def _on_step(self) -> bool:
        return True
