"""InterTaskMapping wiring on a synthetic pair whose mapping is known (issue 15).

The target task is a known linear image of the source task (states s_t = M s_s, the
same actions), so both sides are smooth, non-degenerate and cheap. The tests check each
stage against an independently written reference, not χ's accuracy: Alg. 4's pairs on
the stored codes, the SPGP's training set, predict's standardise → GP → un-standardise
(std included), the sizes when n_source ≤ n_target, and a fit with non-default
(β, σ, c), c ≠ 1, against the paper's Eqs. 6–8 solved by cvxpy.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

from gym_transfer import Transitions
from gym_transfer.exceptions import ConvergenceWarning, NotFittedError
from gym_transfer.mapping import InterTaskMapping
from gym_transfer.mapping.spgp import SparseGP

M_TRUE = np.array([[1.0, 0.5], [0.0, 2.0], [-1.0, 1.0]])  # target state = M_TRUE @ source state


def synthetic_pair(n_source: int, n_target: int, seed: int = 0) -> tuple[Transitions, Transitions]:
    """Source: a 2-D linear system with actions ±1; target: its image under M_TRUE."""
    rng = np.random.default_rng(seed)
    A = np.array([[0.9, 0.1], [-0.2, 0.95]])
    B = np.array([0.05, 0.1])

    def task(n: int, to_target: bool) -> Transitions:
        s = rng.uniform(-1, 1, size=(n, 2))
        a = rng.integers(0, 2, size=n)
        s2 = s @ A.T + np.outer(2 * a - 1.0, B)
        r = -np.abs(s2).sum(1)
        if to_target:
            s, s2 = s @ M_TRUE.T, s2 @ M_TRUE.T
        return Transitions(obs=s, actions=a, rewards=r, next_obs=s2, terminated=np.zeros(n, bool),
                           truncated=np.ones(n, bool), action_values=np.array([-1.0, 1.0]))

    return task(n_source, False), task(n_target, True)


def _standardise(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mean, std = X.mean(axis=0), X.std(axis=0)
    return (X - mean) / std, mean, std


def _fit(source, target, **kw):
    params = dict(n_atoms=15, n_pseudo_inputs=20, gp_max_iter=20, sc_max_iter=5, random_state=0, verbose=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small budgets: convergence notes expected
        return InterTaskMapping(**{**params, **kw}).fit(source, target)


@pytest.fixture(scope="module")
def fitted():
    source, target = synthetic_pair(150, 200)  # n_source <= n_target
    return source, target, _fit(source, target)


def test_sizes_with_fewer_source_than_target_samples(fitted):
    source, target, chi = fitted
    assert (chi.n_features_in_, chi.n_outputs_) == (5, 7)
    assert chi.unify_atoms_.shape == (7, 5) and chi.unify_codes_.shape == (150, 7)
    assert chi.atoms_.shape == (15, 7) and chi.source_codes_.shape == (150, 15)
    assert chi.target_codes_.shape == (200, 15)
    assert chi.pairs_.shape == (200, 2) and chi.pairs_.dtype.kind == "i"
    np.testing.assert_array_equal(chi.pairs_[:, 1], np.arange(200))  # one pair per target sample
    assert 0 <= chi.pairs_[:, 0].min() and chi.pairs_[:, 0].max() < 150
    assert chi.gp_.X_train_.shape == (200, 5) and chi.gp_.Y_train_.shape == (200, 7)
    Y, sd = chi.predict(source.triplets()[:11], return_std=True)
    assert Y.shape == sd.shape == (11, 7)
    out = chi.transfer(source)
    assert len(out) == 150 and out.obs_dim == 3


@pytest.mark.parametrize("metric", ["euclidean", "cosine"])
def test_pairs_are_alg4_on_the_stored_codes(metric):
    source, target = synthetic_pair(150, 200, seed=1)
    chi = _fit(source, target, metric=metric)
    C, Phi = chi.source_codes_, chi.target_codes_
    if metric == "cosine":  # nearest by angle = Euclidean between unit rows (zero rows stay 0)
        def unit(X):
            n = np.linalg.norm(X, axis=1, keepdims=True)
            return np.divide(X, n, out=np.zeros_like(X), where=n > 0)
        C, Phi = unit(C), unit(Phi)
    D = ((Phi[:, None, :] - C[None, :, :]) ** 2).sum(axis=2)  # (n_target, n_source)
    np.testing.assert_array_equal(chi.pairs_[:, 1], np.arange(200))
    chosen = D[np.arange(200), chi.pairs_[:, 0]]
    # nearest, up to exact ties (sparse codes can coincide): the chosen distance is the minimum
    np.testing.assert_allclose(chosen, D.min(axis=1), rtol=1e-9, atol=1e-12)
    # and the pairing is not trivial on this data: many source samples are used
    assert len(np.unique(chi.pairs_[:, 0])) > 20


def test_spgp_is_trained_on_the_pairs(fitted):
    source, target, chi = fitted
    Xs, _, _ = _standardise(source.triplets())
    Xt, _, _ = _standardise(target.triplets())
    np.testing.assert_allclose(chi.gp_.X_train_, Xs[chi.pairs_[:, 0]], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(chi.gp_.Y_train_, Xt[chi.pairs_[:, 1]], rtol=1e-12, atol=1e-12)
    # the pairs are not the identity, so "source row i -> target row i" would differ
    assert not np.array_equal(chi.pairs_[:, 0], np.arange(150).repeat(2)[:200])
    assert np.mean(chi.pairs_[:, 0] == np.arange(200) % 150) < 0.2


def test_predict_is_standardise_gp_unstandardise(fitted):
    source, target, chi = fitted
    _, s_mean, s_std = _standardise(source.triplets())
    _, t_mean, t_std = _standardise(target.triplets())
    X = np.random.default_rng(5).normal(size=(25, 5)) * s_std + s_mean  # fresh points, not the training set
    mu_z, sd_z = chi.gp_.predict((X - s_mean) / s_std, return_std=True)
    Y, sd = chi.predict(X, return_std=True)
    np.testing.assert_allclose(Y, mu_z * t_std + t_mean, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sd, sd_z * t_std, rtol=1e-10, atol=1e-12)  # std in target units, no shift
    assert np.ptp(t_std) > 0.5  # the target dimensions have different scales: a unit slip shows
    np.testing.assert_array_equal(chi.predict(X), Y)


def test_spgp_fit_reproduced_from_its_training_set(fitted):
    """An SparseGP fit on (standardised source[pairs], standardised target[pairs]) with
    χ's settings and seed predicts what χ's SPGP predicts."""
    source, target, chi = fitted
    Xs, _, _ = _standardise(source.triplets())
    Xt, _, _ = _standardise(target.triplets())
    gp = SparseGP(n_pseudo_inputs=20, max_iter=20, random_state=chi.gp_.random_state)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gp.fit(Xs[chi.pairs_[:, 0]], Xt[chi.pairs_[:, 1]])
    Z = np.random.default_rng(1).normal(size=(10, 5))
    np.testing.assert_allclose(gp.predict(Z), chi.gp_.predict(Z), rtol=1e-9, atol=1e-9)


# --------------------------------------------------------- non-default (β, σ, c)
def _cvx_codes(X: np.ndarray, B: np.ndarray, weight: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference solutions of min_a weight·‖x − Bᵀa‖² + β‖a‖₁ per row, and the optimal values."""
    cp = pytest.importorskip("cvxpy")
    codes, values = [], []
    for x in X:
        a = cp.Variable(B.shape[0])
        prob = cp.Problem(cp.Minimize(weight * cp.sum_squares(x - B.T @ a) + beta * cp.norm1(a)))
        prob.solve(solver=cp.CLARABEL)
        codes.append(a.value)
        values.append(prob.value)
    return np.array(codes), np.array(values)


