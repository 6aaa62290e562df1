"""mapping/similarity.py: the row transforms' dtype and edge rows, the Mahalanobis ridge
and its floor against a reference, a pool of one candidate (from mutmut's survivors of
mapping/similarity, session 5)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.distance import cdist
from test_variants import _greedy_reference

from gym_transfer.mapping.similarity import (
    _CHUNK,
    MAHALANOBIS_RIDGE,
    assign_nearest,
    metric_transform,
    nearest_indices,
    pair_by_similarity,
)


def test_the_row_transforms_compute_in_float64():
    X = np.array([[3.0, 4.0], [0.1, 0.7]], dtype=np.float32)
    for metric in ("euclidean", "cosine", "mahalanobis"):
        out = metric_transform(metric, X.astype(np.float64))(X)
        assert out.dtype == np.float64, metric
    np.testing.assert_array_equal(metric_transform("euclidean", X)(X), X.astype(np.float64))


def test_cosine_scales_short_rows_up_to_unit_length():
    X = np.array([[0.3, 0.4], [0.0, 0.5], [1e-3, 0.0], [0.0, 0.0], [6.0, -8.0]])
    np.testing.assert_allclose(metric_transform("cosine", X)(X),
                               [[0.6, 0.8], [0.0, 1.0], [1.0, 0.0], [0.0, 0.0], [0.6, -0.8]], rtol=1e-15)


def test_the_mahalanobis_ridge_is_relative_to_the_mean_variance_even_when_it_is_small():
    rng = np.random.default_rng(3)
    pooled = rng.normal(size=(80, 3)) * np.array([0.01, 0.03, 0.002])  # mean variance ~3e-4
    cov = np.cov(pooled, rowvar=False)
    assert np.mean(np.diag(cov)) < 1e-3
    cov += MAHALANOBIS_RIDGE * np.mean(np.diag(cov)) * np.eye(3)
    f = metric_transform("mahalanobis", pooled)
    Q, C = pooled[:6], pooled[6:15]
    np.testing.assert_allclose(cdist(f(Q), f(C)), cdist(Q, C, "mahalanobis", VI=np.linalg.inv(cov)), rtol=1e-10)


def test_a_constant_pool_gets_the_floor_ridge():
    """Zero variance: Σ = ridge · 1e-12 · I, so rows are scaled by 1 / sqrt(ridge · 1e-12)."""
    f = metric_transform("mahalanobis", np.ones((5, 2)), ridge=0.25)
    np.testing.assert_allclose(f(np.array([[1.0, 2.0]])), [[1.0 / np.sqrt(0.25e-12), 2.0 / np.sqrt(0.25e-12)]],
                               rtol=1e-12)


def test_a_pool_of_one_candidate():
    Q = np.random.default_rng(0).normal(size=(7, 3))
    C = np.array([[0.5, -1.0, 2.0]])
    for metric in ("euclidean", "cosine", "mahalanobis"):
        assert nearest_indices(Q, C, metric).tolist() == [0] * 7
    assert pair_by_similarity(C, Q).tolist() == [[0, i] for i in range(7)]
    assert assign_nearest(Q, C).tolist() == [0] * 7
    assert assign_nearest(Q, C, replace=False).tolist() == [0] * 7


def test_unique_assignment_past_one_chunk_equals_the_full_search():
    """replace=False with more queries than one chunk (the top-k lists are built chunk by
    chunk) and a pool smaller than the lists (they are padded when rebuilt)."""
    rng = np.random.default_rng(7)
    Q, C = rng.normal(size=(_CHUNK + 52, 3)) * 0.5, rng.normal(size=(60, 3))
    out = assign_nearest(Q, C, replace=False)
    np.testing.assert_array_equal(out, _greedy_reference(Q, C))
    counts = np.bincount(out, minlength=60)
    assert counts.min() == len(Q) // 60 and counts.max() == -(-len(Q) // 60)


def test_float32_inputs_are_compared_in_float64():
    """Rows near 1000 that differ by ~0.01: in float32, ‖q‖² − 2 q·c + ‖c‖² loses the
    differences (the nearest is wrong for most rows); the look-up converts to float64."""
    rng = np.random.default_rng(0)
    Q = (rng.normal(size=(400, 3)) * 0.01 + 1000).astype(np.float32)
    C = (rng.normal(size=(50, 3)) * 0.01 + 1000).astype(np.float32)
    q64, c64 = Q.astype(np.float64), C.astype(np.float64)
    in32 = ((Q * Q).sum(1)[:, None] - 2 * Q @ C.T + (C * C).sum(1)[None]).argmin(1)
    assert (in32 != cdist(q64, c64, "sqeuclidean").argmin(1)).mean() > 0.5  # float32 would matter
    np.testing.assert_array_equal(assign_nearest(Q, C), cdist(q64, c64, "sqeuclidean").argmin(1))
    np.testing.assert_array_equal(assign_nearest(Q, C, replace=False), assign_nearest(q64, c64, replace=False))


def test_ties_go_to_the_lowest_index_in_a_large_pool():
    """500 candidates on a 4 × 4 grid (many exact duplicates), queries at cell centres (four
    equidistant grid points): the lowest index wins, as the docstring says. scikit-learn's
    default algorithm (a k-d tree at this size) returns other tied indices."""
    rng = np.random.default_rng(0)
    C = rng.integers(0, 4, size=(500, 2)).astype(float)
    Q = rng.integers(0, 4, size=(300, 2)) + 0.5
    ref = cdist(Q, C, "sqeuclidean").argmin(axis=1)  # argmin: the first of the ties
    np.testing.assert_array_equal(nearest_indices(Q, C), ref)
    np.testing.assert_array_equal(pair_by_similarity(C, Q)[:, 0], ref)


def test_top_k_is_the_k_nearest_free_candidates_in_order_of_distance():
    # _top_k against a brute-force sort, free candidates only, for k = 1, 2, n_free - 1, n_free
    # and beyond it (clipped to n_free). Continuous points: no two distances tie. (With an exact
    # tie at the k-th place, argpartition may keep either candidate: noticed, session 6.)
    from gym_transfer.mapping.similarity import _sq_dists, _top_k

    rng = np.random.default_rng(7)
    for m, free in ((8, np.ones(8, bool)), (8, np.array([1, 0, 1, 1, 0, 1, 1, 0], bool)),
                    (300, rng.random(300) < 0.7)):  # 300: where argpartition's kth matters for k = 1
        Q, C = rng.normal(size=(9, 2)), rng.normal(size=(m, 2))
        c_sq = (C * C).sum(1)
        D = _sq_dists(Q, C, c_sq)
        n_free = int(free.sum())
        for k in (1, 2, n_free - 1, n_free, n_free + 3):
            idx, dist = _top_k(Q, C, c_sq, free, k)
            m = min(k, n_free)
            want = np.array([sorted(np.flatnonzero(free), key=lambda j, i=i: D[i, j])[:m] for i in range(len(Q))])
            assert idx.shape == dist.shape == (len(Q), m), (k, free)
            np.testing.assert_array_equal(idx, want)
            np.testing.assert_array_equal(dist, np.take_along_axis(D, want, axis=1))


def test_cosine_leaves_every_all_zero_row_exactly_zero_without_a_warning():
    """An empty code has no direction: its row stays exactly 0 (``out=zeros``). Arrays past
    NumPy's small-block cache (1 KiB) come from malloc, whose reused blocks are not zero:
    without ``out`` the masked entries would be whatever memory was there (and NumPy warns)."""
    rng = np.random.default_rng(5)
    for n, d in ((1, 2), (5, 3), (200, 3), (3000, 8)):
        X = rng.normal(size=(n, d)) * 3.0
        zero = np.zeros(n, bool)
        zero[[0, n // 2, n - 1]] = True
        X[zero] = 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            out = metric_transform("cosine", X)(X)
        assert out.shape == X.shape
        np.testing.assert_array_equal(out[zero], 0.0)
        if (~zero).any():
            ref = X[~zero] / np.sqrt(np.einsum("ij,ij->i", X[~zero], X[~zero]))[:, None]
            np.testing.assert_allclose(out[~zero], ref, rtol=1e-14)


def test_cosine_nearest_treats_an_all_zero_row_as_the_zero_vector():
    """The module docstring: rows are scaled to unit length, a zero row stays the zero vector
    (Euclidean distance 0 to another zero row, 1 to every unit row), then Euclidean. This is
    not scikit-learn's ``"cosine"``, which puts a zero row at cosine distance 1 from every row."""
    deg = np.deg2rad
    C = np.array([[2.0, 0.0], [0.0, 0.0], [0.0, 3.0]])  # 0°, empty, 90°
    Q = np.array([[0.0, 0.0]] + [[5 * np.cos(deg(a)), 5 * np.sin(deg(a))] for a in (40, 135, 260, 285)])
    # the zero query: the zero candidate (0 < 1); 40°, 135°: the candidate 40° / 45° away
    # (‖u − v‖² = 2 − 2 cos < 1); 260°, 285°: every unit candidate is more than 60° away
    # (2 − 2 cos > 1), so the zero candidate is the nearest.
    want = [1, 0, 2, 1, 1]
    assert nearest_indices(Q, C, "cosine").tolist() == want
    assert pair_by_similarity(C, Q, "cosine")[:, 0].tolist() == want
    assert nearest_indices(Q[::-1], C, "cosine").tolist() == want[::-1]
    from sklearn.neighbors import NearestNeighbors
    sk = NearestNeighbors(n_neighbors=1, metric="cosine", algorithm="brute").fit(C)
    assert sk.kneighbors(Q, return_distance=False)[:, 0].tolist() == [0, 0, 2, 1, 0]  # it differs at 0° and 285°


