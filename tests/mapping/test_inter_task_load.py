"""InterTaskMapping.save / load: each refusal's whole message, and what a round trip keeps
(issue 15, from mutmut's survivors).

test_strict_loaders.py checks that a tampered file is refused naming its path; a check
that raised a different error (or none, for a tampering it does not try) passed it. Here
each check of ``load`` meets the one tampering it exists for, with the reason it gives.
"""

from __future__ import annotations

import re
import zipfile

import numpy as np
import pytest
import torch
from test_inter_task_wiring import _fit, synthetic_pair
from test_strict_loaders import _tamper

from gym_transfer import Transitions
from gym_transfer.mapping import InterTaskMapping

N_S, N_T = 30, 40  # fewer source than target samples: a column slip in the pairs check shows


def _with_env_id(t: Transitions, env_id: str) -> Transitions:
    return Transitions(obs=t.obs, actions=t.actions, rewards=t.rewards, next_obs=t.next_obs, terminated=t.terminated,
                       truncated=t.truncated, action_values=t.action_values, env_id=env_id)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    source, target = synthetic_pair(N_S, N_T, seed=21)
    source, target = _with_env_id(source, "Src-v0"), _with_env_id(target, "Tgt-v0")
    chi = _fit(source, target, n_atoms=6, n_pseudo_inputs=5, gp_max_iter=3, sc_max_iter=2)
    return chi, chi.save(tmp_path_factory.mktemp("chi") / "chi.npz")


def _set_index(col: int, value: int):
    def f(a):
        a[3, col] = value
        return a
    return f


def _meta_set(key, value):
    return lambda m: {**m, key: value}


_SHORT_IN = {k: (lambda a: a[..., :-1]) for k in ("source_mean_", "source_scale_", "gp.pseudo_inputs",
                                                    "gp.log_lengthscales", "gp.X_train")}
_SHORT_OUT = {k: (lambda a: a[..., :-1]) for k in ("target_mean_", "target_scale_", "gp.Y_train", "gp.y_mean",
                                                     "gp.y_scale")}

#: tampering -> the reason load gives (after "'<path>' is not a valid ... file: ")
CASES = {
    **{f"{k} removed": (dict(drop=(k,)), f"arrays [{k!r}] are missing")
       for k in ("pairs_", "atoms_", "gp.pseudo_inputs", "source.obs", "target.obs")},
    "atoms_ one column wider": (dict(arrays={"atoms_": lambda a: np.hstack([a, a[:, :1]])}),
                                "array 'atoms_' is 8 wide for 7 unifying atoms"),
    "a source index = n_source": (dict(arrays={"pairs_": _set_index(0, N_S)}),
                                  f"array 'pairs_' indexes past the {N_S} source / {N_T} target samples"),
    "a target index = n_target": (dict(arrays={"pairs_": _set_index(1, N_T)}),
                                  f"array 'pairs_' indexes past the {N_S} source / {N_T} target samples"),
    "source_mean_ 2-D": (dict(arrays={"source_mean_": lambda a: a[:, None]}),
                         "array 'source_mean_' has shape (5, 1), expected (n,)"),
    "target_mean_ 2-D": (dict(arrays={"target_mean_": lambda a: a[:, None]}),
                         "array 'target_mean_' has shape (7, 1), expected (n,)"),
    "unify_atoms_ 1-D": (dict(arrays={"unify_atoms_": lambda a: a.ravel()}),
                         "array 'unify_atoms_' has shape (35,), expected (n, n)"),
    "atoms_ 3-D": (dict(arrays={"atoms_": lambda a: a[None]}), "array 'atoms_' has shape (1, 6, 7), expected (n, n)"),
    "source_codes_ one row short": (dict(arrays={"source_codes_": lambda a: a[:-1]}),
                                    f"array 'source_codes_' has shape ({N_S - 1}, 6), expected ({N_S}, 6)"),
    "zero source scale": (dict(arrays={"source_scale_": lambda a: a * 0}),
                          "array 'source_scale_' must be > 0 everywhere; its minimum is 0.0"),
    "pairs_ of 3 columns": (dict(arrays={"pairs_": lambda a: np.hstack([a, a[:, :1]])}),
                            f"array 'pairs_' has shape ({N_T}, 3), expected (n, 2)"),
    "pseudo-inputs one column short": (dict(arrays={"gp.pseudo_inputs": lambda a: a[..., :-1]}),
                                       "array 'pseudo_inputs' has shape (1, 5, 4), expected (n, n, 5)"),
    "lengthscales for two SPGPs": (dict(arrays={"gp.log_lengthscales": lambda a: np.vstack([a, a])}),
                                   "array 'log_lengthscales' has shape (2, 5), expected (1, 5)"),
    "a negative index": (dict(arrays={"pairs_": _set_index(0, -1)}), "array 'pairs_' must be >= 0; its minimum is -1"),
    "zero SPGP output scale": (dict(arrays={"gp.y_scale": lambda a: a * 0}),
                               "array 'y_scale' must be > 0 everywhere; its minimum is 0.0"),
    "SPGP inputs and outputs of different lengths": (dict(arrays={"gp.X_train": lambda a: a[:-1]}),
                                                     "arrays 'gp.X_train' and 'gp.Y_train' have different lengths"),
    "source scaler narrower than the triplets": (dict(arrays=_SHORT_IN),
                                                 "its scalers have widths 4/7 for triplets of 5/7"),
    "target scaler narrower than the triplets": (dict(arrays=_SHORT_OUT),
                                                 "its scalers have widths 5/6 for triplets of 5/7"),
    "alpha_code infinite": (dict(meta=_meta_set("alpha_code", float("inf"))), "its solver penalties are infinite"),
    "alpha_project infinite": (dict(meta=_meta_set("alpha_project", float("inf"))),
                               "its solver penalties are infinite"),
}
# a saved metric that is neither a name nor None (None: a callable's, which load replaces by a name to check the
# rest) is checked as fit checks it (kills load's "probe = chi if ... and False": the metric went unchecked)
CASES["metric of the wrong type"] = (
    dict(meta=lambda m: {**m, "params": {**m["params"], "metric": 5}}),
    "The 'metric' parameter of InterTaskMapping must be a metric name or a callable. Got 'int' instead.")