def _objective(X: np.ndarray, B: np.ndarray, A: np.ndarray, weight: float, beta: float) -> np.ndarray:
    return weight * ((X - A @ B) ** 2).sum(axis=1) + beta * np.abs(A).sum(axis=1)


def test_non_default_beta_sigma_c_solve_the_papers_equations():
    """β = 0.3, σ = 0.8, c = 2.5: Alg. 1's atoms obey ‖b_j‖² ≤ c, and the stored codes of
    Algs. 1, 2 and 3 are the optima of Eqs. 6, 7 and 8 (paper units) for the stored atoms.
    With c = 1 and σ² = ½ (the defaults) a slip in the √c or σ conversion would not show."""
    beta, sigma, c = 0.3, 0.8, 2.5
    source, target = synthetic_pair(120, 100, seed=2)
    chi = _fit(source, target, beta=beta, sigma=sigma, c=c, n_atoms=12)
    assert (chi.alpha_code_, chi.alpha_project_) == pytest.approx((beta * sigma**2 / np.sqrt(c), beta / (2 * np.sqrt(c))))
    for atoms in (chi.unify_atoms_, chi.atoms_):
        sq = (atoms**2).sum(axis=1)
        assert sq.max() <= c * (1 + 1e-9)
        assert sq.max() >= 0.5 * c  # the bound is c, not 1 (atoms are not left unit-norm)
    Xs, _, _ = _standardise(source.triplets())
    Xt, _, _ = _standardise(target.triplets())
    rows = np.arange(0, 100, 12)
    w6 = 1.0 / (2 * sigma**2)
    cases = [
        ("Eq. 6 (Alg. 1)", Xs[rows], chi.unify_atoms_, chi.unify_codes_[rows], w6),
        ("Eq. 7 (Alg. 2)", chi.unify_codes_[rows], chi.atoms_, chi.source_codes_[rows], w6),
        ("Eq. 8 (Alg. 3)", Xt[rows], chi.atoms_, chi.target_codes_[rows], 1.0),
    ]
    for name, X, B, A, weight in cases:
        _, ref_val = _cvx_codes(X, B, weight, beta)
        got = _objective(X, B, A, weight, beta)
        # the stored codes reach the reference optimum (solver tolerances ~1e-6 relative)
        np.testing.assert_allclose(got, ref_val, rtol=1e-4, atol=1e-6, err_msg=name)
        # and a code off by the factor √c (the conversion slip) would be far from it
        assert np.all(_objective(X, B, A * np.sqrt(c), weight, beta) > ref_val * (1 + 1e-2)), name


