"""run_sweep's contract beyond its rows: the run order, the config file's checks, messages
and merged settings, the result's fields, failure counts and warnings, the progress bar,
and a backend that cannot stream (chunked).

Written from the mutants of ``experiments/sweep`` that the other sweep tests let
through (docs/testing.md, session 9). Only the cheap baseline ``random-uniform`` runs
here, so no χ is fit.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import time
import warnings
from pathlib import Path

import pytest
from _sweep_rows import comparable

import gym_transfer.experiments.sweep as sweep_mod
from gym_transfer.experiments import SweepConfig, register_method, run_sweep
from gym_transfer.experiments.methods import _REGISTRY, random_method
from gym_transfer.experiments.records import run_key

CHEAP = dict(methods=("random-uniform",), grid=(60, 80), seeds=(0,), n_eval_episodes=2, max_control_steps=50,
             n_source=300, n_target=200, sarsa_episodes=20)


def test_plan_runs_puts_the_largest_sample_count_first():
    cfg = SweepConfig(**{**CHEAP, "grid": (200, 600, 400), "seeds": (1, 0), "methods": ("random-uniform",
                                                                                    "random-episodes")})
    assert sweep_mod.plan_runs(cfg) == [
        (m, n, s) for n in (600, 400, 200) for s in (1, 0) for m in ("random-uniform", "random-episodes")
    ]


def test_a_config_file_of_another_format_is_refused_with_its_reason(tmp_path):
    path = tmp_path / sweep_mod.CONFIG_NAME
    path.write_text(json.dumps({"format": "something else", "config": {}}))
    with pytest.raises(ValueError) as err:
        run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=0)
    assert str(err.value) == f"{path} is not a valid sweep config file: not a sweep config"
    path.write_text("{not json")
    with pytest.raises(ValueError, match=f"^{path} is not a valid sweep config file: Expecting property name"):
        run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=0)
    assert not (tmp_path / "results.csv").exists()


def test_other_settings_are_refused_naming_exactly_the_differing_ones(tmp_path):
    sweep_mod._check_config_file(tmp_path, SweepConfig(**CHEAP))
    other = SweepConfig(**{**CHEAP, "n_eval_episodes": 3, "max_control_steps": 60})
    with pytest.raises(ValueError) as err:
        run_sweep(other, tmp_path, verbose=0)
    assert str(err.value) == (
        f"{tmp_path} holds a sweep run with other settings (differing: max_control_steps, n_eval_episodes). "
        "Use another output directory, or the same settings to resume or extend it."
    )


def test_an_extended_sweep_records_the_union_of_its_grid_seeds_and_methods(tmp_path):
    first = SweepConfig(**{**CHEAP, "grid": (80, 60), "seeds": (3, 1), "methods": ("random-uniform",)})
    sweep_mod._check_config_file(tmp_path, first)
    more = first.replace(grid=(100, 60), seeds=(2, 1), methods=("random-episodes", "random-uniform"))
    sweep_mod._check_config_file(tmp_path, more)
    saved = json.loads((tmp_path / sweep_mod.CONFIG_NAME).read_text())
    assert saved["format"] == "gym_transfer.experiments.SweepConfig" and saved["version"] == 1
    merged = SweepConfig.from_dict(saved["config"])
    assert merged.grid == (60, 80, 100)  # sorted union
    assert merged.seeds == (3, 1, 2)  # first seen first
    assert merged.methods == ("random-uniform", "random-episodes")
    assert merged.result_key() == first.result_key()


def test_the_result_names_its_files_and_its_wall_time(tmp_path):
    t0 = time.perf_counter()
    res = run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=0)
    elapsed = time.perf_counter() - t0
    assert res.out_dir == tmp_path and res.csv_path == tmp_path / "results.csv"
    assert 0 < res.wall_time_s <= elapsed
    assert res.n_executed == 2 and res.n_skipped == 0 and res.n_failed == 0


@pytest.fixture
def failing_method():
    reason = "deliberate failure " + "x" * 400  # longer than the 300 characters a warning keeps

    def boom(ctx):
        raise RuntimeError(reason)

    register_method("test-fails-long", boom, kind="baseline", description="always fails", overwrite=True)
    try:
        yield "test-fails-long"
    finally:
        _REGISTRY.pop("test-fails-long", None)


def test_every_failed_run_is_counted_and_warned_at_the_callers_line(tmp_path, failing_method):
    cfg = SweepConfig(**{**CHEAP, "methods": (failing_method,)})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = run_sweep(cfg, tmp_path, verbose=0)
    assert res.n_failed == 2 and res.n_executed == 2
    failed = [w for w in rec if issubclass(w.category, RuntimeWarning) and "failed:" in str(w.message)]
    assert len(failed) == 2
    rows = {run_key(r): r for r in res.rows}
    for w in failed:
        key = next(k for k in rows if str(w.message).startswith(f"run {k} failed: "))
        assert str(w.message) == f"run {key} failed: {rows[key]['error'][:300]}"
        assert len(rows[key]["error"]) > 300
        assert w.filename == __file__  # the user's line, not the package's
        assert w.category is RuntimeWarning


def test_the_progress_bar_counts_each_run_once_and_shows_the_last(tmp_path, capsys):
    run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=1)
    err = capsys.readouterr().err
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("runs: 100%") and "| 2/2 [" in last
    assert "random-uniform n=" in last and " steps" in last


def test_verbose_0_prints_nothing(tmp_path, capsys):
    run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=0)
    assert capsys.readouterr().err == ""


_UNIFORM = random_method("uniform")


def _uniform_noting_its_process(ctx):
    """random-uniform, leaving a file named after the process that ran it (module level: pickled by name)."""
    (Path(os.environ["GYM_TRANSFER_TEST_PIDS"]) / f"{os.getpid()}-{ctx.n_samples}").touch()
    return _UNIFORM(ctx)


def test_a_backend_that_cannot_stream_runs_in_chunks_in_workers_and_gives_the_same_rows(tmp_path, monkeypatch):
    register_method("test-uniform-pid", _uniform_noting_its_process, kind="baseline", description="notes its pid",
                    overwrite=True)
    try:
        cfg = SweepConfig(**{**CHEAP, "methods": ("test-uniform-pid",), "grid": (60, 70, 80)})
        pids = {}
        for name, kwargs in (("one", {"n_jobs": 1}), ("mp", {"n_jobs": 2, "backend": "multiprocessing"}),
                             ("threads", {"n_jobs": 2, "backend": "threading"})):
            (tmp_path / f"pids-{name}").mkdir()
            monkeypatch.setenv("GYM_TRANSFER_TEST_PIDS", str(tmp_path / f"pids-{name}"))
            res = run_sweep(cfg, tmp_path / name, verbose=0, **kwargs)
            assert res.n_executed == 3 and res.n_failed == 0
            pids[name] = ({int(p.name.split("-")[0]) for p in (tmp_path / f"pids-{name}").iterdir()}, res.rows)
        assert pids["one"][0] == {os.getpid()}
        assert os.getpid() not in pids["mp"][0]  # n_jobs=2 ran them in worker processes
        assert len(list((tmp_path / "pids-mp").iterdir())) == 3
        assert pids["threads"][0] == {os.getpid()}  # the threading backend, as asked: threads of this process
        assert comparable(pids["threads"][1]) == comparable(pids["one"][1])
        assert comparable(pids["mp"][1]) == comparable(pids["one"][1])
    finally:
        _REGISTRY.pop("test-uniform-pid", None)


def _failing_artefacts(config, out_dir, seed):
    raise RuntimeError("no χ today")


def test_a_seed_whose_artefacts_fail_fails_its_runs_and_warns_at_the_callers_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep_mod, "build_seed_artefacts", _failing_artefacts)
    cfg = SweepConfig(**{**CHEAP, "methods": ("trlspi-nearest", "random-uniform")})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = run_sweep(cfg, tmp_path, verbose=1)
    bars = capsys.readouterr().err.replace("\r", "\n").splitlines()
    seed_bar = [b for b in bars if b.startswith("π*_s and χ per seed:")]
    assert seed_bar and seed_bar[-1].startswith("π*_s and χ per seed: 100%") and "| 1/1 [" in seed_bar[-1]
    seed_warnings = [w for w in rec if str(w.message) == "artefacts of seed 0 failed: RuntimeError: no χ today"]
    assert len(seed_warnings) == 1 and seed_warnings[0].filename == __file__
    assert seed_warnings[0].category is RuntimeWarning
    assert res.n_failed == 2  # the two TrLSPI runs; the baseline runs without artefacts
    errors = {run_key(r): r["error"] for r in res.rows}
    assert errors == {("trlspi-nearest", 60, 0): "artefacts of seed 0 failed: RuntimeError: no χ today",
                      ("trlspi-nearest", 80, 0): "artefacts of seed 0 failed: RuntimeError: no χ today",
                      ("random-uniform", 60, 0): "", ("random-uniform", 80, 0): ""}


@pytest.mark.parametrize("n_jobs", [0, True, "2", 1.5, None])
def test_n_jobs_must_be_a_non_zero_int(tmp_path, n_jobs):
    with pytest.raises(ValueError) as err:
        run_sweep(SweepConfig(**CHEAP), tmp_path, n_jobs=n_jobs, verbose=0)
    assert str(err.value) == f"The 'n_jobs' parameter of run_sweep must be a non-zero int. Got {n_jobs!r} instead."
    assert not (tmp_path / "config.json").exists()


def test_the_defaults_warn_nothing(tmp_path):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=0)
    assert res.n_failed == 0
    assert [str(w.message) for w in rec if issubclass(w.category, (FutureWarning, DeprecationWarning))] == []


def test_failed_artefacts_quietly_at_verbose_0_and_in_chunks_on_a_non_streaming_backend(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sweep_mod, "build_seed_artefacts", _failing_artefacts)  # forked workers inherit it
    cfg = SweepConfig(**{**CHEAP, "methods": ("trlspi-nearest",), "seeds": (0, 1, 2)})
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = run_sweep(cfg, tmp_path, n_jobs=2, backend="multiprocessing", verbose=0)
    assert capsys.readouterr().err == ""
    assert res.n_failed == 6
    assert sorted(str(w.message) for w in rec if "artefacts of seed" in str(w.message)) == [
        f"artefacts of seed {s} failed: RuntimeError: no χ today" for s in (0, 1, 2)]


def test_resume_false_names_the_backup_by_its_time(tmp_path):
    cfg = SweepConfig(**CHEAP)
    run_sweep(cfg, tmp_path, verbose=0)
    run_sweep(cfg, tmp_path, resume=False, verbose=0)
    names = [p.name for p in tmp_path.glob("results.csv.*")]
    assert len(names) == 1 and re.fullmatch(r"results\.csv\.\d{8}-\d{6}\.bak", names[0]), names


def test_a_missing_nested_out_dir_is_created(tmp_path):
    out = tmp_path / "a" / "b" / "c"
    res = run_sweep(SweepConfig(**CHEAP), out, verbose=0)
    assert (out / "results.csv").exists() and res.n_executed == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"backend": "nope"}, "The 'backend' parameter of run_sweep must be one of {backends}. Got 'nope' instead."),
        ({"scheduler": "tcp://x:1"},
         "The 'scheduler' parameter of run_sweep must be given only with backend='dask'. Got 'tcp://x:1' instead."),
        ({"threads_per_run": 0}, "The 'threads_per_run' parameter of run_sweep must be an int >= 1. Got 0 instead."),
    ],
)
def test_bad_arguments_are_refused_with_the_whole_message(tmp_path, kwargs, message):
    with pytest.raises(ValueError) as err:
        run_sweep(SweepConfig(**CHEAP), tmp_path, verbose=0, **kwargs)
    assert str(err.value) == message.format(backends=sweep_mod.available_backends())


def test_threads_per_run_none_is_accepted_and_other_values_warn_that_they_do_nothing(tmp_path):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        a = run_sweep(SweepConfig(**CHEAP), tmp_path / "none", threads_per_run=None, verbose=0)
        b = run_sweep(SweepConfig(**CHEAP), tmp_path / "two", threads_per_run=2, verbose=0)
    assert a.n_failed == 0 and b.n_failed == 0
    future = [w for w in rec if issubclass(w.category, FutureWarning)]
    assert [str(w.message) for w in future] == [
        "The 'threads_per_run' parameter of run_sweep has no effect and will be removed: every computation runs "
        "on one BLAS / torch thread so that results do not depend on it. Got 2."]
    assert comparable(a.rows) == comparable(b.rows)


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="dask.distributed not installed")
def test_a_dask_scheduler_address_is_the_cluster_connected_to(tmp_path, monkeypatch):
    import distributed

    class Connected(Exception):
        pass

    def client(*args, **kwargs):
        raise Connected(args)

    monkeypatch.setattr(distributed, "Client", client)
    with pytest.raises(Connected) as got:
        run_sweep(SweepConfig(**CHEAP), tmp_path, backend="dask", scheduler="tcp://127.0.0.1:1", verbose=0)
    assert got.value.args[0] == ("tcp://127.0.0.1:1",)
