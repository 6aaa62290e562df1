"""Reproduce Fig. 5 of Bou Ammar et al. and test its three conclusions, with the library API.

The same sweep as ``python -m gym_transfer reproduce`` (which has every option); this
script shows the few calls it takes::

    python examples/reproduce_paper.py --seeds 10 --out results/ --n-jobs 2
    python examples/reproduce_paper.py --backend dask --n-jobs 8      # on a LocalCluster

Interrupt it at any time: running it again resumes from ``<out>/results.csv``.
"""

from __future__ import annotations

import argparse

import gym_transfer  # noqa: F401  (registers the environments)
from gym_transfer.experiments import SweepConfig, run_sweep, write_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10)")
    parser.add_argument("--out", default="results", help="sweep directory (default results/)")
    parser.add_argument("--n-jobs", type=int, default=1, help="parallel runs (default 1)")
    parser.add_argument("--backend", default=None, help="joblib backend, e.g. loky or dask")
    args = parser.parse_args()

    # The paper's set-up: grid 500..20,000 step 500, χ from 5,000 / 2,000 random samples,
    # control steps capped at 3,000; both random schemes and both TrLSPI modes.
    config = SweepConfig(seeds=tuple(range(args.seeds)))
    result = run_sweep(config, args.out, n_jobs=args.n_jobs, backend=args.backend)
    report = write_report(args.out, result.rows, fixed_n_window=config.fixed_n_window,
                          command=f"python examples/reproduce_paper.py --seeds {args.seeds} --out {args.out}")
    print(report.markdown)
    print(f"{result.n_executed} runs computed and {result.n_skipped} reused in {result.wall_time_s / 60:.1f} min; "
          f"CSV {result.csv_path}, plot {report.plot_png}, table {report.table_md}.")


if __name__ == "__main__":
    main()