# ------------------------------------------ from mutmut's survivors (issue 15)
def test_spgp_gets_the_mappings_settings():
    """Each SPGP setting of the mapping reaches its SparseGP (a dropped keyword falls back
    to SparseGP's own default, e.g. 100 pseudo-inputs instead of n_pseudo_inputs)."""
    source, target = synthetic_pair(60, 50, seed=3)
    # non-default device name and verbosity too: SparseGP's defaults are "cpu" and 0
    chi = _fit(source, target, n_pseudo_inputs=7, gp_max_iter=4, gp_multi_output="independent", device="cpu:0",
               verbose=1)
    gp = chi.gp_
    assert (gp.n_pseudo_inputs, gp.max_iter, gp.multi_output, gp.device, gp.verbose) == (
        7, 4, "independent", "cpu:0", 1)
    assert gp.n_iter_ <= 4
    # independent: one set of 7 pseudo-inputs per output dimension
    assert gp.pseudo_inputs_.shape == (chi.n_outputs_, 7, chi.n_features_in_)


def test_each_spgp_gets_its_own_seed_from_the_mappings_generator(fitted):
    """The SPGP's seed is a draw of the mapping's generator over a wide range: 40
    generators give 40 different seeds (a range of 61 values, say, would repeat one with
    probability 1 − e^(−780/61) ≈ 1; the int32 range repeats with probability ~4e-7).
    Which wide range is not specified, so the test does not bound it."""
    source, target, chi = fitted
    X, Y = np.random.default_rng(0).normal(size=(20, 5)), np.random.default_rng(1).normal(size=(20, 7))
    tiny = InterTaskMapping(n_pseudo_inputs=3, gp_max_iter=0)
    seeds = [tiny._fit_gp(X, Y, np.random.default_rng(s)).random_state for s in range(40)]
    assert len(set(seeds)) == 40 and all(s >= 0 for s in seeds)
    again = tiny._fit_gp(X, Y, np.random.default_rng(7))
    assert again.random_state == seeds[7]  # seeded


def _not_fitted(method: str) -> str:
    return re.escape(f"This InterTaskMapping instance is not fitted yet. Call 'fit' before '{method}'.")


