"""Similarity and pairing — Algorithm 4, lines 1–4 — and the nearest-sample assignment
of Algorithm 5, line 9.

For every projected target activation φ_i the closest source activation c_j (Euclidean
by default) is found; the pair (source triplet j → target triplet i) becomes one training
point of the regressor. The metric is a parameter — the paper's first item of future work
:

- ``"euclidean"`` (default, the paper's);
- ``"cosine"``: nearest by angle. Rows are scaled to unit norm and compared by Euclidean
  distance, which orders pairs exactly as ``1 − cos`` does (‖u − v‖² = 2 − 2 cos). An
  all-zero activation (a sparse code can be empty) has no direction: it stays the zero
  vector, at distance 1 from every unit row: as near as a unit row at 60° (cos = ½), so
  it is nearer than any unit row more than 60° away (an orthogonal one is √2 away);
- ``"mahalanobis"``: ``(u − v)ᵀ Σ⁻¹ (u − v)`` with Σ the covariance of the *pooled*
  source and target activations plus a ridge ``ridge · mean(diag Σ) · I`` (sparse codes
  have atoms that are almost never used, whose variance would otherwise be ~0). Computed
  by whitening with the Cholesky factor of Σ⁻¹, then Euclidean — the same order;
- any other scikit-learn ``NearestNeighbors`` metric name or a callable (brute force).

:func:`assign_nearest` is the pool look-up of ``InterTaskMapping.transfer(mode="nearest")``
with the diversity options: without replacement (greedy unique assignment) or uniformly
among the k nearest.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from sklearn.neighbors import NearestNeighbors

from gym_transfer._validation import param_error

__all__ = ["nearest_indices", "pair_by_similarity", "metric_transform", "assign_nearest", "BUILTIN_METRICS"]

Metric = str | Callable[[np.ndarray, np.ndarray], float]

#: Metrics computed here by a row transform + Euclidean distance.
BUILTIN_METRICS = ("euclidean", "cosine", "mahalanobis")
#: Relative ridge of the Mahalanobis covariance (times the mean activation variance).
MAHALANOBIS_RIDGE = 1e-2
_CHUNK = 2048
_TOP_K = 64


def _pad(a: np.ndarray, width: int, value: float = 0) -> np.ndarray:
    if a.shape[1] >= width:
        return a
    return np.hstack([a, np.full((a.shape[0], width - a.shape[1]), value, dtype=a.dtype)])


def _top_k(
    Q: np.ndarray, C: np.ndarray, c_sq: np.ndarray, free: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """The (up to) k nearest free candidates of each query, sorted by (distance, index).

    Only the free columns are searched (not all of them with the taken ones masked as inf:
    a free candidate at distance inf, from a query whose ‖q‖² overflows, would tie with
    them). ``cols`` is increasing, so the (distance, column) order is the (distance, index)
    order."""
    cols = np.flatnonzero(free)
    k = max(1, min(k, cols.size))
    idx = np.empty((Q.shape[0], k), dtype=np.int64)
    dist = np.empty((Q.shape[0], k))
    C, c_sq = C[cols], c_sq[cols]
    for s in range(0, Q.shape[0], _CHUNK):
        D = _sq_dists(Q[s:s + _CHUNK], C, c_sq)
        part = np.argpartition(D, k - 1, axis=1)[:, :k] if k < D.shape[1] else np.tile(np.arange(D.shape[1]), (D.shape[0], 1))
        pd = np.take_along_axis(D, part, axis=1)
        order = np.lexsort((part, pd), axis=1)
        idx[s:s + _CHUNK] = cols[np.take_along_axis(part, order, axis=1)]
        dist[s:s + _CHUNK] = np.take_along_axis(pd, order, axis=1)
    return idx, dist


def metric_transform(
    metric: str, pooled: np.ndarray, ridge: float = MAHALANOBIS_RIDGE
) -> Callable[[np.ndarray], np.ndarray]:
    """The row map under which ``metric`` becomes the Euclidean distance.

    Parameters
    ----------
    metric : {"euclidean", "cosine", "mahalanobis"}
    pooled : ndarray of shape (n, d)
        Rows the Mahalanobis covariance is estimated from (both sides of the pairing).
    ridge : float
        Relative ridge of the covariance (Mahalanobis only).

    Returns
    -------
    callable ndarray (m, d) -> ndarray (m, d)
    """
    if metric == "euclidean":
        return lambda X: np.asarray(X, dtype=np.float64)
    if metric == "cosine":
        def unit(X: np.ndarray) -> np.ndarray:
            X = np.asarray(X, dtype=np.float64)
            norm = np.linalg.norm(X, axis=1, keepdims=True)
            return np.divide(X, norm, out=np.zeros_like(X), where=norm > 0)
        return unit
    if metric == "mahalanobis":
        cov = np.atleast_2d(np.cov(np.asarray(pooled, dtype=np.float64), rowvar=False))
        d = cov.shape[0]
        cov = cov + ridge * max(float(np.mean(np.diag(cov))), 1e-12) * np.eye(d)
        # Σ = L Lᵀ  ⇒  (u−v)ᵀ Σ⁻¹ (u−v) = ‖L⁻¹(u−v)‖²: rows map to L⁻¹ x.
        L = np.linalg.cholesky(cov)
        Linv = np.linalg.solve(L, np.eye(d))
        return lambda X: np.asarray(X, dtype=np.float64) @ Linv.T
    raise param_error("metric", "metric_transform", f"one of {BUILTIN_METRICS}", metric)


def _sq_dists(Q: np.ndarray, C: np.ndarray, c_sq: np.ndarray) -> np.ndarray:
    d = (Q * Q).sum(axis=1)[:, None] - 2.0 * Q @ C.T + c_sq[None, :]
    return np.maximum(d, 0.0)


def nearest_indices(queries: np.ndarray, candidates: np.ndarray, metric: Metric = "euclidean") -> np.ndarray:
    """Index of the nearest candidate row for every query row.

    Parameters
    ----------
    queries : ndarray of shape (n, d)
    candidates : ndarray of shape (m, d)
    metric : str or callable
        A built-in (:data:`BUILTIN_METRICS`, the covariance of ``"mahalanobis"`` pooled
        from both arrays) or a scikit-learn metric.

    Returns
    -------
    ndarray of shape (n,), int
        Ties go to the lowest index (brute force, deterministic).
    """
    if isinstance(metric, str) and metric in ("cosine", "mahalanobis"):
        f = metric_transform(metric, np.vstack([queries, candidates]))
        queries, candidates, metric = f(queries), f(candidates), "euclidean"
    nn = NearestNeighbors(n_neighbors=1, metric=metric, algorithm="brute").fit(candidates)
    return nn.kneighbors(queries, return_distance=False)[:, 0].astype(np.int64)


def pair_by_similarity(
    source_codes: np.ndarray, target_codes: np.ndarray, metric: Metric = "euclidean"
) -> np.ndarray:
    """The training pairs of χ (Alg. 4): one per target sample.

    Parameters
    ----------
    source_codes : ndarray of shape (m, d_n)
        C, the source activations of Alg. 2.
    target_codes : ndarray of shape (f, d_n)
        Φ, the projected target activations of Alg. 3.
    metric : str or callable
        See the module docstring.

    Returns
    -------
    pairs : ndarray of shape (f, 2), int
        Rows ``(source_index, target_index)``.
    """
    src = nearest_indices(target_codes, source_codes, metric)
    return np.stack([src, np.arange(target_codes.shape[0], dtype=np.int64)], axis=1)


def assign_nearest(
    queries: np.ndarray,
    candidates: np.ndarray,
    *,
    replace: bool = True,
    k_nearest: int = 1,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Pool index for every query (Euclidean): nearest, among the k nearest, or unique.

    Parameters
    ----------
    queries : ndarray of shape (n, d)
    candidates : ndarray of shape (m, d)
    replace : bool, default=True
        ``False``: greedy unique assignment — in rounds, every unassigned query proposes
        its nearest *free* candidate and each proposed candidate goes to its closest
        proposer (ties: lowest query index). When ``n > m`` the pool cannot cover all
        queries once: after every ``m`` assignments the pool is freed again, so each
        candidate is used ``⌊n/m⌋`` or ``⌈n/m⌉`` times (as balanced as possible).
    k_nearest : int, default=1
        With ``replace=True``: a candidate drawn uniformly among each query's
        ``min(k, m)`` nearest (seeded by ``rng``); 1 is the plain nearest.
    rng : numpy Generator, optional
        Needed when ``k_nearest > 1``.

    Returns
    -------
    ndarray of shape (n,), int

    Notes
    -----
    Candidates at exactly the same distance from a query are interchangeable: which of them
    a query gets (or proposes, or, with ``k_nearest > 1``, which of those tied at the k-th
    place enter its draw) is unspecified, though the same for the same inputs. Only the
    proposers' ties have a rule (lowest query index).
    """
    Q = np.asarray(queries, dtype=np.float64)
    C = np.asarray(candidates, dtype=np.float64)
    n, m = Q.shape[0], C.shape[0]
    c_sq = (C * C).sum(axis=1)
    out = np.empty(n, dtype=np.int64)
    if replace:
        k = min(int(k_nearest), m)
        if k > 1 and rng is None:
            raise ValueError("assign_nearest needs rng when k_nearest > 1.")
        for s in range(0, n, _CHUNK):
            D = _sq_dists(Q[s:s + _CHUNK], C, c_sq)
            if k == 1:
                out[s:s + _CHUNK] = D.argmin(axis=1)
            else:
                assert rng is not None
                top = np.argpartition(D, k - 1, axis=1)[:, :k]
                pick = rng.integers(0, k, size=top.shape[0])
                out[s:s + _CHUNK] = top[np.arange(top.shape[0]), pick]
        return out
    todo = np.arange(n)
    while todo.size:  # each pass assigns min(len(todo), m) queries, each candidate once
        free = np.ones(m, dtype=bool)
        n_pass = min(todo.size, m)
        assigned_in_pass = 0
        # Each query keeps its K nearest candidates sorted; its proposal is the first free
        # one, and the list is recomputed among the free candidates only when all K are
        # taken — the same result as a full search each round, at a fraction of the cost.
        lists, dists = _top_k(Q[todo], C, c_sq, free, _TOP_K)
        ptr = np.zeros(todo.size, dtype=np.int64)
        while assigned_in_pass < n_pass:
            rows = np.arange(todo.size)
            while True:
                taken = (ptr < lists.shape[1]) & ~free[lists[rows, np.minimum(ptr, lists.shape[1] - 1)]]
                if not taken.any():
                    break
                ptr[taken] += 1
            stale = ptr >= lists.shape[1]
            if stale.any():
                lists_s, dists_s = _top_k(Q[todo[stale]], C, c_sq, free, _TOP_K)
                width = max(lists.shape[1], lists_s.shape[1])
                lists, dists = _pad(lists, width), _pad(dists, width, np.inf)
                lists[stale], dists[stale] = _pad(lists_s, width), _pad(dists_s, width, np.inf)
                ptr[stale] = 0
            best = lists[rows, ptr]
            best_d = dists[rows, ptr]
            # each proposed candidate goes to its closest proposer (stable: lowest index on ties)
            order = np.lexsort((rows, best_d, best))
            first = np.ones(order.size, dtype=bool)
            first[1:] = best[order][1:] != best[order][:-1]
            winners = order[first]
            if winners.size > n_pass - assigned_in_pass:  # end of a pass: the closest win
                winners = winners[np.argsort(best_d[winners], kind="stable")[: n_pass - assigned_in_pass]]
            out[todo[winners]] = best[winners]
            free[best[winners]] = False
            assigned_in_pass += winners.size
            keep = np.ones(todo.size, dtype=bool)
            keep[winners] = False
            todo, lists, dists, ptr = todo[keep], lists[keep], dists[keep], ptr[keep]
    return out
