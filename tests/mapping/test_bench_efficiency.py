"""benchmarks/bench_efficiency.py's aggregate: ratios of means (not means of ratios), paired
over seeds and held-out sets, the comparator composed with χ's symmetry, the 20-seed and
all-seed view, and the pre-registered plan kept across regenerations."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _scripts import load_script
from scipy.stats import trim_mean

from gym_transfer.pairs import get_pair


def _load() -> Any:
    return load_script("benchmarks/bench_efficiency.py")


be = _load()


def _row(pair: str, seed: int, rep: int, arm: str, steps: float, mode: str = "simulate",
         digest: str = "d") -> dict[str, str]:
    return {"pair": pair, "seed": str(seed), "rep": str(rep), "mode": mode, "arm": arm, "mapping_digest": digest,
            "control_steps": str(steps), "cpu_s": "0.5"}


def _runs(per_seed: dict[int, dict[str, list[float]]], pair: str = "psu-to-psu") -> list[dict[str, str]]:
    """Rows from {seed: {arm: [steps of rep 0, rep 1, …]}}; arms left out get the comparator's values."""
    rows = []
    for seed, arms in per_seed.items():
        for arm in be.ARMS:
            for rep, v in enumerate(arms.get(arm, arms["comparator"])):
                rows.append(_row(pair, seed, rep, arm, v))
    return rows


# ------------------------------------------------------------------ ratio_ci
def test_ratio_ci_is_a_ratio_of_means_not_a_mean_of_ratios() -> None:
    num, den = np.array([2.0, 10.0, 10.0]), np.array([1.0, 10.0, 10.0])
    pt, lo, hi = be.ratio_ci(num, den, "mean")
    assert pt == pytest.approx(22 / 21)  # the mean of the ratios would be 4/3
    assert lo <= pt <= hi


def test_ratio_ci_iqm_trims_a_quarter_each_side() -> None:
    num = np.array([1.0, 2, 3, 4, 6, 9, 20, 1000])
    den = np.full(8, 2.0) + np.arange(8) * 1e-3
    pt, _, _ = be.ratio_ci(num, den, "iqm")
    assert pt == pytest.approx(5.5 / trim_mean(den, 0.25))  # [3, 4, 6, 9]; the median is 5, the mean 130.6
    assert be.ratio_ci(num, den, "mean")[0] == pytest.approx(num.mean() / den.mean())


def test_ratio_ci_pairs_the_seeds() -> None:
    # Seeds differ a lot (100 … 3,000 steps), the learned arm is 0.95 × the comparator on each seed
    # within 1 %: a paired bootstrap gives a narrow interval about 0.95; resampling the two arms
    # independently (or misaligning the seeds) gives one of width ~0.5.
    rng = np.random.default_rng(0)
    den = rng.uniform(100, 3000, size=20)
    num = 0.95 * den * (1 + rng.normal(0, 0.01, size=20))
    pt, lo, hi = be.ratio_ci(num, den, "mean")
    assert lo < 0.95 < hi
    assert hi - lo < 0.03
    _, lo_s, hi_s = be.ratio_ci(num, rng.permutation(den), "mean")  # the pairing broken
    assert hi_s - lo_s > 0.3


def test_ratio_ci_without_spread_or_seeds_has_no_interval() -> None:
    assert be.ratio_ci(np.array([3.0, 3.0, 3.0]), np.array([2.0, 2.0, 2.0]), "mean")[0] == pytest.approx(1.5)
    assert all(math.isnan(x) for x in be.ratio_ci(np.array([3.0, 3.0, 3.0]), np.array([2.0, 2.0, 2.0]), "mean")[1:])
    assert math.isnan(be.ratio_ci(np.array([1.0, 2.0]), np.array([1.0, 3.0]), "mean")[1])