def test_k_nearest_draws_from_exactly_the_k_nearest_one_integer_per_query():
    """k = 64 of 300 candidates, 1,024 copies of each of five queries (three chunks): each
    query's picks are exactly its 64 nearest (a correct draw misses one of them with
    probability 64 · (63/64)^1024 ≈ 7e-6), and the Generator advances by one
    ``integers(0, k)`` draw per chunk of queries, the stream a caller's later draws continue
    from. (This NumPy's SIMD argpartition sorts its last partition fully, so a wrong ``kth``
    shows only for some rows; queries 2 and 14 of this seed are such rows, found at k = 64.)"""
    r = np.random.default_rng(3)
    C, q = r.normal(size=(300, 2)), r.normal(size=(64, 2))[[0, 1, 2, 3, 14]]
    copies = 1024
    Q = np.repeat(q, copies, axis=0)
    k = 64
    near = np.argsort(cdist(q, C, "sqeuclidean"), axis=1)[:, :k]  # continuous points: no ties
    rng = np.random.default_rng(11)
    picks = assign_nearest(Q, C, k_nearest=k, rng=rng)
    for i in range(len(q)):
        assert set(picks[i * copies:(i + 1) * copies].tolist()) == set(near[i].tolist()), i
    ref = np.random.default_rng(11)
    for s in range(0, len(Q), _CHUNK):
        ref.integers(0, k, size=min(_CHUNK, len(Q) - s))
    assert rng.bit_generator.state == ref.bit_generator.state
    # the plain nearest (k = 1, no draw) past two chunks
    Q2 = r.normal(size=(2 * _CHUNK + 10, 2))
    np.testing.assert_array_equal(assign_nearest(Q2, C), cdist(Q2, C, "sqeuclidean").argmin(axis=1))


