"""Speed of the environments: PoleSwingUp-v0 against Gymnasium's CartPole-v1, and
collect_transitions for 20,000 samples (both sampling schemes).

Run: ``.venv/bin/python benchmarks/bench_envs.py`` (``--quick`` for a smoke run).
Both envs go through ``gym.make`` (same wrappers), the same pre-drawn action sequence and
the same reset rule, interleaved in each repeat so that load on the machine hits both
alike; the figure is the median over the repeats. Goal: ratio >= 0.9.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer import collect_transitions


def steps_per_second(env_id: str, actions: list[int]) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()
    elapsed = time.perf_counter() - t0
    env.close()
    return len(actions) / elapsed


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=50_000, help="steps per repeat")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--samples", type=int, default=20_000, help="collect_transitions size")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a smoke test")
    args = parser.parse_args(argv)
    if args.quick:
        args.steps, args.repeats, args.samples = 2_000, 3, 1_000

    actions = [int(a) for a in np.random.default_rng(0).integers(2, size=args.steps)]
    ours, theirs = [], []
    for _ in range(args.repeats):
        ours.append(steps_per_second("PoleSwingUp-v0", actions))
        theirs.append(steps_per_second("CartPole-v1", actions))
    ours_med, theirs_med = statistics.median(ours), statistics.median(theirs)
    ratio = statistics.median(o / t for o, t in zip(ours, theirs, strict=True))

    collect: dict[str, float] = {}
    for env_id in ("PoleSwingUp-v0", "gym_transfer/MountainCar-v0"):
        for scheme in ("episodes", "uniform"):
            times = []
            for _ in range(3):
                env = gym.make(env_id)
                t0 = time.perf_counter()
                collect_transitions(env, args.samples, seed=0, states=scheme)  # type: ignore[arg-type]
                times.append(time.perf_counter() - t0)
            collect[f"{env_id} {scheme}"] = statistics.median(times)

    print(f"## Environment speed ({args.repeats} repeats x {args.steps:,} steps, median)\n")
    print("| env | steps/s |")
    print("|---|---:|")
    print(f"| PoleSwingUp-v0 | {ours_med:,.0f} |")
    print(f"| CartPole-v1 (Gymnasium) | {theirs_med:,.0f} |")
    print(f"| **ratio** (goal >= 0.9) | **{ratio:.2f}** |\n")
    print(f"## collect_transitions, {args.samples:,} samples (median of 3)\n")
    print("| env | states | seconds | samples/s |")
    print("|---|---|---:|---:|")
    for key, sec in collect.items():
        env_id, scheme = key.rsplit(" ", 1)
        print(f"| {env_id} | {scheme} | {sec:.2f} | {args.samples / sec:,.0f} |")
    return {"ratio": ratio, "ours": ours_med, "cartpole": theirs_med, **collect}


if __name__ == "__main__":
    main()