# ------------------------------------------------------------------ paired_means
def test_paired_means_align_seeds_and_held_out_sets_across_arms() -> None:
    runs = _runs({16: {"comparator": [100, 300], "learned": [50, 250]},
                  9: {"comparator": [1000, 3000], "learned": [900]},  # learned has rep 0 only
                  3: {"comparator": [7, 7]}})
    runs = [r for r in runs if not (r["seed"] == "3" and r["arm"] == "learned")]  # seed 3 lacks an arm
    order = np.random.default_rng(0).permutation(len(runs))
    runs = [runs[i] for i in order]  # row order must not matter (nor set order: {16, 9} iterates 16 first)
    seeds, M = be.paired_means(runs, "psu-to-psu", "simulate")
    assert seeds == [9, 16]
    # seed 9: rep 0 only, for every arm (1000, not the mean 2000 of the comparator's two sets)
    np.testing.assert_allclose(M["comparator"], [1000, 200])
    np.testing.assert_allclose(M["learned"], [900, 150])
    np.testing.assert_allclose(M["exact"], [1000, 200])
    seeds, M = be.paired_means(runs, "psu-to-psu", "simulate", arms=("learned", "comparator"), seeds={16})
    assert seeds == [16] and M["learned"].tolist() == [150]
    assert be.paired_means(runs, "psu-to-psu", "nearest")[0] == []
    assert be.paired_means(runs, "cartpole-to-psu", "simulate")[0] == []


def test_ratio_rows_efficiency_from_per_seed_means() -> None:
    runs = _runs({0: {"comparator": [100, 300], "learned": [100, 100]},  # seed means 200, 100
                  1: {"comparator": [3000, 3000], "learned": [3000, 2400], "wrong": [10, 20]},  # 3000, 2700
                  2: {"comparator": [1000, 1000], "learned": [1000, 1000], "exact": [500, 1500]}})
    rows = {(r["ratio"], r["statistic"]): r for r in be.ratio_rows(runs, "psu-to-psu", "simulate")}
    assert set(rows) == {(k, s) for k in be.RATIOS for s in ("mean", "iqm")}
    e = rows[("efficiency", "mean")]
    assert e["value"] == pytest.approx((100 + 2700 + 1000) / (200 + 3000 + 1000))  # 0.905; mean of ratios 0.8
    assert (e["n_seeds"], e["reps_per_seed"]) == (3, "2")
    assert e["numerator_mean_steps"] == pytest.approx(3800 / 3)
    assert rows[("control_wrong", "mean")]["value"] == pytest.approx((200 + 15 + 1000) / 4200)
    assert rows[("control_exact", "mean")]["value"] == pytest.approx(1.0)
    sub = {r["ratio"]: r for r in be.ratio_rows(runs, "psu-to-psu", "simulate", seeds={0, 1}, stats=("mean",))}
    assert sub["efficiency"]["value"] == pytest.approx(2800 / 3200)
    assert sub["efficiency"]["n_seeds"] == 2


def test_sets_per_seed_reports_incomplete_runs() -> None:
    runs = _runs({0: {"comparator": [1, 2, 3]}, 1: {"comparator": [1, 2]}})
    assert be.sets_per_seed(runs, "psu-to-psu", "simulate") == "2–3"
    assert be.sets_per_seed([r for r in runs if r["rep"] != "2"], "psu-to-psu", "simulate") == "2"


def test_narrowing_uses_the_first_sets_of_every_seed() -> None:
    rng = np.random.default_rng(1)
    runs = _runs({s: {"comparator": list(rng.uniform(100, 3000, 4)), "learned": list(rng.uniform(100, 3000, 4))}
                  for s in range(5)})
    rows = {r["sets_per_seed"]: r for r in be.narrowing(runs) if r["pair"] == "psu-to-psu"}
    assert set(rows) == {"1", "2", "4"}

    def value(rep_max: int) -> float:
        sub = [r for r in runs if int(r["rep"]) < rep_max]
        _, M = be.paired_means(sub, "psu-to-psu", "simulate")
        return float(M["learned"].mean() / M["comparator"].mean())

    for k in (1, 2, 4):
        assert rows[str(k)]["efficiency"][0] == pytest.approx(value(k))
    assert value(1) != pytest.approx(value(4))


def test_by_seed_count_gives_the_first_20_seeds_and_all() -> None:
    rng = np.random.default_rng(2)
    runs = _runs({s: {"comparator": list(rng.uniform(100, 3000, 2)), "learned": list(rng.uniform(100, 3000, 2))}
                  for s in range(25)})
    rows = [r for r in be.by_seed_count(runs) if r["pair"] == "psu-to-psu"]
    assert [(r["seeds"], r["efficiency"]["n_seeds"]) for r in rows] == [("0–19", 20), ("0–24", 25)]
    first = {r["ratio"]: r for r in be.ratio_rows(runs, "psu-to-psu", "simulate", seeds=set(range(20)),
                                                 stats=("mean",))}
    assert rows[0]["efficiency"]["value"] == pytest.approx(first["efficiency"]["value"])
    assert rows[0]["efficiency"]["value"] != pytest.approx(rows[1]["efficiency"]["value"])
    # with 20 seeds or fewer there is one view only
    assert [r["seeds"] for r in be.by_seed_count(runs, first=30) if r["pair"] == "psu-to-psu"] == ["0–24"]


