"""Benchmark: LSPI on PoleSwingUp-v0 from 20,000 uniform-state random samples.

Measures (median of ``--repeats`` runs, BLAS single-threaded as inside ``LSPI.fit``):

1. LSPI to convergence with the default basis (goal: under 2 s on 2 cores; the paper
   reports 17-22.5 minutes per run on a Core i7), and with a degree-2 polynomial;
2. one LSTDQ iteration (build A, b for a policy + rank-safe solve) against a plain
   ``numpy.linalg.lstsq`` of the same A, b, and against the textbook dense construction
   ``Φᵀ(Φ − γΦ′)`` on the (n, k·n_actions) block features;
3. ``evaluate`` of 10 episodes, lockstep path against step-by-step.

Run: ``.venv/bin/python benchmarks/bench_lspi.py [--repeats 5] [--n 20000]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer import collect_transitions
from gym_transfer.agents import LSPI, PolynomialBasis, evaluate
from gym_transfer.agents.basis import action_blocks, block_weights
from gym_transfer.agents.lstdq import BlockLSTDQ, lstdq_matrices, solve_rank_safe


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--n", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=str, default=None, help="also write the figures to this file")
    args = parser.parse_args()
    warnings.simplefilter("ignore")

    env = gym.make("PoleSwingUp-v0")
    samples = collect_transitions(env, args.n, seed=args.seed, states="uniform")
    out: dict[str, float | int | str] = {"n_samples": args.n, "repeats": args.repeats}

    # 1. LSPI to convergence.
    agent = LSPI(env).fit(samples)
    out["default_basis"] = repr(agent.basis).split("(")[0] + f"(k={agent.basis.n_features})"
    out["lspi_iterations"] = agent.n_iter_
    out["lspi_fit_s"] = _median_time(lambda: LSPI(env).fit(samples), args.repeats)
    lo, hi = env.unwrapped.sampling_bounds  # type: ignore[attr-defined]
    poly = PolynomialBasis(4, 2, low=lo, high=hi)
    out["lspi_fit_poly2_s"] = _median_time(lambda: LSPI(env, basis=poly).fit(samples), args.repeats)

    # 2. One LSTDQ iteration against lstsq of the same system.
    psi, psi2 = agent.basis.phi(samples.obs), agent.basis.phi(samples.next_obs)
    n_a = agent.n_actions
    assert agent.weights_ is not None  # fitted above
    next_actions = np.argmax(psi2 @ block_weights(agent.weights_, n_a), axis=1)
    system = BlockLSTDQ(psi, samples.actions, samples.rewards, psi2, n_a, absorbing=samples.terminated, ridge=1e-6)
    A, b = system.matrices(next_actions, 0.95)
    phi = action_blocks(psi, samples.actions, n_a)
    phi2 = action_blocks(psi2, next_actions, n_a) * ~samples.terminated[:, None]
    reps = max(args.repeats, 20)
    with threadpool_limits(limits=1, user_api="blas"):
        out["lstdq_iteration_s"] = _median_time(lambda: solve_rank_safe(*system.matrices(next_actions, 0.95)), reps)
        out["numpy_lstsq_same_A_b_s"] = _median_time(lambda: np.linalg.lstsq(A, b, rcond=None), reps)
        out["dense_textbook_iteration_s"] = _median_time(
            lambda: solve_rank_safe(*lstdq_matrices(phi, phi2, samples.rewards, 0.95, ridge=1e-6)), args.repeats
        )
    out["ratio_iteration_over_lstsq"] = out["lstdq_iteration_s"] / out["numpy_lstsq_same_A_b_s"]  # type: ignore[operator]
    out["ratio_dense_over_iteration"] = out["dense_textbook_iteration_s"] / out["lstdq_iteration_s"]  # type: ignore[operator]

    # 3. evaluate: lockstep vs step-by-step, 10 episodes (up to 3,000 steps each).
    res = evaluate(agent, env, 10, seed=0)
    out["eval_total_steps"] = int(res.lengths.sum())
    out["eval_lockstep_s"] = _median_time(lambda: evaluate(agent, env, 10, seed=0), 3)
    out["eval_step_s"] = _median_time(lambda: evaluate(agent, env, 10, seed=0, vectorized=False), 3)

    width = max(len(k) for k in out)
    for k, v in out.items():
        print(f"{k:<{width}}  {v:.4g}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
