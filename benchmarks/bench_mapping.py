"""Benchmark of InterTaskMapping.fit at the paper's sizes, by stage.

5,000 random Mountain Car + 2,000 random Pole Swing-Up transitions, d_n = 100. Also the
fast-vs-cvxpy projection time ratio, peak memory, and the collapse diagnostics of the
"Known risk" (spread of predicted states against the pool, distinct samples, actions).

    .venv/bin/python benchmarks/bench_mapping.py [--threads 2] [--skip-cvxpy]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc
import warnings

import gymnasium as gym
import numpy as np
import torch

import gym_transfer  # noqa: F401
from gym_transfer import collect_transitions
from gym_transfer.mapping import InterTaskMapping, sparse_project


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--repeats", type=int, default=3, help="timed fits per target scheme")
    ap.add_argument("--skip-cvxpy", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    mc, psu = gym.make("gym_transfer/MountainCar-v0"), gym.make("PoleSwingUp-v0")
    src = collect_transitions(mc, 5000, seed=args.seed)
    for states in ("episodes", "uniform"):
        tgt = collect_transitions(psu, 2000, seed=args.seed, states=states)
        # Timing and memory apart: tracemalloc hooks every allocation and slowed the
        # sparse-coding stages ~10x when both were measured in one fit.
        walls, fits = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                chi = InterTaskMapping(random_state=args.seed, verbose=0).fit(src, tgt)
            walls.append(time.perf_counter() - t0)
            fits.append(chi.fit_times_)
        tracemalloc.start()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            InterTaskMapping(random_state=args.seed, verbose=0).fit(src, tgt)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"\n== target samples: {states} ==  fit {np.median(walls):.2f} s (median of {args.repeats}), "
              f"tracemalloc peak {peak / 2**20:.0f} MiB")
        for k in chi.fit_times_:
            v = float(np.median([f[k] for f in fits]))
            print(f"  {k:16s} {v:6.2f} s  converged={chi.converged_.get(k, '-')}")
        print(f"  warnings: {len(caught)}", *[str(w.message)[:160] for w in caught])
        pi_src = src  # random-policy source samples (the transfer set of TrLSPI would come from pi*_s)
        Y, sd = chi.predict(pi_src.triplets(), return_std=True)
        print("  predicted-state std :", np.round(Y[:, :4].std(0), 3))
        print("  target-pool std     :", np.round(tgt.obs.std(0), 3))
        print(f"  mean predictive std (state dims): {np.round(sd[:, :4].mean(0), 3)}")
        print(f"  distinct source samples in pairs_: {len(np.unique(chi.pairs_[:, 0]))} / {len(src)}")
        near = chi.transfer(pi_src[:2000])
        print(f"  'nearest' transfer of 2000: distinct pool samples {len(np.unique(near.obs, axis=0))}, "
              f"action 'right' {near.actions.mean():.2f} (pool {tgt.actions.mean():.2f})")
        sim = chi.transfer(pi_src[:2000], mode="simulate", env=psu)
        print(f"  'simulate' transfer: obs std {np.round(sim.obs.std(0), 3)}, terminated {sim.terminated.mean():.2f}")
    if not args.skip_cvxpy:
        Xt = (tgt.triplets() - chi.target_mean_) / chi.target_scale_
        Z = chi.atoms_ / np.sqrt(chi.c)
        t0 = time.perf_counter()
        fast, _ = sparse_project(Xt, Z, chi.alpha_project_, solver="cd")
        t_fast = time.perf_counter() - t0
        t0 = time.perf_counter()
        ref, _ = sparse_project(Xt, Z, chi.alpha_project_, solver="cvxpy")
        t_cvx = time.perf_counter() - t0
        obj = lambda U: 0.5 * ((Xt - U @ Z) ** 2).sum(1) + chi.alpha_project_ * np.abs(U).sum(1)  # noqa: E731
        print(f"\nprojection 2000x{Z.shape[0]}: cd {t_fast:.2f} s, cvxpy/Clarabel {t_cvx:.2f} s, "
              f"ratio {t_cvx / t_fast:.1f}x; max objective gap {np.max(obj(fast) - obj(ref)):.2e}")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