if not torch.cuda.is_available():
    CASES["SPGP on a CUDA device"] = (
        dict(meta=lambda m: {**m, "params": {**m["params"], "device": "cuda:1"}}),
        "its SPGP device is 'cuda:1', which this machine does not have; load it with device='cpu'")


@pytest.mark.parametrize("case", list(CASES))
def test_each_check_of_load_gives_its_reason(saved, tmp_path, case):
    _, path = saved
    change, reason = CASES[case]
    bad = _tamper(path, tmp_path / "bad.npz", **change)
    msg = f"{str(bad)!r} is not a valid gym_transfer.InterTaskMapping file: {reason}"
    with pytest.raises(ValueError, match="^" + re.escape(msg) + "$"):
        InterTaskMapping.load(bad)


def test_a_round_trip_keeps_the_env_ids_the_penalties_and_the_fit_report(saved):
    chi, path = saved
    loaded = InterTaskMapping.load(path)
    assert (loaded.source_.env_id, loaded.target_.env_id) == ("Src-v0", "Tgt-v0")
    assert (loaded.alpha_code_, loaded.alpha_project_) == (chi.alpha_code_, chi.alpha_project_)
    assert loaded.fit_times_ == chi.fit_times_ and loaded.converged_ == chi.converged_
    assert loaded.source_ == chi.source_ and loaded.target_ == chi.target_
    for k in ("source_mean_", "source_scale_", "target_mean_", "target_scale_", "unify_atoms_", "unify_codes_",
              "atoms_", "source_codes_", "target_codes_", "pairs_"):
        np.testing.assert_array_equal(getattr(loaded, k), getattr(chi, k), err_msg=k)
    x = chi.source_.triplets()[:9]
    np.testing.assert_array_equal(loaded.predict(x), chi.predict(x))


def test_load_onto_a_named_device(saved):
    chi, path = saved
    loaded = InterTaskMapping.load(path, device="cpu:0")
    assert (loaded.device, loaded.gp_.device) == ("cpu:0", "cpu:0")
    assert InterTaskMapping.load(path).gp_.device == "cpu"  # the saved one by default


def test_a_callable_metric_is_saved_as_none(tmp_path):
    """It is code, not data: the file keeps the fit (pairs, SPGP), the loaded mapping says metric=None."""
    source, target = synthetic_pair(20, 25, seed=22)
    chi = _fit(source, target, n_atoms=4, n_pseudo_inputs=3, gp_max_iter=2, sc_max_iter=2,
               metric=lambda a, b: float(np.abs(a - b).sum()))
    loaded = InterTaskMapping.load(chi.save(tmp_path / "callable"))
    assert loaded.metric is None and callable(chi.metric)
    np.testing.assert_array_equal(loaded.pairs_, chi.pairs_)
    x = source.triplets()[:5]
    np.testing.assert_array_equal(loaded.predict(x), chi.predict(x))


def test_files_without_env_ids_or_pairs_still_load(saved, tmp_path):
    """Files written before the env ids were saved load with unknown ids; an empty pair
    list is not an index past the samples."""
    chi, path = saved
    old = InterTaskMapping.load(_tamper(path, tmp_path / "old.npz", meta=lambda m: {
        k: v for k, v in m.items() if k != "env_ids"}))
    assert (old.source_.env_id, old.target_.env_id) == (None, None)
    no_pairs = InterTaskMapping.load(_tamper(path, tmp_path / "np.npz",
                                              arrays={"pairs_": lambda a: np.zeros((0, 2), np.int64)}))
    assert no_pairs.pairs_.shape == (0, 2)
    x = chi.source_.triplets()[:4]
    np.testing.assert_array_equal(no_pairs.predict(x), chi.predict(x))


def test_the_file_is_compressed(saved):
    """The two sample pools dominate a mapping's file: save deflates it."""
    _, path = saved
    with zipfile.ZipFile(path) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
