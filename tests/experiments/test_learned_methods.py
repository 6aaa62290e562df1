"""TrLSPI through fit_mapping's other learners in the sweep (gym_transfer/experiments/learned.py)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401
from gym_transfer import collect_transitions
from gym_transfer.experiments import SweepConfig, get_method, register_method, run_sweep
from gym_transfer.experiments import learned as learned_mod
from gym_transfer.experiments.learned import LEARNED, learned_mapping, learned_method
from gym_transfer.mapping import fit_mapping

FAST = {"dynamics": {"n_steps": 15, "n_restarts": 2, "screen_steps": 5, "max_candidates": 64, "n_train": 200},
        "gromov-wasserstein": {"n_subsample": 60, "n_pseudo_inputs": 10, "gp_max_iter": 5, "gw_max_iter": 10}}


class _Base:  # what learned_mapping reads of the seed's χ: the samples it was fit on
    def __init__(self, source, target):
        self.source_, self.target_ = source, target


@pytest.fixture(scope="module")
def samples():
    src = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 300, seed=0, states="uniform")
    tgt = collect_transitions(gym.make("PoleSwingUp-v0"), 200, seed=1, states="uniform")
    return src, tgt


@pytest.mark.parametrize("learner", ["dynamics", "gromov-wasserstein"])
def test_learned_mapping_fits_on_the_seeds_samples_once_and_caches(samples, tmp_path, learner, monkeypatch):
    src, tgt = samples

    class Art:
        root = Path(tmp_path)
        meta = {"seeds": {"chi_fit": 7}}
        mapping = _Base(src, tgt)

    monkeypatch.setattr(learned_mod, "_MEMO", {})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chi, t_fit = learned_mapping(Art, learner, FAST[learner])
        # the same learner on the same samples with the seed's χ fit seed: only the learner differs
        direct = fit_mapping(src, tgt, method=learner, random_state=7, **FAST[learner])
    X = src.triplets()[:50]
    np.testing.assert_allclose(chi.predict(X), direct.predict(X), rtol=1e-10, atol=1e-10)
    assert learned_mapping(Art, learner, FAST[learner])[0] is chi  # memoised in the process
    files = sorted(p.name for p in tmp_path.glob(f"mapping_{learner}_*"))
    assert [f.rsplit(".", 1)[1] for f in files if not f.endswith(".lock")] == ["json", "npz"]
    meta = json.loads(next(tmp_path.glob(f"mapping_{learner}_*.json")).read_text())
    assert meta["fit_time_s"] == t_fit > 0 and meta["random_state"] == 7 and meta["options"] == FAST[learner]
    # a new process (empty memo) loads the fit from disk instead of fitting again
    monkeypatch.setattr(learned_mod, "_MEMO", {})
    monkeypatch.setattr(learned_mod, "time", None)  # fitting again would call time.perf_counter
    again, t_again = learned_mapping(Art, learner, FAST[learner])
    assert again is not chi and t_again == t_fit
    np.testing.assert_allclose(again.predict(X), chi.predict(X), rtol=1e-12, atol=1e-12)
    # other options are another fit, in another file
    monkeypatch.setattr(learned_mod, "time", __import__("time"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        learned_mapping(Art, learner, {**FAST[learner], "verbose": 0})
    assert len(list(tmp_path.glob(f"mapping_{learner}_*.npz"))) == 2
    # after a change to the mapping code the cached fit is stale: fitted again, not loaded
    import gym_transfer.mapping.fit as fit_mod

    assert meta["code"] == fit_mod.code_revision()
    monkeypatch.setattr(learned_mod, "_MEMO", {})
    monkeypatch.setattr(fit_mod, "code_revision", lambda: "0badc0de")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        learned_mapping(Art, learner, FAST[learner])
    meta_path = next(p for p in tmp_path.glob(f"mapping_{learner}_*.json")
                     if json.loads(p.read_text())["options"] == FAST[learner])
    assert json.loads(meta_path.read_text())["code"] == "0badc0de"


def test_builtin_learned_methods():
    from gym_transfer.experiments.report import METHOD_LABELS

    assert all(METHOD_LABELS.get(name, name) != name for name in LEARNED)  # human names in figures and tables
    assert set(LEARNED) == {"trlspi-gw-nearest", "trlspi-gw-simulate", "trlspi-dynamics-nearest",
                            "trlspi-dynamics-simulate"}
    for name, (build, _) in LEARNED.items():
        spec = get_method(name)
        assert spec.build is build and spec.kind == "transfer" and spec.needs_artefacts
        learner = "dynamics" if "dynamics" in name else "gromov-wasserstein"
        assert dict(spec.params) == {"learner": learner, "mode": name.rsplit("-", 1)[1], "mapping_options": {}}


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"learner": "paper"}, ValueError, "learner"),
    ({"learner": "dynamic"}, ValueError, "learner"),
    ({"learner": "dynamics", "mode": "nearst"}, ValueError, "mode"),
    ({"learner": "dynamics", "mapping_options": {"n_steps": np.int64(3).reshape(1)}}, TypeError, "mapping_options"),
])
def test_learned_method_bad_input(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        learned_method(**kwargs)


def test_tiny_sweep_with_a_learned_mapping(tmp_path):
    name = "test-trlspi-dynamics-simulate-fast"
    register_method(name, learned_method("dynamics", "simulate", FAST["dynamics"]), kind="transfer",
                    description="fast dynamics learner", overwrite=True)
    cfg = SweepConfig(grid=(200,), seeds=(0,), methods=("random-uniform", name), n_eval_episodes=2,
                      max_control_steps=200, n_source=300, n_target=200, sarsa_episodes=10,
                      mapping_kwargs={"n_atoms": 20, "n_pseudo_inputs": 20, "gp_max_iter": 10, "sc_max_iter": 5})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_sweep(cfg, tmp_path, verbose=0)
    assert res.n_failed == 0, [r["error"] for r in res.rows]
    row = next(r for r in res.rows if r["method"] == name)
    meta = json.loads(next((tmp_path / "artefacts" / "seed_0000").glob("mapping_dynamics_*.json")).read_text())
    paper_chi = json.loads((tmp_path / "artefacts" / "seed_0000" / "meta.json").read_text())["chi_fit_time_s"]
    assert float(row["chi_fit_time_s"]) == pytest.approx(meta["fit_time_s"]) != pytest.approx(paper_chi)
    assert json.loads(row["params"])["learner"] == "dynamics" and int(row["n_train"]) == 200


def test_figure_of_a_sweep_without_the_papers_modes(tmp_path, monkeypatch):
    # The learned-mapping sweep runs neither trlspi-nearest nor trlspi-simulate: its first column is
    # not "the paper's comparison", and the paper's TrLSPI markers are not drawn in a learner's colour.
    from matplotlib.colors import to_rgba

    from gym_transfer.experiments.report import plot_results
    from tests.experiments.test_report_synthetic import _capture_figure, _rows

    rename = {"trlspi-nearest": "trlspi-gw-nearest", "trlspi-simulate": "trlspi-gw-simulate"}
    base = _rows(100, -3, -2, seeds=3)
    rows = [{**r, "method": rename.get(r["method"], r["method"])} for r in base]
    rows += [{**r, "method": m} for m in ("trlspi-dynamics-nearest", "trlspi-dynamics-simulate")
             for r in base if r["method"] == "trlspi-simulate"]
    saved = _capture_figure(monkeypatch)
    plot_results(rows, tmp_path / "fig.png", max_control_steps=3000)
    (fig,) = saved
    # one column per learner, each with both random schemes, titled by what it compares
    assert [ax.get_title(loc="center") for ax in fig.axes[:2]] == [
        "TrLSPI through a Gromov–Wasserstein χ (beyond the paper)",
        "TrLSPI through a dynamics-consistent affine χ (beyond the paper)"]
    for ax, learner in zip(fig.axes[:2], ("GW", "dynamics"), strict=True):
        labels = sorted(ln.get_label().split(" (")[0] for ln in ax.get_lines() if len(ln.get_xdata()) > 1
                        and not ln.get_label().startswith("_"))
        assert labels == ["Random, episodes", "Random, uniform states",
                          f"TrLSPI, nearest, {learner} χ", f"TrLSPI, simulate, {learner} χ"]
    legend = fig.axes[2].get_legend()
    star = next(h for t, h in zip(legend.get_texts(), legend.legend_handles, strict=True)
                if t.get_text().endswith("TrLSPI"))
    assert to_rgba(star.get_color()) == to_rgba("k")


def test_panel_groups_one_column_per_family_with_its_title():
    # --methods all: the paper's modes, then each learner, then the variants, each column with a
    # reference baseline and a title naming what it compares.
    from gym_transfer.experiments.report import MAX_CURVES, _panel_groups, _panel_title

    base = ["random-uniform", "random-episodes"]
    paper = ["trlspi-nearest", "trlspi-simulate"]
    gw = ["trlspi-gw-nearest", "trlspi-gw-simulate"]
    dyn = ["trlspi-dynamics-nearest", "trlspi-dynamics-simulate"]
    var = ["trlspi-simulate-allactions", "trlspi-nearest-unique-mix50"]
    methods = [*base, *var[:1], *paper, *dyn, *gw, *var[1:]]  # registry order need not be family order
    kinds = {m: "baseline" if m in base else "transfer" for m in methods}
    groups = _panel_groups(methods, kinds)
    assert groups == [[*base, *paper], [*base, *dyn], [*base, *gw], [*base, *var]]
    assert all(len(g) <= MAX_CURVES for g in groups)
    assert [_panel_title(g, kinds) for g in groups] == [
        "the paper's comparison: random samples vs TrLSPI through its χ",
        "TrLSPI through a dynamics-consistent affine χ (beyond the paper)",
        "TrLSPI through a Gromov–Wasserstein χ (beyond the paper)",
        "the paper's TrLSPI with options beyond the paper (docs/variants.md)"]
    # a family longer than a column keeps its overflow in a further column with the reference
    many = [*base, *paper, *var, "trlspi-simulate-allactions-mix50", "trlspi-simulate-posterior-allactions"]
    groups = _panel_groups(many, {m: "baseline" if m in base else "transfer" for m in many})
    assert groups[0] == [*base, *paper] and groups[1][0] == "random-uniform" and len(groups[1]) == MAX_CURVES
    assert sorted(m for g in groups for m in g if m not in base) == sorted(many[2:])
