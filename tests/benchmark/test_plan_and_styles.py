"""The benchmark's plan order and its figures' arm styles."""

from __future__ import annotations

import itertools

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
