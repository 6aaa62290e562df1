"""What InterTaskMapping.fit hands each stage and reports of it, and transfer / diagnostics
as the composition they document (issue 15, from mutmut's survivors).

fit is observed through spies on the functions it calls (each forwards to the real one):
Algs. 1–2 (``learn_dictionary``), Alg. 3 (``sparse_project``) and Alg. 4's pairing get the
mapping's settings and the arrays of the paper's data flow; ``converged_`` and the
convergence warning say what those stages returned; ``fit_times_`` are durations.
transfer is ``predict`` then :func:`~gym_transfer.mapping.transfer.transfer_predictions`
in the fit's standardised target units, with each option as given.
"""

from __future__ import annotations

import math
import re
import time
import warnings

import numpy as np
import pytest
from test_inter_task_wiring import _fit, _standardise, synthetic_pair

import gym_transfer.mapping.inter_task as inter_task
from gym_transfer.exceptions import ConvergenceWarning
from gym_transfer.mapping.diagnostics import diagnostics
from gym_transfer.mapping.transfer import TransferOptions, transfer_predictions

SMALL = dict(n_atoms=6, n_pseudo_inputs=5, gp_max_iter=3, sc_max_iter=2)


def _spy(monkeypatch, name, fake_n_bad=None):
    """Record each call of inter_task.<name> (args, kwargs, result); forward to the real one."""
    real, calls = getattr(inter_task, name), []

    def spy(*args, **kwargs):
        out = real(*args, **kwargs)
        if fake_n_bad is not None:
            out = (out[0], fake_n_bad)
        calls.append((args, kwargs, out))
        return out

    monkeypatch.setattr(inter_task, name, spy)
    return calls


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(30, 40, seed=31)


def test_each_stage_gets_the_papers_arrays_and_the_mappings_settings(pair, monkeypatch, capsys):
    """c = 2.5, β = 0.3, σ = 0.8, sc_max_iter=3, cvxpy, cosine, verbose=1: every setting
    reaches its stage (a dropped one would fall back to the stage's own default)."""
    source, target = pair
    dicts = _spy(monkeypatch, "learn_dictionary")
    projections = _spy(monkeypatch, "sparse_project")
    pairings = _spy(monkeypatch, "pair_by_similarity")
    chi = _fit(source, target, **{**SMALL, "sc_max_iter": 3}, c=2.5, beta=0.3, sigma=0.8, projection_solver="cvxpy",
               metric="cosine", verbose=1)
    Xs, _, _ = _standardise(source.triplets())
    Xt, _, _ = _standardise(target.triplets())
    assert len(dicts) == 2 and len(projections) == 1 and len(pairings) == 1
    (args1, kw1, alg1), (args2, kw2, alg2) = dicts
    np.testing.assert_allclose(args1[0], Xs, rtol=1e-12, atol=1e-12)
    assert args1[1:] == (7, chi.alpha_code_)  # d_t atoms (the target triplet width)
    assert {k: kw1[k] for k in ("c", "max_iter", "progress", "desc")} == dict(
        c=2.5, max_iter=3, progress=True, desc="Alg. 1 (unify dimensions)")
    np.testing.assert_array_equal(args2[0], alg1.codes)
    np.testing.assert_array_equal(chi.unify_codes_, alg1.codes)
    assert args2[1:] == (6, chi.alpha_code_)
    assert {k: kw2[k] for k in ("c", "max_iter", "progress", "desc")} == dict(
        c=2.5, max_iter=3, progress=True, desc="Alg. 2 (high-information bases)")
    # one seeded generator drives both dictionaries (and, after them, the SPGP's seed)
    assert isinstance(kw1["rng"], np.random.Generator) and kw2["rng"] is kw1["rng"]
    (pargs, pkw, (phi, n_bad)) = projections[0]
    np.testing.assert_allclose(pargs[0], Xt, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pargs[1], alg2.atoms / math.sqrt(2.5), rtol=1e-15)  # Eq. 8 on unit-norm atoms
    assert pargs[2] == chi.alpha_project_ and pkw == {"solver": "cvxpy"}
    np.testing.assert_allclose(chi.target_codes_, phi / math.sqrt(2.5), rtol=1e-15)  # back to the paper's units
    sargs, skw, _ = pairings[0]
    assert (sargs[0] is alg2.codes or np.array_equal(sargs[0], alg2.codes)) and skw == {}
    np.testing.assert_array_equal(sargs[1], chi.target_codes_)
    assert sargs[2] == "cosine"
    # converged_ is what each stage returned
    assert chi.converged_ == {"alg1_unify": alg1.converged, "alg2_high_info": alg2.converged,
                              "alg3_projection": n_bad == 0, "alg4_spgp": chi.gp_.converged_}
    assert n_bad == 0 and chi.converged_["alg3_projection"] is True  # cvxpy solves every sample
    assert all(isinstance(v, bool | np.bool_) for v in chi.converged_.values())
    assert "Alg. 1 (unify dimensions)" in capsys.readouterr().err  # the progress bars are on


