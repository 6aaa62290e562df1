"""Sparse coding with an L1 penalty and norm-bounded atoms — Algorithms 1 and 2.

The paper's Eqs. 6 and 7 (after Lee et al. 2007, its reference [7]) are

    min_{B, A}  Σ_i 1/(2σ²) ‖x_i − Σ_j a_ij b_j‖²  +  β Σ_ij |a_ij|   s.t. ‖b_j‖² ≤ c,

and Eq. 8 (Algorithm 3) is ``min_φ ‖x − Σ_j φ_j z_j‖² + β‖φ‖₁`` with the atoms fixed.

**One penalty convention, converted in one place** (:func:`solver_penalties`). All
solvers here solve scikit-learn's form with unit-norm atoms,

    ½‖x − Dᵀu‖² + α‖u‖₁,  ‖d_j‖ ≤ 1.

Multiplying Eq. 6 by σ² and substituting b = √c·d, a = u/√c gives
``α = β σ² / √c`` for Eqs. 6–7; Eq. 8 (no σ, no ½) gives ``α = β / (2√c)``. With the
default σ² = ½ the three problems coincide (``‖x − Da‖² + β‖a‖₁``) and α = β/2 for all.
l1_ls and feature-sign search (Lee et al.) write ``‖x − Da‖² + λ‖a‖₁``: λ = 2α.
Codes are returned in the paper's units (a = u/√c) and atoms as b = √c·d.

Solvers (chosen for speed, same optimisation problems):

- codes: inside the alternation a few warm-started coordinate-descent sweeps vectorised
  over samples (:func:`lasso_cd`, inexact on purpose), and for the returned codes scikit-learn's compiled coordinate descent
  run to its duality-gap tolerance (:func:`lasso`);
- atoms: block coordinate descent with projection onto the norm ball (Mairal et al.
  2010), alternated with a few warm-started coding sweeps; a final coding pass runs to
  convergence so the returned codes are lasso solutions for the returned atoms.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

__all__ = ["solver_penalties", "lasso", "lasso_cd", "lasso_kkt_violation", "learn_dictionary", "SparseCode"]


def solver_penalties(beta: float, sigma: float, c: float) -> tuple[float, float]:
    """Convert the paper's (β, σ, c) to the solvers' α (see the module docstring).

    Returns
    -------
    alpha_code : float
        α of Eqs. 6–7 (Algorithms 1–2): ``β σ² / √c``.
    alpha_project : float
        α of Eq. 8 (Algorithm 3): ``β / (2√c)``.
    """
    return beta * sigma**2 / math.sqrt(c), beta / (2.0 * math.sqrt(c))


def _soft(x: np.ndarray, t: float) -> np.ndarray:
    return np.sign(x) * np.maximum(np.abs(x) - t, 0.0)


def _duality_gap(X: np.ndarray, D: np.ndarray, U: np.ndarray, alpha: float) -> np.ndarray:
    """Per-sample duality gap of ½‖x − Dᵀu‖² + α‖u‖₁ (≥ 0, 0 at the optimum)."""
    R = X - U @ D
    corr = np.abs(R @ D.T).max(axis=1) if D.shape[0] else np.zeros(X.shape[0])
    s = np.minimum(1.0, alpha / np.maximum(corr, 1e-300))
    nu = R * s[:, None]
    primal = 0.5 * (R * R).sum(1) + alpha * np.abs(U).sum(1)
    dual = 0.5 * (X * X).sum(1) - 0.5 * ((X - nu) ** 2).sum(1)
    return primal - dual


def lasso(
    X: np.ndarray,
    D: np.ndarray,
    alpha: float,
    init: np.ndarray | None = None,
    max_iter: int = 2000,
) -> tuple[np.ndarray, int]:
    """Lasso codes of many samples: ``min_u ½‖x − Dᵀu‖² + α‖u‖₁`` for every row x.

    scikit-learn's compiled coordinate descent with the Gram matrix precomputed
    (``sparse_encode(algorithm="lasso_cd")``, which rescales α for ``Lasso``'s 1/(2n)
    loss). On the over-complete, strongly correlated dictionaries of Alg. 2–3 it needs
    hundreds to thousands of sweeps for some samples; the per-sample warnings are
    collected and counted instead of flooding the user.

    Parameters
    ----------
    X : ndarray of shape (n, d)
    D : ndarray of shape (k, d)
        Atoms as rows, unit norm.
    alpha : float
    init : ndarray of shape (n, k), optional
        Warm start (not modified: ``sparse_encode`` fits into its ``init``, so a copy is passed).
    max_iter : int
        Coordinate-descent sweeps per sample. (No ``tol``: ``sparse_encode`` fixes the
        duality-gap tolerance of its coordinate descent; a ``tol`` here would do nothing.)

    Returns
    -------
    U : ndarray of shape (n, k)
    n_not_converged : int
        Samples that stopped at ``max_iter``.
    """
    from sklearn.decomposition import sparse_encode
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        U = sparse_encode(
            X, D, gram=D @ D.T, algorithm="lasso_cd", alpha=alpha,
            init=None if init is None else np.array(init, dtype=np.float64),
            max_iter=max_iter, check_input=False, positive=False,
        )
    n_bad = sum(issubclass(w.category, ConvergenceWarning) for w in caught)
    for w in caught:  # anything that is not a convergence report is passed on
        if not issubclass(w.category, ConvergenceWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return np.asarray(U, dtype=np.float64), n_bad


def lasso_cd(
    X: np.ndarray,
    D: np.ndarray,
    alpha: float,
    init: np.ndarray | None = None,
    max_iter: int = 1000,
    tol: float = 1e-8,
    check_every: int = 5,
) -> tuple[np.ndarray, int, bool]:
    """Lasso codes of many samples at once by cyclic coordinate descent.

    Solves, for every row x of ``X``, ``min_u ½‖x − Dᵀu‖² + α‖u‖₁``.

    Parameters
    ----------
    X : ndarray of shape (n, d)
    D : ndarray of shape (k, d)
        Atoms as rows.
    alpha : float
    init : ndarray of shape (n, k), optional
        Warm start.
    max_iter : int
        Maximum sweeps over the k coordinates.
    tol : float
        Stop when every sample's duality gap is below ``tol`` times the batch's mean
        ½‖x‖² (converged samples leave the batch).
    check_every : int
        Sweeps between duality-gap checks.

    Returns
    -------
    U : ndarray of shape (n, k)
    n_iter : int
        Sweeps done.
    converged : bool
    """
    n, k = X.shape[0], D.shape[0]
    U = np.zeros((n, k)) if init is None else np.array(init, dtype=np.float64, copy=True)
    G = D @ D.T
    diag = np.diag(G).copy()
    thresh = tol * max(0.5 * float((X * X).sum(1).mean()), 1e-12)
    # Samples are independent problems: keep sweeping only those not yet converged.
    rows = np.arange(n)
    Xa, Ua = X, U.copy()
    # Residual correlations C = XDᵀ − UG, kept up to date after each coordinate move.
    C = Xa @ D.T - Ua @ G
    it = 0
    for it in range(1, max_iter + 1):
        for j in range(k):
            if diag[j] <= 0.0:  # a zero atom: its code stays 0
                continue
            old = Ua[:, j]
            new = _soft(C[:, j] + old * diag[j], alpha) / diag[j]
            delta = new - old
            if np.any(delta):
                Ua[:, j] = new
                C -= np.outer(delta, G[j])
        if it % check_every == 0 or it == max_iter:
            done = _duality_gap(Xa, D, Ua, alpha) <= thresh
            U[rows[done]] = Ua[done]
            if done.all():
                return U, it, True
            if done.any():
                keep = ~done
                rows, Xa, Ua, C = rows[keep], Xa[keep], Ua[keep], C[keep]
    U[rows] = Ua
    return U, it, False


def lasso_kkt_violation(X: np.ndarray, D: np.ndarray, U: np.ndarray, alpha: float) -> float:
    """Largest violation of the lasso optimality conditions (0 at the exact optimum).

    For ``½‖x − Dᵀu‖² + α‖u‖₁`` with g = D(x − Dᵀu): g_j = α·sign(u_j) where u_j ≠ 0 and
    |g_j| ≤ α where u_j = 0.
    """
    g = (X - U @ D) @ D.T
    nz = U != 0
    on = np.abs(g - alpha * np.sign(U))[nz]
    off = np.maximum(np.abs(g) - alpha, 0.0)[~nz]
    return float(max(on.max(initial=0.0), off.max(initial=0.0)))


@dataclass(frozen=True)
class SparseCode:
    """Result of :func:`learn_dictionary`, in the paper's units.

    Attributes
    ----------
    atoms : ndarray of shape (k, d)
        Bases b_j as rows, ``‖b_j‖² ≤ c``.
    codes : ndarray of shape (n, k)
        Activations a_ij.
    n_iter : int
        Outer (atoms ↔ codes) iterations.
    converged : bool
        Outer loop and the final coding pass both converged.
    objective : float
        Final value of the solver-form objective ``Σ ½‖x − Dᵀu‖² + α‖u‖₁``.
    """

    atoms: np.ndarray
    codes: np.ndarray
    n_iter: int
    converged: bool
    objective: float


def _update_atoms(D: np.ndarray, U: np.ndarray, X: np.ndarray) -> np.ndarray:
    """One block-coordinate pass over the atoms of ½‖X − UD‖² s.t. ‖d_j‖ ≤ 1."""
    A = U.T @ U
    B = U.T @ X
    D = D.copy()
    for j in range(D.shape[0]):
        if A[j, j] <= 1e-12:  # unused atom: the paper leaves unneeded bases with zero activation
            continue
        D[j] += (B[j] - A[j] @ D) / A[j, j]
        D[j] /= max(1.0, float(np.linalg.norm(D[j])))
    return D


def learn_dictionary(
    X: np.ndarray,
    n_atoms: int,
    alpha: float,
    c: float = 1.0,
    max_iter: int = 10,
    tol: float = 1e-4,
    inner_sweeps: int = 3,
    rng: np.random.Generator | None = None,
    progress: bool = False,
    desc: str = "sparse coding",
) -> SparseCode:
    """Dictionary learning for Eqs. 6–7, solver form ``½‖X − UD‖² + α‖U‖₁``, ‖d_j‖ ≤ 1.

    Parameters
    ----------
    X : ndarray of shape (n, d)
        Data (standardised triplets for Alg. 1, Alg. 1's codes for Alg. 2).
    n_atoms : int
        k (d_t for Alg. 1, d_n for Alg. 2).
    alpha : float
        Penalty in the solver form (:func:`solver_penalties`).
    c : float
        The paper's bound ‖b_j‖² ≤ c; only rescales the returned atoms and codes.
    max_iter : int
        Outer iterations.
    tol : float
        Stop when the objective falls by at most ``tol`` (relative) in one iteration.
    inner_sweeps : int
        Warm-started coordinate-descent sweeps of the codes per outer iteration.
    rng : numpy Generator, optional
        Initial atoms: randomly chosen samples, normalised.
    progress : bool
        tqdm bar over outer iterations.

    Returns
    -------
    SparseCode
    """
    rng = np.random.default_rng(0) if rng is None else rng
    n, d = X.shape
    idx = rng.choice(n, size=n_atoms, replace=n_atoms > n)
    D = X[idx] + 1e-3 * rng.standard_normal((n_atoms, d))  # noise splits repeated picks
    D /= np.maximum(np.linalg.norm(D, axis=1, keepdims=True), 1e-12)
    U = np.zeros((n, n_atoms))
    prev = math.inf
    outer_ok = False
    it = 0
    for it in tqdm(range(1, max_iter + 1), desc=desc, disable=not progress, leave=False):  # noqa: B007
        U, _, _ = lasso_cd(X, D, alpha, init=U, max_iter=inner_sweeps, check_every=inner_sweeps)
        D = _update_atoms(D, U, X)
        R = X - U @ D
        obj = 0.5 * float((R * R).sum()) + alpha * float(np.abs(U).sum())
        if math.isfinite(prev) and prev - obj <= tol * abs(prev):
            outer_ok = True
            break
        prev = obj
    U, n_bad = lasso(X, D, alpha, init=U)
    code_ok = n_bad == 0
    R = X - U @ D
    obj = 0.5 * float((R * R).sum()) + alpha * float(np.abs(U).sum())
    s = math.sqrt(c)
    return SparseCode(atoms=D * s, codes=U / s, n_iter=it, converged=outer_ok and code_ok, objective=obj)
