"""Run every benchmark of the repository (``make bench``).

The speed benchmarks run at their default (paper) sizes; the two long experiment
benchmarks (the DQN prefill comparison, ~15 min, and the variant tuning) run only with
``--full``, since their results are committed under ``results/`` and ``docs/``.
Each benchmark prints its own markdown table; timings are medians and ratios against a
baseline measured in the same run (the machines are noisy).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

FAST = [
    ["bench_envs.py"],
    ["bench_lspi.py"],
    ["bench_basis.py"],
    ["bench_mapping.py"],
    ["bench_variants.py", "--repeats", "3"],
    ["diagnose_transfer.py"],
    ["bench_sweep.py", "--grid", "4000,12000,20000", "--repeats", "3"],
]
FULL = [
    ["bench_sb3_dqn.py", "--arms", "dqn,transfer,pool,keep-apart", "--out", "results", "--resume"],
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="also run the long DQN prefill benchmark")
    parser.add_argument("--quick", action="store_true", help="smoke-run the benchmarks that have a --quick mode")
    args = parser.parse_args(argv)
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")  # small products: threads only contend
    jobs = FAST + (FULL if args.full else [])
    failed = []
    for job in jobs:
        cmd = [sys.executable, str(HERE / job[0]), *job[1:]]
        if args.quick and job[0] in ("bench_envs.py", "bench_sweep.py"):
            cmd = [sys.executable, str(HERE / job[0]), "--quick"]
        print(f"\n=== {' '.join(job)}", flush=True)
        if subprocess.run(cmd, env=env).returncode != 0:
            failed.append(job[0])
    if failed:
        print(f"\nfailed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
