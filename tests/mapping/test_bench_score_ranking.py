"""benchmarks/bench_score_ranking.py: the rank agreement (Spearman of −score, not Pearson, sign
right), the bootstrap over whole seeds, the one-threshold separation, monotonicity in the level,
the two graded families (rotation about the pool mean in standardised units; a reflection on a
region of source-sample share p, s and s′ together) and the per-family statistics."""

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

from gym_transfer.mapping import HandCodedMapping


def _load() -> Any:
    return load_script("benchmarks/bench_score_ranking.py")


bs = _load()


def _r2(t: np.ndarray, p: np.ndarray) -> float:
    return float(1 - np.sum((t - p) ** 2) / np.sum((t - t.mean()) ** 2))


# ------------------------------------------------------------------ agreement
def test_agreement_is_a_rank_correlation_of_minus_the_score() -> None:
    r2 = np.linspace(-2.0, 1.0, 12)
    score = np.exp(-8.0 * r2)  # lower score ⇔ better R², strongly non-linear: Pearson would be ≈ 0.6
    assert bs.agreement(score, r2) == pytest.approx(1.0)
    assert bs.agreement(-score, r2) == pytest.approx(-1.0)  # the sign is part of the definition
    assert np.corrcoef(-score, r2)[0, 1] < 0.8
    swapped = score.copy()
    swapped[[0, 1]] = swapped[[1, 0]]  # one adjacent swap of 12: ρ = 1 − 6·2/(12·143)
    assert bs.agreement(swapped, r2) == pytest.approx(1 - 12 / (12 * 143))
    assert math.isnan(bs.agreement(np.ones(5), np.arange(5.0)))


def test_seed_bootstrap_draws_whole_seeds_with_replacement() -> None:
    seeds = np.repeat(np.arange(5), 4)  # 5 seeds × 4 fits
    reps = bs.seed_bootstrap_indices(seeds, 200, np.random.default_rng(0))
    duplicated = 0
    for idx in reps:
        assert len(idx) == 20  # as many seeds as there are, each with all its fits
        counts = np.bincount(seeds[idx], minlength=5)
        for s in range(5):
            assert counts[s] % 4 == 0  # never part of a seed's fits
            if counts[s]:
                assert sorted(set(idx[seeds[idx] == s].tolist())) == list(range(4 * s, 4 * s + 4))
        duplicated += counts.max() > 4
    assert duplicated > 150  # with replacement: a seed drawn twice in most replicates


def test_agreement_ci_brackets_the_point_and_is_exact_when_every_seed_agrees() -> None:
    rng = np.random.default_rng(1)
    seeds = np.repeat(np.arange(6), 5)
    truth = rng.normal(size=30)
    score = -truth + 0.01 * rng.normal(size=30)
    pt, lo, hi = bs.agreement_ci(score, truth, seeds, np.random.default_rng(0), n_boot=300)
    assert lo <= pt <= hi and pt > 0.99
    noisy = rng.normal(size=30)
    pt2, lo2, hi2 = bs.agreement_ci(noisy, truth, seeds, np.random.default_rng(0), n_boot=300)
    assert lo2 < pt2 < hi2 and hi2 - lo2 > 0.3


# ----------------------------------------------------------------- separation
def test_separation_counts_the_fewest_misclassified_with_low_score_meaning_good() -> None:
    score = np.array([0.0, 1e-14, 5e-6, 0.04, 0.2, 0.6])
    good = np.array([True, True, True, False, False, False])
    sep = bs.separation(score, good)
    assert sep["n_wrong"] == 0 and sep["n"] == 6
    assert sep["max_with"] == 5e-6 and sep["min_without"] == 0.04
    assert 5e-6 < sep["threshold"] < 0.04
    # one fit without a correspondence scores below one with: the best threshold gets 1 wrong
    sep1 = bs.separation(np.array([0.0, 0.03, 5e-6, 0.01, 0.2]), np.array([True, True, True, False, False]))
    assert sep1["n_wrong"] == 1 and sep1["min_without"] == 0.01 and sep1["max_with"] == 0.03
    # a tie of a good and a bad fit cannot be split
    assert bs.separation(np.array([0.1, 0.1]), np.array([True, False]))["n_wrong"] == 1
    # the reverse direction would classify all wrong: here it is n − (the best), not n
    assert bs.separation(score[::-1], good)["n_wrong"] == 3
    with pytest.raises(ValueError, match="separation"):
        bs.separation(np.zeros(3), np.zeros(2, dtype=bool))