def test_by_set_range_splits_the_first_sets_from_the_fresh_ones() -> None:
    rng = np.random.default_rng(3)
    runs = _runs({s: {"comparator": list(rng.uniform(100, 3000, 6)), "learned": list(rng.uniform(100, 3000, 6))}
                  for s in range(5)})
    rows = [r for r in be.by_set_range(runs, first=2) if r["pair"] == "psu-to-psu"]
    assert [(r["sets"], r["fresh"], r["efficiency"]["reps_per_seed"]) for r in rows] == [
        ("0–1", False, "2"), ("2–5", True, "4"), ("0–5", False, "6")]

    def value(lo: int, hi: int) -> float:
        sub = [r for r in runs if lo <= int(r["rep"]) < hi]
        _, M = be.paired_means(sub, "psu-to-psu", "simulate")
        return float(M["learned"].mean() / M["comparator"].mean())

    for r, (lo, hi) in zip(rows, ((0, 2), (2, 6), (0, 6)), strict=True):
        assert r["efficiency"]["value"] == pytest.approx(value(lo, hi))
    assert len({round(r["efficiency"]["value"], 9) for r in rows}) == 3
    # a pair with no more sets than `first` has no such view
    assert [r for r in be.by_set_range(runs, first=6) if r["pair"] == "psu-to-psu"] == []


def test_by_set_range_restricted_to_seeds_uses_only_those_seeds() -> None:
    rng = np.random.default_rng(4)
    runs = _runs({s: {"comparator": list(rng.uniform(100, 3000, 4)), "learned": list(rng.uniform(100, 3000, 4))}
                  for s in range(6)})
    rows = [r for r in be.by_set_range(runs, first=2, seeds={0, 1, 2}) if r["pair"] == "psu-to-psu"]
    assert [(r["sets"], r["efficiency"]["n_seeds"]) for r in rows] == [("0–1", 3), ("2–3", 3), ("0–3", 3)]
    sub = [r for r in runs if int(r["rep"]) >= 2]
    _, M = be.paired_means(sub, "psu-to-psu", "simulate", seeds={0, 1, 2})
    assert rows[1]["efficiency"]["value"] == pytest.approx(float(M["learned"].mean() / M["comparator"].mean()))
    allseeds = [r for r in be.by_set_range(runs, first=2) if r["pair"] == "psu-to-psu"]
    assert allseeds[1]["efficiency"]["n_seeds"] == 6
    assert allseeds[1]["efficiency"]["value"] != pytest.approx(rows[1]["efficiency"]["value"])


def test_by_seed_block_splits_the_first_seeds_from_the_fresh_ones() -> None:
    rng = np.random.default_rng(5)
    runs = _runs({s: {"comparator": list(rng.uniform(100, 3000, 2)), "learned": list(rng.uniform(100, 3000, 2))}
                  for s in range(9)})
    rows = [r for r in be.by_seed_block(runs, first=4) if r["pair"] == "psu-to-psu"]
    assert [(r["seeds"], r["fresh"], r["efficiency"]["n_seeds"]) for r in rows] == [
        ("0–3", False, 4), ("4–8", True, 5), ("0–8", False, 9)]

    def value(seeds: set[int]) -> float:
        _, M = be.paired_means(runs, "psu-to-psu", "simulate", seeds=seeds)
        return float(M["learned"].mean() / M["comparator"].mean())

    for r, seeds in zip(rows, (set(range(4)), set(range(4, 9)), set(range(9))), strict=True):
        assert r["efficiency"]["value"] == pytest.approx(value(seeds))
    assert len({round(r["efficiency"]["value"], 9) for r in rows}) == 3
    # a pair with no seed beyond `first` has no such view
    assert [r for r in be.by_seed_block(runs, first=9) if r["pair"] == "psu-to-psu"] == []


