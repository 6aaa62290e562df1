"""What ``make demo`` runs: the environments, then a small version of the paper's experiment.

1. One random-policy episode of each task, printed, and an ``rgb_array`` frame of each
   saved as PNG under ``results/demo/``.
2. A small reproduction sweep — 3 seeds, a coarse grid, few evaluation episodes — with
   all four methods (LSPI on uniform / episode random samples, TrLSPI
   "nearest" / "simulate"); it prints the table beside the paper's numbers and saves the
   plot as ``results/demo/fig5.png``. A few minutes on 2 cores.

The full experiment is ``python -m gym_transfer reproduce --seeds 10 --out results/``
(docs/experiments.md). Run this again and finished runs are reused; ``--fresh`` starts over.
"""

from __future__ import annotations

import argparse
import os
import shutil
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless rendering
os.environ.setdefault("MPLBACKEND", "Agg")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import gym_transfer  # noqa: E402, F401  (registers the environments)
from gym_transfer.experiments import SweepConfig, run_sweep, write_report  # noqa: E402

OUT = Path("results/demo")


def show_envs(out: Path) -> None:
    """A random rollout of each task, and a rendered frame as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for env_id in ("gym_transfer/MountainCar-v0", "PoleSwingUp-v0"):
        env = gym.make(env_id, render_mode="rgb_array")
        obs, _ = env.reset(seed=0)
        rng = np.random.default_rng(0)
        steps, ret, done = 0, 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))  # type: ignore[attr-defined]
            steps, ret, done = steps + 1, ret + float(r), term or trunc
        print(f"{env_id}: random policy, {steps} steps, return {ret:.2f}, final state {np.round(obs, 3)}")
        try:
            frame = env.render()
        except Exception as exc:  # rendering needs pygame-ce: pip install 'gym-transfer[render]'
            print(f"  (no frame: {exc})")
            continue
        path = out / f"{env_id.split('/')[-1]}.png"
        plt.imsave(path, np.asarray(frame))
        print(f"  frame saved to {path}")
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=OUT, help="output directory (default results/demo)")
    parser.add_argument("--n-jobs", type=int, default=2, help="parallel runs (default 2)")
    parser.add_argument("--fresh", action="store_true", help="delete the sweep of an earlier demo first")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    print("== 1. The environments ==")
    show_envs(args.out)

    print("\n== 2. A small reproduction of the paper's Fig. 5 ==")
    config = SweepConfig(
        grid=(1000, 2000, 4000, 8000, 16000),  # the paper: 500, 1,000, ..., 20,000
        seeds=(0, 1, 2),  # the full run: 10
        n_eval_episodes=5,  # the full run: 10
    )  # χ from 5,000 / 2,000 random samples and SARSA(λ) for π*_s, as in the full run
    sweep_dir = args.out / "sweep"
    if args.fresh and sweep_dir.exists():
        shutil.rmtree(sweep_dir)
    t0 = time.perf_counter()
    result = run_sweep(config, sweep_dir, n_jobs=args.n_jobs, verbose=1)
    files = write_report(sweep_dir, result.rows, fixed_n_window=config.fixed_n_window,
                         command="python examples/demo.py")
    print(files.markdown)
    shutil.copyfile(files.plot_png, args.out / "fig5.png")
    print(f"\n{result.n_executed} runs computed, {result.n_skipped} reused, {result.n_failed} failed "
          f"in {time.perf_counter() - t0:.0f} s; plot saved to {args.out / 'fig5.png'}, "
          f"table to {files.table_md}.")


if __name__ == "__main__":
    main()
