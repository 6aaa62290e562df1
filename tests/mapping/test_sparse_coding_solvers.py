"""The lasso solvers of sparse_coding, each against an independent reference (issue 15).

Every solver here minimises ``½‖x − Dᵀu‖² + α‖u‖₁`` per row x. The references are
written out in this file: one cyclic coordinate-descent sweep that recomputes the
residual from scratch (``lasso_cd`` keeps correlations up to date instead), the lasso
optimality conditions entry by entry, the duality gap's formula, and one block
coordinate pass over the atoms written as the exact minimiser of each block.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import sklearn.decomposition
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import Lasso

from gym_transfer.mapping import sparse_coding as sc
from gym_transfer.mapping.sparse_coding import (
    _duality_gap,
    _update_atoms,
    lasso,
    lasso_cd,
    lasso_kkt_violation,
    learn_dictionary,
)


def _problem(seed=2, n=12, k=6, d=4):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, d)), rng.normal(size=(k, d))


def _soft(z, t):
    return np.sign(z) * np.maximum(np.abs(z) - t, 0.0)


def _ref_sweep(X, D, U, alpha):
    """One cyclic sweep j = 0..k-1, each coordinate the exact 1-D lasso minimiser."""
    U = np.array(U, dtype=float)
    for j in range(D.shape[0]):
        dj2 = D[j] @ D[j]
        if dj2 == 0:
            continue
        r = X - U @ D  # the whole residual, recomputed
        U[:, j] = _soft(r @ D[j] + U[:, j] * dj2, alpha) / dj2
    return U


def _gap_threshold(X, tol):
    return tol * max(0.5 * (X**2).sum(1).mean(), 1e-12)


# ------------------------------------------------------------------- _duality_gap
def test_no_atoms_gap_is_zero_and_lasso_cd_returns_empty_codes():
    X = _problem()[0]  # n = 12 samples of d = 4: a (d,)-shaped gap cannot broadcast
    D = np.zeros((0, 4))
    gap = _duality_gap(X, D, np.zeros((12, 0)), 0.3)
    np.testing.assert_array_equal(gap, np.zeros(12))  # nothing to fit: primal = dual = ½‖x‖²
    U, n_iter, ok = lasso_cd(X, D, 0.3, check_every=1)
    assert U.shape == (12, 0) and n_iter == 1 and ok is True


# -------------------------------------------------------------------------- lasso_cd
@pytest.mark.parametrize("sweeps", [1, 2, 3])
def test_lasso_cd_is_cyclic_coordinate_descent_sweep_by_sweep(sweeps):
    X, D = _problem()
    D[2] = 0.0  # a zero atom: skipped
    alpha = 0.25
    start = np.random.default_rng(7).normal(size=(12, 6)) * 0.3
    start[:, 2] = 0.0
    for init in (None, start):
        ref = np.zeros((12, 6)) if init is None else start
        for _ in range(sweeps):
            ref = _ref_sweep(X, D, ref, alpha)
        U, n_iter, ok = lasso_cd(X, D, alpha, init=init, max_iter=sweeps, tol=0.0, check_every=1)
        np.testing.assert_allclose(U, ref, rtol=1e-12, atol=1e-14)
        assert n_iter == sweeps and ok is False  # tol = 0: a gap > 0 never passes


def test_lasso_cd_warm_start_and_integer_init():
    X, D = _problem()
    alpha = 0.25
    opt, _, ok = lasso_cd(X, D, alpha, max_iter=5000, tol=1e-14, check_every=1)
    assert ok
    # started at the optimum, one sweep already meets the tolerance
    U, n_iter, ok = lasso_cd(X, D, alpha, init=opt, max_iter=1, tol=1e-10, check_every=1)
    assert ok is True and n_iter == 1
    np.testing.assert_allclose(U, opt, atol=1e-7)
    # an integer start is a start, not an integer array to write the codes into
    zeros_int = np.zeros((12, 6), dtype=np.int64)
    U_int, n_int, ok_int = lasso_cd(X, D, alpha, init=zeros_int, max_iter=3, tol=0.0, check_every=1)
    U_none, n_none, _ = lasso_cd(X, D, alpha, max_iter=3, tol=0.0, check_every=1)
    assert U_int.dtype == np.float64 and n_int == n_none == 3
    np.testing.assert_array_equal(U_int, U_none)
    assert np.abs(U_none).max() > 0.1 and np.all(zeros_int == 0)


def test_lasso_cd_with_no_sweeps_returns_its_start():
    X, D = _problem()
    start = np.full((12, 6), 0.5)
    U, n_iter, ok = lasso_cd(X, D, 0.25, init=start, max_iter=0)
    assert n_iter == 0 and ok is False
    np.testing.assert_array_equal(U, start)
    assert U is not start


def test_lasso_cd_tolerance_is_relative_to_the_mean_half_squared_norm():
    # Scaling x and α by a power of two scales every iterate exactly and the gaps by its
    # square, so with a threshold tol · mean ½‖x‖² the run is the same, sweep for sweep
    # (0.125: mean ½‖x‖² = 0.037, under 1; 8: 153).
    X, D = _problem()
    U1, n1, ok1 = lasso_cd(X, D, 0.25, max_iter=5000, tol=1e-10, check_every=1)
    assert ok1 and n1 == 158
    for s in (0.125, 8.0):
        Us, ns, oks = lasso_cd(s * X, D, s * 0.25, max_iter=5000, tol=1e-10, check_every=1)
        assert oks and ns == n1
        np.testing.assert_array_equal(Us, s * U1)


def test_lasso_cd_stops_at_the_first_check_that_every_gap_passes():
    X, D = _problem()
    alpha, tol = 0.25, 1e-10
    thresh = _gap_threshold(X, tol)
    U, n, ok = lasso_cd(X, D, alpha, max_iter=5000, tol=tol, check_every=1)
    assert ok and np.all(_duality_gap(X, D, U, alpha) <= thresh)
    early, n_early, ok_early = lasso_cd(X, D, alpha, max_iter=n - 1, tol=tol, check_every=1)
    assert n_early == n - 1 and ok_early is False
    assert _duality_gap(X, D, early, alpha).max() > thresh
    # one sample (none leaves the batch early): converged after 47 sweeps
    x = X[3:4]
    _, n1, ok = lasso_cd(x, D, alpha, max_iter=5000, tol=tol, check_every=1)
    assert ok and n1 == 47
    _, n5, ok = lasso_cd(x, D, alpha, max_iter=5000, tol=tol, check_every=5)
    assert ok and n5 == 50  # checked at multiples of 5 only
    _, n_last, ok = lasso_cd(x, D, alpha, max_iter=47, tol=tol, check_every=54)
    assert ok is True and n_last == 47  # and always at the last sweep


def test_lasso_cd_gap_threshold_is_inclusive():
    # α above every |⟨x, d_j⟩|: u = 0 is optimal and its gap is exactly 0, which meets
    # tol = 0 (≤, not <)
    X, D = _problem()
    big = 1.01 * np.abs(X @ D.T).max()
    U, n_iter, ok = lasso_cd(X, D, big, max_iter=50, tol=0.0, check_every=1)
    assert ok is True and n_iter == 1 and np.all(U == 0)


# ----------------------------------------------------------------- lasso_kkt_violation
def _ref_kkt(X, D, U, alpha):
    worst = 0.0
    for x, u in zip(X, U, strict=True):
        g = D @ (x - D.T @ u)
        for gj, uj in zip(g, u, strict=True):
            v = abs(gj - alpha * np.sign(uj)) if uj != 0 else max(abs(gj) - alpha, 0.0)
            worst = max(worst, v)
    return worst


def test_kkt_violation_is_the_worst_entry_on_and_off_the_support():
    X, D = _problem()
    alpha = 0.25
    rng = np.random.default_rng(3)
    opt, _, _ = lasso_cd(X, D, alpha, max_iter=5000, tol=1e-14, check_every=1)
    on_support = opt.copy()
    on_support[opt != 0] += 0.05 * rng.normal(size=(opt != 0).sum())  # only the support is off
    off_support = np.where(opt == 0, 0.0, opt)
    off_support[:, 0] = 0.0  # atom 0 dropped: the worst violation is off the support
    cases = {
        "optimum": opt,
        "on support": on_support,
        "off support": off_support,
        "all zero": np.zeros((12, 6)),
        "all nonzero": opt + 0.01,
    }
    assert np.all(cases["all nonzero"] != 0)
    values = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0-division warning from the zero entries
        for name, U in cases.items():
            values[name] = lasso_kkt_violation(X, D, U, alpha)
            assert values[name] == pytest.approx(_ref_kkt(X, D, U, alpha), rel=1e-12, abs=1e-15), name
    assert values["optimum"] < 1e-5
    assert values["on support"] > 1e-2 and values["off support"] > 1e-2 and values["all zero"] > 1.0


# ------------------------------------------------------------------------ _update_atoms
def _ref_update_atoms(D, U, X):
    """For each atom in turn, the minimiser of ½‖X − UD‖² over it alone, on the unit ball."""
    D = D.copy()
    for j in range(D.shape[0]):
        a = U[:, j]
        if a @ a <= 1e-12:
            continue
        R_j = X - U @ D + np.outer(a, D[j])  # the residual without atom j
        d = a @ R_j / (a @ a)
        D[j] = d / max(1.0, np.linalg.norm(d))
    return D


def test_update_atoms_is_one_projected_block_coordinate_pass():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(30, 4))
    D = rng.normal(size=(5, 4))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    U = rng.normal(size=(30, 5))
    U[:, 0] = 0.0  # unused first atom: left as it is, and the others still updated
    U[:, 2] *= 0.1  # Σu² < 1: still updated
    U[:, 4] = 0.0
    U[7, 4] = 1e-6  # Σu² = 1e-12 exactly: counted as unused (≤)
    assert (U[:, 4] @ U[:, 4]) == 1e-12 and 0.01 < U[:, 2] @ U[:, 2] < 1.0
    D_in = D.copy()
    out = _update_atoms(D, U, X)
    np.testing.assert_array_equal(D, D_in)  # the input is not modified
    np.testing.assert_allclose(out, _ref_update_atoms(D, U, X), rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(out[[0, 4]], D[[0, 4]])
    norms = np.linalg.norm(out, axis=1)
    assert np.all(norms <= 1 + 1e-12)
    # the ball is active for some atoms and not for others (a shrink by 2 would show)
    assert np.any(np.isclose(norms[1:4], 1.0)) and np.any(norms[1:4] < 0.9)
    # each block step is a minimiser: the objective does not rise
    obj = lambda D_: 0.5 * ((X - U @ D_) ** 2).sum()  # noqa: E731
    assert obj(out) < obj(D)


# -------------------------------------------------------------------------------- lasso
def test_lasso_counts_exactly_the_samples_that_stopped_at_max_iter():
    X, D = _problem()
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    alpha = 0.05
    for max_iter in (1, 3):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            U, n_bad = lasso(X, D, alpha, max_iter=max_iter)
        assert not any(issubclass(w.category, ConvergenceWarning) for w in caught)  # counted, not shown
        # the reference: each sample's own scikit-learn Lasso, α rescaled for its 1/(2d) loss
        expected = 0
        for x in X:
            with warnings.catch_warnings(record=True) as own:
                warnings.simplefilter("always", ConvergenceWarning)
                Lasso(alpha=alpha / 4, fit_intercept=False, tol=1e-8, max_iter=max_iter).fit(D.T, x)
            expected += any(issubclass(w.category, ConvergenceWarning) for w in own)
        assert type(n_bad) is int and n_bad == expected and 0 < n_bad <= 12
    U, n_bad = lasso(X, D, alpha)
    assert n_bad == 0 and U.dtype == np.float64
    assert lasso_kkt_violation(X, D, U, alpha) < 1e-4


def test_lasso_warm_start_is_used():
    X, D = _problem()
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    opt, n_bad = lasso(X, D, 0.05)
    assert n_bad == 0
    cold, n_cold = lasso(X, D, 0.05, max_iter=1)
    warm, n_warm = lasso(X, D, 0.05, init=opt, max_iter=1)
    assert n_cold == 12 and n_warm == 0
    np.testing.assert_allclose(warm, opt, atol=1e-6)


def test_lasso_leaves_its_warm_start_unchanged():
    # sklearn's sparse_encode fits into the init it is given (coef_ = init, in place); lasso's
    # caller keeps its array, as with lasso_cd, and a second call from the same start is the same
    X, D = _problem()
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    start = np.random.default_rng(3).normal(size=(X.shape[0], D.shape[0])) * 0.1
    kept = start.copy()
    first, _ = lasso(X, D, 0.05, init=start, max_iter=3)
    np.testing.assert_array_equal(start, kept)
    again, _ = lasso(X, D, 0.05, init=start, max_iter=3)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, start)  # it did move from its start


def test_lasso_takes_an_integer_or_float32_warm_start_as_float64():
    # the copy lasso passes to sparse_encode is float64: an int64 start kept as int64 has its
    # iterates truncated inside scikit-learn's warm-started Lasso (codes off by about 1), a
    # float32 one rounded (off by about 1e-7)
    X, D = _problem()
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    normal = np.random.default_rng(4).normal(size=(X.shape[0], D.shape[0]))
    for start, dtype in ((np.round(normal * 2), np.int64), (normal.astype(np.float32).astype(np.float64), np.float32)):
        want, _ = lasso(X, D, 0.05, init=start, max_iter=3)
        got, _ = lasso(X, D, 0.05, init=start.astype(dtype), max_iter=3)
        np.testing.assert_array_equal(got, want)


def test_lasso_default_cap_is_2000_sweeps():
    # nearly collinear atoms and a small α: coordinate descent is slow, and no sample
    # reaches sklearn's tolerance in 2000 sweeps, so the cap decides the codes
    # (learn_dictionary's final pass runs lasso with its default cap)
    rng = np.random.default_rng(0)
    D = rng.normal(size=4) + 1e-2 * rng.normal(size=(6, 4))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    X = rng.normal(size=(5, 4))
    U, n_bad = lasso(X, D, 1e-3)
    U_2000, n_2000 = lasso(X, D, 1e-3, max_iter=2000)
    U_2001, _ = lasso(X, D, 1e-3, max_iter=2001)
    assert n_bad == n_2000 == 5
    np.testing.assert_array_equal(U, U_2000)
    assert np.abs(U_2001 - U_2000).max() > 1e-4


def test_lasso_returns_float64_codes_for_float32_input():
    X, D = _problem()
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    U, _ = lasso(X.astype(np.float32), D.astype(np.float32), 0.05)
    assert U.dtype == np.float64 and U.shape == (12, 6)


def _solver_with_notes(monkeypatch):
    """sparse_encode emitting one convergence report and the same note from two lines."""
    real = sklearn.decomposition.sparse_encode
    first = _solver_with_notes.__code__.co_firstlineno + 7  # the line of the first note

    def encode(*args, **kwargs):
        warnings.warn("not converged", ConvergenceWarning, stacklevel=1)
        warnings.warn("a note from the solver", UserWarning, stacklevel=1)
        warnings.warn("a note from the solver", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(sklearn.decomposition, "sparse_encode", encode)
    return first


@pytest.mark.parametrize(("action", "lines"), [("always", [0, 1]), ("default", [0, 1]), ("module", [0]),
                                               ("ignore", [])])
def test_lasso_passes_other_warnings_on_unchanged(monkeypatch, action, lines):
    # Each note comes out with its own category, text, file and line, under the caller's
    # filters as if the solver had warned directly: "module" shows one of the two same
    # texts, "ignore" none. The convergence report is counted and never shown.
    first = _solver_with_notes(monkeypatch)
    X, D = _problem()
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter(action)
        _, n_bad = lasso(X, D, 0.05)
    assert n_bad == 1
    assert [(w.category, str(w.message), w.filename, w.lineno) for w in caught] == [
        (UserWarning, "a note from the solver", __file__, first + i) for i in lines
    ]


# --------------------------------------------------- learn_dictionary (Alg. 1's alternation)
def _data(n=60, d=4, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, 3)) @ rng.standard_normal((3, d))
    return (X - X.mean(0)) / X.std(0)


def _ref_initial_atoms(X, k, rng):
    """Randomly chosen samples (distinct unless k > n), a little noise, unit rows."""
    idx = rng.choice(X.shape[0], size=k, replace=k > X.shape[0])
    D = X[idx] + 1e-3 * rng.standard_normal((k, X.shape[1]))
    return D / np.linalg.norm(D, axis=1, keepdims=True)


def _ref_learn(X, k, alpha, max_iter, tol, inner_sweeps, rng):
    """The alternation before the final coding pass: (atoms, codes, iterations, converged)."""
    D = _ref_initial_atoms(X, k, rng)
    U = np.zeros((X.shape[0], k))
    prev, it = np.inf, 0
    for it in range(1, max_iter + 1):
        for _ in range(inner_sweeps):  # warm-started sweeps of the codes
            U = _ref_sweep(X, D, U, alpha)
        D = _ref_update_atoms(D, U, X)
        obj = 0.5 * ((X - U @ D) ** 2).sum() + alpha * np.abs(U).sum()
        if prev < np.inf and prev - obj <= tol * prev:
            return D, U, it, True
        prev = obj
    return D, U, it, False


def _spy_on_the_final_pass(monkeypatch, n_bad=None):
    """Record what learn_dictionary hands to lasso (and optionally replace its count)."""
    real = sc.lasso
    seen = {}

    def spy(X, D, alpha, init=None, **kwargs):
        seen.update(D=D.copy(), init=None if init is None else init.copy(), kwargs=kwargs)
        U, bad = real(X, D, alpha, init=init, **kwargs)
        seen.update(U=U.copy(), n_bad=bad)
        return U, (bad if n_bad is None else n_bad)

    monkeypatch.setattr(sc, "lasso", spy)
    return seen


ALTERNATIONS = {  # name: (n_atoms, alpha, c, max_iter, tol, inner_sweeps, iterations, converged)
    "runs out": (5, 0.1, 1.0, 3, 1e-4, 3, 3, False),
    "converges, c = 4": (5, 0.1, 4.0, 40, 1e-3, 3, 17, True),
    "ten sweeps": (7, 0.2, 1.0, 40, 1e-3, 10, 10, True),
}


@pytest.mark.parametrize("name", list(ALTERNATIONS))
def test_learn_dictionary_is_the_alternation_then_a_final_lasso(monkeypatch, name):
    k, alpha, c, max_iter, tol, sweeps, iterations, converged = ALTERNATIONS[name]
    X = _data()
    seen = _spy_on_the_final_pass(monkeypatch)
    code = learn_dictionary(X, k, alpha, c=c, max_iter=max_iter, tol=tol, inner_sweeps=sweeps,
                            rng=np.random.default_rng(5))
    D_ref, U_ref, it_ref, ok_ref = _ref_learn(X, k, alpha, max_iter, tol, sweeps, np.random.default_rng(5))
    assert ok_ref is converged and it_ref == iterations
    assert 1 < it_ref < max_iter or not converged  # the outer test stopped it
    assert code.n_iter == it_ref and seen["n_bad"] == 0
    assert code.converged is ok_ref
    # the final pass starts from the alternation's atoms and codes (warm start)
    np.testing.assert_allclose(seen["D"], D_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(seen["init"], U_ref, rtol=1e-9, atol=1e-12)
    # returned in the paper's units, b = √c·d and a = u/√c
    s = math.sqrt(c)
    np.testing.assert_array_equal(code.atoms, seen["D"] * s)
    np.testing.assert_array_equal(code.codes, seen["U"] / s)
    assert np.all((code.atoms**2).sum(1) <= c * (1 + 1e-12))
    D, U = code.atoms / s, code.codes * s
    assert code.objective == pytest.approx(0.5 * ((X - U @ D) ** 2).sum() + alpha * np.abs(U).sum(), rel=1e-12)


@pytest.mark.parametrize(("name", "n_bad"), [("runs out", 0), ("converges, c = 4", 0), ("converges, c = 4", 1),
                                             ("converges, c = 4", 2), ("runs out", 1)])
def test_converged_means_the_outer_loop_and_every_final_code(monkeypatch, name, n_bad):
    k, alpha, c, max_iter, tol, sweeps, _, outer = ALTERNATIONS[name]
    _spy_on_the_final_pass(monkeypatch, n_bad=n_bad)
    code = learn_dictionary(_data(), k, alpha, c=c, max_iter=max_iter, tol=tol, inner_sweeps=sweeps,
                            rng=np.random.default_rng(5))
    assert code.converged is (outer and n_bad == 0)


def test_all_zero_data_converges_at_the_second_iteration():
    # the objective is 0 from the start: no fall at all (0 ≤ tol · 0) is convergence
    code = learn_dictionary(np.zeros((7, 3)), 4, 0.1, max_iter=10, rng=np.random.default_rng(0))
    assert code.n_iter == 2 and code.converged is True and code.objective == 0.0
    np.testing.assert_array_equal(code.codes, np.zeros((7, 4)))


@pytest.mark.parametrize(("n_atoms", "scale"), [(5, 1.0), (60, 1.0), (90, 1.0), (5, 0.1)])
def test_initial_atoms_are_distinct_samples_normalised(n_atoms, scale):
    # max_iter = 0: no alternation, the atoms returned are the initial ones
    # (k = n: still distinct samples; k > n: drawn with replacement; scale 0.1: rows
    # shorter than 1 are normalised too)
    X = scale * _data()
    code = learn_dictionary(X, n_atoms, 0.1, c=4.0, max_iter=0, rng=np.random.default_rng(3))
    D0 = _ref_initial_atoms(X, n_atoms, np.random.default_rng(3))
    np.testing.assert_allclose(code.atoms, 2.0 * D0, rtol=1e-14, atol=1e-15)
    assert code.n_iter == 0 and code.converged is False
    if n_atoms <= 60:  # each atom near its own sample
        near = np.abs(code.atoms[:, None, :] / 2 - (X / np.linalg.norm(X, axis=1, keepdims=True))[None]).max(-1)
        assert len(set(near.argmin(1))) == n_atoms and near.min(1).max() < 1e-2 / scale  # noise 1e-3


def test_rng_is_used_and_its_default_is_seed_0():
    X = _data()
    kw = dict(n_atoms=5, alpha=0.1, max_iter=2)
    default = learn_dictionary(X, **kw)
    seeded = learn_dictionary(X, **kw, rng=np.random.default_rng(0))
    other = learn_dictionary(X, **kw, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(default.atoms, seeded.atoms)
    np.testing.assert_array_equal(default.codes, seeded.codes)
    assert np.abs(other.atoms - seeded.atoms).max() > 0.1


def test_the_defaults_inter_task_relies_on():
    # InterTaskMapping passes c, max_iter, rng, progress and desc, and leaves tol and
    # inner_sweeps at their defaults: 1e-4 and 3
    X = _data()
    kw = dict(n_atoms=5, alpha=0.1, c=1.0, max_iter=40)
    default = learn_dictionary(X, **kw, rng=np.random.default_rng(5))
    explicit = learn_dictionary(X, **kw, tol=1e-4, inner_sweeps=3, rng=np.random.default_rng(5))
    assert default.n_iter == explicit.n_iter and default.converged == explicit.converged
    np.testing.assert_array_equal(default.atoms, explicit.atoms)
    np.testing.assert_array_equal(default.codes, explicit.codes)
    for other in (dict(tol=1e-3), dict(inner_sweeps=4)):
        changed = learn_dictionary(X, **kw, **other, rng=np.random.default_rng(5))
        assert changed.n_iter != default.n_iter or np.abs(changed.atoms - default.atoms).max() > 1e-6


class _RecordingBar:
    """A stand-in for tqdm: records its arguments and yields the iterable."""

    calls: list = []

    def __init__(self, iterable, **kwargs):
        _RecordingBar.calls.append((list(iterable), kwargs))
        self.iterable = iterable

    def __iter__(self):
        return iter(self.iterable)


@pytest.mark.parametrize("progress", [True, False])
def test_progress_bar_over_the_outer_iterations(monkeypatch, progress):
    monkeypatch.setattr(sc, "tqdm", _RecordingBar)
    monkeypatch.setattr(_RecordingBar, "calls", [])
    sweeps = []
    real = sc.lasso_cd
    monkeypatch.setattr(sc, "lasso_cd", lambda *a, **kw: sweeps.append(1) or real(*a, **kw))
    code = learn_dictionary(_data(), 5, 0.1, max_iter=3, tol=-1.0, progress=progress, desc="Alg. 1 (test)",
                            rng=np.random.default_rng(0))
    assert _RecordingBar.calls == [([1, 2, 3], dict(desc="Alg. 1 (test)", disable=not progress, leave=False))]
    assert len(sweeps) == 3 and code.n_iter == 3 and code.converged is False
