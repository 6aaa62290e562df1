"""Sparse coding (Algs. 1-2) and the L1 projection (Alg. 3, Eq. 8)."""

import math

import numpy as np
import pytest

from gym_transfer.mapping.projection import sparse_project
from gym_transfer.mapping.sparse_coding import (
    _duality_gap,
    lasso_cd,
    lasso_kkt_violation,
    learn_dictionary,
    solver_penalties,
)


def _data(n=400, d=5, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, 3)) @ rng.standard_normal((3, d))
    return (X - X.mean(0)) / X.std(0)


def test_penalty_conversion():
    assert solver_penalties(0.2, math.sqrt(0.5), 1.0) == pytest.approx((0.1, 0.1))
    a_code, a_proj = solver_penalties(1.0, 2.0, 4.0)
    assert a_code == pytest.approx(1.0 * 4.0 / 2.0) and a_proj == pytest.approx(1.0 / 4.0)


@pytest.mark.parametrize("c", [1.0, 4.0])
def test_dictionary_reconstructs_sparsely_with_bounded_atoms(c):
    X = _data()
    code = learn_dictionary(X, 9, alpha=0.1, c=c, max_iter=20, rng=np.random.default_rng(0))
    norms2 = (code.atoms**2).sum(1)
    assert np.all(norms2 <= c * (1 + 1e-9))
    rel = np.linalg.norm(code.codes @ code.atoms - X) / np.linalg.norm(X)
    assert rel < 0.15
    assert np.mean(code.codes == 0) > 0.4  # sparse: most activations exactly zero
    # The codes are lasso solutions for the returned atoms (in solver units).
    s = math.sqrt(c)
    assert lasso_kkt_violation(X, code.atoms / s, code.codes * s, 0.1) < 1e-3


def test_overcomplete_second_stage():
    A = learn_dictionary(_data(), 9, 0.1, rng=np.random.default_rng(0)).codes
    code = learn_dictionary(A, 40, 0.1, rng=np.random.default_rng(1))
    assert code.codes.shape == (400, 40) and code.atoms.shape == (40, 9)
    assert np.linalg.norm(code.codes @ code.atoms - A) / np.linalg.norm(A) < 0.2


def test_projection_cd_matches_cvxpy_and_kkt():
    rng = np.random.default_rng(0)
    Z = rng.standard_normal((15, 6))
    Z /= np.linalg.norm(Z, axis=1, keepdims=True)
    X = rng.standard_normal((40, 6))
    alpha = 0.1
    fast, n_bad = sparse_project(X, Z, alpha, solver="cd", max_iter=20000)  # more sweeps; the tolerance is sklearn's
    ref, _ = sparse_project(X, Z, alpha, solver="cvxpy")
    obj = lambda U: 0.5 * ((X - U @ Z) ** 2).sum(1) + alpha * np.abs(U).sum(1)  # noqa: E731
    np.testing.assert_allclose(obj(fast), obj(ref), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(fast, ref, atol=2e-3)
    assert lasso_kkt_violation(X, Z, fast, alpha) < 1e-4  # optimality of Eq. 8
    assert np.mean(fast == 0) > 0.3


def test_projection_bad_solver():
    with pytest.raises(ValueError, match="'solver' parameter"):
        sparse_project(np.zeros((2, 2)), np.eye(2), 0.1, solver="lars")


# -------------------------------------- the inner solver (issue 15, mutation gaps)
def _lasso_problem(seed=0, n=12, k=6, d=4):
    rng = np.random.default_rng(seed)
    D = rng.normal(size=(k, d))
    D[2] = 0.0  # a zero atom: its code must stay 0
    return rng.normal(size=(n, d)), D


def _cvx(X, D, alpha):
    cp = pytest.importorskip("cvxpy")
    out = []
    for x in X:
        u = cp.Variable(D.shape[0])
        cp.Problem(cp.Minimize(0.5 * cp.sum_squares(x - D.T @ u) + alpha * cp.norm1(u))).solve(solver=cp.CLARABEL)
        out.append(u.value)
    return np.array(out)


def test_duality_gap_is_primal_minus_a_feasible_dual():
    X, D = _lasso_problem()
    alpha = 0.3
    U = np.random.default_rng(1).normal(size=(12, 6)) * 0.2
    R = X - U @ D
    # the dual point: the residual scaled into {ν : ‖Dν‖_∞ ≤ α}
    s = np.minimum(1.0, alpha / np.abs(R @ D.T).max(axis=1))
    nu = R * s[:, None]
    assert np.all(np.abs(nu @ D.T).max(axis=1) <= alpha + 1e-12)
    primal = 0.5 * (R**2).sum(1) + alpha * np.abs(U).sum(1)
    dual = X @ nu.T
    dual = np.diag(dual) - 0.5 * (nu**2).sum(1)
    np.testing.assert_allclose(_duality_gap(X, D, U, alpha), primal - dual, rtol=1e-12, atol=1e-12)
    assert np.all(_duality_gap(X, D, U, alpha) > 0)
    np.testing.assert_allclose(_duality_gap(X, D, _cvx(X, D, alpha), alpha), 0.0, atol=1e-6)  # 0 at the optimum
    # α above every |⟨x, d_j⟩|: u = 0 is optimal, and its gap is exactly 0 (the residual
    # itself is dual feasible, not scaled up)
    big = 1.01 * np.abs(X @ D.T).max()
    np.testing.assert_allclose(_duality_gap(X, D, np.zeros((12, 6)), big), 0.0, atol=1e-12)


@pytest.mark.parametrize("init", [False, True])
def test_lasso_cd_reaches_the_optimum_and_its_tolerance(init):
    X, D = _lasso_problem(seed=2)
    alpha, tol = 0.25, 1e-10
    ref = _cvx(X, D, alpha)
    # (a start off the optimum; not on the zero atom, whose code lasso_cd never moves —
    # a non-zero initial code there would stay, and the gap never close)
    start = np.where(np.arange(6) == 2, 0.0, ref + 0.1) if init else None
    U, n_iter, converged = lasso_cd(X, D, alpha, init=start, max_iter=5000, tol=tol, check_every=1)
    assert converged and 1 <= n_iter < 5000
    thresh = tol * 0.5 * (X**2).sum(1).mean()
    assert np.all(_duality_gap(X, D, U, alpha) <= thresh)  # every sample, not only on average
    np.testing.assert_allclose(U, ref, atol=1e-4)
    assert np.all(U[:, 2] == 0.0) and (U == 0).sum() > 12  # sparse, and the zero atom untouched
    if init:
        np.testing.assert_array_equal(start, np.where(np.arange(6) == 2, 0.0, ref + 0.1))  # init not modified
    capped, n_iter, converged = lasso_cd(X, D, alpha, max_iter=1, tol=tol, check_every=1)
    assert n_iter == 1 and not converged and np.any(_duality_gap(X, D, capped, alpha) > thresh)
    # a looser tolerance stops earlier, each sample within it
    loose, n_loose, ok = lasso_cd(X, D, alpha, max_iter=5000, tol=1e-3, check_every=1)
    assert ok and n_loose < lasso_cd(X, D, alpha, max_iter=5000, tol=tol, check_every=1)[1]
    assert np.all(_duality_gap(X, D, loose, alpha) <= 1e-3 * 0.5 * (X**2).sum(1).mean())
