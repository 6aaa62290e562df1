"""Similarity and pairing — Algorithm 4, lines 1–4.

For every projected target activation φ_i the closest source activation c_j (Euclidean
by default) is found; the pair (source triplet j → target triplet i) becomes one training
point of the regressor. The metric is a parameter (any scikit-learn ``NearestNeighbors``
metric name or a callable), the hook for the variants of issue 7.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from sklearn.neighbors import NearestNeighbors

__all__ = ["nearest_indices", "pair_by_similarity"]

Metric = str | Callable[[np.ndarray, np.ndarray], float]


def nearest_indices(queries: np.ndarray, candidates: np.ndarray, metric: Metric = "euclidean") -> np.ndarray:
    """Index of the nearest candidate row for every query row.

    Parameters
    ----------
    queries : ndarray of shape (n, d)
    candidates : ndarray of shape (m, d)
    metric : str or callable

    Returns
    -------
    ndarray of shape (n,), int
        Ties go to the lowest index (brute force, deterministic).
    """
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

    Returns
    -------
    pairs : ndarray of shape (f, 2), int
        Rows ``(source_index, target_index)``.
    """
    src = nearest_indices(target_codes, source_codes, metric)
    return np.stack([src, np.arange(target_codes.shape[0], dtype=np.int64)], axis=1)
