"""Which LSPI basis for PoleSwingUp-v0: the measurement behind ``default_basis``.

LSPI (γ = 0.95) on uniform-state random samples, for each basis and sample count, over
sample seeds 100..100+S-1. Control steps = median length of 10 greedy episodes from the
start distribution (cap 3,000); the table shows the median over seeds and the per-seed
values. Run: ``python benchmarks/bench_basis.py [--seeds 4] [--sizes 2000,20000]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import gymnasium as gym
import numpy as np

import gym_transfer  # noqa: F401  (registers the environments)
from gym_transfer import LSPI, collect_transitions, evaluate
from gym_transfer.agents import Basis, PolynomialBasis, RBFBasis


def bases(env: gym.Env) -> dict[str, Basis]:
    low, high = (np.asarray(b) for b in env.unwrapped.sampling_bounds)  # type: ignore[attr-defined]
    return {
        "RBF 3^4 + constant (default)": RBFBasis(low=low, high=high, n_centers=3),
        "polynomial degree 2": PolynomialBasis(4, 2, low=low, high=high),
        "polynomial degree 3": PolynomialBasis(4, 3, low=low, high=high),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=4, help="sample seeds 100, 101, ...")
    parser.add_argument("--sizes", default="2000,20000", help="comma-separated sample counts")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    env = gym.make("PoleSwingUp-v0")
    print("| basis | " + " | ".join(f"{n:,} samples: median (per seed)" for n in sizes) + " | fit time at the largest n |")
    print("|---|" + "---|" * len(sizes) + "---|")
    for name, basis in bases(env).items():
        cells, fit_s = [], float("nan")
        for n in sizes:
            steps = []
            for seed in range(100, 100 + args.seeds):
                data = collect_transitions(env, n, seed=seed, states="uniform")
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # non-convergence is part of what is measured
                    agent = LSPI(env, basis=basis, gamma=0.95, random_state=seed).fit(data)
                fit_s = time.perf_counter() - t0
                steps.append(float(np.median(evaluate(agent, env, n_episodes=10, seed=seed).lengths)))
            cells.append(f"{np.median(steps):,.0f} ({', '.join(f'{s:.0f}' for s in steps)})")
        print(f"| {name} | " + " | ".join(cells) + f" | {fit_s:.2f} s |")


if __name__ == "__main__":
    main()