@pytest.mark.skipif(np.finfo(np.longdouble).eps == np.finfo(np.float64).eps, reason="long double is double here")
def test_mahalanobis_converts_long_double_rows_to_float64():
    """np.linalg has no long double (its Cholesky refuses float128): the covariance is
    estimated from the pool converted to float64 and the rows are mapped in float64, so
    long double rows give the float64 rows' map and the float64 look-up."""
    rng = np.random.default_rng(9)
    Q = rng.normal(size=(30, 3)) * np.array([1.0, 4.0, 0.3])
    C = rng.normal(size=(20, 3)) * np.array([1.0, 4.0, 0.3])
    Ql, Cl = Q.astype(np.longdouble), C.astype(np.longdouble)
    pooled = np.vstack([Q, C])
    cov = np.cov(pooled, rowvar=False)
    cov += MAHALANOBIS_RIDGE * np.mean(np.diag(cov)) * np.eye(3)
    ref = cdist(Q, C, "mahalanobis", VI=np.linalg.inv(cov))
    f = metric_transform("mahalanobis", np.vstack([Ql, Cl]))
    fq, fc = f(Ql), f(Cl)
    assert fq.dtype == fc.dtype == np.float64
    np.testing.assert_allclose(cdist(fq, fc), ref, rtol=1e-10)
    np.testing.assert_array_equal(nearest_indices(Ql, Cl, "mahalanobis"), ref.argmin(axis=1))
    np.testing.assert_array_equal(pair_by_similarity(Cl, Ql, "mahalanobis")[:, 0], ref.argmin(axis=1))