def test_strictly_increasing_follows_the_levels_not_the_row_order() -> None:
    assert bs.strictly_increasing([0, 10, 5], [0.0, 0.5, 0.2])
    assert not bs.strictly_increasing([0, 5, 10], [0.0, 0.5, 0.2])
    assert not bs.strictly_increasing([0, 5, 10], [0.0, 0.2, 0.2])  # a plateau is not strict


# ------------------------------------------------------------------ families
def _identity(d: int = 3) -> HandCodedMapping:
    return HandCodedMapping(np.eye(d), [0, 1], source=[-1.0, 1.0], target=[-1.0, 1.0])


def _triplets(n: int, d: int, rng: np.random.Generator, scale: np.ndarray, center: np.ndarray) -> np.ndarray:
    s = center + scale * rng.normal(size=(n, d))
    s2 = s + 0.01 * rng.normal(size=(n, d))
    a = rng.choice([-1.0, 1.0], size=(n, 1))
    return np.concatenate([s, a, s2], axis=1)


def test_rotation_is_about_the_center_in_standardised_units_with_r2_two_cos_minus_one() -> None:
    rng = np.random.default_rng(0)
    scale, center = np.array([3.0, 0.2, 1.0]), np.array([1.0, -0.5, 0.0])
    X = _triplets(20000, 3, rng, scale, center)
    ref = _identity()
    assert np.allclose(bs.rotation_mapping(ref, (0, 1), 0.0, center, scale).predict(X), X)
    for deg in (10.0, 35.0, 90.0):
        Y = bs.rotation_mapping(ref, (0, 1), deg, center, scale).predict(X)
        Z, Zx = (Y[:, :3] - center) / scale, (X[:, :3] - center) / scale
        phi = math.radians(deg)
        assert np.allclose(Z[:, 0], math.cos(phi) * Zx[:, 0] - math.sin(phi) * Zx[:, 1])
        assert np.allclose(Z[:, 1], math.sin(phi) * Zx[:, 0] + math.cos(phi) * Zx[:, 1])
        assert np.allclose(Y[:, 2], X[:, 2]) and np.array_equal(Y[:, 3], X[:, 3])  # other dim, action kept
        assert np.allclose(Y[:, 4:6], center[:2] + scale[:2] * (np.c_[math.cos(phi) * (X[:, 4] - center[0]) / 3.0
                                                                       - math.sin(phi) * (X[:, 5] + 0.5) / 0.2,
                                                                       math.sin(phi) * (X[:, 4] - center[0]) / 3.0
                                                                       + math.cos(phi) * (X[:, 5] + 0.5) / 0.2]))
        for j in (0, 1):  # the ideal ground truth of the family
            assert _r2(X[:, j], Y[:, j]) == pytest.approx(2 * math.cos(phi) - 1, abs=0.03)
    with pytest.raises(ValueError, match="plane"):
        bs.rotation_mapping(ref, (1, 1), 5.0, center, scale)


