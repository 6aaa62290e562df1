"""Run a whole sweep: every (method, n, seed) of a :class:`SweepConfig`, in parallel.

Parallel through joblib, so ``backend`` is any joblib backend ("loky", "threading",
"multiprocessing", "sequential", one a library registered such as Ray's) or "dask",
which runs the same tasks on a ``dask.distributed`` cluster (a scheduler address, an
existing ``Client``, or a ``LocalCluster`` started here). The sweep is resumable: rows are
appended to ``<out>/results.csv`` as runs finish, and a later call with the same result
configuration skips the runs that already have an error-free row. Each run's seeds depend
only on ``(base_seed, seed, n, method)``, so the order and placement of runs do not change
the rows.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import joblib
from filelock import FileLock, Timeout
from joblib import Parallel, delayed
from tqdm.auto import tqdm

from gym_transfer._io import atomic_write
from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import check_positive_int, param_error
from gym_transfer._warnings import warn
from gym_transfer.experiments.config import SweepConfig
from gym_transfer.experiments.methods import MethodSpec, get_method
from gym_transfer.experiments.pipeline import build_seed_artefacts
from gym_transfer.experiments.records import RunKey, append_rows, finished_keys, read_rows, run_key
from gym_transfer.experiments.runs import _warn_threads_deprecated, empty_row, execute_run

__all__ = ["SweepLockedError", "SweepResult", "run_sweep", "plan_runs", "available_backends", "CSV_NAME", "CONFIG_NAME"]

CSV_NAME = "results.csv"
LOCK_NAME = ".sweep.lock"
CONFIG_NAME = "config.json"
_CONFIG_FORMAT = "gym_transfer.experiments.SweepConfig"
_OWNER = "run_sweep"


class SweepLockedError(RuntimeError):
    """Another process is running a sweep into the same directory."""


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out_dir, csv_path : Path
    rows : list of dict
        The CSV's rows that belong to this config's (methods × grid × seeds).
    n_executed, n_skipped, n_failed : int
        Runs computed now, runs already in the CSV, runs of ``n_executed`` that failed.
    wall_time_s : float
    """

    out_dir: Path
    csv_path: Path
    rows: list[dict[str, Any]]
    n_executed: int
    n_skipped: int
    n_failed: int
    wall_time_s: float


def available_backends() -> list[str]:
    """joblib's registered backends plus "dask"."""
    from joblib.parallel import BACKENDS

    return sorted({*BACKENDS, "dask"})


def plan_runs(config: SweepConfig) -> list[RunKey]:
    """All ``(method, n, seed)`` of a config, largest n first.

    Longest runs first keeps parallel workers busy to the end (LPT scheduling); the order
    does not change any row.
    """
    return [
        (m, n, s) for n in sorted(config.grid, reverse=True) for s in config.seeds for m in config.methods
    ]


def _check_config_file(out_dir: Path, config: SweepConfig) -> None:
    """Refuse to mix rows of two different result configurations in one directory."""
    path = out_dir / CONFIG_NAME
    if path.exists():
        try:
            saved = json.loads(path.read_text())
            if saved.get("format") != _CONFIG_FORMAT:
                raise ValueError("not a sweep config")
            old = SweepConfig.from_dict(saved["config"])
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path} is not a valid sweep config file: {exc}") from exc
        new_key, old_key = config.result_key(), old.result_key()
        if new_key != old_key:
            diff = sorted(k for k in new_key if new_key[k] != old_key.get(k))
            raise ValueError(
                f"{out_dir} holds a sweep run with other settings (differing: {', '.join(diff)}). "
                "Use another output directory, or the same settings to resume or extend it."
            )
        # grid, seeds and methods may grow: remember the union for the report
        config = config.replace(
            grid=tuple(sorted(set(old.grid) | set(config.grid))),
            seeds=tuple(dict.fromkeys(old.seeds + config.seeds)),
            methods=tuple(dict.fromkeys(old.methods + config.methods)),
        )
    payload = {"format": _CONFIG_FORMAT, "version": 1, "config": config.to_dict()}
    with atomic_write(path, "w") as fh:
        fh.write(json.dumps(payload, indent=2))


