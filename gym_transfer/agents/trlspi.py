"""Transfer Least-Squares Policy Iteration — Algorithm 5 of Bou Ammar et al.

Steps 1-4 of the algorithm (dimension unification, high-information representation,
sparse projection, similarity + χ) are :meth:`InterTaskMapping.fit`. This module does
steps 5-11: take source triplets sampled with the source policy π*_s, map them into the
target task with χ, take the closest real target triplets (``mode="nearest"``) or query
the target env as a generative model at the mapped state and action
(``mode="simulate"``), and run LSPI to convergence on them.

Data flow: source ``Transitions`` → (subsample ``n_transfer``) → ``mapping.transfer`` →
target ``Transitions`` (``transferred_``) → :class:`~gym_transfer.agents.lspi.LSPI`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer.agents._common import EnvSpec, NotFittedError, check_fitted, env_spec
from gym_transfer.agents.basis import Basis
from gym_transfer.agents.lspi import LSPI, check_basis
from gym_transfer.transitions import Transitions

__all__ = ["TrLSPI", "transfer_diagnostics"]


def transfer_diagnostics(transferred: Transitions) -> dict[str, Any]:
    """Spread and balance of a batch of transferred samples.

    The design's measured risk is χ collapsing towards the mean target triplet:
    "nearest" then picks few distinct pool samples and the decoded actions are
    unbalanced, and LSPI cannot estimate Q for an action it rarely sees. These numbers
    make that visible.

    Returns
    -------
    dict
        ``n``; ``n_distinct`` (distinct (s, a, s′) rows); ``action_fractions``
        (list, per action); ``obs_std`` (list, per state dimension);
        ``terminated_fraction``.
    """
    trip = transferred.triplets()
    counts = np.bincount(transferred.actions, minlength=transferred.n_actions)
    return {
        "n": len(transferred),
        "n_distinct": int(np.unique(trip, axis=0).shape[0]),
        "action_fractions": (counts / max(1, len(transferred))).tolist(),
        "obs_std": transferred.obs.std(axis=0).tolist(),
        "terminated_fraction": float(transferred.terminated.mean()),
    }


class TrLSPI:
    """LSPI on samples transferred from a source task by an inter-task mapping χ.

    Bou Ammar, Taylor, Tuyls & Weiss, "Reinforcement Learning Transfer using a Sparse
    Coded Inter-Task Mapping", Algorithm 5.

    Parameters
    ----------
    env : gymnasium.Env
        The target task (e.g. ``PoleSwingUp-v0``).
    mapping : InterTaskMapping
        Fitted with target samples from ``env`` (same triplet width and action values).
    source_samples : Transitions, optional
        Source-task transitions to transfer. The paper's algorithm uses samples taken
        greedily with a near-optimal source policy π*_s, e.g.
        ``collect_transitions(source_env, n, policy=SarsaLambda(...).learn(...))``.
        Default: the source transitions the mapping was fit on (``mapping.source_``,
        usually random-policy samples) — convenient but weaker than π*_s samples.
    n_transfer : int, default=5000
        Number of source samples transferred; a larger ``source_samples`` is subsampled
        without replacement (seeded), a smaller one is used whole.
    mode : {"nearest", "simulate"}, default="nearest"
        ``"nearest"``: the closest real target triplets to χ's predictions (Alg. 5,
        step 9). ``"simulate"``: the target env is queried at χ's mapped state and
        action (the black-box generative model of §5.1).
    basis : Basis, optional
        LSPI basis; default :func:`~gym_transfer.agents.basis.default_basis`.
    gamma : float in [0, 1), default=0.95
    random_state : None, int or Generator
        Seeds the subsampling, the mapping's transfer and LSPI.
    **lspi_kwargs
        Passed to :class:`LSPI` (``tol``, ``max_iter``, ``ridge``, ``verbose``).

    Attributes
    ----------
    transferred_ : Transitions
        The target-task samples LSPI learned from.
    source_used_ : Transitions
        The source samples that were transferred.
    diagnostics_ : dict
        :func:`transfer_diagnostics` of ``transferred_``.
    lspi_ : LSPI
        The fitted learner; ``predict``/``q_values`` delegate to it.
    n_iter_ : int
        LSPI iterations (the paper's convergence measure).
    converged_ : bool
    transfer_time_, lspi_time_ : float
        Wall seconds of ``mapping.transfer`` and of the LSPI fit in the last :meth:`learn`.
    """

    def __init__(
        self,
        env: gym.Env,
        mapping: Any,
        source_samples: Transitions | None = None,
        n_transfer: int = 5000,
        mode: Literal["nearest", "simulate"] = "nearest",
        basis: Basis | None = None,
        gamma: float = 0.95,
        random_state: int | np.random.Generator | None = None,
        **lspi_kwargs: Any,
    ) -> None:
        owner = type(self).__name__
        self.env = env
        self._spec: EnvSpec = env_spec(env, owner)
        if not (hasattr(mapping, "transfer") and hasattr(mapping, "fit")):
            raise param_error("mapping", owner, "an InterTaskMapping", type(mapping).__name__, TypeError)
        self.mapping = mapping
        if source_samples is not None and not isinstance(source_samples, Transitions):
            raise param_error("source_samples", owner, "None or a Transitions", type(source_samples).__name__, TypeError)
        self.source_samples = source_samples
        self.n_transfer = check_positive_int(n_transfer, "n_transfer", owner)
        if mode not in ("nearest", "simulate"):
            raise param_error("mode", owner, "one of 'nearest', 'simulate'", mode)
        self.mode = mode
        self.random_state = random_state
        self._rng = check_random_state(random_state, "random_state", owner)
        check_in_range(gamma, "gamma", owner, 0.0, 1.0, high_closed=False)
        if basis is not None:
            check_basis(basis, self._spec.obs_dim, owner)
        # Validates the LSPI options now rather than after a transfer.
        self._lspi_template = LSPI(env, basis=basis, gamma=gamma, random_state=0, **lspi_kwargs)
        self.basis = self._lspi_template.basis
        self.gamma = self._lspi_template.gamma
        self.lspi_kwargs = dict(lspi_kwargs)
        if getattr(mapping, "n_outputs_", None) is not None:
            self._check_mapping()
        self.lspi_: LSPI | None = None
        self.transferred_: Transitions | None = None
        self.source_used_: Transitions | None = None
        self.diagnostics_: dict[str, Any] | None = None
        self.n_iter_ = 0
        self.converged_ = False
        self.transfer_time_ = float("nan")
        self.lspi_time_ = float("nan")

    # ------------------------------------------------------------ checks
    def _check_mapping(self) -> Transitions:
        owner = type(self).__name__
        m = self.mapping
        n_out = getattr(m, "n_outputs_", None)
        target = getattr(m, "target_", None)
        if n_out is None or target is None:
            raise NotFittedError(f"The mapping given to {owner} is not fitted yet. Call mapping.fit(source, target) first.")
        width = 2 * self._spec.obs_dim + 1
        if int(n_out) != width or not np.array_equal(target.action_values, self._spec.action_values):
            raise param_error(
                "mapping", owner,
                f"fit for this target env (triplet width {width}, action values {self._spec.action_values.tolist()})",
                f"a mapping fit for triplet width {int(n_out)}, action values {target.action_values.tolist()}",
            )
        source = self.source_samples if self.source_samples is not None else getattr(m, "source_", None)
        if source is None:
            raise param_error("source_samples", owner, "given when the mapping keeps no source_", None)
        n_in = getattr(m, "n_features_in_", None)
        src_fit = getattr(m, "source_", None)
        if (n_in is not None and source.triplet_dim != int(n_in)) or (
            src_fit is not None and not np.array_equal(source.action_values, src_fit.action_values)
        ):
            raise param_error(
                "source_samples", owner,
                f"from the mapping's source task (triplet width {n_in}"
                + (f", action values {src_fit.action_values.tolist()})" if src_fit is not None else ")"),
                f"triplet width {source.triplet_dim}, action values {source.action_values.tolist()}",
            )
        return source  # type: ignore[no-any-return]

    # ------------------------------------------------------------ learning
    def learn(self) -> TrLSPI:
        """Transfer ``n_transfer`` source samples through χ and run LSPI on them.

        Returns
        -------
        self
        """
        source = self._check_mapping()
        rng = self._rng
        if len(source) > self.n_transfer:
            # Without replacement: each source sample at most once (Alg. 5, step 5).
            idx = np.sort(rng.choice(len(source), size=self.n_transfer, replace=False))
            source = source[idx]
        t0 = time.perf_counter()
        transferred = self.mapping.transfer(
            source, mode=self.mode, env=self.env, random_state=int(rng.integers(2**31 - 1))
        )
        self.transfer_time_ = time.perf_counter() - t0
        if not isinstance(transferred, Transitions) or transferred.obs_dim != self._spec.obs_dim or not np.array_equal(
            transferred.action_values, self._spec.action_values
        ):
            raise RuntimeError("mapping.transfer did not return Transitions of the target env.")
        lspi = LSPI(
            self.env, basis=self.basis, gamma=self.gamma, random_state=int(rng.integers(2**31 - 1)), **self.lspi_kwargs
        )
        t0 = time.perf_counter()
        lspi.fit(transferred)
        self.lspi_time_ = time.perf_counter() - t0
        self.source_used_ = source
        self.transferred_ = transferred
        self.diagnostics_ = transfer_diagnostics(transferred)
        self.lspi_ = lspi
        self.n_iter_ = lspi.n_iter_
        self.converged_ = lspi.converged_
        return self

    # ------------------------------------------------------------ acting
    @property
    def weights_(self) -> np.ndarray | None:
        return None if self.lspi_ is None else self.lspi_.weights_

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·) of the learned policy; see :meth:`LSPI.q_values`."""
        check_fitted(self, "lspi_", type(self).__name__)
        assert self.lspi_ is not None
        return self.lspi_.q_values(obs)

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Greedy action(s); see :meth:`LSPI.predict`."""
        check_fitted(self, "lspi_", type(self).__name__)
        assert self.lspi_ is not None
        return self.lspi_.predict(obs, deterministic=deterministic)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save the learned policy (an LSPI file: ``LSPI.load`` reads it back). The
        mapping has its own ``save``."""
        check_fitted(self, "lspi_", type(self).__name__)
        assert self.lspi_ is not None
        return self.lspi_.save(path)