def test_unfitted_errors_name_the_method(fitted):
    source = fitted[0]
    chi = InterTaskMapping()
    with pytest.raises(NotFittedError, match=_not_fitted("predict")):
        chi.predict(source.triplets())
    with pytest.raises(NotFittedError, match=_not_fitted("decode_actions")):
        chi.decode_actions(np.zeros((2, 7)))
    with pytest.raises(NotFittedError, match=_not_fitted("uncertainty")):
        chi.uncertainty(np.ones((2, 7)))
    with pytest.raises(NotFittedError, match=_not_fitted("transfer")):
        chi.transfer(source)
    with pytest.raises(NotFittedError, match=_not_fitted("save")):
        chi.save("never-written")


def test_bad_triplets_errors_name_parameter_and_method(fitted):
    chi = fitted[2]
    msg = "The 'source_triplets' parameter of InterTaskMapping.predict must be of shape (n, 5) as the mapping " \
          "was fit. Got 'shape (2, 7)' instead."
    with pytest.raises(ValueError, match=re.escape(msg)):
        chi.predict(np.zeros((2, 7)))
    msg = "The 'target_triplets' parameter of InterTaskMapping.decode_actions must be of shape (n, 7) as the " \
          "mapping was fit. Got 'shape (2, 5)' instead."
    with pytest.raises(ValueError, match=re.escape(msg)):
        chi.decode_actions(np.zeros((2, 5)))


def test_predict_memo_is_keyed_by_the_input(fitted, monkeypatch):
    """predict remembers its last input's SPGP pass (one entry), and only for that input."""
    source, _, chi = fitted
    X1, X2 = source.triplets()[:10], source.triplets()[10:20]  # same shape, different rows
    reference1, reference2 = chi.predict(X1), chi.predict(X2)  # before the spy: fresh passes
    calls = []
    real = chi.gp_.predict

    def spy(X, return_std=False):
        calls.append(X.copy())
        return real(X, return_std=return_std)

    monkeypatch.setattr(chi.gp_, "predict", spy)
    chi.__dict__.pop("_last_prediction", None)
    Y1, sd1 = chi.predict(X1, return_std=True)
    np.testing.assert_array_equal(Y1, reference1)
    Y1[:] = 0.0  # a copy: the memo is not changed through it
    again = chi.predict(X1)
    assert len(calls) == 1  # the second call on the same input did not rerun the SPGP
    np.testing.assert_array_equal(again, reference1)
    np.testing.assert_array_equal(chi.predict(X2), reference2)  # same shape, other rows: a new pass
    assert len(calls) == 2 and not np.array_equal(reference1, reference2)
    np.testing.assert_array_equal(chi.predict(X1, return_std=True)[1], sd1)
    assert len(calls) == 3


def test_fit_times_convergence_keys_and_progress_line(capsys):
    """fit_times_ has one entry per stage and their total; converged_ one per iterative
    stage; verbose=1 prints the stage times on one line of stderr, in order."""
    source, target = synthetic_pair(60, 50, seed=4)
    chi = _fit(source, target, verbose=1)
    stages = ["standardise", "alg1_unify", "alg2_high_info", "alg3_projection", "alg4_pairing", "alg4_spgp"]
    assert list(chi.fit_times_) == [*stages, "total"]
    assert all(chi.fit_times_[k] >= 0 for k in stages)
    assert chi.fit_times_["total"] == pytest.approx(sum(chi.fit_times_[k] for k in stages), rel=1e-12)
    assert set(chi.converged_) == {"alg1_unify", "alg2_high_info", "alg3_projection", "alg4_spgp"}
    assert chi.converged_["alg4_spgp"] == chi.gp_.converged_
    err = capsys.readouterr().err
    line = [x for x in err.splitlines() if x.startswith("InterTaskMapping.fit: ")]
    assert len(line) == 1, err
    names = ["standardise", "Alg. 1", "Alg. 2", "Alg. 3", "Alg. 4 pairing", "SPGP", "total"]
    assert re.fullmatch(r"InterTaskMapping\.fit: " + ", ".join(re.escape(n) + r" \d+\.\d s" for n in names), line[0])
    quiet = _fit(source, target, verbose=0)
    assert "InterTaskMapping.fit" not in capsys.readouterr().err
    np.testing.assert_array_equal(quiet.pairs_, chi.pairs_)  # verbose changes what is printed only


_PARAM = "The '{}' parameter of InterTaskMapping must be {}. Got {} instead."


