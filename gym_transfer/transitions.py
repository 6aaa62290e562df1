"""The one container every stage speaks: a batch of transitions (s, a, r, s').

Data flow of the package: env → :func:`collect_transitions` → :class:`Transitions`
→ :class:`~gym_transfer.InterTaskMapping` → transferred :class:`Transitions` in the
target task → LSPI or an SB3 replay buffer.

A :class:`Transitions` maps one-to-one onto SB3's ``ReplayBuffer.add`` (``done`` is
``terminated``; ``truncated`` becomes ``infos["TimeLimit.truncated"]``) and onto
offline-RL datasets (D4RL/Minari keep terminations and truncations apart too).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from gym_transfer import env_protocol
from gym_transfer._io import loading, read_npz, resolve_npz, write_npz
from gym_transfer._validation import check_positive_int, check_random_state, param_error
from gym_transfer._warnings import warn
from gym_transfer.exceptions import InvalidParameterError

__all__ = ["Transitions", "collect_transitions", "Policy"]

#: A policy: a callable ``obs (d_s,) -> action`` or any object with an SB3-like
#: ``predict(obs, deterministic=True) -> (action, state)`` method.
Policy = Callable[[np.ndarray], Any] | Any

_FORMAT = "gym_transfer.Transitions"
_FORMAT_VERSION = 1
_ARRAYS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated", "action_values")


@dataclass(frozen=True, eq=False)
class Transitions:
    """A batch of ``n`` transitions from one environment.

    Parameters
    ----------
    obs : ndarray of shape (n, d_s)
        States the actions were taken in.
    actions : ndarray of shape (n,)
        Discrete action indices in ``[0, n_actions)``.
    rewards : ndarray of shape (n,)
        Rewards received.
    next_obs : ndarray of shape (n, d_s)
        The states reached (the real final observation at episode ends).
    terminated : ndarray of shape (n,), bool
        True where ``next_obs`` is absorbing (the MDP ended).
    truncated : ndarray of shape (n,), bool
        True where the episode was cut by a time limit (``next_obs`` is not absorbing).
    action_values : ndarray of shape (n_actions,)
        The physical value of each discrete action (e.g. ``[-1, 0, 1]`` for Mountain
        Car's throttle), distinct; :meth:`triplets` writes actions as these values.
    env_id : str or None, default=None
        Where the samples came from: the Gymnasium id of the env that produced them
        (:func:`collect_transitions` records it; saved and loaded with them; files
        written before it existed load with None). Kept by slicing, and by
        :meth:`concatenate` when all parts agree.

    Notes
    -----
    Arrays are copied to canonical dtypes (float64, int64, bool) and validated: equal
    lengths, consistent widths, finite values, actions in range.

    Examples
    --------
    >>> import numpy as np
    >>> from gym_transfer import Transitions
    >>> t = Transitions(obs=np.zeros((2, 1)), actions=[0, 1], rewards=[0.0, 1.0],
    ...                 next_obs=np.ones((2, 1)), terminated=[False, True],
    ...                 truncated=[False, False], action_values=[-1.0, 1.0])
    >>> len(t), t.triplets().tolist()
    (2, [[0.0, -1.0, 1.0], [0.0, 1.0, 1.0]])
    """

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    action_values: np.ndarray
    env_id: str | None = None

    def __post_init__(self) -> None:
        owner = "Transitions"
        conv = {
            "obs": np.float64,
            "next_obs": np.float64,
            "rewards": np.float64,
            "action_values": np.float64,
        }
        arrays: dict[str, np.ndarray] = {}
        for name in _ARRAYS:
            value = getattr(self, name)
            try:
                if name in conv:
                    arr = np.array(value, dtype=conv[name], copy=True)
                elif name == "actions":
                    raw = np.asarray(value)
                    if raw.size and not (
                        np.issubdtype(raw.dtype, np.integer)
                        or (np.issubdtype(raw.dtype, np.floating) and np.all(raw == np.round(raw)))
                    ):
                        raise param_error(name, owner, "integer action indices", f"dtype {raw.dtype}", TypeError)
                    arr = np.array(raw, dtype=np.int64, copy=True)
                else:
                    raw = np.asarray(value)
                    if raw.size and raw.dtype != np.bool_ and not np.all(np.isin(raw, (0, 1))):
                        raise param_error(name, owner, "booleans", f"values {np.unique(raw)[:5]}")
                    arr = np.array(raw, dtype=np.bool_, copy=True)
            except (TypeError, ValueError) as exc:
                if isinstance(exc, InvalidParameterError):  # already names the parameter
                    raise
                raise param_error(name, owner, "array-like", type(value).__name__, TypeError) from exc
            object.__setattr__(self, name, arr)
            arrays[name] = arr

        obs, next_obs = arrays["obs"], arrays["next_obs"]
        if obs.ndim == 1:  # a batch of scalar states
            obs = obs.reshape(-1, 1)
            object.__setattr__(self, "obs", obs)
        if next_obs.ndim == 1:
            next_obs = next_obs.reshape(-1, 1)
            object.__setattr__(self, "next_obs", next_obs)
        if obs.ndim != 2:
            raise param_error("obs", owner, "of shape (n, d_s)", f"shape {obs.shape}")
        if next_obs.shape != obs.shape:
            raise param_error("next_obs", owner, f"of the same shape as obs {obs.shape}", f"shape {next_obs.shape}")
        n = obs.shape[0]
        for name in ("actions", "rewards", "terminated", "truncated"):
            a = arrays[name]
            if a.shape != (n,):
                raise param_error(name, owner, f"of shape ({n},) like obs", f"shape {a.shape}")
        av = arrays["action_values"]
        if av.ndim != 1 or av.size == 0:
            raise param_error("action_values", owner, "a non-empty 1-D array", f"shape {av.shape}")
        for name in ("obs", "next_obs", "rewards", "action_values"):
            a = getattr(self, name)
            if not np.all(np.isfinite(a)):
                bad = int(a.size - np.count_nonzero(np.isfinite(a)))
                raise param_error(name, owner, "finite (no NaN or inf)", f"{bad} non-finite values")
        if np.unique(av).size != av.size:
            # decoding (nearest action value) and action maps need one value per action
            raise param_error("action_values", owner, "distinct values, one per action", f"{av.tolist()}")
        acts = arrays["actions"]
        if acts.size and (acts.min() < 0 or acts.max() >= av.size):
            raise param_error(
                "actions", owner, f"action indices in [0, {av.size})", f"values in [{acts.min()}, {acts.max()}]"
            )
        for name in _ARRAYS:
            getattr(self, name).setflags(write=False)
        if self.env_id is not None and not isinstance(self.env_id, str):
            raise param_error("env_id", owner, "None or a Gymnasium id (str)", self.env_id, TypeError)

    # ------------------------------------------------------------------ basics
    def __len__(self) -> int:
        return int(self.obs.shape[0])

    def __repr__(self) -> str:
        return (
            f"Transitions(n={len(self)}, obs_dim={self.obs_dim}, n_actions={self.n_actions}, "
            f"terminated={int(self.terminated.sum())}, truncated={int(self.truncated.sum())})"
        )

    @property
    def obs_dim(self) -> int:
        """Dimension d_s of the states."""
        return int(self.obs.shape[1])

    @property
    def n_actions(self) -> int:
        """Number of discrete actions of the environment the samples came from."""
        return int(self.action_values.size)

    @property
    def triplet_dim(self) -> int:
        """Width 2·d_s + 1 of :meth:`triplets`."""
        return 2 * self.obs_dim + 1

    @property
    def dones(self) -> np.ndarray:
        """``terminated | truncated`` (episode boundaries), shape (n,)."""
        return self.terminated | self.truncated

    def __getitem__(self, index: int | slice | Sequence[int] | np.ndarray) -> Transitions:
        """Select transitions by slice, integer array or boolean mask (always a batch)."""
        if isinstance(index, int | np.integer):
            index = [int(index)]
        return Transitions(
            obs=self.obs[index],
            actions=self.actions[index],
            rewards=self.rewards[index],
            next_obs=self.next_obs[index],
            terminated=self.terminated[index],
            truncated=self.truncated[index],
            action_values=self.action_values,
            env_id=self.env_id,
        )

    def __add__(self, other: Transitions) -> Transitions:
        return Transitions.concatenate([self, other])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Transitions):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in _ARRAYS)

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def concatenate(cls, parts: Sequence[Transitions]) -> Transitions:
        """Join batches from the same environment (same width and action values)."""
        parts = list(parts)
        if not parts:
            raise param_error("parts", "Transitions.concatenate", "a non-empty sequence", parts)
        first = parts[0]
        for i, p in enumerate(parts):
            if not isinstance(p, Transitions):
                raise param_error(f"parts[{i}]", "Transitions.concatenate", "a Transitions", type(p).__name__, TypeError)
            if p.obs_dim != first.obs_dim or not np.array_equal(p.action_values, first.action_values):
                raise param_error(
                    f"parts[{i}]",
                    "Transitions.concatenate",
                    f"from the same env as parts[0] (obs_dim={first.obs_dim}, action_values={first.action_values.tolist()})",
                    f"obs_dim={p.obs_dim}, action_values={p.action_values.tolist()}",
                )
        ids = {p.env_id for p in parts}
        return cls(
            **{k: np.concatenate([getattr(p, k) for p in parts]) for k in _ARRAYS if k != "action_values"},
            action_values=first.action_values,
            env_id=ids.pop() if len(ids) == 1 else None,
        )

    def triplets(self) -> np.ndarray:
        """The (s, a, s') matrix of the paper, actions written as their action values.

        Returns
        -------
        ndarray of shape (n, 2 * d_s + 1)
            Columns ``[s_1..s_d, a, s'_1..s'_d]``.
        """
        a = self.action_values[self.actions][:, None]
        return np.hstack([self.obs, a, self.next_obs])

    # ------------------------------------------------------------- save / load
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save as an uncompressed ``.npz`` (no pickle); returns the path written.

        The file is written to a temporary name and renamed, so a failed save never
        leaves a half-written file behind.
        """
        meta = {} if self.env_id is None else {"env_id": self.env_id}
        return write_npz(path, _FORMAT, _FORMAT_VERSION, meta, {k: getattr(self, k) for k in _ARRAYS})

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Transitions:
        """Load a file written by :meth:`save` (``allow_pickle=False``).

        Raises
        ------
        FileNotFoundError
            If there is no such file.
        ValueError
            If the file is not a Transitions file, is truncated or corrupt, or has a
            newer format version.
        """
        name = "gym_transfer Transitions"
        p = resolve_npz(path, "Transitions")
        meta, arrays = read_npz(p, _FORMAT, _FORMAT_VERSION, _ARRAYS, name=name)
        with loading(p, name):
            # Inconsistent arrays (wrong dtype, shape, NaN) mean a corrupt file too.
            return cls(**{k: arrays[k] for k in _ARRAYS}, env_id=meta.get("env_id"))  # older files: None

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # pickle (joblib, Dask, multiprocessing) rebuilds through the constructor, so the
        # copy is validated and read-only like the original (a plain unpickle of a
        # read-only array comes back writeable)
        return (type(self), (*(getattr(self, k) for k in _ARRAYS), self.env_id))

    # ------------------------------------------------------------- converters
    def to_dict(self) -> dict[str, np.ndarray]:
        """The arrays as a dict (D4RL-style keys ``observations``, ``next_observations``, ...)."""
        return {
            "observations": self.obs,
            "actions": self.actions,
            "rewards": self.rewards,
            "next_observations": self.next_obs,
            "terminals": self.terminated,
            "timeouts": self.truncated,
        }


# ---------------------------------------------------------------------- collection
def _check_spaces(env: gym.Env, owner: str) -> None:
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box) or not isinstance(act_space, gym.spaces.Discrete):
        raise TypeError(
            f"{owner} needs an env with a Box observation space and a Discrete action space. "
            f"Got observation_space={obs_space} and action_space={act_space} instead."
        )
    if len(obs_space.shape) != 1:
        raise TypeError(f"{owner} needs a 1-D Box observation space. Got {obs_space} instead.")


def env_action_values(env: gym.Env) -> np.ndarray:
    """The physical value of each discrete action: ``action_values`` where the env (or a
    wrapper) defines it (our envs do), else the indices ``0..n-1`` shifted by the space's
    start (:func:`gym_transfer.env_protocol.action_values`)."""
    return env_protocol.action_values(env)


def check_actions(actions: Any, n_actions: int, owner: str, param: str = "policy") -> np.ndarray:
    """A policy's output as int64 action indices, refused unless each is an integer in [0, n).

    ``env.step(0.7)`` is refused by a ``Discrete`` space, so a policy's 0.7 must not
    silently become action 0 (``int(0.7)``) either; 1.0 is taken as 1.

    Parameters
    ----------
    actions : array-like of shape (m,) or scalar
    n_actions : int
    owner, param : str
        For the message.

    Returns
    -------
    ndarray of shape (m,), int64
    """
    a = np.asarray(actions)
    if a.dtype.kind in "iu":
        out = a.astype(np.int64).reshape(-1)
    elif a.dtype.kind in "fb":
        f = a.astype(np.float64).reshape(-1)
        if not np.all(np.isfinite(f)) or not np.all(f == np.round(f)):
            raise param_error(param, owner, f"returning integer actions in [0, {n_actions})", actions)
        out = f.astype(np.int64)
    else:
        raise param_error(param, owner, f"returning integer actions in [0, {n_actions})", actions, TypeError)
    if out.size and (out.min() < 0 or out.max() >= n_actions):
        raise param_error(param, owner, f"returning integer actions in [0, {n_actions})", actions)
    return out


def check_action_values(t: Transitions, expected: np.ndarray, param: str, owner: str, whose: str) -> None:
    """Refuse ``t`` when its action values differ from ``expected`` (those of ``whose``).

    Same triplet width is not the same task: CartPole's [0, 1] and PoleSwingUp's [-1, 1]
    both have 2 actions and 4-D states, but the value in a triplet means another force.
    """
    exp = np.asarray(expected, dtype=np.float64).ravel()
    if not np.array_equal(t.action_values, exp):
        raise param_error(
            param, owner, f"from a task with the action values of {whose} ({exp.tolist()})",
            f"action_values={t.action_values.tolist()}",
        )


def warn_other_env(t: Transitions, env_id: str | None, param: str, owner: str, whose: str) -> None:
    """Warn when ``t`` records another env id than ``env_id`` (both known).

    Not an error: same action values, same widths, and a user may mean it (a pool from
    a variant of the task, a prefill from a sibling env).
    """
    if t.env_id is not None and env_id is not None and t.env_id != env_id:
        # at the user's line: a fixed stacklevel named the package's own caller
        # (sb3.py, inter_task.py), since the call depth differs per caller
        warn(
            f"{owner}: {param} come from {t.env_id!r}, {whose} from {env_id!r}; "
            "fine if intended (same action values and widths), a mistake otherwise.",
        )


def _policy_fn(policy: Policy | None, env: gym.Env, rng: np.random.Generator) -> Callable[[np.ndarray], int]:
    n = int(env.action_space.n)  # type: ignore[attr-defined]
    owner = "collect_transitions"

    def one(a: Any) -> int:
        b = check_actions(a, n, owner)
        if b.size != 1:
            raise param_error("policy", owner, "returning one action per observation", a)
        return int(b[0])

    if policy is None:
        return lambda obs: int(rng.integers(n))
    if hasattr(policy, "predict"):
        return lambda obs: one(policy.predict(obs, deterministic=True)[0])
    if callable(policy):
        return lambda obs: one(policy(obs))
    raise param_error(
        "policy", "collect_transitions", "None, a callable obs -> action or an object with predict()",
        type(policy).__name__, TypeError,
    )


def collect_transitions(
    env: gym.Env,
    n: int,
    policy: Policy | None = None,
    seed: int | None = None,
    states: Literal["episodes", "uniform"] = "episodes",
    *,
    low: np.ndarray | Sequence[float] | None = None,
    high: np.ndarray | Sequence[float] | None = None,
    progress: bool = False,
) -> Transitions:
    """Collect exactly ``n`` transitions from ``env``.

    Parameters
    ----------
    env : gymnasium.Env
        Any env with a 1-D ``Box`` observation space and a ``Discrete`` action space.
        ``states="uniform"`` also needs ``reset(options={"state": s})`` (our envs).
    n : int
        Number of transitions, >= 1.
    policy : callable or object with ``predict``, optional
        ``obs -> action`` or an SB3-like agent (its deterministic action is used). The
        default is a uniformly random policy seeded by ``seed``.
    seed : int, optional
        Seeds the env's first reset, the random policy and the uniform states. Same
        seed, same transitions.
    states : {"episodes", "uniform"}
        ``"episodes"``: roll out episodes from the env's start distribution, resetting on
        termination and truncation; the recorded ``next_obs`` of the last step is the real
        final observation. ``"uniform"``: the "random sampling scheme" of LSPI
        experiments — each transition starts from a state drawn uniformly in
        ``[low, high]`` (default ``env.unwrapped.sampling_bounds``) and takes one step.
    low, high : array-like of shape (d_s,), optional
        Bounds for ``states="uniform"``.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    Transitions
        ``len == n``. For ``"uniform"`` each transition is marked ``truncated`` unless
        it terminated, since its successor is not followed.

    Raises
    ------
    TypeError
        If the env's spaces are not Box / Discrete.
    ValueError
        On a bad ``n``, ``states`` or bounds.
    """
    owner = "collect_transitions"
    _check_spaces(env, owner)
    n = check_positive_int(n, "n", owner)
    if states not in ("episodes", "uniform"):
        raise param_error("states", owner, "one of 'episodes', 'uniform'", states)
    rng = check_random_state(seed, "seed", owner)
    # The env's first reset takes an int seed; a Generator given as seed supplies one.
    env_seed = None if seed is None else int(rng.integers(2**31)) if isinstance(seed, np.random.Generator) else int(seed)
    act = _policy_fn(policy, env, rng)
    d = int(env.observation_space.shape[0])  # type: ignore[index]
    obs_buf = np.empty((n, d))
    next_buf = np.empty((n, d))
    act_buf = np.empty(n, dtype=np.int64)
    rew_buf = np.empty(n)
    term_buf = np.zeros(n, dtype=bool)
    trunc_buf = np.zeros(n, dtype=bool)
    bar = tqdm(total=n, desc=f"collect {states}", disable=not progress, leave=False)

    if states == "episodes":
        obs, _ = env.reset(seed=env_seed)
        for i in range(n):
            a = act(obs)
            nxt, r, term, trunc, _ = env.step(a)
            obs_buf[i], act_buf[i], rew_buf[i], next_buf[i] = obs, a, r, nxt
            term_buf[i], trunc_buf[i] = term, trunc
            obs = env.reset()[0] if (term or trunc) else nxt
            bar.update(1)
    else:
        base = env.unwrapped
        if low is None or high is None:
            bounds = env_protocol.sampling_bounds(env)
            if bounds is None:
                raise param_error(
                    "low/high", owner, "given when the env has no 'sampling_bounds'", None
                )
            lo_b, hi_b = (np.asarray(b, dtype=np.float64) for b in bounds)
        lo = np.asarray(low if low is not None else lo_b, dtype=np.float64)
        hi = np.asarray(high if high is not None else hi_b, dtype=np.float64)
        if lo.shape != (d,) or hi.shape != (d,) or np.any(lo > hi) or not np.all(np.isfinite(lo + hi)):
            raise param_error("low/high", owner, f"finite arrays of shape ({d},) with low <= high", (lo, hi))
        env.reset(seed=env_seed)
        for i in range(n):
            s = rng.uniform(lo, hi)
            try:
                obs, _ = env.reset(options={"state": s})
            except TypeError as exc:  # pragma: no cover - depends on third-party envs
                raise TypeError(
                    f"states='uniform' needs an env whose reset accepts options={{'state': ...}}; "
                    f"{type(base).__name__} does not."
                ) from exc
            # Envs that ignore unknown options (Gymnasium's CartPole) would silently start
            # elsewhere: check the state was taken (float32 observations round it).
            if i == 0 and not np.allclose(obs, s, rtol=1e-6, atol=1e-6):
                raise TypeError(
                    f"states='uniform' needs an env whose reset accepts options={{'state': ...}}; "
                    f"{type(base).__name__} ignored it (asked for {s.tolist()}, started at "
                    f"{np.asarray(obs).tolist()})."
                )
            a = act(obs)
            nxt, r, term, trunc, _ = env.step(a)
            obs_buf[i], act_buf[i], rew_buf[i], next_buf[i] = obs, a, r, nxt
            term_buf[i] = term
            trunc_buf[i] = not term  # the successor is not followed: a cut, not an end
            bar.update(1)
    bar.close()
    return Transitions(
        obs=obs_buf,
        actions=act_buf,
        rewards=rew_buf,
        next_obs=next_buf,
        terminated=term_buf,
        truncated=trunc_buf,
        action_values=env_action_values(env),
        env_id=env.spec.id if env.spec is not None else None,
    )
