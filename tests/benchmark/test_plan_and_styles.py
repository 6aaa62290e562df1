"""The benchmark's plan order and its figures' arm styles."""

from __future__ import annotations

import itertools
import math

from gym_transfer.benchmark import BenchmarkConfig
from gym_transfer.benchmark.pairs import PAIRS, regimes_of
from gym_transfer.benchmark.plots import arm_style


def test_plan_keeps_each_pair_and_seed_together_largest_n_first() -> None:
    cfg = BenchmarkConfig(pairs=("cartpole-to-psu", "ip-to-cartpole"), regimes=("episodic",),
                          grid=(100, 300, 200), seeds=(4, 1, 2))
    plan = cfg.plan()
    assert len(plan) == len(set(plan)) == cfg.n_runs == 2 * 3 * 5 * 3  # 2 pairs, 3 seeds, 5 episodic arms, 3 counts
    groups = [k for k, _ in itertools.groupby(plan, key=lambda s: (s[0], s[5]))]
    # each (pair, seed) is one contiguous block, in the order given
    assert groups == [(p, s) for p in ("cartpole-to-psu", "ip-to-cartpole") for s in (4, 1, 2)]
    for _, block in itertools.groupby(plan, key=lambda s: (s[0], s[5], s[1])):
        ns = [s[4] for s in block]
        assert ns == sorted(ns, reverse=True)


def test_one_style_per_arm_distinct_within_every_panel() -> None:
    cfg = BenchmarkConfig(pairs=tuple(PAIRS), regimes=("episodic",))
    seen: dict[str, tuple[str, str]] = {}
    for p in PAIRS:
        for r in regimes_of(PAIRS[p]):
            arms = cfg.arms(p, r)
            styles = [arm_style(a) for a in arms]
            assert len({c for c, _ in styles}) == len(arms), (p, r, arms)
            for a, st in zip(arms, styles, strict=True):
                assert seen.setdefault(a, st) == st
    assert arm_style("some-new-arm:learned") == arm_style("some-new-arm:learned")


def test_a_partly_run_grid_is_compared_on_the_counts_every_seed_has() -> None:
    from gym_transfer.benchmark.metrics import transfer_metrics

    def row(arm: str, n: int, s: int, score: float) -> dict[str, object]:
        return {"pair": "ip-to-cartpole", "regime": "episodic", "learner": "lspi", "arm": arm, "n_samples": n,
                "seed": s, "kind": "transfer" if ":" in arm else "baseline", "charged_samples": n, "score": score,
                "error": ""}

    rows = []
    for s in range(20):
        for n in (500, 1000) + ((1500,) if s < 12 else ()):  # 1,500 run for 12 of the 20 seeds
            rows.append(row("random-episodes", n, s, 100.0))
            rows.append(row("eps-greedy", n, s, 10.0))
            # +5 at the counts every seed has; −1,000 at the partly run count
            rows.append(row("guided:reference", n, s, 105.0 if n < 1500 else -900.0))
    m = transfer_metrics(rows, "ip-to-cartpole", "episodic", "lspi", "guided:reference")
    assert m["n_seeds"] == 20 and m["n_compared"] == 2 and m["compared_n"] == "500,1000"
    assert m["total_reward"] == 5.0 and m["verdict"] == "helps"
    assert m["jumpstart"] == 5.0 and math.isnan(m["asymptotic"])


def test_aggregate_takes_each_arm_over_its_own_pairs_and_skips_thin_pairs() -> None:
    from gym_transfer.benchmark.metrics import aggregate

    def row(pair: str, arm: str, s: int, score: float) -> dict[str, object]:
        return {"pair": pair, "regime": "episodic", "learner": "lspi", "arm": arm, "n_samples": 500, "seed": s,
                "kind": "transfer" if ":" in arm else "baseline", "charged_samples": 500, "score": score,
                "error": ""}

    rows = []
    for pair, n_seeds in (("ip-to-cartpole", 20), ("mc-to-cartpole", 20), ("acrobot-to-cartpole", 5)):
        for s in range(n_seeds):
            rows += [row(pair, "random-episodes", s, 250.0), row(pair, "eps-greedy", s, 100.0),
                     row(pair, "nearest:paper", s, 50.0 + s)]
            if pair == "ip-to-cartpole":
                rows.append(row(pair, "guided:reference", s, 400.0 + s))  # beats the baseline on every seed
    agg = aggregate(rows, "episodic", "lspi", ["ip-to-cartpole", "mc-to-cartpole", "acrobot-to-cartpole"])
    assert agg["pairs"] == ["ip-to-cartpole", "mc-to-cartpole"]  # 5 seeds: left out
    assert agg["arm_pairs"]["guided:reference"] == ["ip-to-cartpole"]
    assert agg["arm_pairs"]["nearest:paper"] == ["ip-to-cartpole", "mc-to-cartpole"]
    assert agg["baseline"] == "random-episodes" and agg["arm_seeds"]["guided:reference"] == 20
    assert agg["poi"]["guided:reference"][0] == 1.0 and agg["poi"]["nearest:paper"][0] == 0.0
    assert agg["iqm"]["random-episodes"][0] == 0.5  # 250 / 500
