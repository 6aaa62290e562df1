"""FQI / TrFQI in the benchmark: options refused before any run, rows and charges, the
same rows for n_jobs 1 and 2, and resuming a directory."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

import gym_transfer  # noqa: F401
from gym_transfer.benchmark import BenchmarkConfig, read_results, run_benchmark
from gym_transfer.benchmark.runs import KEY

FQI_TINY = {"n_estimators": 3, "max_iter": 4, "tol": 0.0, "min_samples_leaf": 2}
TINY = dict(pairs=("ip-to-cartpole",), regimes=("episodic",), learners=("fqi",), mappings=("reference",),
            grid=(60, 120), seeds=(0,), n_eval_episodes=2, n_source=80, n_target=80, fqi_kwargs=FQI_TINY)
_TIMES = {"learn_time_s", "sample_time_s", "chi_fit_time_s", "run_time_s", "cpu_time_s"}


def test_bad_fqi_options_are_refused_by_the_config(tmp_path: Any) -> None:
    with pytest.raises(TypeError, match="'fqi_kwargs' parameter of BenchmarkConfig must be options of .*n_trees"):
        BenchmarkConfig(learners=("fqi",), fqi_kwargs={"n_trees": 3})
    with pytest.raises(ValueError, match="'fqi_kwargs' parameter of BenchmarkConfig must be valid options .*n_estimators"):
        BenchmarkConfig(learners=("fqi",), fqi_kwargs={"n_estimators": 0})
    with pytest.raises(ValueError, match="'fqi_grid' parameter of BenchmarkConfig"):
        BenchmarkConfig(learners=("fqi",), fqi_grid=(1,))
    BenchmarkConfig(learners=("lspi",), fqi_kwargs={"n_trees": 3})  # FQI's options matter only for FQI
    with pytest.raises(ValueError, match="'ip-to-cartpole' cannot run the 'generative' regime"):
        run_benchmark(BenchmarkConfig(**{**TINY, "regimes": ("generative",)}), tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_fqi_rows_charges_and_iterations(tmp_path: Any, cheap_source_policy: Any) -> None:
    cfg = BenchmarkConfig(**{**TINY, "grid": (500,), "fqi_grid": (60,)})
    assert {s[4] for s in cfg.plan()} == {60}  # the FQI sub-grid, not the grid
    rows = {r["arm"]: r for r in run_benchmark(cfg, tmp_path, verbose=0).rows}
    assert set(rows) == {"random-episodes", "eps-greedy", "nearest:reference", "guided:reference"}
    assert all(not r["error"] for r in rows.values()), [r["error"] for r in rows.values()]
    assert {a: r["algorithm"] for a, r in rows.items()} == {
        "random-episodes": "FQI", "eps-greedy": "FQI", "nearest:reference": "TrFQI", "guided:reference": "FQI"}
    assert {a: r["charged_samples"] for a, r in rows.items()} == {
        "random-episodes": 60, "eps-greedy": 60, "nearest:reference": 80, "guided:reference": 60}
    assert all(r["n_iter"] == 4 for r in rows.values())  # tol=0: exactly max_iter regressions
    assert rows["nearest:reference"]["n_train"] == 60 and rows["nearest:reference"]["n_distinct"] <= 60


def _strip(rows: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
    return {tuple(r[k] for k in KEY): {k: v for k, v in r.items() if k not in _TIMES} for r in rows}


@pytest.mark.slow
def test_fqi_rows_equal_for_n_jobs_1_and_2_and_resume(tmp_path: Any) -> None:
    # MC -> PSU runs both regimes; SARSA's π*_s is cheap in each worker; the paper's χ is fitted in stage 1
    cfg = BenchmarkConfig(**{**TINY, "pairs": ("mc-to-psu",), "regimes": ("generative", "episodic"),
                             "mappings": ("paper",), "n_source": 150, "n_target": 150})
    r1 = run_benchmark(cfg, tmp_path / "a", n_jobs=1, verbose=0)
    r2 = run_benchmark(cfg, tmp_path / "b", n_jobs=2, verbose=0)
    # generative: uniform, simulate, nearest; episodic: random-episodes, eps-greedy, nearest; x 2 n
    assert r1.n_failed == 0 and r1.n_executed == cfg.n_runs == len(r1.rows) == 12
    assert {r["algorithm"] for r in r1.rows} == {"FQI", "TrFQI"}
    a, b = _strip(r1.rows), _strip(r2.rows)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == pytest.approx(b[k], nan_ok=True), k
    # extending the directory by a seed runs that seed only, and keeps the first rows
    more = dataclasses.replace(cfg, seeds=(0, 1))
    r3 = run_benchmark(more, tmp_path / "a", n_jobs=1, verbose=0)
    assert r3.n_executed == 12 and r3.n_skipped == 12
    back = _strip(read_results(tmp_path / "a" / "results.csv"))
    assert len(back) == 24 and all(back[k] == pytest.approx(a[k], nan_ok=True) for k in a)
    with pytest.raises(ValueError, match="other settings \\(differing: fqi_kwargs\\)"):
        run_benchmark(dataclasses.replace(cfg, fqi_kwargs={**FQI_TINY, "max_iter": 5}), tmp_path / "a", verbose=0)
