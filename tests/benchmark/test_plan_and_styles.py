"""The benchmark's plan order and its figures' arm styles."""

from __future__ import annotations

import itertools
import math

import pytest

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
    cfg = BenchmarkConfig(pairs=tuple(PAIRS), regimes=("episodic",), mappings=("paper", "reference", "dynamics"))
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


def test_aggregate_probability_of_improvement_is_at_equal_charged_samples() -> None:
    # The baseline scores n / 10 at n = 1,000 … 4,000 (its mean over its grid: 250). A
    # transfer arm run at raw n = 1,000 and 2,000 is charged 2,000 more samples (χ's pool),
    # 3,000 and 4,000, where the baseline scores 300 and 400 (mean 350). An arm scoring 280
    # is worse at equal charge on every seed (probability of improvement 0); compared with
    # the baseline's mean over its own raw grid (the bug this catches) it would win on
    # every seed (280 > 250). An arm scoring 360 wins either way.
    from gym_transfer.benchmark.metrics import aggregate

    rows = []
    for pair in ("ip-to-cartpole", "mc-to-cartpole"):
        for s in range(20):
            for n in (1000, 2000, 3000, 4000):
                rows.append({"pair": pair, "regime": "episodic", "learner": "lspi", "arm": "random-episodes",
                             "n_samples": n, "seed": s, "kind": "baseline", "charged_samples": n,
                             "score": n / 10 + 0.01 * s, "error": ""})
            for n in (1000, 2000):
                for arm, score in (("nearest:paper", 280.0), ("guided:paper", 360.0)):
                    rows.append({"pair": pair, "regime": "episodic", "learner": "lspi", "arm": arm,
                                 "n_samples": n, "seed": s, "kind": "transfer", "charged_samples": n + 2000,
                                 "score": score + 0.01 * s, "error": ""})
    agg = aggregate(rows, "episodic", "lspi", ["ip-to-cartpole", "mc-to-cartpole"])
    assert agg["baseline"] == "random-episodes"
    assert agg["poi"]["nearest:paper"][0] == 0.0
    assert agg["poi"]["guided:paper"][0] == 1.0
    # the IQM still describes each arm's own curve over its raw grid: IQM over seeds of
    # (280 + 0.01 s) / 500, the middle half of s = 0 … 19 averaging 9.5
    assert abs(agg["iqm"]["nearest:paper"][0] - (280 + 0.095) / 500) < 1e-9


def test_benchmark_report_tables_are_written_atomically(tmp_path, monkeypatch) -> None:
    # metrics.csv and verdicts.md replace the old files whole or not at all: a write that
    # fails half-way (here the CSV writer, after the header) leaves the old file as it
    # was and no temporary behind. Writing in place (the old code) truncated it.
    import csv as csv_module

    from gym_transfer.benchmark import report

    rows = []
    for s in range(2):
        for arm, score in (("random-episodes", 100.0), ("nearest:paper", 50.0)):
            rows.append({"pair": "ip-to-cartpole", "regime": "episodic", "learner": "lspi", "arm": arm,
                         "n_samples": 500, "seed": s, "kind": "transfer" if ":" in arm else "baseline",
                         "charged_samples": 500, "score": score + s, "error": ""})
    report.write_report(tmp_path, rows)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert "Inverted Pendulum → CartPole" in before["verdicts.md"].decode("utf-8")  # UTF-8 whatever the locale
    real_writer = csv_module.writer

    class _Writer:
        def __init__(self, fh):
            self.inner, self.n = real_writer(fh), 0

        def writerow(self, row):
            self.n += 1
            if self.n == 2:
                raise OSError("disk full")
            self.inner.writerow(row)

    monkeypatch.setattr(report.csv, "writer", _Writer)
    with pytest.raises(OSError, match="disk full"):
        report.write_report(tmp_path, rows)
    assert (tmp_path / "metrics.csv").read_bytes() == before["metrics.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(before)


def test_more_than_five_arms_are_split_into_panels_of_at_most_five(tmp_path) -> None:
    # Three χ on CartPole → PSU's episodic regime make 7 curves: two panels, each with
    # both baselines, the arms of one χ kept together, none over five curves.
    from gym_transfer.benchmark.plots import _pack_arms, plot_pair

    arms = ["random-episodes", "eps-greedy", "nearest:paper", "nearest:reference", "guided:reference",
            "nearest:dynamics", "guided:dynamics"]
    packs = _pack_arms(arms)
    assert packs == [["random-episodes", "eps-greedy", "nearest:paper", "nearest:reference", "guided:reference"],
                     ["random-episodes", "eps-greedy", "nearest:dynamics", "guided:dynamics"]]
    assert _pack_arms(arms[:5]) == [arms[:5]]  # five fit in one panel
    rows = [{"pair": "cartpole-to-psu", "regime": "episodic", "learner": "lspi", "arm": a, "n_samples": n, "seed": s,
             "kind": "transfer" if ":" in a else "baseline", "charged_samples": n + (2000 if ":" in a else 0),
             "score": 100.0 + s, "error": ""} for a in arms for n in (500, 1000) for s in range(3)]
    path = plot_pair(rows, "cartpole-to-psu", tmp_path / "pair.png")  # raised "at most five curves a panel"
    assert path.stat().st_size > 10_000


def test_summary_gives_each_pair_regime_learner_its_best_arm_and_counts_the_rest() -> None:
    from gym_transfer.benchmark.report import summary_markdown

    def m(arm: str, total: float, lo: float, hi: float, verdict: str, regime: str = "episodic") -> dict:
        return {"pair": "mc-to-mc3d", "regime": regime, "learner": "lspi", "arm": arm, "baseline": "random-episodes",
                "n_seeds": 20, "n_compared": 10, "total_reward": total, "total_reward_low": lo,
                "total_reward_high": hi, "verdict": verdict}

    table = [m("nearest:paper", -3.0, -5.0, -1.0, "hurts"), m("guided:reference", 14.0, 6.0, 23.0, "helps"),
             m("nearest:reference", 0.0, -1.0, 1.0, "no detectable difference"),
             m("simulate:paper", -7.0, -9.0, -5.0, "hurts", regime="generative"),
             {"pair": "mc-to-mc3d", "regime": "generative", "learner": "lspi", "arm": "nearest:paper", "n_seeds": 0}]
    lines = summary_markdown(table).splitlines()
    assert len(lines) == 2 + 2  # header, rule, one line per (pair, regime, learner); unmeasured arms left out
    episodic = next(line for line in lines if "| episodic |" in line)
    assert "χ-guided episodes (hand-coded χ)" in episodic and "| 14 [6, 23] | helps |" in episodic
    assert episodic.endswith("| hurts 1, no detectable difference 1 |")
    generative = next(line for line in lines if "| generative |" in line)
    assert "| -7 [-9, -5] | hurts | – |" in generative