@pytest.mark.parametrize(
    ("kwargs", "exc", "param", "expected", "got"),
    [
        (dict(n_atoms=0), ValueError, "n_atoms", "an int >= 1", "0"),
        (dict(beta=0.0), ValueError, "beta", "in (0.0, inf)", "0.0"),
        (dict(sigma=math.inf), ValueError, "sigma", "in (0.0, inf)", "inf"),
        (dict(c=-1.0), ValueError, "c", "in (0.0, inf)", "-1.0"),
        (dict(sc_max_iter=0), ValueError, "sc_max_iter", "an int >= 1", "0"),
        (dict(projection_solver="lars"), ValueError, "projection_solver", "one of 'cd', 'cvxpy'", "'lars'"),
        (dict(metric=3), TypeError, "metric", "a metric name or a callable", "'int'"),
        (dict(include_rewards=1), TypeError, "include_rewards", "a bool", "1"),
        (dict(n_pseudo_inputs=0), ValueError, "n_pseudo_inputs", "an int >= 1", "0"),
        (dict(gp_max_iter=-1), ValueError, "gp_max_iter", "an int >= 0", "-1"),
        (dict(gp_multi_output="both"), ValueError, "gp_multi_output", "one of 'shared', 'independent'", "'both'"),
        (dict(device="gpu0"), ValueError, "device", "a torch device such as 'cpu' or 'cuda'", "'gpu0'"),
    ],
)
def test_every_parameter_error_is_exact_and_raised_at_fit(kwargs, exc, param, expected, got):
    source, target = synthetic_pair(20, 20, seed=5)
    chi = InterTaskMapping(**kwargs)  # scikit-learn convention: the constructor only stores
    with pytest.raises(exc, match="^" + re.escape(_PARAM.format(param, expected, got)) + "$"):
        chi.fit(source, target)
    assert not hasattr(chi, "gp_")  # nothing fitted is left behind


def test_parameter_boundaries_are_accepted():
    source, target = synthetic_pair(30, 30, seed=6)
    chi = _fit(source, target, gp_max_iter=0, include_rewards=np.bool_(True), n_atoms=3, metric="cosine")
    assert chi.gp_.n_iter_ == 0 and chi.atoms_.shape[0] == 3
    if not __import__("torch").cuda.is_available():
        with pytest.raises(ValueError, match=re.escape(
                _PARAM.format("device", "'cpu' on this machine (torch sees no CUDA device)", "'cuda'"))):
            InterTaskMapping(device="cuda").fit(source, target)


@pytest.mark.parametrize(
    ("conv", "n_bad", "parts", "advice"),
    [
        ({"alg1_unify": False, "alg2_high_info": True, "alg3_projection": True, "alg4_spgp": True}, 0,
         "Alg. 1 at sc_max_iter=5 outer iterations", "increase sc_max_iter for a converged χ (slower)"),
        ({"alg1_unify": True, "alg2_high_info": True, "alg3_projection": True, "alg4_spgp": False}, 0,
         "the SPGP at gp_max_iter=20 L-BFGS iterations", "increase gp_max_iter for a converged χ (slower)"),
        ({"alg1_unify": True, "alg2_high_info": True, "alg3_projection": False, "alg4_spgp": True}, 7,
         "Alg. 3 left 7 of 200 target samples short of its duality-gap tolerance (projection_solver='cvxpy' "
         "solves them exactly)", "see projection_solver"),
        ({"alg1_unify": True, "alg2_high_info": False, "alg3_projection": True, "alg4_spgp": False}, 0,
         "Alg. 2 at sc_max_iter=5 outer iterations; the SPGP at gp_max_iter=20 L-BFGS iterations",
         "increase sc_max_iter and gp_max_iter for a converged χ (slower)"),
    ],
)
def test_the_convergence_warning_names_exactly_the_stages_that_stopped(fitted, conv, n_bad, parts, advice):
    chi = fitted[2]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chi._warn_not_converged(conv, n_bad, 200)
    assert len(caught) == 1 and issubclass(caught[0].category, ConvergenceWarning)
    assert str(caught[0].message) == (
        f"InterTaskMapping.fit stopped before convergence: {parts}. χ depends on these caps: {advice}; converged_ "
        "says which stage stopped. At the defaults, converging changed χ's predictions by about half as much as "
        "another seed does (docs/mapping.md).")


def test_no_convergence_warning_when_every_stage_converged(fitted):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fitted[2]._warn_not_converged(dict.fromkeys(("alg1_unify", "alg2_high_info", "alg3_projection", "alg4_spgp"),
                                                    True), 0, 200)
    assert caught == []


