"""LSTDQ (Lagoudakis & Parr 2003, Fig. 5) as small pure vectorised functions.

For state-action features Φ (n, K), next-state features Φ′_π under the evaluated policy
π (rows of zeros for absorbing next states) and rewards r, LSTDQ solves A w = b with

    A = Φᵀ (Φ − γ Φ′_π) + n·ridge·I,      b = Φᵀ r.

Samples whose episode was *truncated* (time limit, or the one-step "uniform" sampling
scheme) are not absorbing: their successor still has a value, so their Φ′ row stays.
Only ``terminated`` samples get a zero row.

One home for each of LSTDQ's two steps:

- **the system (A, b)** — :class:`BlockLSTDQ` for the per-action block features of
  :func:`~gym_transfer.agents.basis.action_blocks`, computed block by block from the state
  features ψ (n, k): about ``n_actions² / 2`` times fewer flops than the dense form and no
  (n, k·n_actions) temporaries. LSPI uses it. :func:`lstdq_matrices` is the same system
  written as the formula above, for any features Φ: the definition that
  :class:`BlockLSTDQ` is tested against.
- **the solve** — :func:`solve_rank_safe`: LU, falling back to a minimum-norm
  least-squares solution when A is singular or ill-conditioned (an action never seen in
  the samples leaves a zero block in A).

``w = solve_rank_safe(*system.matrices(next_actions, gamma))`` is one LSTDQ evaluation.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

__all__ = ["BlockLSTDQ", "lstdq_matrices", "solve_rank_safe"]


def solve_rank_safe(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``A x = b``; on a singular or numerically singular A return the
    minimum-norm least-squares solution instead.

    LU (``scipy.linalg.solve``) is tried first; SciPy estimates the condition number
    from the factorisation and warns when it is below machine precision, which is
    turned into the fallback to SVD-based ``lstsq`` (``gelsd``).

    Parameters
    ----------
    A : ndarray of shape (K, K)
    b : ndarray of shape (K,)

    Returns
    -------
    ndarray of shape (K,)
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
        try:
            x = scipy.linalg.solve(A, b, check_finite=False)
            if np.all(np.isfinite(x)):
                return np.asarray(x)
        except (scipy.linalg.LinAlgError, scipy.linalg.LinAlgWarning, ValueError):
            pass
    x, *_ = scipy.linalg.lstsq(A, b, cond=None, check_finite=False, lapack_driver="gelsd")
    return np.asarray(x)


def _check_gamma(gamma: float) -> float:
    g = float(gamma)
    if not 0.0 <= g < 1.0:
        raise ValueError(f"The 'gamma' parameter of lstdq must be in [0, 1). Got {gamma!r} instead.")
    return g


def lstdq_matrices(
    features: np.ndarray,
    next_features: np.ndarray,
    rewards: np.ndarray,
    gamma: float,
    *,
    ridge: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The LSTDQ system ``(A, b)`` in dense form.

    Parameters
    ----------
    features : ndarray of shape (n, K)
        Φ, features of the sampled (s, a).
    next_features : ndarray of shape (n, K)
        Φ′_π, features of (s′, π(s′)); zero rows for absorbing s′.
    rewards : ndarray of shape (n,)
    gamma : float in [0, 1)
    ridge : float, default=0
        Adds ``n * ridge * I`` to A (Tikhonov regularisation scaled with n so that its
        strength does not depend on the sample count).

    Returns
    -------
    A : ndarray of shape (K, K)
    b : ndarray of shape (K,)

    Examples
    --------
    One state, one action, reward 1, self-loop: Q = 1 / (1 − γ).

    >>> A, b = lstdq_matrices(np.ones((1, 1)), np.ones((1, 1)), np.ones(1), 0.5)
    >>> float(solve_rank_safe(A, b)[0])
    2.0
    """
    g = _check_gamma(gamma)
    phi = np.asarray(features, dtype=np.float64)
    nxt = np.asarray(next_features, dtype=np.float64)
    r = np.asarray(rewards, dtype=np.float64)
    if phi.ndim != 2 or nxt.shape != phi.shape or r.shape != (phi.shape[0],):
        raise ValueError(
            f"lstdq needs features (n, K), next_features of the same shape and rewards (n,). "
            f"Got {phi.shape}, {nxt.shape} and {r.shape} instead."
        )
    A = phi.T @ (phi - g * nxt)
    if ridge:
        A[np.diag_indices_from(A)] += phi.shape[0] * float(ridge)
    return A, phi.T @ r


