"""Tiny sweeps with the real environments, LSPI, SARSA(λ), χ and TrLSPI."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import shutil

import pytest
from _sweep_rows import comparable

import gym_transfer.experiments.sweep as sweep_mod
from gym_transfer.experiments import (
    COLUMNS,
    SweepConfig,
    read_rows,
    register_method,
    run_sweep,
    write_report,
)
from gym_transfer.experiments.methods import _REGISTRY, random_method
from gym_transfer.experiments.pipeline import artefact_dir

BASELINES = ("random-uniform", "random-episodes")
METHODS = (*BASELINES, "trlspi-nearest", "trlspi-simulate")
# χ small enough to fit in about a second
TINY = dict(
    grid=(200, 400), seeds=(0, 1), n_eval_episodes=3, max_control_steps=400,
    n_source=300, n_target=200, sarsa_episodes=20,
    mapping_kwargs={"n_atoms": 20, "n_pseudo_inputs": 20, "gp_max_iter": 20, "sc_max_iter": 5},
)


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    cfg = SweepConfig(methods=METHODS, **TINY)
    return cfg, out, run_sweep(cfg, out, n_jobs=1, verbose=0)


def test_tiny_sweep_writes_schema_plot_and_table(tiny_sweep):
    cfg, out, res = tiny_sweep
    assert res.n_executed == cfg.n_runs == 16 and res.n_failed == 0
    with (out / "results.csv").open() as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == COLUMNS
        raw = list(reader)
    assert len(raw) == 16
    rows = read_rows(out / "results.csv")
    assert {(r["method"], r["n_samples"], r["seed"]) for r in rows} == {
        (m, n, s) for m in METHODS for n in cfg.grid for s in cfg.seeds
    }
    for r in rows:
        assert r["error"] == ""
        assert 1 <= r["control_steps"] <= cfg.max_control_steps
        assert r["eval_episodes"] == 3 and r["n_train"] == r["n_samples"]
        assert r["lspi_iterations"] >= 1 and r["lspi_time_s"] > 0
        assert 0 < r["diag_action_share_min"] <= 0.5
        transfer = r["method"].startswith("trlspi")
        assert r["kind"] == ("transfer" if transfer else "baseline")
        for col in ("chi_fit_time_s", "diag_pool_share", "diag_chi_std_mean"):
            assert (r[col] >= 0) if transfer else math.isnan(r[col]), (r["method"], col)
    # uniform-state samples cover the sampling box; episodes from near upright do not
    spread = {r["method"]: r["diag_box_spread_mean"] for r in rows}
    assert spread["random-uniform"] > 0.9 > 0.7 > spread["random-episodes"]
    # one π*_s, χ and source pool per seed, saved in the areas' formats
    for s in cfg.seeds:
        meta = json.loads((artefact_dir(out, s) / "meta.json").read_text())
        assert meta["format"] == "gym_transfer.experiments.SeedArtefacts" and meta["pool_size"] == 400
        assert {"sarsa", "mapping", "source_pool"} == set(meta["files"])
        assert all((artefact_dir(out, s) / f).exists() for f in meta["files"].values())
    files = write_report(out)
    assert files.plot_png.exists() and files.plot_png.stat().st_size > 10_000
    md = files.table_md.read_text()
    assert ("| quantity | paper: transfer | paper: random | ours: Random, uniform states | ours: Random, episodes "
            "| ours: TrLSPI, nearest | ours: TrLSPI, simulate |") in md
    assert "## The paper's conclusions" in md
    for c in (1, 2, 3):  # each conclusion tested for each TrLSPI mode
        assert f"| {c} | TrLSPI, nearest |" in md and f"| {c} | TrLSPI, simulate |" in md


def test_artefacts_are_built_once_and_reused(tiny_sweep, tmp_path, monkeypatch):
    cfg, out, _ = tiny_sweep
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    mapping_file = artefact_dir(copy, 0) / "mapping.npz"
    before = mapping_file.stat().st_mtime_ns
    import gym_transfer.experiments.pipeline as pipeline

    def no_fit(*args, **kwargs):
        raise AssertionError("χ was fit again")

    monkeypatch.setattr(pipeline, "fit_mapping", no_fit)
    # a longer grid re-collects only the source pool; χ and π*_s are reused
    res = run_sweep(cfg.replace(grid=(200, 400, 600)), copy, verbose=0)
    assert res.n_executed == 8 and res.n_failed == 0
    assert mapping_file.stat().st_mtime_ns == before
    assert json.loads((artefact_dir(copy, 0) / "meta.json").read_text())["pool_size"] == 600


def test_resume_skips_finished_runs(tmp_path, monkeypatch):
    calls = []
    real = sweep_mod.execute_run

    def counting(spec, config, n, seed, *args, **kwargs):
        calls.append((spec.name, n, seed))
        return real(spec, config, n, seed, *args, **kwargs)

    monkeypatch.setattr(sweep_mod, "execute_run", counting)
    cfg = SweepConfig(methods=("random-uniform",), **{**TINY, "seeds": (0,)})
    run_sweep(cfg, tmp_path, verbose=0)
    assert len(calls) == 2
    res = run_sweep(cfg, tmp_path, verbose=0)
    assert len(calls) == 2 and res.n_skipped == 2 and res.n_executed == 0
    # extending the sweep (a seed, a sample count) computes only the new runs
    res = run_sweep(cfg.replace(seeds=(0, 1), grid=(200, 400, 600)), tmp_path, verbose=0)
    assert len(calls) == 2 + 4 and res.n_skipped == 2 and len(res.rows) == 6
    assert len(read_rows(tmp_path / "results.csv")) == 6


def test_interrupted_sweep_resumes_where_it_stopped(tmp_path, monkeypatch):
    real = sweep_mod.execute_run
    calls = []

    def dies_on_third(spec, config, n, seed, *args, **kwargs):
        calls.append(n)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(spec, config, n, seed, *args, **kwargs)

    monkeypatch.setattr(sweep_mod, "execute_run", dies_on_third)
    cfg = SweepConfig(methods=BASELINES, **{**TINY, "seeds": (0,)})
    with pytest.raises(KeyboardInterrupt):
        run_sweep(cfg, tmp_path, verbose=0)
    assert len(read_rows(tmp_path / "results.csv")) == 2  # appended as they finished
    monkeypatch.setattr(sweep_mod, "execute_run", real)
    res = run_sweep(cfg, tmp_path, verbose=0)
    assert res.n_executed == 2 and res.n_skipped == 2


# warnings.catch_warnings is process-wide, so with runs in threads (threading backend, Dask
# with processes=False) the solvers' convergence warnings, recorded or silenced per run,
# can escape from one thread while another holds the filters
THREADED = [
    pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning"),
    pytest.mark.filterwarnings("ignore::gym_transfer.agents.ConvergenceWarning"),
]


@THREADED[0]
@THREADED[1]
def test_same_seeds_same_rows(tiny_sweep, tmp_path):
    cfg, _, res = tiny_sweep
    again = run_sweep(cfg, tmp_path, n_jobs=2, backend="threading", verbose=0)
    assert comparable(again.rows) == comparable(res.rows)
    other = run_sweep(cfg.replace(base_seed=1), tmp_path / "other", verbose=0)
    assert comparable(other.rows) != comparable(res.rows)


def test_failed_run_is_recorded_and_retried(tmp_path):
    def boom(ctx):
        raise RuntimeError("deliberate failure")

    register_method("test-fails", boom, kind="baseline", description="always fails", overwrite=True)
    try:
        cfg = SweepConfig(methods=("test-fails",), **{**TINY, "seeds": (0,), "grid": (200,)})
        with pytest.warns(RuntimeWarning, match="deliberate failure"):
            res = run_sweep(cfg, tmp_path, verbose=0)
        assert res.n_failed == 1 and "RuntimeError: deliberate failure" in res.rows[0]["error"]
        register_method("test-fails", random_method("uniform"), kind="baseline", description="fixed", overwrite=True)
        res = run_sweep(cfg, tmp_path, verbose=0)
        assert res.n_executed == 1 and res.rows[0]["error"] == ""
    finally:
        _REGISTRY.pop("test-fails", None)


def test_sweep_refuses_a_directory_of_other_settings(tiny_sweep):
    cfg, out, _ = tiny_sweep
    with pytest.raises(ValueError, match="other settings.*n_eval_episodes"):
        run_sweep(cfg.replace(n_eval_episodes=4), out, verbose=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"backend": "nope"}, "'backend' parameter of run_sweep must be one of"),
        ({"n_jobs": 0}, "'n_jobs' parameter of run_sweep"),
        ({"scheduler": "tcp://x:1"}, "'scheduler' parameter of run_sweep must be given only with backend='dask'"),
    ],
)
def test_sweep_rejects_bad_arguments(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        run_sweep(SweepConfig(**TINY), tmp_path, **kwargs)


def test_unknown_method_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="Unknown method 'nope'. Registered methods: random-uniform"):
        run_sweep(SweepConfig(methods=("nope",), **TINY), tmp_path)


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="dask.distributed not installed")
@THREADED[0]
@THREADED[1]
def test_tiny_sweep_on_a_local_dask_cluster(tiny_sweep, tmp_path):
    from distributed import Client, LocalCluster

    cfg, _, res = tiny_sweep
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster, Client(cluster):
        on_dask = run_sweep(cfg, tmp_path, backend="dask", verbose=0)
    assert on_dask.n_executed == 16 and on_dask.n_failed == 0
    assert comparable(on_dask.rows) == comparable(res.rows)