def _relabelled(t: Transitions, action_values) -> Transitions:
    return Transitions(obs=t.obs, actions=t.actions, rewards=t.rewards, next_obs=t.next_obs, terminated=t.terminated,
                       truncated=t.truncated, action_values=action_values)


def test_transfer_errors_are_exact(fitted):
    import gymnasium as gym

    import gym_transfer  # noqa: F401  (registers the envs)
    from gym_transfer.mapping.transfer import TransferOptions

    source, target, chi = fitted
    pre = "The '{}' parameter of InterTaskMapping.transfer must be "
    cases = [
        (dict(source_transitions=_relabelled(source, [-2.0, 2.0])), ValueError, pre.format("source_transitions")
         + "from a task with the action values of the fit's source ([-1.0, 1.0]). Got 'action_values=[-2.0, 2.0]' "
         "instead."),
        (dict(source_transitions=source, target_pool=_relabelled(target, [0.0, 1.0])), ValueError,
         pre.format("target_pool") + "from a task with the action values of the fit's target ([-1.0, 1.0]). Got "
         "'action_values=[0.0, 1.0]' instead."),
        (dict(source_transitions=source, env=gym.make("gym_transfer/MountainCar-v0")), ValueError, pre.format("env")
         + "a target env with the fit's action values [-1.0, 1.0]. Got '[-1.0, 0.0, 1.0]' instead."),
        (dict(source_transitions=source, options={"replace": False}), TypeError, pre.format("options")
         + "None or a TransferOptions. Got 'dict' instead."),
        (dict(source_transitions=source, options=TransferOptions(), replace=False), ValueError, pre.format("options")
         + f"None when transfer options are also given as keywords. Got {TransferOptions()!r} instead."),
        (dict(source_transitions=source, mode="simulate", options=TransferOptions(k_nearest=2)), ValueError,
         pre.format("k_nearest") + "left at its default when mode='simulate' (no pool look-up). Got 2 instead."),
        (dict(source_transitions=source, mode="simulate"), ValueError, pre.format("env")
         + "a target gymnasium.Env when mode='simulate'. Got None instead."),
        (dict(source_transitions=source, random_state="x"), TypeError, pre.format("random_state")
         + "None, a non-negative int or a numpy Generator. Got 'x' instead."),
        (dict(source_transitions=source[:0]), ValueError, pre.format("source_transitions")
         + "a Transitions with at least 1 samples. Got '0 samples' instead."),
        (dict(source_transitions=target), ValueError, pre.format("source_transitions")
         + "of triplet width 5 as in fit. Got 'width 7' instead."),
    ]
    for kwargs, exc, msg in cases:
        with pytest.raises(exc, match="^" + re.escape(msg) + "$"):
            chi.transfer(**kwargs)
    # the options object with the keywords at their defaults is accepted, and equals them
    assert chi.transfer(source, options=TransferOptions(replace=False)) == chi.transfer(source, replace=False)


def test_other_warnings_of_the_spgp_fit_pass_through_unchanged(monkeypatch):
    """_fit_gp folds the SPGP's ConvergenceWarning into fit's one summary, but any other
    warning of the SPGP fit reaches the user as it was raised (message, category, place)."""
    real_fit = SparseGP.fit

    def noisy_fit(self, X, Y):
        warnings.warn_explicit("an SPGP note", RuntimeWarning, "spgp_origin.py", 123)
        return real_fit(self, X, Y)

    monkeypatch.setattr(SparseGP, "fit", noisy_fit)
    source, target = synthetic_pair(40, 30, seed=8)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        InterTaskMapping(n_atoms=5, n_pseudo_inputs=4, gp_max_iter=2, sc_max_iter=2, random_state=0,
                         verbose=0).fit(source, target)
    notes = [w for w in caught if w.category is RuntimeWarning]
    assert [(str(w.message), w.filename, w.lineno) for w in notes] == [("an SPGP note", "spgp_origin.py", 123)]
    # and the SPGP's own ConvergenceWarning is only in the one summary warning of fit
    conv = [str(w.message) for w in caught if issubclass(w.category, ConvergenceWarning)]
    assert len(conv) == 1 and conv[0].startswith("InterTaskMapping.fit stopped before convergence")
