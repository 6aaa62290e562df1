"""SparseGP: FITC likelihood against a dense computation, exact-GP limit, accuracy."""

import numpy as np
import pytest
import torch
from scipy.stats import multivariate_normal
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from gym_transfer.mapping.spgp import SparseGP, _fitc_parts, fitc_nlml


def _rbf_np(A, B, ls, sf2):
    d = (A[:, None, :] - B[None, :, :]) / ls
    return sf2 * np.exp(-0.5 * (d**2).sum(-1))


def test_fitc_nlml_equals_dense_gaussian():
    rng = np.random.default_rng(0)
    X, y = rng.standard_normal((30, 2)), rng.standard_normal(30)
    Xbar, ls, sf2, sn2 = rng.standard_normal((6, 2)), np.array([0.7, 1.3]), 1.5, 0.2
    Knn, Knm, Kmm = _rbf_np(X, X, ls, sf2), _rbf_np(X, Xbar, ls, sf2), _rbf_np(Xbar, Xbar, ls, sf2)
    Q = Knm @ np.linalg.solve(Kmm, Knm.T)
    cov = Q + np.diag(np.diag(Knn - Q)) + sn2 * np.eye(30)
    dense = -multivariate_normal(np.zeros(30), cov).logpdf(y)
    assert fitc_nlml(X, y, Xbar, ls, sf2, sn2, jitter=0.0) == pytest.approx(dense, rel=1e-9)


def test_pseudo_inputs_at_training_points_match_exact_gp():
    rng = np.random.default_rng(1)
    X = rng.uniform(-3, 3, (25, 1))
    y = np.sin(X[:, 0]) + 0.1 * rng.standard_normal(25)
    gp = SparseGP(n_pseudo_inputs=25, max_iter=0, random_state=0).fit(X, y)
    # With M = N the random subset is a permutation of X: FITC is the exact GP.
    assert np.allclose(np.sort(gp.pseudo_inputs_[0, :, 0]), np.sort(X[:, 0]))
    ls, sf2, sn2 = gp.lengthscales_[0, 0], gp.signal_variance_[0], gp.noise_variance_[0]
    kernel = ConstantKernel(sf2, "fixed") * RBF(ls, "fixed") + WhiteKernel(sn2, "fixed")
    ys = (y - y.mean()) / y.std()
    exact = GaussianProcessRegressor(kernel, optimizer=None, alpha=1e-12).fit(X, ys)
    Xs = np.linspace(-3, 3, 40)[:, None]
    m_exact, s_exact = exact.predict(Xs, return_std=True)
    m, s = gp.predict(Xs, return_std=True)
    np.testing.assert_allclose((m - y.mean()) / y.std(), m_exact, atol=1e-4)
    np.testing.assert_allclose(s / y.std(), s_exact, atol=1e-4)


def test_noisy_1d_close_to_exact_gp():
    rng = np.random.default_rng(2)
    f = lambda x: np.sin(3 * x) + 0.5 * x  # noqa: E731
    X = rng.uniform(-2, 2, (300, 1))
    y = f(X[:, 0]) + 0.2 * rng.standard_normal(300)
    Xt = np.linspace(-2, 2, 200)[:, None]
    gp = SparseGP(n_pseudo_inputs=15, max_iter=100, random_state=0).fit(X, y)
    kernel = ConstantKernel() * RBF() + WhiteKernel()
    ref = GaussianProcessRegressor(kernel, random_state=0).fit(X, y)
    err = np.sqrt(np.mean((gp.predict(Xt) - f(Xt[:, 0])) ** 2))
    err_ref = np.sqrt(np.mean((ref.predict(Xt) - f(Xt[:, 0])) ** 2))
    assert err < 1.3 * err_ref + 0.02
    assert err < 0.1  # and far below the noise level 0.2


def test_gradients_finite_and_multi_output_shapes():
    rng = np.random.default_rng(3)
    X = torch.tensor(rng.standard_normal((40, 3)))
    Y = torch.tensor(rng.standard_normal((2, 40, 1)))
    Xbar = torch.tensor(rng.standard_normal((2, 8, 3)), requires_grad=True)
    logls = torch.zeros(2, 3, dtype=torch.float64, requires_grad=True)
    lsf = torch.zeros(2, dtype=torch.float64, requires_grad=True)
    lsn = torch.full((2,), -2.0, dtype=torch.float64, requires_grad=True)
    val, _ = _fitc_parts(X, Y, Xbar, logls.exp(), lsf.exp(), lsn.exp(), 1e-6)
    val.backward()
    for p in (Xbar, logls, lsf, lsn):
        assert p.grad is not None and torch.isfinite(p.grad).all()
    Ynp = rng.standard_normal((40, 3))
    for mode in ("shared", "independent"):
        gp = SparseGP(n_pseudo_inputs=8, max_iter=5, multi_output=mode, random_state=0)
        with pytest.warns(Warning, match="max_iter"):
            gp.fit(X.numpy(), Ynp)
        m, s = gp.predict(X.numpy()[:4], return_std=True)
        assert m.shape == s.shape == (4, 3) and np.all(s > 0)


def test_jitter_grows_only_when_needed():
    from gym_transfer.mapping.spgp import _cholesky_jitter

    one = torch.ones(1, dtype=torch.float64)
    bad = torch.tensor([[[1.0, 1.0], [1.0, 1.0]]], dtype=torch.float64) - 2e-4 * torch.eye(2)
    _, jitter = _cholesky_jitter(bad, one, 1e-6)
    assert jitter == pytest.approx(1e-3)  # 1e-6, 1e-5, 1e-4 fail; 1e-3 is the first that works
    good = torch.eye(2, dtype=torch.float64)[None]
    assert _cholesky_jitter(good, one, 1e-6)[1] == 1e-6  # no failure, no growth


def test_spgp_errors():
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().predict(np.zeros((1, 1)))
    with pytest.raises(ValueError, match="multi_output"):
        SparseGP(multi_output="x").fit(np.zeros((3, 1)), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        SparseGP().fit(np.array([[np.nan], [1.0]]), np.zeros(2))
    gp = SparseGP(n_pseudo_inputs=2, max_iter=0).fit(np.arange(4.0)[:, None], np.arange(4.0))
    with pytest.raises(ValueError, match="width 1"):
        gp.predict(np.zeros((2, 3)))
