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


# --------------------------- the unoptimised fit against Snelson's formulas (issue 15)
def _fitc_reference(X, y, Z, ls, sf2, sn2, Xs, jitter=1e-6):
    """Snelson & Ghahramani's FITC predictive mean and variance (of a new noisy y), dense."""
    def k(A, B):
        d = ((A[:, None, :] - B[None, :, :]) / ls) ** 2
        return sf2 * np.exp(-0.5 * d.sum(-1))

    Kmm = k(Z, Z) + jitter * sf2 * np.eye(len(Z))
    Knm, Ksm = k(X, Z), k(Xs, Z)
    Qnn_diag = np.einsum("nm,mk,nk->n", Knm, np.linalg.inv(Kmm), Knm)
    lam = sf2 - Qnn_diag + sn2
    S = np.linalg.inv(Kmm + Knm.T @ (Knm / lam[:, None]))
    mean = Ksm @ S @ (Knm.T @ (y / lam[:, None]))
    Qss = np.einsum("nm,mk,nk->n", Ksm, np.linalg.inv(Kmm), Ksm)
    var = sf2 - Qss + np.einsum("nm,mk,nk->n", Ksm, S, Ksm) + sn2
    return mean, var


@pytest.mark.parametrize("multi_output", ["shared", "independent"])
def test_max_iter_0_is_snelsons_initialisation_and_predicts_by_fitc(multi_output):
    """max_iter=0 keeps the initial hyperparameters (a random subset of the inputs as
    pseudo-inputs, ℓ = half the range, a constant input dimension ℓ = 1, σ_f² = 1,
    σ_n² = 0.25 + 1e-8), so predict can be checked against dense FITC formulas written
    here: mean, std, un-standardisation, the per-output groups of "independent"."""
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-2, 2, 40), rng.uniform(0, 10, 40), np.full(40, 7.0)])
    Y = np.column_stack([np.sin(X[:, 0]) * 3 + 5, X[:, 1] ** 0.5 - 2])
    gp = SparseGP(n_pseudo_inputs=6, max_iter=0, multi_output=multi_output, random_state=11).fit(X, Y)
    assert gp.n_iter_ == 0 and gp.converged_
    draw = np.random.default_rng(11)
    P = 1 if multi_output == "shared" else 2
    idx = np.stack([draw.choice(40, size=6, replace=False) for _ in range(P)])
    np.testing.assert_array_equal(gp.pseudo_inputs_, X[idx])
    span = X.max(0) - X.min(0)
    np.testing.assert_allclose(gp.lengthscales_, np.tile([span[0] / 2, span[1] / 2, 1.0], (P, 1)), rtol=1e-12)
    np.testing.assert_allclose(gp.signal_variance_, np.ones(P), rtol=1e-12)
    np.testing.assert_allclose(gp.noise_variance_, np.full(P, 0.25 + 1e-8), rtol=1e-12)
    np.testing.assert_allclose(gp.y_mean_, Y.mean(0), rtol=1e-12)
    np.testing.assert_allclose(gp.y_scale_, Y.std(0), rtol=1e-12)
    Xs = np.column_stack([rng.uniform(-2.5, 2.5, 9), rng.uniform(-1, 11, 9), np.full(9, 7.0)])
    Ys = (Y - Y.mean(0)) / Y.std(0)
    mean, std = gp.predict(Xs, return_std=True)
    for j in range(2):
        g = 0 if P == 1 else j
        m_ref, v_ref = _fitc_reference(X, Ys[:, [j]], X[idx[g]], gp.lengthscales_[g], 1.0, 0.25 + 1e-8, Xs)
        np.testing.assert_allclose(mean[:, j], m_ref[:, 0] * Y.std(0)[j] + Y.mean(0)[j], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(std[:, j], np.sqrt(v_ref) * Y.std(0)[j], rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(gp.predict(Xs), mean)
    # a 1-D target gives 1-D outputs, the same numbers as its 2-D column
    one = SparseGP(n_pseudo_inputs=6, max_iter=0, multi_output=multi_output, random_state=11).fit(X, Y[:, 0])
    m1, s1 = one.predict(Xs, return_std=True)
    assert m1.shape == s1.shape == (9,)
    two = SparseGP(n_pseudo_inputs=6, max_iter=0, random_state=11).fit(X, Y[:, :1])
    np.testing.assert_allclose(m1, two.predict(Xs)[:, 0], rtol=1e-12)


def test_more_pseudo_inputs_than_samples_and_a_constant_target():
    X = np.linspace(0, 1, 5)[:, None]
    gp = SparseGP(n_pseudo_inputs=50, max_iter=0, random_state=0).fit(X, np.full(5, 2.0))
    assert gp.pseudo_inputs_.shape == (1, 5, 1)  # M = min(M, N)
    assert gp.y_scale_.tolist() == [1.0]  # a constant target is not divided by 0
    np.testing.assert_allclose(gp.predict(np.array([[0.5], [3.0]])), 2.0, atol=1e-12)


# ------------------------------------- session 4 (mutation testing of spgp.py)
import re  # noqa: E402
import warnings  # noqa: E402

from gym_transfer.exceptions import ConvergenceWarning, NotFittedError  # noqa: E402


def _exact(text):
    return "^" + re.escape(text) + "$"


@pytest.mark.parametrize(("make", "exc", "message"), [
    (lambda: SparseGP().predict(np.zeros((1, 1))), NotFittedError,
     "This SparseGP instance is not fitted yet. Call 'fit' first."),
    (lambda: SparseGP(multi_output="x").fit(np.zeros((3, 1)), np.zeros(3)), ValueError,
     "The 'multi_output' parameter of SparseGP must be one of 'shared', 'independent'. Got 'x' instead."),
    (lambda: SparseGP(n_pseudo_inputs=0).fit(np.zeros((3, 1)), np.zeros(3)), ValueError,
     "The 'n_pseudo_inputs' parameter of SparseGP must be an int >= 1. Got 0 instead."),
    (lambda: SparseGP(max_iter=-1).fit(np.zeros((3, 1)), np.zeros(3)), ValueError,
     "The 'max_iter' parameter of SparseGP must be an int >= 0. Got -1 instead."),
    (lambda: SparseGP().fit(np.zeros(3), np.zeros(3)), ValueError,
     "The 'X' parameter of SparseGP must be a 2-D array. Got 'an array of shape (3,)' instead."),
    (lambda: SparseGP().fit(np.zeros((3, 1)), np.zeros((3, 1, 1))), ValueError,
     "The 'Y' parameter of SparseGP must be of shape (3,) or (3, k). Got 'shape (3, 1, 1)' instead."),
    (lambda: SparseGP().fit(np.zeros((3, 1)), np.zeros((4, 2))), ValueError,
     "The 'Y' parameter of SparseGP must be of shape (3,) or (3, k). Got 'shape (4, 2)' instead."),
    (lambda: SparseGP().fit(np.zeros((3, 1)), np.zeros(4)), ValueError,
     "The 'Y' parameter of SparseGP must be of shape (3,) or (3, k). Got 'shape (4,)' instead."),
    (lambda: SparseGP().fit(np.zeros((1, 3)), np.zeros(1)), ValueError,
     "The 'X' parameter of SparseGP must be at least 2 samples. Got '1 samples' instead."),
    (lambda: SparseGP(random_state="a").fit(np.zeros((3, 1)), np.zeros(3)), TypeError,
     "The 'random_state' parameter of SparseGP must be None, a non-negative int or a numpy Generator. Got 'a' "
     "instead."),
    (lambda: SparseGP().fit(np.zeros((2, 1)), np.array([np.inf, 1.0])), ValueError,
     "The 'Y' parameter of SparseGP must be finite (no NaN or inf). Got '1 non-finite values' instead."),
    (lambda: SparseGP(n_pseudo_inputs=2, max_iter=0).fit(np.arange(4.0)[:, None], np.arange(4.0)).predict(
        np.zeros((2, 3))), ValueError,
     "The 'X' parameter of SparseGP.predict must be of width 1 as in fit. Got 'width 3' instead."),
    (lambda: SparseGP(n_pseudo_inputs=2, max_iter=0).fit(np.arange(4.0)[:, None], np.arange(4.0)).predict(
        np.array([[np.nan]])), ValueError,
     "The 'X' parameter of SparseGP.predict must be finite (no NaN or inf). Got '1 non-finite values' instead."),
])
def test_spgp_errors_are_exact(make, exc, message):
    with pytest.raises(exc, match=_exact(message)):
        make()


def test_convergence_is_reported_and_warned_exactly():
    X = np.linspace(0, 1, 20)[:, None]
    y = np.sin(6 * X[:, 0])
    with pytest.warns(ConvergenceWarning) as rec:
        capped = SparseGP(n_pseudo_inputs=3, max_iter=2, tol=1e-9, random_state=0).fit(X, y)
    assert [str(w.message) for w in rec] == [
        "SparseGP stopped after max_iter=2 L-BFGS iterations before the FITC likelihood converged (tol=1e-09); "
        "increase max_iter for a tighter fit."]
    assert (capped.n_iter_, capped.converged_) == (2, False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        done = SparseGP(n_pseudo_inputs=3, max_iter=500, tol=1e-3, random_state=0).fit(X, y)
    assert done.converged_ is True and 0 < done.n_iter_ < 500
    # the same fit with the iterations capped just below what it needed stops unconverged
    with pytest.warns(ConvergenceWarning):
        short = SparseGP(n_pseudo_inputs=3, max_iter=done.n_iter_ - 1, tol=1e-3, random_state=0).fit(X, y)
    assert (short.n_iter_, short.converged_) == (done.n_iter_ - 1, False)
    # the objective is the NLML of the final parameters, summed over outputs, in standardised units
    ys = (y - y.mean()) / y.std()
    ref = fitc_nlml(X, ys, done.pseudo_inputs_[0], done.lengthscales_[0], done.signal_variance_[0],
                    done.noise_variance_[0], jitter=done.jitter_)
    assert done.nlml_ == pytest.approx(ref, rel=1e-10)


def test_lbfgs_gets_the_documented_settings(monkeypatch):
    seen = {}
    real = torch.optim.LBFGS

    def spy(params, **kwargs):
        seen.update(kwargs)
        return real(params, **kwargs)

    monkeypatch.setattr(torch.optim, "LBFGS", spy)
    X = np.linspace(0, 1, 12)[:, None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        SparseGP(n_pseudo_inputs=3, max_iter=7, tol=3e-5, random_state=0).fit(X, X[:, 0] ** 2)
    # max_iter and tol are the user's; the evaluation cap and the rest are the module's choices
    assert seen == {"lr": 1.0, "max_iter": 7, "max_eval": 11, "tolerance_grad": 1e-7, "tolerance_change": 3e-5,
                    "history_size": 20, "line_search_fn": "strong_wolfe"}


@pytest.mark.parametrize(("multi_output", "y_cols"), [("shared", 2), ("independent", 2), ("shared", 0)])
def test_state_round_trip_predicts_the_same(multi_output, y_cols):
    """_get_state / _from_state (what InterTaskMapping.save/load store): the rebuilt
    SPGP has the same attributes and predicts the same mean and std, at random points."""
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (30, 2))
    Y = np.column_stack([np.sin(3 * X[:, 0]) + 4, X[:, 1] * 10])
    Y = Y[:, 0] if y_cols == 0 else Y
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp = SparseGP(n_pseudo_inputs=5, max_iter=3, multi_output=multi_output, tol=1e-4, random_state=1).fit(X, Y)
    meta, arrays = gp._get_state()
    back = SparseGP._from_state(meta, arrays)
    assert back.get_params() == {**gp.get_params(), "random_state": None}
    assert (back.n_iter_, back.converged_, back.jitter_) == (gp.n_iter_, gp.converged_, gp.jitter_)
    for name in ("pseudo_inputs_", "lengthscales_", "signal_variance_", "noise_variance_", "X_train_", "Y_train_",
                 "y_mean_", "y_scale_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(gp, name), err_msg=name)
    assert back.nlml_ == gp.nlml_
    Xs = rng.uniform(-1.5, 1.5, (8, 2))
    m, s = gp.predict(Xs, return_std=True)
    mb, sb = back.predict(Xs, return_std=True)
    assert mb.shape == m.shape == ((8,) if y_cols == 0 else (8, 2))
    np.testing.assert_array_equal(mb, m)
    np.testing.assert_array_equal(sb, s)


@pytest.mark.parametrize(("verbose", "n_outputs"), [(0, 1), (1, 1), (1, 2)])
def test_verbose_shows_the_lbfgs_bar_to_the_iteration_count(verbose, n_outputs, monkeypatch):
    import gym_transfer.mapping.spgp as spgp_module

    bars = []

    class Bar:
        def __init__(self, **kwargs):
            self.kwargs, self.n, self.postfix, self.closed = kwargs, 0, None, False
            bars.append(self)

        def update(self, k):
            self.n += k

        def set_postfix_str(self, text, refresh=True):
            self.postfix = text

        def close(self):
            self.closed = True

    monkeypatch.setattr(spgp_module, "tqdm", Bar)
    X = np.linspace(0, 1, 12)[:, None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        Y = np.column_stack([np.sin(5 * X[:, 0]), X[:, 0]])[:, :n_outputs]
        gp = SparseGP(n_pseudo_inputs=3, max_iter=4, random_state=0, verbose=verbose).fit(X, Y)
    [bar] = bars
    assert bar.kwargs == {"total": 4, "desc": "SPGP (L-BFGS)", "disable": verbose == 0, "leave": False}
    assert bar.n == gp.n_iter_ and 0 < gp.n_iter_ <= 4 and bar.closed
    # the last evaluated objective, per point (NLML / (N · outputs)), to 4 significant digits
    value = float(bar.postfix.removeprefix("NLML/point "))
    per_point = gp.nlml_ / (12 * n_outputs)
    assert bar.postfix == f"NLML/point {value:.4g}" and abs(value - per_point) < 0.05 * abs(per_point)


def test_jitter_is_relative_to_the_scale_and_capped():
    from gym_transfer.mapping.spgp import _cholesky_jitter

    bad = torch.tensor([[[1.0, 1.0], [1.0, 1.0]]], dtype=torch.float64) - 0.015 * torch.eye(2)
    one = torch.ones(1, dtype=torch.float64)
    assert _cholesky_jitter(bad, one, 1e-6)[1] == pytest.approx(1e-1)  # 0.01 · 1 < 0.015 < 0.1 · 1
    assert _cholesky_jitter(bad, 2 * one, 1e-6)[1] == pytest.approx(1e-2)  # 0.01 · 2 > 0.015
    hopeless = torch.tensor([[[1.0, 1.0], [1.0, 1.0]]], dtype=torch.float64) - 0.5 * torch.eye(2)
    with pytest.raises(np.linalg.LinAlgError, match=_exact(
            "SparseGP: K_MM is not positive definite even with jitter 0.1; the pseudo-inputs have collapsed "
            "(try fewer n_pseudo_inputs).")):
        _cholesky_jitter(hopeless, one, 1e-6)
    # a failure at the first leading minor (cholesky_ex's info = 1) is a failure too
    first = torch.tensor([[[-0.5, 0.0], [0.0, 1.0]]], dtype=torch.float64)
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite even with jitter 0.1"):
        _cholesky_jitter(first, one, 1e-6)


def test_fitc_nlml_adds_no_jitter_by_default():
    # (mutmut: the default jitter 0.0 -> 1.0 survived: the dense test passed jitter=0.0)
    rng = np.random.default_rng(0)
    X, y = rng.standard_normal((30, 2)), rng.standard_normal(30)
    Xbar, ls = rng.standard_normal((6, 2)), np.array([0.7, 1.3])
    assert fitc_nlml(X, y, Xbar, ls, 1.5, 0.2) == fitc_nlml(X, y, Xbar, ls, 1.5, 0.2, jitter=0.0)
    assert fitc_nlml(X, y, Xbar, ls, 1.5, 0.2) != fitc_nlml(X, y, Xbar, ls, 1.5, 0.2, jitter=1e-3)


def test_predict_refuses_a_1d_input_exactly():
    gp = SparseGP(n_pseudo_inputs=2, max_iter=0).fit(np.arange(4.0)[:, None], np.arange(4.0))
    with pytest.raises(ValueError, match=_exact(
            "The 'X' parameter of SparseGP.predict must be a 2-D array. Got 'an array of shape (2,)' instead.")):
        gp.predict(np.zeros(2))


def test_state_round_trip_keeps_convergence_and_the_device():
    # (mutmut: `converged` saved or restored as False, the device not given to the rebuilt
    # SPGP, and device_ None survived: the round trip was of an unconverged fit on "cpu")
    X = np.linspace(0, 1, 20)[:, None]
    gp = SparseGP(n_pseudo_inputs=3, max_iter=500, tol=1e-3, random_state=0).fit(X, np.sin(6 * X[:, 0]))
    assert gp.converged_ is True
    back = SparseGP._from_state(*gp._get_state())
    assert back.converged_ is True and back.n_iter_ == gp.n_iter_
    other = SparseGP._from_state(*gp._get_state(), device="cpu:0")
    assert other.device == "cpu:0" and other.device_ == torch.device("cpu:0")
    np.testing.assert_array_equal(other.predict(X), gp.predict(X))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_state_round_trip_onto_cuda():
    # the tensors of the rebuilt SPGP are on its device (on a CPU-only machine every
    # device=None reads as the CPU, so only this test tells them apart)
    X = np.linspace(0, 1, 20)[:, None]
    gp = SparseGP(n_pseudo_inputs=3, max_iter=0, random_state=0).fit(X, np.sin(6 * X[:, 0]))
    back = SparseGP._from_state(*gp._get_state(), device="cuda")
    assert back._X.device.type == back._Y.device.type == "cuda"
    assert {p.device.type for p in back._params.values()} == {"cuda"}
    np.testing.assert_allclose(back.predict(X), gp.predict(X), rtol=1e-10)


@pytest.mark.parametrize("multi_output", ["shared", "independent"])
def test_far_from_the_data_predict_is_the_prior_with_the_fitted_noise(multi_output):
    # (mutmut: predict's noise floor `+ 1e-8` -> `- 1e-8` survived: the reference test's
    # rtol=1e-6 cannot see it.) Far from every pseudo-input K_*M = 0, so the predictive
    # mean is the training mean and the variance sf² + noise_variance_ — the noise
    # fit reports, floor included — in the outputs' units, to rounding.
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (25, 2))
    Y = np.column_stack([np.sin(3 * X[:, 0]) + 2, 5 * X[:, 1]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gp = SparseGP(n_pseudo_inputs=4, max_iter=3, multi_output=multi_output, random_state=0).fit(X, Y)
    mean, std = gp.predict(np.array([[1e3, -1e3]]), return_std=True)
    np.testing.assert_allclose(mean[0], Y.mean(0), rtol=1e-13)
    expected = np.sqrt(gp.signal_variance_ + gp.noise_variance_) * Y.std(0)  # P = 1 broadcasts to both
    np.testing.assert_allclose(std[0], expected, rtol=1e-13)


def test_initialisation_edges_two_samples_short_spans_constant_columns():
    # (mutmut: `N < 2` -> `<= 2` / `< 3`, the span threshold 1e-12 -> 1.000000000001, the
    # output-std check over all columns at once, and device_ None survived)
    X = np.array([[0.0, 0.1, 3.0], [0.5, 0.3, 3.0]])  # spans 0.5, 0.2, 0
    Y = np.array([[1.0, 7.0], [2.0, 7.0]])  # the second output constant
    gp = SparseGP(n_pseudo_inputs=2, max_iter=0, random_state=0).fit(X, Y)  # two samples are enough
    np.testing.assert_allclose(gp.lengthscales_, [[0.25, 0.1, 1.0]], rtol=1e-12)  # half the span; 1 if none
    np.testing.assert_array_equal(gp.y_scale_, [0.5, 1.0])  # a constant column is not divided by 0
    assert gp.device_ == torch.device("cpu")
    np.testing.assert_allclose(gp.predict(np.array([[1e3, 1e3, 3.0]]))[0], [1.5, 7.0], rtol=1e-12)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_fit_and_predict_on_cuda():
    X = np.linspace(0, 1, 20)[:, None]
    gp = SparseGP(n_pseudo_inputs=3, max_iter=0, random_state=0, device="cuda").fit(X, np.sin(6 * X[:, 0]))
    assert gp._X.device.type == gp._Y.device.type == "cuda"
    assert {p.device.type for p in gp._params.values()} == {"cuda"}
    cpu = SparseGP(n_pseudo_inputs=3, max_iter=0, random_state=0).fit(X, np.sin(6 * X[:, 0]))
    np.testing.assert_allclose(gp.predict(X), cpu.predict(X), rtol=1e-10)


def test_independent_nlml_is_the_sum_of_the_outputs_own():
    # (mutmut: a term of the FITC NLML summed over all groups before the final sum survived:
    # with one group it is the same; with P groups that term is counted P times)
    rng = np.random.default_rng(6)
    X = rng.uniform(-1, 1, (30, 2))
    Y = np.column_stack([np.sin(3 * X[:, 0]), X[:, 1] ** 2, X[:, 0] * X[:, 1]])
    gp = SparseGP(n_pseudo_inputs=5, max_iter=0, multi_output="independent", random_state=2).fit(X, Y)
    Ys = (Y - Y.mean(0)) / Y.std(0)
    parts = [fitc_nlml(X, Ys[:, j], gp.pseudo_inputs_[j], gp.lengthscales_[j], gp.signal_variance_[j],
                       gp.noise_variance_[j], jitter=gp.jitter_) for j in range(3)]
    assert gp.nlml_ == pytest.approx(sum(parts), rel=1e-12)


@pytest.mark.parametrize(("tol", "max_iter", "n_iter", "evals", "cap", "converged"), [
    (1e-3, 9, 7, 14, 14, False),  # stopped by the evaluation cap, two iterations before the iteration cap
    (1e-2, 20, 18, 30, 31, True),  # converged one evaluation short of the cap
])
def test_converged_means_lbfgs_stopped_before_both_of_its_caps(monkeypatch, tol, max_iter, n_iter, evals, cap,
                                                                converged):
    """converged_ is False when L-BFGS ran out of iterations *or* of function evaluations
    (its max_eval); the two fits sit at the evaluation cap and one evaluation below it.
    The evaluations are L-BFGS's own count (state["func_evals"]), not the module's."""
    made = []
    real = torch.optim.LBFGS

    class Recording(real):
        def __init__(self, params, **kwargs):
            super().__init__(params, **kwargs)
            made.append(self)

    monkeypatch.setattr(torch.optim, "LBFGS", Recording)
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (20, 1))
    y = np.sin(4 * X[:, 0]) + 0.1 * rng.normal(size=20)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gp = SparseGP(n_pseudo_inputs=4, max_iter=max_iter, tol=tol, random_state=0).fit(X, y)
    (opt,) = made
    state = opt.state[opt.param_groups[0]["params"][0]]
    assert (gp.n_iter_, state["func_evals"], opt.defaults["max_eval"]) == (n_iter, evals, cap)
    assert n_iter < max_iter and converged is (evals < cap)
    assert gp.converged_ is converged
    assert [w.category for w in caught] == ([] if converged else [ConvergenceWarning])