def test_flip_breaks_a_share_p_reflecting_s_and_s_next_together() -> None:
    rng = np.random.default_rng(3)
    ref = _identity()
    train = rng.uniform(-1, 1, size=(5000, 3))
    X = np.concatenate([rng.uniform(-1, 1, size=(4000, 3)), rng.choice([-1.0, 1.0], size=(4000, 1)),
                        np.zeros((4000, 3))], axis=1)
    X[:, 4:] = X[:, :3] + 0.01
    assert np.array_equal(bs.flip_mapping(ref, 1, 0.0, 0.0, train).predict(X), X)
    full = bs.flip_mapping(ref, 1, 1.0, 0.0, train).predict(X)
    assert np.allclose(full[:, [1, 5]], -X[:, [1, 5]]) and np.array_equal(np.delete(full, [1, 5], 1),
                                                                           np.delete(X, [1, 5], 1))
    for p in (0.1, 0.35):
        chi = bs.flip_mapping(ref, 1, p, 0.0, train)
        assert chi.region(train).mean() == pytest.approx(p, abs=0.002)
        Y = chi.predict(X)
        rows = chi.region(X[:, :3])
        assert rows.mean() == pytest.approx(p, abs=0.03)
        assert np.allclose(Y[rows][:, [1, 5]], -X[rows][:, [1, 5]])
        off = bs.flip_mapping(ref, 1, p, 0.25, train).predict(X)  # reflected about the centre given
        assert np.allclose(off[rows][:, [1, 5]], 0.5 - X[rows][:, [1, 5]])
        assert np.array_equal(Y[~rows], X[~rows]) and np.array_equal(np.delete(Y, [1, 5], 1), np.delete(X, [1, 5], 1))
        # membership is blind to the reflected axis (so the reflection keeps the distribution) …
        mirrored = X[:, :3].copy()
        mirrored[:, 1] = -mirrored[:, 1]
        assert np.array_equal(chi.region(mirrored), rows)
        for q in (-0.5, 0.0, 0.5):  # the mapped distribution of the reflected axis is kept
            assert np.mean(Y[:, 1] > q) == pytest.approx(np.mean(X[:, 1] > q), abs=0.03)
        # … and is not an axis-aligned slab of one other coordinate
        assert chi.direction[1] == 0 and np.count_nonzero(chi.direction) == 2
    with pytest.raises(ValueError, match="share"):
        bs.flip_mapping(ref, 1, 1.5, 0.0, train)
    with pytest.raises(ValueError, match="direction"):
        bs.FlipMapping(ref, 0, 0.0, np.ones(3), np.zeros(3), np.ones(3), 0.0)


# ------------------------------------------------------------- family stats
def _row(family: str, seed: int, variant: str, level: float, score: float, r2: float, acc: float) -> dict[str, Any]:
    return {"family": family, "pair": "psu-to-psu", "seed": seed, "variant": variant, "level": level,
            "dynamics_score": score, "r2_min": r2, "pairing_accuracy": acc}


def test_family_stats_rank_over_mappings_with_the_reference_as_level_zero() -> None:
    rows = []
    for seed in (0, 1):
        rows.append(_row("reference", seed, "", 0.0, 0.0, 1.0, 1.0))
        for v, k in (("0-1", 1.0), ("2-3", 3.0)):
            for lv in (5.0, 20.0, 90.0):
                rows.append(_row("rotation", seed, v, lv, k * lv * (1 + 0.01 * seed), math.cos(math.radians(lv)),
                                 1 - lv / 100))
        rows.append(_row("flip", seed, "0", 0.5, 9.0, -1.0, 0.5))  # another family: left out
    st = bs.family_stats(rows, "psu-to-psu", "rotation")
    assert st["n_mappings"] == 7  # the reference once, 2 variants × 3 levels
    # ranks: score 0,5,15,20,60,90,270 vs R²: 1, c5, c5, c20, c20, 0, 0 — ties in the truth, not in the score
    assert 0.9 < st["rho_r2"] < 1.0
    assert st["monotone"] == (4, 4) and st["per_seed"][0] == pytest.approx(st["rho_r2"])
    assert st["per_variant"]["0-1"] == (pytest.approx(1.0), True)
    rows[3]["dynamics_score"] = 1000.0  # seed 0, variant 0-1, level 90 … now a non-monotone series at 20°
    rows[2]["dynamics_score"] = 2000.0
    st2 = bs.family_stats(rows, "psu-to-psu", "rotation")
    assert st2["monotone"] == (3, 4)