def test_rewards_are_coded_with_the_triplets_when_asked(pair, monkeypatch):
    source, target = pair
    dicts = _spy(monkeypatch, "learn_dictionary")
    projections = _spy(monkeypatch, "sparse_project")
    _fit(source, target, include_rewards=True, **SMALL)
    Xs, _, _ = _standardise(source.triplets())
    Xt, _, _ = _standardise(target.triplets())
    rs, _, _ = _standardise(source.rewards[:, None])
    rt, _, _ = _standardise(target.rewards[:, None])
    np.testing.assert_allclose(dicts[0][0][0], np.hstack([Xs, rs]), rtol=1e-12, atol=1e-12)
    assert dicts[0][0][1] == 8  # d_t + 1 atoms
    np.testing.assert_allclose(projections[0][0][0], np.hstack([Xt, rt]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n_bad", [1, 3])
def test_the_warning_counts_the_samples_alg3_left(pair, monkeypatch, n_bad):
    """fit reports the count Alg. 3 returned, out of the target samples."""
    source, target = pair
    _spy(monkeypatch, "sparse_project", fake_n_bad=n_bad)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chi = inter_task.InterTaskMapping(random_state=0, verbose=0, **SMALL).fit(source, target)
    assert chi.converged_["alg3_projection"] is False
    texts = [str(w.message) for w in caught if issubclass(w.category, ConvergenceWarning)]
    assert len(texts) == 1
    assert f"Alg. 3 left {n_bad} of 40 target samples short of its duality-gap tolerance" in texts[0]


def test_stage_times_are_durations_of_this_fit(pair):
    source, target = pair
    t0 = time.perf_counter()
    chi = _fit(source, target, **SMALL)
    elapsed = time.perf_counter() - t0
    stages = ["standardise", "alg1_unify", "alg2_high_info", "alg3_projection", "alg4_pairing", "alg4_spgp"]
    assert all(0 <= chi.fit_times_[k] <= elapsed for k in stages), (chi.fit_times_, elapsed)
    assert chi.fit_times_["total"] <= elapsed


@pytest.fixture(scope="module")
def fitted(pair):
    source, target = pair
    chi = _fit(source, target, **SMALL)
    # another pool of the target task, on other scales than the fit's target samples
    _, other = synthetic_pair(5, 60, seed=32)
    return source, target, chi, other


_CASES = [dict(), dict(replace=False), dict(k_nearest=3), dict(std_quantile=0.5), dict(max_std="median"),
          dict(posterior="sample", posterior_scale=0.5), dict(balance_actions=True)]


@pytest.mark.parametrize("kwargs", _CASES, ids=[",".join(c) or "defaults" for c in _CASES])
@pytest.mark.parametrize("pool", ["fit's", "other"])
def test_transfer_is_predict_then_transfer_predictions(fitted, kwargs, pool):
    source, target, chi, other = fitted
    if kwargs.get("max_std") == "median":
        kwargs = {"max_std": float(np.median(chi.uncertainty(chi.predict(source.triplets(), return_std=True)[1])))}
    target_pool = None if pool == "fit's" else other
    got = chi.transfer(source, target_pool=target_pool, random_state=3, **kwargs)
    Y, sd = chi.predict(source.triplets(), return_std=True)

    def reference(standardisation):
        return transfer_predictions(Y, sd, mode="nearest", options=TransferOptions(**kwargs),
                                    target_action_values=np.array([-1.0, 1.0]), rng=np.random.default_rng(3),
                                    target_pool=target if target_pool is None else other,
                                    standardisation=standardisation)

    assert got == reference((_standardise(target.triplets())[1], _standardise(target.triplets())[2]))
    if not kwargs:  # in the pool's raw units the look-up picks other samples: the units matter here
        assert got != reference(None)
    if "max_std" in kwargs or "std_quantile" in kwargs:
        assert 0 < len(got) < len(source)


def test_transfer_errors_of_the_look_up_name_transfer(fitted):
    source, _, chi, _ = fitted
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError, match="^" + re.escape(
                "The 'target_pool' parameter of InterTaskMapping.transfer must be of triplet width 7. Got 'width 5' "
                "instead.") + "$"):
            chi.transfer(source, target_pool=source)  # same action values, the source's width


def test_diagnostics_passes_the_pool_and_the_source(fitted):
    source, target, chi, other = fitted
    out = chi.transfer(source[:20])
    got = chi.diagnostics(out, target_pool=other, source=source)
    np.testing.assert_equal(got, diagnostics(chi, out, target_pool=other, source=source))
    assert not math.isnan(got["chi_std_mean"])  # computed from the source given
    assert got["pool_share"] != diagnostics(chi, out, source=source)["pool_share"]  # against the pool given
    np.testing.assert_equal(chi.diagnostics(out), diagnostics(chi, out))