def test_unique_assignment_stays_balanced_when_squared_distances_overflow():
    """Queries scaled by 1e157: ‖q‖² overflows, so every distance of such a query is inf and
    all candidates tie. The docstring's balance (each candidate ⌊n/m⌋ or ⌈n/m⌉ times) must
    hold all the same: a rebuilt top-k list holds free candidates only. (Masking the taken
    candidates as inf let them tie with the free ones at inf and be assigned again: counts
    from 1 to 4 on the first draw, 0 to 5 and 0 to 8 on the next ones.)"""
    rng = np.random.default_rng(0)
    for _ in range(3):
        C = rng.normal(size=(100, 2))
        Q = rng.normal(size=(250, 2)) * 0.1
        Q[rng.random(250) < 0.3] *= 1e157
        with np.errstate(over="ignore"):  # the overflow is the point
            assert np.isinf((Q * Q).sum(axis=1)).sum() > 50
            counts = np.bincount(assign_nearest(Q, C, replace=False), minlength=100)
        assert counts.min() == 2 and counts.max() == 3, (counts.min(), counts.max())


def test_top_k_of_a_query_at_infinite_distance_is_the_free_candidates_in_index_order():
    """Every distance of the query is inf: sorted by (distance, index), its nearest free
    candidates are the free ones in index order, never a taken one."""
    from gym_transfer.mapping.similarity import _top_k

    C = np.arange(12.0).reshape(6, 2)
    Q = np.array([[1e157, 1e157], [-3e160, 2.0]])
    free = np.array([0, 1, 0, 1, 1, 0], bool)
    for k, want in ((1, [1]), (2, [1, 3]), (3, [1, 3, 4]), (64, [1, 3, 4])):
        with np.errstate(over="ignore"):
            idx, dist = _top_k(Q, C, (C * C).sum(1), free, k)
        assert idx.dtype == np.int64 and dist.dtype == np.float64
        assert idx.tolist() == [want, want], k
        np.testing.assert_array_equal(dist, np.inf)


def test_top_k_past_argpartitions_full_sort_size_of_free_columns():
    """_top_k searches the free columns only, so their number is the size argpartition sees:
    300 free of 420 (this NumPy's SIMD argpartition sorts rows of up to 256 fully, where a
    wrong ``kth`` would not show). Against a brute-force sort of the free candidates."""
    from gym_transfer.mapping.similarity import _sq_dists, _top_k

    rng = np.random.default_rng(8)
    Q, C = rng.normal(size=(9, 2)), rng.normal(size=(420, 2))
    free = np.zeros(420, bool)
    free[rng.choice(420, size=300, replace=False)] = True
    c_sq = (C * C).sum(1)
    D = _sq_dists(Q, C, c_sq)
    cols = np.flatnonzero(free)
    for k in (1, 2, 3, 64, 299):
        want = cols[np.argsort(D[:, cols], axis=1, kind="stable")[:, :k]]  # continuous points: no ties
        idx, dist = _top_k(Q, C, c_sq, free, k)
        np.testing.assert_array_equal(idx, want)
        np.testing.assert_array_equal(dist, np.take_along_axis(D, want, axis=1))
