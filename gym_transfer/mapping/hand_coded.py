"""A mapping χ given by hand: an explicit state map and an action map.

The oracle of the task pairs whose correspondence is known (``gym_transfer.pairs``), and
the way for a user to plug in a Taylor-style inter-task mapping (Taylor, Stone & Liu,
JMLR 2007: a map of state variables and one of actions). It satisfies
:class:`~gym_transfer.mapping.base.InvertibleMapping`, so TrLSPI, the replay-buffer
prefill and :func:`gym_transfer.mapping.assess` take it like any learned mapping.

A source triplet ``[s, a, s']`` goes to ``[G s + b, v_t(H(a)), G s' + b]``: the state
map (a matrix ``G`` of shape (d_t, d_s) with an offset ``b``, or a callable) is applied
to both states, the source action is read off its action value and relabelled by the
action map ``H`` (source action index → target action index), and ``v_t`` writes the
target action's value. Nothing is random and nothing is learned, so ``predict``'s std
is zero.

Learned linear or affine mappings are built on the same class: construct it from the
learned matrix, offset and action map (``HandCodedMapping(G, H, source=..., target=...,
state_offset=b)``), or subclass it and call :meth:`HandCodedMapping._set_maps` in ``fit``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from gym_transfer import env_protocol
from gym_transfer._io import check_array, loading, read_npz, write_npz
from gym_transfer._validation import (
    check_finite_array,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer.mapping.transfer import TransferOptions, check_mode, transfer_predictions
from gym_transfer.transitions import Transitions

__all__ = ["HandCodedMapping"]

_FORMAT = "gym_transfer.HandCodedMapping"
_VERSION = 1
_TRANSITION_KEYS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated", "action_values")

#: A state map given as code: ndarray (n, d_s) → ndarray (n, d_t).
StateMap = Callable[[np.ndarray], np.ndarray]
#: An action map given as code: source action indices (n,) int → target action indices (n,) int.
ActionMap = Callable[[np.ndarray], np.ndarray]
#: What describes a task's side of the mapping: an env, a Transitions of the task, or its action values.
TaskLike = gym.Env | Transitions | np.ndarray | list[float] | tuple[float, ...]


def _task_info(task: Any, param: str, owner: str) -> tuple[np.ndarray, int | None]:
    """Action values (n_actions,) and observation width (or None) of an env, Transitions or array."""
    if isinstance(task, gym.Env):
        space = task.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise param_error(param, owner, "an env with a 1-D Box observation space", space, TypeError)
        if not isinstance(task.action_space, gym.spaces.Discrete):
            raise param_error(param, owner, "an env with a Discrete action space", task.action_space, TypeError)
        return env_protocol.action_values(task), int(space.shape[0])
    if isinstance(task, Transitions):
        return task.action_values.copy(), task.obs_dim
    if isinstance(task, str) or task is None:
        raise param_error(param, owner, "a gymnasium.Env, a Transitions or an array of action values", task, TypeError)
    av = check_finite_array(task, param, owner, ndim=1)
    if av.size == 0:
        raise param_error(param, owner, "a non-empty array of action values", "an empty array")
    return av, None


class HandCodedMapping:
    """An inter-task mapping χ given by an explicit state map and action map.

    Parameters
    ----------
    state_map : array-like of shape (d_t, d_s), or callable
        A matrix ``G``: target state ``= G @ s + state_offset``. Or a callable taking
        source states ndarray (n, d_s) to target states ndarray (n, d_t) (then
        ``source_dim``/``target_dim`` are needed unless ``source``/``target`` are envs
        or Transitions, and the mapping cannot be saved).
    action_map : array-like of shape (n_source_actions,), int, or callable
        ``action_map[i]``: the target action index for source action index ``i``. A
        callable takes source action indices (n,) to target action indices (n,); it is
        tabulated once on ``0 .. n_source_actions - 1``.
    source, target : gymnasium.Env, Transitions or array-like of shape (n_actions,)
        The source and target tasks: an env or a batch of its transitions (action
        values and observation width are read from it, through
        :func:`gym_transfer.env_protocol.action_values`), or the action values alone.
    state_offset : array-like of shape (d_t,), optional
        Offset ``b`` of the matrix form (default zeros). Not with a callable.
    inverse_state_map : callable, optional
        Target states (n, d_t) → source states (n, d_s), for :meth:`inverse_states`
        with a callable ``state_map``. The matrix form uses the pseudo-inverse.
    source_dim, target_dim : int, optional
        d_s and d_t, needed with a callable ``state_map`` when ``source``/``target``
        carry no observation width.
    name : str, optional
        A label kept in reports and saved files.

    Attributes
    ----------
    n_features_in_ : int
        Source triplet width, ``2 * d_s + 1``.
    n_outputs_ : int
        Target triplet width, ``2 * d_t + 1``.
    source_dim_, target_dim_ : int
        d_s and d_t.
    source_action_values_ : ndarray of shape (n_source_actions,)
    target_action_values_ : ndarray of shape (n_target_actions,)
    state_matrix_ : ndarray of shape (d_t, d_s) or None
        ``G`` (None for a callable state map).
    state_offset_ : ndarray of shape (d_t,) or None
        ``b`` (None for a callable state map).
    action_map_ : ndarray of shape (n_source_actions,), int
        Target action index of each source action.
    source_, target_ : Transitions or None
        The samples given to :meth:`fit` (``target_`` is the default pool of
        ``transfer(mode="nearest")``); None until then.

    Notes
    -----
    Nothing is learned: the constructor validates the maps and sets the fitted
    attributes, so the mapping is usable at once (``predict``, ``map_states``,
    ``transfer`` with a pool or an env). :meth:`fit` only checks and keeps data.

    Examples
    --------
    The mirror of a cart-pole, ``(x, ẋ, θ, θ̇, a) → −(…)``:

    >>> import numpy as np
    >>> from gym_transfer.mapping import HandCodedMapping
    >>> chi = HandCodedMapping(-np.eye(4), [1, 0], source=[-1.0, 1.0], target=[-1.0, 1.0])
    >>> chi.predict(np.array([[0.1, 0.0, 0.2, 0.0, -1.0, 0.1, 0.0, 0.2, 0.0]])).tolist()
    [[-0.1, 0.0, -0.2, 0.0, 1.0, -0.1, 0.0, -0.2, 0.0]]
    >>> chi.map_actions(np.array([0, 1])).tolist(), chi.n_features_in_, chi.n_outputs_
    ([1, 0], 9, 9)
    """

    def __init__(
        self,
        state_map: np.ndarray | list[list[float]] | StateMap,
        action_map: np.ndarray | list[int] | tuple[int, ...] | ActionMap,
        *,
        source: TaskLike,
        target: TaskLike,
        state_offset: np.ndarray | list[float] | None = None,
        inverse_state_map: StateMap | None = None,
        source_dim: int | None = None,
        target_dim: int | None = None,
        name: str | None = None,
    ) -> None:
        self.state_map = state_map
        self.action_map = action_map
        self.source = source
        self.target = target
        self.state_offset = state_offset
        self.inverse_state_map = inverse_state_map
        self.source_dim = source_dim
        self.target_dim = target_dim
        self.name = name
        owner = type(self).__name__
        src_av, src_d = _task_info(source, "source", owner)
        tgt_av, tgt_d = _task_info(target, "target", owner)
        for param, given, known in (("source_dim", source_dim, src_d), ("target_dim", target_dim, tgt_d)):
            if given is not None:
                check_positive_int(given, param, owner)
                if known is not None and int(given) != known:
                    raise param_error(param, owner, f"{known}, the observation width of the task given", given)
        if name is not None and not isinstance(name, str):
            raise param_error("name", owner, "None or a str", name, TypeError)
        self._set_maps(
            state_map, action_map, src_av, tgt_av, state_offset=state_offset, inverse_state_map=inverse_state_map,
            source_dim=source_dim if source_dim is not None else src_d,
            target_dim=target_dim if target_dim is not None else tgt_d,
        )
        self.source_: Transitions | None = None
        self.target_: Transitions | None = None

    # ----------------------------------------------------------- the maps
    def _set_maps(
        self,
        state_map: Any,
        action_map: Any,
        source_action_values: np.ndarray,
        target_action_values: np.ndarray,
        *,
        state_offset: Any = None,
        inverse_state_map: StateMap | None = None,
        source_dim: int | None = None,
        target_dim: int | None = None,
    ) -> None:
        """Validate the maps and set every fitted attribute (the hook for learned subclasses).

        Parameters
        ----------
        state_map : array-like of shape (d_t, d_s), or callable
        action_map : array-like of shape (n_source_actions,), int, or callable
        source_action_values : ndarray of shape (n_source_actions,)
        target_action_values : ndarray of shape (n_target_actions,)
        state_offset : array-like of shape (d_t,), optional
        inverse_state_map : callable, optional
        source_dim, target_dim : int, optional
            Required with a callable ``state_map``; checked against the matrix otherwise.
        """
        owner = type(self).__name__
        src_av = np.asarray(source_action_values, dtype=np.float64).ravel()
        tgt_av = np.asarray(target_action_values, dtype=np.float64).ravel()
        if callable(state_map):
            if state_offset is not None:
                raise param_error("state_offset", owner, "None with a callable state_map (put it in the callable)",
                                  "an offset", TypeError)
            for param, d in (("source_dim", source_dim), ("target_dim", target_dim)):
                if d is None:
                    raise param_error(param, owner, "given (or an env/Transitions as the task) when state_map is a "
                                      "callable", None)
            G, b = None, None
            d_s, d_t = int(source_dim), int(target_dim)  # type: ignore[arg-type]
        else:
            G = check_finite_array(state_map, "state_map", owner, ndim=2)
            d_t, d_s = G.shape
            if d_s == 0 or d_t == 0:
                raise param_error("state_map", owner, "a non-empty matrix of shape (d_t, d_s)", f"shape {G.shape}")
            want = (d_t if target_dim is None else int(target_dim), d_s if source_dim is None else int(source_dim))
            if G.shape != want:
                raise param_error("state_map", owner, f"of shape {want} (d_t, d_s) to fit the tasks' observation "
                                  "widths", f"shape {G.shape}")
            if state_offset is None:
                b = np.zeros(d_t)
            else:
                b = check_finite_array(state_offset, "state_offset", owner, ndim=1)
                if b.shape != (d_t,):
                    raise param_error("state_offset", owner, f"of shape ({d_t},) like state_map's rows",
                                      f"shape {b.shape}")
            if inverse_state_map is not None:
                raise param_error("inverse_state_map", owner, "None with a matrix state_map (its pseudo-inverse is "
                                  "used)", "a callable", TypeError)
        if inverse_state_map is not None and not callable(inverse_state_map):
            raise param_error("inverse_state_map", owner, "None or a callable", inverse_state_map, TypeError)
        n_src, n_tgt = src_av.size, tgt_av.size
        H = self._tabulate_actions(action_map, n_src, n_tgt, owner)

        self.source_dim_, self.target_dim_ = d_s, d_t
        self.n_features_in_ = 2 * d_s + 1
        self.n_outputs_ = 2 * d_t + 1
        self.source_action_values_ = src_av.copy()
        self.target_action_values_ = tgt_av.copy()
        self.state_matrix_ = G
        self.state_offset_ = b
        self.action_map_ = H
        self._state_fn: StateMap | None = state_map if G is None else None
        self._inverse_fn = inverse_state_map
        if G is not None and b is not None:
            G.setflags(write=False)
            b.setflags(write=False)
        self.action_map_.setflags(write=False)

    @staticmethod
    def _tabulate_actions(action_map: Any, n_src: int, n_tgt: int, owner: str) -> np.ndarray:
        if callable(action_map):
            try:
                raw = np.asarray(action_map(np.arange(n_src, dtype=np.int64)))
            except Exception as exc:
                raise param_error("action_map", owner, "a callable that maps source action indices (n,) to target "
                                  "action indices (n,)", f"a callable that raised {exc!r}", TypeError) from exc
        else:
            if isinstance(action_map, str) or action_map is None:
                raise param_error("action_map", owner, "an array of target action indices or a callable",
                                  action_map, TypeError)
            raw = np.asarray(action_map)
        if raw.shape != (n_src,):
            raise param_error("action_map", owner, f"one target action index per source action, shape ({n_src},)",
                              f"shape {raw.shape}")
        if not (np.issubdtype(raw.dtype, np.integer) or (np.issubdtype(raw.dtype, np.floating)
                                                         and np.all(raw == np.round(raw)))):
            raise param_error("action_map", owner, "integer target action indices", f"dtype {raw.dtype}", TypeError)
        H = raw.astype(np.int64)
        if H.min() < 0 or H.max() >= n_tgt:
            raise param_error("action_map", owner, f"target action indices in [0, {n_tgt})", H.tolist())
        return H

    @classmethod
    def identity(cls, task: TaskLike, *, name: str | None = "identity") -> HandCodedMapping:
        """The identity mapping of a task to itself (pair (a) of ``gym_transfer.pairs``).

        Parameters
        ----------
        task : gymnasium.Env or Transitions
            Gives the observation width and the action values.

        Returns
        -------
        HandCodedMapping
        """
        av, d = _task_info(task, "task", f"{cls.__name__}.identity")
        if d is None:
            raise param_error("task", f"{cls.__name__}.identity", "a gymnasium.Env or a Transitions", "action values",
                              TypeError)
        return cls(np.eye(d), np.arange(av.size), source=av, target=av, name=name)

    # ---------------------------------------------------------------- fit
    def fit(self, source: Transitions | None = None, target: Transitions | None = None) -> HandCodedMapping:
        """Keep the samples of the two tasks (nothing is learned) after checking them.

        Parameters
        ----------
        source : Transitions, optional
            Source samples; kept as ``source_`` (TrLSPI's default source samples).
        target : Transitions, optional
            Target samples; kept as ``target_`` (the default pool of ``"nearest"``).

        Returns
        -------
        self
        """
        owner = f"{type(self).__name__}.fit"
        for param, t, width, av in (("source", source, self.n_features_in_, self.source_action_values_),
                                    ("target", target, self.n_outputs_, self.target_action_values_)):
            if t is None:
                continue
            if not isinstance(t, Transitions):
                raise param_error(param, owner, "None or a Transitions", type(t).__name__, TypeError)
            if t.triplet_dim != width or not np.array_equal(t.action_values, av):
                raise param_error(param, owner, f"of triplet width {width} with action values {av.tolist()}",
                                  f"width {t.triplet_dim}, action values {t.action_values.tolist()}")
        if source is not None:
            self.source_ = source
        if target is not None:
            self.target_ = target
        return self

    # ---------------------------------------------------------- mapping
    def _check_states(self, X: Any, d: int, param: str, method: str) -> np.ndarray:
        owner = f"{type(self).__name__}.{method}"
        X = check_finite_array(X, param, owner, ndim=2)
        if X.shape[1] != d:
            raise param_error(param, owner, f"of shape (n, {d})", f"shape {X.shape}")
        return X

    def map_states(self, source_states: np.ndarray) -> np.ndarray:
        """Target states for source states.

        Parameters
        ----------
        source_states : array-like of shape (n, d_s)

        Returns
        -------
        ndarray of shape (n, d_t)
        """
        S = self._check_states(source_states, self.source_dim_, "source_states", "map_states")
        if self.state_matrix_ is not None:
            return S @ self.state_matrix_.T + self.state_offset_  # type: ignore[no-any-return]
        assert self._state_fn is not None
        out = np.asarray(self._state_fn(S), dtype=np.float64)
        if out.shape != (S.shape[0], self.target_dim_) or not np.all(np.isfinite(out)):
            raise ValueError(
                f"{type(self).__name__}.map_states: the state_map callable must return finite target states of shape "
                f"({S.shape[0]}, {self.target_dim_}). Got shape {out.shape} instead."
            )
        return out

    def map_actions(self, source_actions: np.ndarray) -> np.ndarray:
        """Target action indices for source action indices.

        Parameters
        ----------
        source_actions : array-like of shape (n,), int

        Returns
        -------
        ndarray of shape (n,), int
        """
        owner = f"{type(self).__name__}.map_actions"
        a = np.asarray(source_actions)
        n = self.source_action_values_.size
        if a.ndim != 1 or (a.size and not np.issubdtype(a.dtype, np.integer)):
            raise param_error("source_actions", owner, "a 1-D array of integer action indices",
                              f"shape {a.shape}, dtype {a.dtype}", TypeError)
        if a.size and (a.min() < 0 or a.max() >= n):
            raise param_error("source_actions", owner, f"action indices in [0, {n})", f"[{a.min()}, {a.max()}]")
        return self.action_map_[a].copy()

    def inverse_states(self, target_states: np.ndarray) -> np.ndarray:
        """Source states for target states.

        The matrix form uses the Moore–Penrose pseudo-inverse, ``G⁺ (t − b)``: the exact
        inverse for an invertible ``G``, the least-squares source state when
        d_t > d_s (e.g. the mean of x and y for Mountain Car → 3-D Mountain Car), the
        minimum-norm one when d_t < d_s.

        Parameters
        ----------
        target_states : array-like of shape (n, d_t)

        Returns
        -------
        ndarray of shape (n, d_s)

        Raises
        ------
        ValueError
            With a callable ``state_map`` and no ``inverse_state_map``.
        """
        T = self._check_states(target_states, self.target_dim_, "target_states", "inverse_states")
        if self.state_matrix_ is not None:
            return (T - self.state_offset_) @ np.linalg.pinv(self.state_matrix_).T  # type: ignore[no-any-return]
        if self._inverse_fn is None:
            raise ValueError(
                f"{type(self).__name__}.inverse_states needs an inverse: this mapping's state_map is a callable and "
                "no inverse_state_map was given. Pass inverse_state_map=... to the constructor."
            )
        out = np.asarray(self._inverse_fn(T), dtype=np.float64)
        if out.shape != (T.shape[0], self.source_dim_):
            raise ValueError(
                f"{type(self).__name__}.inverse_states: the inverse_state_map callable must return source states of "
                f"shape ({T.shape[0]}, {self.source_dim_}). Got shape {out.shape} instead."
            )
        return out

    @property
    def invertible_(self) -> bool:
        """Whether :meth:`inverse_states` works (a matrix, or a callable with an inverse)."""
        return self.state_matrix_ is not None or self._inverse_fn is not None

    def source_action_indices(self, action_values: np.ndarray) -> np.ndarray:
        """The source action nearest to each action value (the middle triplet column).

        Parameters
        ----------
        action_values : ndarray of shape (n,)

        Returns
        -------
        ndarray of shape (n,), int
        """
        v = np.asarray(action_values, dtype=np.float64).ravel()
        return np.abs(v[:, None] - self.source_action_values_[None, :]).argmin(axis=1).astype(np.int64)

    def predict(
        self, source_triplets: np.ndarray, return_std: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """χ on triplets: ``[s, v_s(a), s'] → [map(s), v_t(H(a)), map(s')]``.

        Parameters
        ----------
        source_triplets : array-like of shape (n, n_features_in_)
            Source triplets as :meth:`gym_transfer.Transitions.triplets` gives them; the
            action column is read as the nearest source action value.
        return_std : bool, default=False
            Also return the predictive std: zeros (the mapping is deterministic).

        Returns
        -------
        target_triplets : ndarray of shape (n, n_outputs_)
        std : ndarray of shape (n, n_outputs_), only if ``return_std``
        """
        owner = f"{type(self).__name__}.predict"
        if isinstance(source_triplets, Transitions):
            raise param_error("source_triplets", owner, "an array of triplets (use .triplets())", "a Transitions",
                              TypeError)
        X = self._check_states(source_triplets, self.n_features_in_, "source_triplets", "predict")
        d = self.source_dim_
        a = self.action_map_[self.source_action_indices(X[:, d])]
        Y = np.concatenate(
            [self.map_states(X[:, :d]), self.target_action_values_[a][:, None], self.map_states(X[:, d + 1:])], axis=1
        )
        return (Y, np.zeros_like(Y)) if return_std else Y

    # ---------------------------------------------------------- transfer
    def transfer(
        self,
        source_transitions: Transitions,
        target_pool: Transitions | None = None,
        mode: Literal["nearest", "simulate"] = "nearest",
        env: gym.Env | None = None,
        random_state: int | np.random.Generator | None = None,
        *,
        options: TransferOptions | None = None,
        actions: Literal["decoded", "all"] = "decoded",
        balance_actions: bool = False,
        replace: bool = True,
        k_nearest: int = 1,
        std_quantile: float | None = None,
        max_std: float | None = None,
        posterior: Literal["mean", "sample"] = "mean",
        posterior_scale: float = 1.0,
    ) -> Transitions:
        """Map source transitions into the target task.

        The mapped triplets (:meth:`predict`) go through
        :func:`gym_transfer.mapping.transfer.transfer_predictions`, Alg. 5's transfer
        steps shared by every mapping.

        Parameters
        ----------
        source_transitions : Transitions
            Source samples (triplet width ``n_features_in_``, the source action values).
        target_pool : Transitions, optional
            ``"nearest"``: the real target transitions to choose from (default the
            ``target`` given to :meth:`fit`). Distances are Euclidean in the pool's
            standardised triplet space (per-column mean and std of the pool).
        mode : {"nearest", "simulate"}
            ``"nearest"``: for each mapped triplet the closest pool transition.
            ``"simulate"``: the target env is set to the mapped state (clipped into its
            :func:`~gym_transfer.env_protocol.sampling_bounds`, or its observation space
            when it has none) and the mapped action is applied; through the env's
            batch ``dynamics`` when it has one, else ``reset(options={"state": s})`` and
            ``step`` per sample.
        env : gymnasium.Env, optional
            The target env; required for ``"simulate"``.
        random_state : None, int or numpy Generator
            Seeds the draw among the ``k_nearest`` and the env's reset in the per-sample
            ``"simulate"`` path.
        options : TransferOptions, optional
            The options below in one validated object (then leave the keywords at their
            defaults); TrLSPI passes one.
        actions, balance_actions, replace, k_nearest : see :class:`~gym_transfer.mapping.transfer.TransferOptions`
            ``actions="all"`` applies every target action at each mapped state;
            ``balance_actions`` re-balances the mapped actions by rank of their value.
        std_quantile, max_std, posterior, posterior_scale
            Must stay at their defaults: a hand-coded mapping has no predictive std.

        Returns
        -------
        Transitions
            One target transition per source sample (``n_actions`` of them with
            ``actions="all"``). ``"simulate"`` marks non-terminal ones ``truncated``
            (their successors are not followed).
        """
        owner = f"{type(self).__name__}.transfer"
        if not isinstance(source_transitions, Transitions):
            raise param_error("source_transitions", owner, "a Transitions", type(source_transitions).__name__,
                              TypeError)
        src = source_transitions
        if src.triplet_dim != self.n_features_in_ or not np.array_equal(src.action_values,
                                                                         self.source_action_values_):
            raise param_error(
                "source_transitions", owner,
                f"of triplet width {self.n_features_in_} with action values {self.source_action_values_.tolist()}",
                f"width {src.triplet_dim}, action values {src.action_values.tolist()}",
            )
        if len(src) == 0:
            raise param_error("source_transitions", owner, "non-empty", "0 transitions")
        keywords = TransferOptions.from_kwargs(
            owner, mode, actions=actions, balance_actions=balance_actions, replace=replace, k_nearest=k_nearest,
            std_quantile=std_quantile, max_std=max_std, posterior=posterior, posterior_scale=posterior_scale,
        )
        if options is None:
            options = keywords
        elif not isinstance(options, TransferOptions):
            raise param_error("options", owner, "None or a TransferOptions", type(options).__name__, TypeError)
        elif keywords != TransferOptions():
            raise param_error("options", owner, "None when transfer options are also given as keywords", options)
        else:
            check_mode(options, mode, owner)
        if options.std_quantile is not None or options.max_std is not None or options.posterior != "mean":
            raise param_error("options", owner, "without std_quantile, max_std or posterior='sample' (a hand-coded "
                              "mapping has no predictive std)", options)
        rng = check_random_state(random_state, "random_state", owner)
        pool: Transitions | None = None
        standardisation = None
        if mode == "nearest":
            pool = self.target_ if target_pool is None else target_pool
            if pool is None:
                raise param_error("target_pool", owner, "a Transitions of the target task (or call fit(target=...))",
                                  None)
            if not isinstance(pool, Transitions) or len(pool) == 0:
                raise param_error("target_pool", owner, "a non-empty Transitions", type(pool).__name__, TypeError)
            if pool.triplet_dim != self.n_outputs_ or not np.array_equal(pool.action_values,
                                                                          self.target_action_values_):
                raise param_error(
                    "target_pool", owner,
                    f"of triplet width {self.n_outputs_} with action values {self.target_action_values_.tolist()}",
                    f"width {pool.triplet_dim}, action values {pool.action_values.tolist()}",
                )
            P = pool.triplets()
            scale = P.std(axis=0)
            # a constant column (one action in the pool) must not divide by zero
            standardisation = (P.mean(axis=0), np.where(scale > 1e-12, scale, 1.0))
        else:
            if env is None:
                raise param_error("env", owner, "a target gymnasium.Env when mode='simulate'", None)
            av = env_protocol.action_values(env)
            if not np.array_equal(av, self.target_action_values_):
                raise param_error("env", owner,
                                  f"the target env (action values {self.target_action_values_.tolist()})",
                                  f"an env with action values {av.tolist()}")
        Y = self.predict(src.triplets())
        assert isinstance(Y, np.ndarray)
        return transfer_predictions(
            Y, None, mode=mode, options=options, target_action_values=self.target_action_values_, rng=rng,
            target_pool=pool, env=env, standardisation=standardisation, owner=owner,
        )

    def diagnostics(self, transferred: Transitions, target_pool: Transitions | None = None,
                    source: Transitions | None = None) -> dict[str, Any]:
        """:func:`gym_transfer.mapping.diagnostics` of a transfer by this mapping (pool default ``target_``)."""
        from gym_transfer.mapping.diagnostics import diagnostics

        return diagnostics(self, transferred, target_pool=target_pool if target_pool is not None else self.target_,
                           source=source)

    # --------------------------------------------------------- save / load
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save the matrix form as one ``.npz`` (arrays + JSON metadata), no pickle.

        The samples kept by :meth:`fit` are saved with it.

        Returns
        -------
        Path
            The path written (``.npz`` appended when missing).

        Raises
        ------
        TypeError
            For a callable state map (code cannot be saved without pickle).
        """
        owner = f"{type(self).__name__}.save"
        if self.state_matrix_ is None:
            raise param_error("state_map", owner, "a matrix to be saved (a callable is code, which is not saved "
                              "without pickle)", "a callable", TypeError)
        arrays: dict[str, np.ndarray] = {
            "state_matrix": np.asarray(self.state_matrix_), "state_offset": np.asarray(self.state_offset_),
            "action_map": self.action_map_, "source_action_values": self.source_action_values_,
            "target_action_values": self.target_action_values_,
        }
        for prefix, t in (("source", self.source_), ("target", self.target_)):
            if t is not None:
                arrays.update({f"{prefix}.{k}": getattr(t, k) for k in _TRANSITION_KEYS})
        return write_npz(path, _FORMAT, _VERSION, {"name": self.name, "class": type(self).__name__}, arrays,
                         compressed=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> HandCodedMapping:
        """Load a mapping written by :meth:`save` (a learned subclass loads as a HandCodedMapping).

        The file is checked as strictly as the constructor checks its arguments:
        format and version, every array's presence, dtype (float maps and action
        values, an integer action map), shape and finiteness, the metadata's keys, and
        each saved pool whole.

        Raises
        ------
        ValueError
            If the file is corrupt, truncated, foreign, tampered with or of a newer
            format version (a ``FileFormatError`` naming the path and the reason).
        """
        required = ("state_matrix", "state_offset", "action_map", "source_action_values", "target_action_values")
        meta, arrays = read_npz(path, _FORMAT, _VERSION, required)
        with loading(path, _FORMAT):  # as strict as the constructor: every field checked
            for key in ("name", "class"):
                if key not in meta:
                    raise ValueError(f"its metadata has no {key!r}")
            if not isinstance(meta["class"], str):
                raise ValueError(f"its metadata's 'class' is {meta['class']!r}, not a str")
            src_av = check_array(arrays, "source_action_values", (None,))
            tgt_av = check_array(arrays, "target_action_values", (None,))
            G = check_array(arrays, "state_matrix", (None, None))
            b = check_array(arrays, "state_offset", (G.shape[0],))
            H = check_array(arrays, "action_map", (src_av.size,), kind="i")
            chi = HandCodedMapping(G, H, source=src_av, target=tgt_av, state_offset=b, name=meta["name"])
            pools: dict[str, Transitions] = {}
            for p in ("source", "target"):
                present = [k for k in _TRANSITION_KEYS if f"{p}.{k}" in arrays]
                if present and len(present) < len(_TRANSITION_KEYS):  # a pool is saved whole or not at all
                    missing = [f"{p}.{k}" for k in _TRANSITION_KEYS if k not in present]
                    raise ValueError(f"arrays {missing} are missing")
                if present:
                    columns: dict[str, Any] = {k: arrays[f"{p}.{k}"] for k in _TRANSITION_KEYS}
                    pools[p] = Transitions(**columns)
            chi.fit(pools.get("source"), pools.get("target"))
        return chi

    def __repr__(self) -> str:
        form = "matrix" if self.state_matrix_ is not None else "callable"
        label = f"{self.name!r}, " if self.name else ""
        return (f"{type(self).__name__}({label}{form} state map {self.source_dim_}→{self.target_dim_}, "
                f"actions {self.action_map_.tolist()})")