class BlockLSTDQ:
    """LSTDQ for per-action block features on a fixed batch, for repeated evaluations.

    LSPI evaluates many policies on the same samples; only π(s′) changes between them.
    This precomputes what does not: the samples sorted by action (so each action's rows
    are a contiguous view), the block-diagonal ``Φᵀ Φ`` (+ ridge) and ``b = Φᵀ r``. Each
    :meth:`matrices` call then costs one ``k × k`` product per pair (a, π(s′)) of
    actions, ``n k²`` flops in all, for ``Φᵀ Φ′_π``.

    :meth:`matrices` equals :func:`lstdq_matrices` on ``action_blocks(ψ, a)`` and
    ``action_blocks(ψ′, π(s′))`` (with zero rows where ``absorbing``), tested.

    Parameters
    ----------
    state_features : ndarray of shape (n, k)
        ψ(s) of the samples.
    actions : ndarray of shape (n,), int
    rewards : ndarray of shape (n,)
    next_state_features : ndarray of shape (n, k)
        ψ(s′).
    n_actions : int
    absorbing : ndarray of shape (n,), bool, optional
        True where s′ is absorbing (``terminated``): its Φ′ row is zero. Truncated
        samples are not absorbing.
    ridge : float, default=0
        Adds ``n * ridge * I`` to A, as in :func:`lstdq_matrices`.

    Examples
    --------
    One state, one action, reward 1: Q = 1 / (1 − γ) for a self-loop, 1 when the
    successor is absorbing.

    >>> psi = np.ones((1, 1))
    >>> loop = BlockLSTDQ(psi, np.array([0]), np.ones(1), psi, 1)
    >>> float(solve_rank_safe(*loop.matrices(np.array([0]), 0.5))[0])
    2.0
    >>> end = BlockLSTDQ(psi, np.array([0]), np.ones(1), psi, 1, absorbing=np.array([True]))
    >>> float(solve_rank_safe(*end.matrices(np.array([0]), 0.5))[0])
    1.0
    """

    def __init__(
        self,
        state_features: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_state_features: np.ndarray,
        n_actions: int,
        *,
        absorbing: np.ndarray | None = None,
        ridge: float = 0.0,
    ) -> None:
        psi = np.asarray(state_features, dtype=np.float64)
        psi_next = np.asarray(next_state_features, dtype=np.float64)
        acts = np.asarray(actions, dtype=np.int64)
        r = np.asarray(rewards, dtype=np.float64)
        n, k = psi.shape
        if psi_next.shape != (n, k) or acts.shape != (n,) or r.shape != (n,):
            raise ValueError(
                "BlockLSTDQ needs state_features (n, k), next_state_features of the same shape, "
                f"actions (n,) and rewards (n,). Got {psi.shape}, {psi_next.shape}, {acts.shape} "
                f"and {r.shape} instead."
            )
        if n and (acts.min() < 0 or acts.max() >= n_actions):
            raise ValueError(f"BlockLSTDQ needs actions in [0, {n_actions}). Got [{acts.min()}, {acts.max()}].")
        live = np.ones(n, dtype=bool) if absorbing is None else ~np.asarray(absorbing, dtype=bool).reshape(n)
        self.n, self.k, self.n_actions = n, k, int(n_actions)
        self._order = np.argsort(acts, kind="stable")
        bounds = np.searchsorted(acts[self._order], np.arange(n_actions + 1))
        self._slices = [slice(int(bounds[a]), int(bounds[a + 1])) for a in range(n_actions)]
        self._psi = psi[self._order]
        # Absorbing successors contribute a zero row of Φ′ (Lagoudakis & Parr 2003, §5).
        self._psi_next = psi_next[self._order] * live[self._order, None]
        K = k * n_actions
        self._A0 = np.zeros((K, K))
        self.b = np.zeros(K)
        r_sorted = r[self._order]
        for a, sl in enumerate(self._slices):
            P = self._psi[sl]
            blk = slice(a * k, (a + 1) * k)
            self._A0[blk, blk] = P.T @ P
            self.b[blk] = P.T @ r_sorted[sl]
        if ridge:
            self._A0[np.diag_indices_from(self._A0)] += n * float(ridge)

    def matrices(self, next_actions: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` for the policy whose actions at the next states are ``next_actions``.

        Parameters
        ----------
        next_actions : ndarray of shape (n,), int
            π(s′), the evaluated policy's action at each next state, in the original
            sample order.
        gamma : float in [0, 1)

        Returns
        -------
        A : ndarray of shape (k * n_actions, k * n_actions)
        b : ndarray of shape (k * n_actions,)
            Block ``a`` belongs to action ``a``; the solved weights' (k, n_actions) view
            is :func:`~gym_transfer.agents.basis.block_weights`.
        """
        g = _check_gamma(gamma)
        nxt = np.asarray(next_actions, dtype=np.int64)[self._order]
        k, n_a = self.k, self.n_actions
        A = self._A0.copy()
        if g:
            for a, sl in enumerate(self._slices):
                if sl.stop == sl.start:
                    continue  # an unseen action leaves a zero block; solve_rank_safe copes
                P, N, nxt_a = self._psi[sl], self._psi_next[sl], nxt[sl]
                rows = slice(a * k, (a + 1) * k)
                for a2 in range(n_a):
                    sel = nxt_a == a2
                    # Block (a, a2) of Φᵀ Φ′_π: samples taking a whose successor's action is a2.
                    if np.any(sel):
                        A[rows, a2 * k : (a2 + 1) * k] -= g * (P[sel].T @ N[sel])
        return A, self.b.copy()
