"""Run a whole benchmark in parallel, resumably: :func:`run_benchmark`.

The machinery is the reproduction sweep's (:mod:`gym_transfer.experiments.sweep`,
:mod:`~gym_transfer.experiments.records`): joblib (or Dask) tasks, rows appended to
``<out>/results.csv`` as runs finish, a ``config.json`` that refuses to mix settings,
and runs with an error-free row skipped on resume. Stage 1 fits each seed's paper χ
(one per pair, regime and seed; saved under ``<out>/artefacts``), stage 2 runs.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from joblib import delayed
from tqdm.auto import tqdm

from gym_transfer._io import atomic_write
from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import param_error
from gym_transfer.benchmark.config import LEARNED_MAPPINGS, BenchmarkConfig
from gym_transfer.benchmark.runs import COLUMN_DOCS, KEY, build_mapping, empty_row, execute_run
from gym_transfer.experiments.records import append_rows, finished_keys, read_rows, run_key
from gym_transfer.experiments.sweep import _joblib_backend, _stream, available_backends

__all__ = ["BenchmarkResult", "run_benchmark", "CSV_NAME", "read_results"]

CSV_NAME = "results.csv"
_CONFIG_NAME = "config.json"
_FORMAT = "gym_transfer.benchmark.BenchmarkConfig"
_OWNER = "run_benchmark"


@dataclass
class BenchmarkResult:
    """What :func:`run_benchmark` did (``rows``: this config's rows of the CSV)."""

    out_dir: Path
    csv_path: Path
    rows: list[dict[str, Any]]
    n_executed: int
    n_skipped: int
    n_failed: int
    wall_time_s: float


def read_results(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The benchmark CSV's rows with their types (the last row of each run)."""
    return read_rows(path, schema=COLUMN_DOCS, key=KEY)


def _check_config_file(out: Path, config: BenchmarkConfig) -> None:
    """Refuse a directory written with other result settings; keep the configs that ran.

    The configs of earlier invocations are kept apart (``"previous"``) rather than merged:
    their union (every pair × every regime) need not be a valid config.
    """
    path = out / _CONFIG_NAME
    previous: list[dict[str, Any]] = []
    if path.exists():
        try:
            saved = json.loads(path.read_text())
            if saved.get("format") != _FORMAT:
                raise ValueError("not a benchmark config")
            old = BenchmarkConfig.from_dict(saved["config"])
            previous = list(saved.get("previous", []))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path} is not a valid benchmark config file: {exc}") from exc
        if old.result_key() != config.result_key():
            diff = sorted(k for k in config.result_key() if config.result_key()[k] != old.result_key().get(k))
            raise ValueError(
                f"{out} holds a benchmark run with other settings (differing: {', '.join(diff)}). "
                "Use another output directory, or the same settings to resume or extend it."
            )
        if old != config:
            previous.append(old.to_dict())
    payload = {"format": _FORMAT, "version": 1, "config": config.to_dict(), "previous": previous}
    with atomic_write(path, "w") as fh:
        fh.write(json.dumps(payload, indent=2))


def _mapping_task(config: BenchmarkConfig, out: str, pair: str, regime: str, mapping: str,
                  seed: int) -> tuple[tuple[str, str, str, int], str]:
    try:
        with deterministic_threads():
            build_mapping(config, out, pair, regime, mapping, seed)
        return (pair, regime, mapping, seed), ""
    except Exception as exc:
        return (pair, regime, mapping, seed), (f"{mapping} χ of {pair}/{regime}/seed {seed} failed: "
                                               f"{type(exc).__name__}: {exc}")


def run_benchmark(
    config: BenchmarkConfig,
    out_dir: str | os.PathLike[str],
    *,
    n_jobs: int = 1,
    backend: str | None = None,
    resume: bool = True,
    verbose: int = 1,
) -> BenchmarkResult:
    """Run (or resume) every run of ``config`` into ``out_dir``.

    Parameters
    ----------
    config : BenchmarkConfig
        Validated on construction: bad pairs, regimes and learners fail before this.
    out_dir : path-like
        Holds ``results.csv``, ``config.json`` and ``artefacts/``.
    n_jobs : int
        Parallel runs (joblib's ``n_jobs``). Rows do not depend on it.
    backend : str, optional
        A joblib backend or "dask" (as :func:`gym_transfer.experiments.run_sweep`).
    resume : bool
        Skip runs with an error-free row; False moves an existing CSV aside.
    verbose : int
        0 silent, 1 progress bars.

    Returns
    -------
    BenchmarkResult
    """
    t_start = time.perf_counter()
    if not isinstance(config, BenchmarkConfig):
        raise param_error("config", _OWNER, "a BenchmarkConfig", type(config).__name__, TypeError)
    if n_jobs == 0 or isinstance(n_jobs, bool) or not isinstance(n_jobs, int):
        raise param_error("n_jobs", _OWNER, "a non-zero int", n_jobs)
    if backend is not None and backend not in available_backends():
        raise param_error("backend", _OWNER, f"one of {available_backends()}", backend)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / CSV_NAME
    _check_config_file(out, config)
    if not resume and csv_path.exists():
        csv_path.rename(out / f"{CSV_NAME}.{time.strftime('%Y%m%d-%H%M%S')}.bak")
    planned = config.plan()
    done = finished_keys(csv_path, schema=COLUMN_DOCS, key=KEY) if resume else set()
    todo = [k for k in planned if k not in done]
    n_failed = 0
    # pinned here too, as run_sweep is: OpenBLAS obeys only the main thread, whose count
    # the threading backend's workers share
    with deterministic_threads(), _joblib_backend(backend, n_jobs, None) as pkw:
        # 1. each learned χ of each (pair, regime, seed), once, saved
        chis = sorted({(p, r, a.split(":")[1], s) for (p, r, _, a, _, s) in todo
                       if ":" in a and a.split(":")[1] in LEARNED_MAPPINGS})
        errors: dict[tuple[str, str, str, int], str] = {}
        if chis:
            tasks = [delayed(_mapping_task)(config, str(out), p, r, m, s) for p, r, m, s in chis]
            with tqdm(total=len(tasks), desc="fit χ per pair, regime, seed", disable=verbose <= 0) as bar:
                for key, err in _stream(pkw, tasks, chunk=max(1, abs(n_jobs))):
                    if err:
                        errors[key] = err
                        warnings.warn(err, RuntimeWarning, stacklevel=2)
                    bar.update(1)
        # 2. the runs
        failed = []
        tasks = []
        for spec in todo:
            err = errors.get((spec[0], spec[1], spec[3].split(":")[-1], spec[5]))
            if err:
                row = empty_row(spec)
                row["error"] = err
                failed.append(row)
            else:
                tasks.append(delayed(execute_run)(config, str(out), spec))
        if failed:
            append_rows(csv_path, failed, schema=COLUMN_DOCS)
            n_failed += len(failed)
        with tqdm(total=len(tasks), desc="benchmark runs", disable=verbose <= 0) as bar:
            for row in _stream(pkw, tasks, chunk=max(1, 4 * abs(n_jobs))):
                append_rows(csv_path, [row], schema=COLUMN_DOCS)
                if row["error"]:
                    n_failed += 1
                    warnings.warn(f"run {run_key(row, KEY)} failed: {row['error'][:300]}", RuntimeWarning, stacklevel=2)
                bar.set_postfix_str(f"{row['pair']} {row['arm']} n={row['n_samples']}")
                bar.update(1)
    keys = set(planned)
    rows = [r for r in read_results(csv_path) if run_key(r, KEY) in keys]
    return BenchmarkResult(out, csv_path, rows, len(todo), len(planned) - len(todo), n_failed,
                           time.perf_counter() - t_start)