@contextlib.contextmanager
def _joblib_backend(backend: str | None, n_jobs: int, scheduler: str | None) -> Iterator[dict[str, Any]]:
    """Parallel kwargs for ``backend``; for "dask", a client is found or started here."""
    if backend != "dask":
        yield {"n_jobs": n_jobs, "backend": backend}
        return
    try:
        from distributed import Client, LocalCluster, get_client
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(
            "backend='dask' needs dask.distributed: pip install 'gym-transfer[dask]'"
        ) from exc
    with contextlib.ExitStack() as stack:
        if scheduler is not None:
            stack.enter_context(Client(scheduler))
        else:
            try:
                get_client()  # an existing client (e.g. the user's cluster) is used as is
            except ValueError:
                cluster = stack.enter_context(
                    LocalCluster(n_workers=n_jobs, threads_per_worker=1, dashboard_address=None)
                )
                stack.enter_context(Client(cluster))
        with joblib.parallel_config(backend="dask"):
            yield {"n_jobs": -1}


def _stream(parallel_kwargs: dict[str, Any], tasks: list[Any], chunk: int) -> Iterator[Any]:
    """Results as they finish; in chunks where a backend cannot stream (multiprocessing)."""
    try:
        yield from Parallel(return_as="generator_unordered", **parallel_kwargs)(tasks)
    except ValueError as exc:
        if "return_as" not in str(exc):
            raise
        for i in range(0, len(tasks), chunk):
            yield from Parallel(**parallel_kwargs)(tasks[i : i + chunk])


def _build_artefacts_task(config: SweepConfig, out_dir: str, seed: int) -> tuple[int, str]:
    try:
        build_seed_artefacts(config, out_dir, seed)
        return seed, ""
    except Exception as exc:  # recorded on that seed's runs; the baselines still run
        return seed, f"artefacts of seed {seed} failed: {type(exc).__name__}: {exc}"


def run_sweep(
    config: SweepConfig,
    out_dir: str | os.PathLike[str],
    *,
    n_jobs: int = 1,
    backend: str | None = None,
    scheduler: str | None = None,
    resume: bool = True,
    threads_per_run: int | None = 1,
    verbose: int = 1,
) -> SweepResult:
    """Run (or resume) the sweep of ``config`` into ``out_dir``.

    Parameters
    ----------
    config : SweepConfig
    out_dir : path-like
        Created if missing. Holds ``results.csv``, ``config.json`` and ``artefacts/``.
    n_jobs : int
        Parallel runs (joblib's ``n_jobs``; -1 is all cores). With "dask", the number of
        workers of a LocalCluster started here.
    backend : str, optional
        A joblib backend name or "dask"; default joblib's (loky when ``n_jobs != 1``).
    scheduler : str, optional
        Address of a running Dask scheduler (``backend="dask"`` only).
    resume : bool
        Skip runs already in the CSV. With False, an existing CSV is moved aside
        (``results.csv.<time>.bak``) and every run is computed again.
    threads_per_run : int or None
        Deprecated, no effect: every computation runs on one BLAS / torch thread, so
        that the rows do not depend on ``n_jobs``, the backend or the machine's cores.
    verbose : int
        0 silent, 1 a progress bar over runs.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        On an unknown method or backend, or an ``out_dir`` holding a sweep with other
        result settings.
    SweepLockedError
        If another process is running a sweep into ``out_dir``.
    """
    t_start = time.perf_counter()
    if n_jobs == 0 or isinstance(n_jobs, bool) or not isinstance(n_jobs, int):
        raise param_error("n_jobs", _OWNER, "a non-zero int", n_jobs)
    if backend is not None and backend not in available_backends():
        raise param_error("backend", _OWNER, f"one of {available_backends()}", backend)
    if scheduler is not None and backend != "dask":
        raise param_error("scheduler", _OWNER, "given only with backend='dask'", scheduler)
    if threads_per_run is not None:
        check_positive_int(threads_per_run, "threads_per_run", _OWNER)
    _warn_threads_deprecated(threads_per_run, "threads_per_run", _OWNER)
    specs: dict[str, MethodSpec] = {m: get_method(m) for m in config.methods}
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise param_error("out_dir", _OWNER, "a directory (created if missing)", f"the existing file {str(out)!r}")
    config.validate_components()  # before any work: a bad kwarg would fail every run
    out.mkdir(parents=True, exist_ok=True)
    with _sweep_lock(out):
        return _run_sweep_locked(config, out, specs, n_jobs, backend, scheduler, resume, verbose, t_start)