def test_cap_shares_counts_the_runs_at_the_cap_on_the_paired_runs() -> None:
    runs = _runs({0: {"comparator": [3000, 100, 3000, 100], "learned": [3000, 100, 100, 100]},
                  1: {"comparator": [200, 200, 200, 200], "learned": [3000, 200, 200, 200]}})
    runs.append(_row("psu-to-psu", 1, 4, "learned", 3000))  # a set the comparator lacks: not paired, not counted
    got = be.cap_shares(runs, "psu-to-psu")
    assert got["comparator"] == (8, pytest.approx(2 / 8), pytest.approx(6000 / 7000))
    assert got["learned"] == (8, pytest.approx(2 / 8), pytest.approx(6000 / 6900))
    assert be.cap_shares(runs, "psu-to-psu", seeds={1})["learned"] == (4, pytest.approx(0.25),
                                                                       pytest.approx(3000 / 3600))
    assert be.cap_shares(runs, "cartpole-to-psu") == {}


def test_seed_block_table_gives_the_fresh_rows_bonferroni_interval(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(6)
    runs = _runs({s: {"comparator": list(rng.uniform(100, 3000, 3)), "learned": list(rng.uniform(100, 3000, 3))}
                  for s in range(12)})
    monkeypatch.setattr(be, "LOOKS", {"psu-to-psu": 4})
    rows = [r for r in be.by_seed_block(runs, first=5) if r["pair"] == "psu-to-psu"]
    lines = be._split_table(rows, "seeds", lambda e: "s", "## T", "intro", runs=runs)
    body = [x for x in lines if x.startswith("| (a)")]
    assert len(body) == 3 and body[0].endswith("| – |") and body[2].endswith("| – |")
    _, M = be.paired_means(runs, "psu-to-psu", "simulate", seeds=set(range(5, 12)))
    wide = be.ratio_ci(M["learned"], M["comparator"], "mean", level=1 - 0.05 / 4)
    narrow = be.ratio_ci(M["learned"], M["comparator"], "mean")
    assert body[1].endswith(f"| 98.75 % (4 looks): {be._fmt(*wide)} |")
    assert wide[1] < narrow[1] and wide[2] > narrow[2]  # the corrected interval is the wider one
    # without runs there is no such column
    assert all(x.count("|") == body[0].count("|") - 1 for x in be._split_table(rows, "seeds", lambda e: "s", "## T",
                                                                            "intro") if x.startswith("| (a)"))


# ------------------------------------------------------------------ fits and arms
def _fit(pair: str, seed: int, matrix: np.ndarray, sym: str, rev: str = "r1", offset: Any = None) -> dict[str, str]:
    d = matrix.shape[0]
    return {"pair": pair, "seed": str(seed), "method": "dynamics", "learner_rev": rev, "commit": "c",
            "fit_cpu_s": "1.0", "state_matrix": json.dumps(matrix.tolist()),
            "state_offset": json.dumps(np.zeros(d).tolist() if offset is None else list(offset)),
            "action_map": json.dumps([0, 1]), "best_symmetry": sym, "r2": json.dumps([1.0] * d), "r2_min": "1.0",
            "dynamics_score": "0.0"}


def test_digest_and_unit_seeds() -> None:
    a = _fit("psu-to-psu", 0, np.eye(4), "identity")
    assert be.digest(a) == be.digest({**a, "learner_rev": "other", "commit": "x", "fit_cpu_s": "9"})
    assert be.digest(a) != be.digest({**a, "best_symmetry": "mirror"})
    assert be.digest(a) != be.digest(_fit("psu-to-psu", 0, np.eye(4) * 1.0001, "identity"))
    seeds = {be.unit_seeds(p, s, r) for p in be.PAIRS for s in range(3) for r in range(3)}
    assert len(seeds) == 27
    assert be.unit_seeds("psu-to-psu", 1, 2) == be.unit_seeds("psu-to-psu", 1, 2)


def test_reproduced_counts_identical_refits_per_revision() -> None:
    old = [_fit("psu-to-psu", s, np.eye(4), "identity", rev="old") for s in range(3)]
    new = [_fit("psu-to-psu", s, np.eye(4) * (1.1 if s == 2 else 1.0), "identity", rev="new") for s in range(4)]
    assert be.reproduced(new, old + new) == {"psu-to-psu": {"old": (2, 3)}}
    assert be.reproduced(new, new) == {}


@pytest.mark.parametrize("pair_id", ["psu-to-psu", "psu-to-psu-transformed"])
def test_arms_compose_the_reference_with_the_chosen_symmetry(pair_id: str) -> None:
    pair = get_pair(pair_id)
    ref = pair.reference_mapping(pair.make_source(), pair.make_target())
    mirror = next(s for s in pair.symmetry_group(pair.make_target()) if s.name == "mirror")
    learned = mirror.compose(ref)  # a learned χ that found the mirrored answer, up to a contraction
    fit = _fit(pair_id, 0, 0.8 * learned.state_matrix_, "mirror")
    fit["action_map"] = json.dumps(learned.action_map_.tolist())
    maps, sym, _ = be.arms(pair, fit)
    assert sym == "mirror" and set(maps) == set(be.ARMS)
    S = np.random.default_rng(0).uniform(-1, 1, size=(50, 4))
    want = ref.map_states(S)
    np.testing.assert_allclose(maps["comparator"].map_states(S), -want, atol=1e-12)  # T ∘ χ*, T the mirror
    np.testing.assert_allclose(maps["exact"].map_states(S), want, atol=1e-12)  # the other member: χ* itself
    assert maps["comparator"].action_map_.tolist() == mirror.action_permutation[ref.action_map_].tolist()
    assert maps["exact"].action_map_.tolist() == ref.action_map_.tolist()
    np.testing.assert_allclose(maps["learned"].map_states(S), -0.8 * want, atol=1e-12)
    flipped = S.copy()
    flipped[:, be.THETA] *= -1  # the wrong control flips the *source* pole angle, then maps as T ∘ χ*
    np.testing.assert_allclose(maps["wrong"].map_states(S), maps["comparator"].map_states(flipped), atol=1e-12)
    # the spread control: T ∘ χ* scaled about the mean mapped state by χ's spread (0.8 here)
    source, _ = pair.collect(0)
    Yc, Yk = maps["comparator"].map_states(source.obs), maps["contracted"].map_states(source.obs)
    np.testing.assert_allclose(Yk.std(axis=0), 0.8 * Yc.std(axis=0), rtol=1e-9)
    np.testing.assert_allclose(Yk.mean(axis=0), Yc.mean(axis=0), atol=1e-9)


# ------------------------------------------------------------------ aggregate end to end
def test_aggregate_keeps_the_plan_and_reports_both_seed_counts(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("OUT", "FITS", "TAG"):
        monkeypatch.setattr(be, name, getattr(be, name))  # aggregate() rebinds them; restore afterwards
    rng = np.random.default_rng(3)
    fits = [_fit("psu-to-psu", s, np.eye(4), "identity", rev="new") for s in range(24)]
    stale = _fit("psu-to-psu", 0, np.eye(4) * 2, "identity", rev="old")
    digests = {s: be.digest(f) for s, f in enumerate(fits)}
    runs = []
    for s in range(24):
        for rep in range(2):
            c = float(rng.uniform(100, 3000))
            for arm in be.ARMS:
                runs.append({**_row("psu-to-psu", s, rep, arm, c * (0.9 if arm == "learned" else 1.0),
                                    digest=digests[s]), "commit": "c"})
    # a run of a stale χ is ignored: matched by digest
    runs.append({**_row("psu-to-psu", 0, 0, "learned", 1e6, digest=be.digest(stale)), "commit": "c"})
    with (tmp_path / "efficiency_fits.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(fits[0]))
        w.writeheader()
        w.writerows([stale, *fits])
    with (tmp_path / "efficiency_runs_0.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(runs[0]))
        w.writeheader()
        w.writerows(runs)
    plan = "## Pre-registered: a plan\n\n- seeds 20–23 on every pair\n- reported whatever it is"
    (tmp_path / "efficiency.md").write_text(f"# old\n\n{plan}\n\n## Old table\n\nstale text\n")
    be.aggregate(argparse.Namespace(out=str(tmp_path), tag="", learner_rev=None))
    md = (tmp_path / "efficiency.md").read_text()
    assert plan in md and "stale text" not in md
    assert "| (a) PSU → PSU | 0–19 | 20 × 2 | 0.90 [" in md
    assert "| (a) PSU → PSU | 0–23 | 24 × 2 | 0.90 [" in md
    assert "0 of 1 at `old`" in md
    rows = list(csv.DictReader((tmp_path / "efficiency.csv").open()))
    e = next(r for r in rows if r["ratio"] == "efficiency" and r["statistic"] == "mean")
    assert float(e["value"]) == pytest.approx(0.9) and e["n_seeds"] == "24"
    assert float(e["ci_low"]) == pytest.approx(0.9) and float(e["ci_high"]) == pytest.approx(0.9)
    assert (tmp_path / "efficiency.png").stat().st_size > 10_000
    be.aggregate(argparse.Namespace(out=str(tmp_path), tag="", learner_rev=None))  # regenerated: kept once
    assert (tmp_path / "efficiency.md").read_text().count("## Pre-registered") == 1