def test_run_and_aggregate_end_to_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two real assessments (a seed outside the plan's), resumed without repeating, then aggregated."""
    monkeypatch.setattr(bs, "OUT", tmp_path)
    jobs = [("reference", "psu-to-psu", 7, "", 0.0), ("rotation", "psu-to-psu", 7, "0-2", 90.0)]
    monkeypatch.setattr(bs, "_jobs", lambda seeds: jobs)
    bs.run(argparse.Namespace(seeds=1))
    bs.run(argparse.Namespace(seeds=1))  # resumed: nothing new
    with (tmp_path / bs.RUNS).open() as f:
        rows = list(csv.DictReader(f))
    assert [r["family"] for r in rows] == ["reference", "rotation"]
    assert float(rows[0]["r2_min"]) == pytest.approx(1.0) and float(rows[0]["dynamics_score"]) < 1e-12
    assert float(rows[1]["r2_min"]) < -0.5 and float(rows[1]["dynamics_score"]) > 0.01
    with (tmp_path / "runs_0.csv").open("w", newline="") as f:  # stored fits in bench_correspondence's format
        w = csv.DictWriter(f, fieldnames=["pair", "method", "seed", "r2_min", "pairing_accuracy", "dynamics_score"])
        w.writeheader()
        for s in range(3):
            for m, r2, sc in (("paper", -0.7, 0.17), ("dynamics", 0.999, 5e-6), ("reference", 1.0, 0.0)):
                w.writerow({"pair": "psu-to-psu", "method": m, "seed": s, "r2_min": r2, "pairing_accuracy": 0.5,
                            "dynamics_score": sc + 1e-3 * s})
    bs.aggregate(argparse.Namespace())
    text = (tmp_path / "score_ranking.md").read_text()
    assert "| (a) PSU → PSU | 9 | +" in text and "0 of 9" in text
    assert "| (a) PSU → PSU | rotation | 2 |" in text
    assert (tmp_path / "score_ranking.png").stat().st_size > 10_000


# ----------------------------------------------- the dimension-wise score (v2)
def test_v2_numbers_parse_the_mean_column_and_take_the_max_of_the_per_dim_list() -> None:
    got = bs._v2_numbers({"dynamics_score_dimwise": "0.25", "dynamics_score_per_dim": "[0.1, 0.7, null, 0.2]"})
    assert got == {"dynamics_score_dimwise": 0.25, "dynamics_score_dimmax": 0.7}
    assert bs._v2_numbers({"dynamics_score": "0.3"}) == {}  # a v1 row has no v2 numbers


def test_with_score_swaps_the_score_and_leaves_the_rows_alone() -> None:
    rows = [{**_row("rotation", 0, "0-1", 5.0, 0.3, 0.9, 0.9), "dynamics_score_dimwise": 0.05}]
    swapped = bs.with_score(rows, "dynamics_score_dimwise")
    assert swapped[0]["dynamics_score"] == 0.05 and rows[0]["dynamics_score"] == 0.3
    # the v1 statistics then rank by the other score: here v2 reverses v1's order of two variants
    rows = [{**_row("reference", 0, "", 0.0, 0.0, 1.0, 1.0), "dynamics_score_dimwise": 0.0}]
    for v, s1, s2 in (("0-1", 0.8, 0.02), ("2-3", 0.05, 0.04)):
        for lv, k in ((5.0, 1.0), (20.0, 4.0)):
            rows.append({**_row("rotation", 0, v, lv, s1 * k, 1.0 - lv / 100, 1.0), "dynamics_score_dimwise": s2 * k})
    v1 = bs.family_stats(rows, "psu-to-psu", "rotation")
    v2 = bs.family_stats(bs.with_score(rows, "dynamics_score_dimwise"), "psu-to-psu", "rotation")
    assert v1["rho_r2"] < 0.8 and v2["rho_r2"] > 0.9


def test_variant_spread_is_max_over_min_at_one_level_without_the_reference() -> None:
    st = {"means": {("reference", 0.0): {"dynamics_score": 0.0}, ("0-1", 20.0): {"dynamics_score": 0.8},
                    ("0-2", 20.0): {"dynamics_score": 0.05}, ("1-2", 20.0): {"dynamics_score": 0.1},
                    ("0-1", 5.0): {"dynamics_score": 0.3}}}
    assert bs.variant_spread(st, 20.0) == pytest.approx(16.0)
    assert math.isnan(bs.variant_spread(st, 5.0))  # one variant: no spread
    assert math.isnan(bs.variant_spread(st, 90.0))


def test_method_orders_rank_by_mean_over_seeds_best_first() -> None:
    fits = [{"pair": "psu-to-psu", "method": m, "seed": s, "r2_min": r2, "v": v}
            for m, s, r2, v in (("paper", 0, -0.5, 0.2), ("paper", 1, -0.9, 0.2), ("gromov-wasserstein", 0, -1.0, 0.3),
                                ("gromov-wasserstein", 1, 0.0, 0.05), ("dynamics", 0, 0.99, 1e-6))]
    by_r2, by_v = bs.method_orders(fits, "v")["psu-to-psu"]
    assert by_r2 == ["dynamics", "gromov-wasserstein", "paper"]  # −0.5 > −0.7
    assert by_v == ["dynamics", "gromov-wasserstein", "paper"]  # 0.175 < 0.2: means, not the seed-0 values
    assert "cartpole-to-psu" not in bs.method_orders(fits, "v")


def test_v2_run_refit_and_aggregate_end_to_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two real assessments in v2 mode (extra columns, v1's file untouched), two reference refits, then
    score_ranking_v2.md."""
    monkeypatch.setattr(bs, "OUT", tmp_path)
    jobs = [("reference", "psu-to-psu", 7, "", 0.0), ("rotation", "psu-to-psu", 7, "0-2", 90.0)]
    monkeypatch.setattr(bs, "_jobs", lambda seeds, first_seed=0: jobs)
    bs.run(argparse.Namespace(seeds=1, v2=True))
    assert not (tmp_path / bs.RUNS).exists()
    with (tmp_path / bs.RUNS_V2).open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == bs.V2_FIELDS and len(rows) == 2
    per = np.array(json.loads(rows[1]["dynamics_score_per_dim"]))
    assert float(rows[1]["dynamics_score_dimwise"]) == pytest.approx(per.mean())
    assert float(rows[0]["dynamics_score_dimwise"]) < 1e-12 < 0.01 < float(rows[1]["dynamics_score_dimwise"])
    monkeypatch.setattr(bs, "_refit_jobs", lambda: [("reference", "psu-to-psu", 0), ("reference", "psu-to-psu", 1)])
    bs.refit(argparse.Namespace(cpu_budget=0.0))  # references are not fits: the budget does not stop them
    fits = bs.load_refits(tmp_path / bs.FITS_V2)
    assert [r["seed"] for r in fits] == [0, 1] and all(r["dynamics_score_dimwise"] < 1e-12 for r in fits)
    text = "\n".join(bs.aggregate_v2())
    assert (tmp_path / "score_ranking_v2.md").read_text() == text + "\n"
    assert "| (a) PSU → PSU | rotation | 2 |" in text and "(a)–(c) | reference, 2 fits" in text
    assert "criterion is **not met**" in text  # 2 mappings cannot give ρ ≥ 0.9 in every cell
    bullet = bs.v2_summary(tmp_path)
    assert len(bullet) == 1 and "(a) rotation " in bullet[0] and "on 2 refit stored fits" in bullet[0]
    assert "misclassifies 0 (v1) / 0 (v2)" in bullet[0] and "**not met**" in bullet[0]
    assert bs.v2_summary(tmp_path / "elsewhere") == []