@contextlib.contextmanager
def _sweep_lock(out: Path) -> Iterator[None]:
    """Hold ``<out>/.sweep.lock`` for the sweep; a second sweep into ``out`` is refused."""
    lock = FileLock(out / LOCK_NAME)
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise SweepLockedError(
            f"Another sweep is running in {out} (it holds {out / LOCK_NAME}). Wait for it to "
            "finish, or use another output directory."
        ) from None
    try:
        yield
    finally:
        lock.release()


def _run_sweep_locked(
    config: SweepConfig, out: Path, specs: dict[str, MethodSpec], n_jobs: int, backend: str | None,
    scheduler: str | None, resume: bool, verbose: int, t_start: float,
) -> SweepResult:
    csv_path = out / CSV_NAME
    _check_config_file(out, config)
    if not resume and csv_path.exists():
        csv_path.rename(out / f"{CSV_NAME}.{time.strftime('%Y%m%d-%H%M%S')}.bak")

    planned = plan_runs(config)
    done = finished_keys(csv_path) if resume else set()
    todo = [k for k in planned if k not in done]
    n_failed = 0
    # pinned here too: OpenBLAS obeys only the main thread, whose count the threading
    # backend's workers share
    with deterministic_threads(), _joblib_backend(backend, n_jobs, scheduler) as pkw:
        # 1. each seed's π*_s, χ and source pool, once (cached on disk)
        seeds = sorted({s for (m, _, s) in todo if specs[m].needs_artefacts})
        seed_errors: dict[int, str] = {}
        if seeds:
            tasks = [delayed(_build_artefacts_task)(config, str(out), s) for s in seeds]
            with tqdm(total=len(seeds), desc="π*_s and χ per seed", disable=verbose <= 0) as bar:
                for seed, err in _stream(pkw, tasks, chunk=max(1, abs(n_jobs))):
                    if err:
                        seed_errors[seed] = err
                        warn(err, RuntimeWarning)  # at the user's line (stacklevel=2 named run_sweep's)
                    bar.update(1)
        # 2. the runs; rows reach the CSV as they finish, so an interrupted sweep resumes
        failed_rows = []
        run_tasks = []
        for m, n, s in todo:
            if specs[m].needs_artefacts and s in seed_errors:
                row = empty_row(specs[m], n, s)
                row["error"] = seed_errors[s]
                failed_rows.append(row)
            else:
                run_tasks.append(delayed(execute_run)(specs[m], config, n, s, str(out), threads=None))
        if failed_rows:
            append_rows(csv_path, failed_rows)
            n_failed += len(failed_rows)
        with tqdm(total=len(run_tasks), desc="runs", disable=verbose <= 0) as bar:
            for row in _stream(pkw, run_tasks, chunk=max(1, 4 * abs(n_jobs))):
                append_rows(csv_path, [row])
                if row["error"]:
                    n_failed += 1
                    warn(f"run {run_key(row)} failed: {row['error'][:300]}", RuntimeWarning)
                bar.set_postfix_str(f"{row['method']} n={row['n_samples']}: {row['control_steps']:.0f} steps")
                bar.update(1)

    keys = set(planned)
    rows = [r for r in read_rows(csv_path) if run_key(r) in keys]
    return SweepResult(
        out_dir=out, csv_path=csv_path, rows=rows, n_executed=len(todo),
        n_skipped=len(planned) - len(todo), n_failed=n_failed, wall_time_s=time.perf_counter() - t_start,
    )
