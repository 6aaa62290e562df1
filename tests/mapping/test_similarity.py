"""mapping/similarity.py against brute-force references (issue 15, mutation gaps): the
three built-in metrics of Alg. 4, ties, chunked look-ups past one chunk, k-nearest
draws and the exact errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from gym_transfer.mapping.similarity import (
    _CHUNK,
    MAHALANOBIS_RIDGE,
    assign_nearest,
    metric_transform,
    nearest_indices,
    pair_by_similarity,
)


def _data(n=60, m=40, d=4, seed=0):
    rng = np.random.default_rng(seed)
    scales = np.array([1.0, 5.0, 0.2, 2.0])[:d]  # unequal, correlated: metrics disagree
    mix = np.eye(d) + 0.5 * rng.normal(size=(d, d))
    return rng.normal(size=(n, d)) * scales @ mix, rng.normal(size=(m, d)) * scales @ mix


def test_euclidean_cosine_mahalanobis_are_the_nearest_under_each_distance():
    Q, C = _data()
    for metric in ("euclidean", "cosine"):
        np.testing.assert_array_equal(nearest_indices(Q, C, metric), cdist(Q, C, metric).argmin(axis=1))
    pooled = np.vstack([Q, C])
    cov = np.cov(pooled, rowvar=False)
    cov += MAHALANOBIS_RIDGE * np.mean(np.diag(cov)) * np.eye(4)
    ref = cdist(Q, C, "mahalanobis", VI=np.linalg.inv(cov)).argmin(axis=1)
    got = nearest_indices(Q, C, "mahalanobis")
    np.testing.assert_array_equal(got, ref)
    # the three really differ on this data, so each check above is its own
    assert (got != nearest_indices(Q, C)).sum() > 5 and (nearest_indices(Q, C, "cosine") != nearest_indices(Q, C)).sum() > 5
    # a callable and scikit-learn names go through NearestNeighbors
    l1 = nearest_indices(Q, C, lambda u, v: float(np.abs(u - v).sum()))
    np.testing.assert_array_equal(l1, cdist(Q, C, "cityblock").argmin(axis=1))
    np.testing.assert_array_equal(nearest_indices(Q, C, "manhattan"), l1)


def test_metric_transform_rows():
    X = np.array([[3.0, 4.0], [0.0, 0.0], [0.0, -2.0]])
    np.testing.assert_allclose(metric_transform("cosine", X)(X), [[0.6, 0.8], [0.0, 0.0], [0.0, -1.0]])
    np.testing.assert_array_equal(metric_transform("euclidean", X)(X.astype(np.float32)), X)
    Q, C = _data(d=3)
    f = metric_transform("mahalanobis", np.vstack([Q, C]), ridge=0.5)
    cov = np.cov(np.vstack([Q, C]), rowvar=False)
    cov += 0.5 * np.mean(np.diag(cov)) * np.eye(3)
    d_ref = cdist(Q[:5], C[:7], "mahalanobis", VI=np.linalg.inv(cov))
    np.testing.assert_allclose(cdist(f(Q[:5]), f(C[:7])), d_ref, rtol=1e-10)
    # a zero-variance pool: the ridge floor keeps the covariance invertible
    flat = metric_transform("mahalanobis", np.ones((5, 2)))(np.array([[1.0, 2.0]]))
    assert np.all(np.isfinite(flat))
    with pytest.raises(ValueError, match=re.escape(
            "The 'metric' parameter of metric_transform must be one of ('euclidean', 'cosine', 'mahalanobis'). "
            "Got 'manhattan' instead.")):
        metric_transform("manhattan", X)


def test_ties_go_to_the_lowest_index():
    C = np.array([[1.0], [-1.0], [1.0], [-1.0]])
    Q = np.zeros((3, 1))
    assert nearest_indices(Q, C).tolist() == [0, 0, 0]
    assert assign_nearest(Q, C).tolist() == [0, 0, 0]
    pairs = pair_by_similarity(C, np.array([[2.0], [-3.0], [0.9]]))
    assert pairs.tolist() == [[0, 0], [1, 1], [0, 2]] and pairs.dtype == np.int64


def test_the_look_up_past_one_chunk_equals_brute_force():
    rng = np.random.default_rng(1)
    Q, C = rng.normal(size=(_CHUNK + 37, 3)), rng.normal(size=(50, 3))
    D = cdist(Q, C, "sqeuclidean")
    np.testing.assert_array_equal(assign_nearest(Q, C), D.argmin(axis=1))
    picks = assign_nearest(Q, C, k_nearest=3, rng=np.random.default_rng(0))
    rank = np.argsort(D, axis=1)[:, :3]
    pos = (rank == picks[:, None]).argmax(axis=1)
    assert (rank == picks[:, None]).any(axis=1).all()  # every pick among its 3 nearest, past the chunk too
    # uniform among the three (2085 draws: each share 1/3 ± 0.04, about 4 standard errors)
    shares = np.bincount(pos, minlength=3) / len(pos)
    np.testing.assert_allclose(shares, 1 / 3, atol=0.04)
    assert (pos[_CHUNK:] > 0).any()  # the second chunk draws too
    again = assign_nearest(Q, C, k_nearest=3, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(picks, again)  # seeded


def test_k_nearest_larger_than_the_pool_and_its_errors():
    Q, C = _data(n=200, m=3)
    picks = assign_nearest(Q, C, k_nearest=10, rng=np.random.default_rng(0))  # k is capped at m = 3
    assert set(picks.tolist()) == {0, 1, 2}
    np.testing.assert_array_equal(assign_nearest(Q, C, k_nearest=1), nearest_indices(Q, C))
    with pytest.raises(ValueError, match=r"^assign_nearest needs rng when k_nearest > 1\.$"):
        assign_nearest(Q, C, k_nearest=2)
    # k_nearest=1 needs no rng, and with one candidate every k is 1
    assert assign_nearest(Q, C[:1], k_nearest=5).tolist() == [0] * 200
