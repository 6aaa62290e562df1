"""Wall time of a reproduction sweep, and the speed-up of ``n_jobs=2`` over ``n_jobs=1``.

Run: ``.venv/bin/python benchmarks/bench_sweep.py`` (``--quick`` for a smoke run).

The per-seed artefacts (π*_s, χ, the source pool) are built once, timed, and copied into
every fresh sweep directory, so each repeat times the runs themselves; the n_jobs=1 and
n_jobs=2 sweeps alternate within each repeat so that load on the shared machine hits both
alike, and the figures are medians over repeats. The full sweep's wall time is then
estimated from the measured per-run times (a linear fit of run time against n per method)
for the paper's grid, 10 seeds and the four methods.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.experiments import PAPER_GRID, SweepConfig, build_seed_artefacts, run_sweep
from gym_transfer.experiments.pipeline import artefact_dir


def _timed_sweep(config: SweepConfig, art_src: Path, n_jobs: int, backend: str | None) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        out = Path(tmp)
        shutil.copytree(art_src, out / "artefacts")
        t0 = time.perf_counter()
        res = run_sweep(config, out, n_jobs=n_jobs, backend=backend, verbose=0)
        elapsed = time.perf_counter() - t0
        if res.n_failed:
            raise RuntimeError(f"{res.n_failed} runs failed: {[r['error'] for r in res.rows if r['error']][:2]}")
        return elapsed, res.rows


def _reference_speedup(n_tasks: int = 8, seconds: float = 0.5) -> float:
    """Speed-up of n_jobs=2 over 1 on identical CPU-bound tasks of fixed *work*: what
    the shared machine offers right now, the ceiling for the sweep's speed-up."""
    from joblib import Parallel, delayed
    from threadpoolctl import threadpool_limits

    def work() -> None:
        with threadpool_limits(1):
            x = np.random.default_rng(0).random((200, 200))
            for _ in range(int(seconds * 400)):
                x = np.tanh(x @ x.T / 200.0)

    Parallel(n_jobs=2)(delayed(work)() for _ in range(2))  # start the workers
    t0 = time.perf_counter()
    for _ in range(n_tasks):
        work()
    seq = time.perf_counter() - t0
    t0 = time.perf_counter()
    Parallel(n_jobs=2)(delayed(work)() for _ in range(n_tasks))
    return seq / (time.perf_counter() - t0)


def _estimate_full(rows: list[dict], n_seeds: int, speedup: float) -> dict[str, float]:
    """Seconds of the paper's full sweep, from run time ≈ a + b·n per method."""
    total = 0.0
    for m in sorted({r["method"] for r in rows}):
        pts = [(r["n_samples"], r["run_time_s"]) for r in rows if r["method"] == m]
        n, t = np.array(pts, dtype=float).T
        b, a = np.polyfit(n, t, 1) if len(set(n)) > 1 else (0.0, float(t.mean()))
        total += float(np.sum(np.maximum(a + b * np.asarray(PAPER_GRID), 0.0))) * n_seeds
    return {"sequential_s": total, "n_jobs2_s": total / speedup}


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid", default="1000,4000,8000", help="sample counts (comma-separated)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds in the timed sweep")
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--backend", default=None, help="joblib backend for n_jobs=2 (default loky)")
    parser.add_argument("--quick", action="store_true", help="a smoke run: tiny sizes, one repeat")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    args = parser.parse_args(argv)

    grid = tuple(int(g) for g in args.grid.split(","))
    config = SweepConfig(grid=grid, seeds=tuple(range(args.seeds)), n_eval_episodes=args.eval_episodes)
    repeats = args.repeats
    if args.quick:
        config = config.replace(grid=(200, 400), seeds=(0, 1), n_eval_episodes=2, max_control_steps=300,
                                n_source=300, n_target=200, sarsa_episodes=10)
        repeats = 1

    with tempfile.TemporaryDirectory(prefix="bench_art_") as tmp:
        t0 = time.perf_counter()
        metas = [build_seed_artefacts(config, tmp, s) for s in config.seeds]
        artefacts_s = time.perf_counter() - t0
        art_src = artefact_dir(tmp, 0).parent
        t1: list[float] = []
        t2: list[float] = []
        rows: list[dict] = []
        for _ in range(repeats):
            e1, rows = _timed_sweep(config, art_src, 1, None)
            e2, _ = _timed_sweep(config, art_src, 2, args.backend)
            t1.append(e1)
            t2.append(e2)

    seq, par = statistics.median(t1), statistics.median(t2)
    reference = _reference_speedup()
    speedup = seq / par
    full = _estimate_full(rows, 10, speedup)
    figures = {
        "runs": config.n_runs,
        "artefacts_per_seed_s": artefacts_s / len(config.seeds),
        "sarsa_per_seed_s": statistics.mean(m["sarsa_time_s"] for m in metas),
        "chi_fit_per_seed_s": statistics.mean(m["chi_fit_time_s"] for m in metas),
        "sweep_n_jobs1_s": seq,
        "sweep_n_jobs2_s": par,
        "speedup_n_jobs2": speedup,
        "reference_speedup_n_jobs2": reference,
        "full_sweep_estimate_n_jobs1_min": (full["sequential_s"] + 10 * artefacts_s / len(config.seeds)) / 60,
        "full_sweep_estimate_n_jobs2_min": (full["n_jobs2_s"] + 10 * artefacts_s / len(config.seeds) / speedup) / 60,
    }
    print(f"sweep of {config.n_runs} runs (grid {config.grid}, {len(config.seeds)} seeds, "
          f"{len(config.methods)} methods, {config.n_eval_episodes} eval episodes), median of {repeats}:")
    print(f"  artefacts per seed: {figures['artefacts_per_seed_s']:.1f} s "
          f"(SARSA(λ) {figures['sarsa_per_seed_s']:.1f} s, χ fit {figures['chi_fit_per_seed_s']:.1f} s)")
    print(f"  n_jobs=1: {seq:.1f} s   n_jobs=2: {par:.1f} s   speed-up {speedup:.2f}x "
          f"(a pure CPU-bound reference gets {reference:.2f}x on this machine now)")
    print(f"  full sweep (paper grid, 10 seeds, 4 methods) estimated: "
          f"{figures['full_sweep_estimate_n_jobs1_min']:.0f} min with n_jobs=1, "
          f"{figures['full_sweep_estimate_n_jobs2_min']:.0f} min with n_jobs=2")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return figures


if __name__ == "__main__":
    main()
