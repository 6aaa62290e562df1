"""Does the ground-truth-free dynamics score rank mappings as the ground truth does?

Two measurements, on the pairs with a known correspondence, (a) PSU → PSU, (b) PSU → PSU
transformed and (c) CartPole → PSU:

1. **Per fit** (no new fits): every fit in ``results/mapping/runs_*.csv``
   (``bench_correspondence.py``: the paper's χ, GW + SPGP, the dynamics-consistent learner
   and the reference, seeds 0–9). Spearman's ρ between −(dynamics score) and the ground
   truth (min R² over the state dimensions; pairing accuracy), per pair and pooled, with a
   95 % percentile bootstrap that resamples *seeds* (a drawn seed brings all its fits);
   the same within the fits without a correspondence; and whether one threshold on the
   score separates the fits with a correspondence (every R² ≥ 0.9) from those without.

2. **Graded families of known quality** (pre-registered in
   ``results/mapping/score_ranking_plan.md``): the reference χ* corrupted by a controlled
   amount, assessed by :func:`gym_transfer.mapping.assess` exactly as the benchmark assesses
   a learner (same held-out samples and target pool per seed):

   - *rotation*: χ_φ = μ + D R_ij(φ) D⁻¹ (χ* − μ) on states s and s′ alike (μ, D the target
     pool's state mean and std; R_ij(φ) a rotation by φ in the plane of target dimensions
     i, j), a ``HandCodedMapping``; φ = 90° is a signed swap of two axes, a wrong symmetry
     of the box of the kind GW lands in; ideal min R² = 2 cos φ − 1;
   - *flip*: χ* with target dimension j reflected about the pool mean, on s and s′ of the
     samples whose source state lies in a region of source-sample share p (a half-space of
     a fixed random direction in χ*'s standardised target coordinates other than j); the
     mapped distribution is kept (a reflection of a symmetric box, in a region blind to
     that axis), the correspondence broken on a share p; ideal min R² = 1 − 4p, pairing
     accuracy ≈ 1 − p.

Commands (the second is resumable: rows go to ``score_ranking_runs.csv`` as they finish)::

    .venv/bin/python benchmarks/bench_score_ranking.py --fits        # part 1 only, seconds
    nice -n 10 .venv/bin/python benchmarks/bench_score_ranking.py --seeds 3
    .venv/bin/python benchmarks/bench_score_ranking.py --aggregate   # score_ranking.md / .png

3. **The dimension-wise score (v2, an option of ``assess``; pre-registered in
   ``results/mapping/score_ranking_v2_plan.md``)** beside today's, on the families at the
   held-out seeds 3–5 and on stored fits refit seed by seed under a CPU budget::

    nice -n 10 .venv/bin/python benchmarks/bench_score_ranking.py --v2 --seeds 3
    nice -n 10 .venv/bin/python benchmarks/bench_score_ranking.py --refit
    .venv/bin/python benchmarks/bench_score_ranking.py --aggregate --v2   # score_ranking_v2.md / .png
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
import warnings
from collections.abc import Sequence
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.mapping import HandCodedMapping, assess
from gym_transfer.pairs import get_pair

PAIRS = ("psu-to-psu", "psu-to-psu-transformed", "cartpole-to-psu")
PAIR_LABELS = {"psu-to-psu": "(a) PSU → PSU", "psu-to-psu-transformed": "(b) PSU → PSU transformed",
               "cartpole-to-psu": "(c) CartPole → PSU"}
METHODS = ("paper", "gromov-wasserstein", "dynamics", "reference")
METHOD_LABELS = {"paper": "paper χ (sparse coding + SPGP)", "gromov-wasserstein": "GW pairing + SPGP",
                 "dynamics": "dynamics-consistent", "reference": "reference mapping"}
#: The pre-registered levels (score_ranking_plan.md). Level 0 of both is the reference itself.
ANGLES_DEG = (0.0, 2.0, 5.0, 10.0, 20.0, 35.0, 55.0, 90.0)
SHARES = (0.0, 0.02, 0.05, 0.1, 0.2, 0.35, 0.6, 1.0)
#: Seed of the flip family's region direction (fixed, the same on every pair and seed).
REGION_SEED = 20261215
#: A correspondence = every state dimension's R² ≥ this (the issue's goal).
R2_GOAL = 0.9
#: The pre-registered criterion: Spearman ρ(−score, min R²) over a family's mappings ≥ this.
RHO_CRITERION = 0.9
OUT = Path("results/mapping")
RUNS = "score_ranking_runs.csv"
FIELDS = ["family", "pair", "seed", "variant", "level", "r2_min", "r2", "best_symmetry", "pairing_accuracy",
          "dynamics_score", "state_distance_ratio", "source_information", "cpu_s"]
#: The dimension-wise score (v2, pre-registered in score_ranking_v2_plan.md): held-out seeds and files.
V2_SEEDS = (3, 4, 5)
RUNS_V2 = "score_ranking_v2_runs.csv"
FITS_V2 = "score_ranking_v2_fits.csv"
V2_FIELDS = FIELDS + ["dynamics_score_dimwise", "dynamics_score_per_dim", "dynamics_residual_per_dim",
                      "dynamics_residual_random_per_dim"]
#: The refits of stored fits (their mappings were not stored): learners in this order, seed by seed,
#: a new fit started only while the refit file's CPU-seconds are below this budget.
REFIT_METHODS = ("paper", "gromov-wasserstein", "dynamics")
REFIT_CPU_BUDGET = 150.0
FITS_FIELDS = ["pair", "method", "seed", "r2_min", "r2", "pairing_accuracy", "dynamics_score",
               "dynamics_score_dimwise", "dynamics_score_per_dim", "stored_r2_min", "stored_dynamics_score", "cpu_s"]
#: The scores compared (CSV column → label); v1 is today's ``dynamics_score``.
SCORES = {"dynamics_score": "v1: today's dynamics score (ratio of the means)",
          "dynamics_score_dimwise": "v2: dimension-wise (mean over dims of the per-dim ratio)",
          "dynamics_score_dimmax": "v2-max: max over dims of the per-dim ratio (reported, not the verdict)"}


# ------------------------------------------------------------- the statistics
def agreement(score: np.ndarray, truth: np.ndarray) -> float:
    """Spearman's ρ between −score and the ground truth: +1 when the lower the dynamics score, the
    better the ground truth, in the same order; NaN when either is constant."""
    score, truth = np.asarray(score, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    if score.size < 2 or np.ptp(score) == 0 or np.ptp(truth) == 0:
        return math.nan
    return float(spearmanr(-score, truth).statistic)


def seed_bootstrap_indices(seeds: np.ndarray, n_boot: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Index sets of a bootstrap over seeds: each replicate draws as many seeds as there are, with
    replacement, and takes *all* items of every drawn seed (the fits of one seed share its samples)."""
    seeds = np.asarray(seeds)
    uniq = np.unique(seeds)
    if uniq.size == 0:
        return []
    members = [np.flatnonzero(seeds == s) for s in uniq]
    return [np.concatenate([members[k] for k in rng.integers(0, uniq.size, size=uniq.size)]) for _ in range(n_boot)]


def agreement_ci(score: np.ndarray, truth: np.ndarray, seeds: np.ndarray, rng: np.random.Generator,
                 n_boot: int = 2000) -> tuple[float, float, float]:
    """:func:`agreement` and its 95 % percentile interval over a bootstrap of seeds."""
    score, truth = np.asarray(score, dtype=np.float64), np.asarray(truth, dtype=np.float64)
    point = agreement(score, truth)
    boots = np.array([agreement(score[i], truth[i]) for i in seed_bootstrap_indices(seeds, n_boot, rng)])
    boots = boots[np.isfinite(boots)]
    if boots.size == 0:
        return point, math.nan, math.nan
    return point, float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975))


def separation(score: np.ndarray, has_correspondence: np.ndarray) -> dict[str, float]:
    """How well one threshold on the score (score < t ⇒ "has a correspondence") classifies the fits.

    Returns ``n_wrong`` (the fewest misclassified over all thresholds), ``n``, ``max_with`` (the
    largest score of a fit with a correspondence), ``min_without`` (the smallest of one without)
    and ``threshold``: the geometric mean of the two when they are separated (any t between them
    classifies every fit right), else the best threshold found.
    """
    score = np.asarray(score, dtype=np.float64)
    good = np.asarray(has_correspondence, dtype=bool)
    if score.shape != good.shape or score.size == 0:
        raise ValueError(f"separation: score and has_correspondence must be equal non-empty 1-D arrays; got "
                         f"shapes {score.shape} and {good.shape}")
    s = np.unique(score)
    cuts = np.concatenate([[s[0] - 1.0], (s[:-1] + s[1:]) / 2, [s[-1] + 1.0]])
    wrong = np.array([int(np.sum((score < t) != good)) for t in cuts])
    best = int(wrong.argmin())
    max_with = float(score[good].max()) if good.any() else math.nan
    min_without = float(score[~good].min()) if (~good).any() else math.nan
    threshold = float(cuts[best])
    if good.any() and (~good).any() and max_with < min_without:
        threshold = math.sqrt(max(max_with, 1e-300) * min_without) if min_without > 0 else threshold
    return {"n_wrong": int(wrong[best]), "n": int(score.size), "max_with": max_with, "min_without": min_without,
            "threshold": threshold}


def strictly_increasing(levels: Sequence[float], values: Sequence[float]) -> bool:
    """Whether ``values`` increase strictly with ``levels`` (taken in the order of the levels)."""
    order = np.argsort(np.asarray(levels, dtype=np.float64), kind="stable")
    v = np.asarray(values, dtype=np.float64)[order]
    return bool(np.all(np.diff(v) > 0))


# ---------------------------------------------------------------- the families
def rotation_mapping(reference: HandCodedMapping, plane: tuple[int, int], angle_deg: float,
                     center: np.ndarray, scale: np.ndarray) -> HandCodedMapping:
    """χ* followed by a rotation by ``angle_deg`` in the plane of target dims ``plane``, in the target's
    standardised units: ``x ↦ c + D R D⁻¹ (χ*(x) − c)`` with D = diag(scale), on s and s′ alike."""
    G, b = reference.state_matrix_, reference.state_offset_
    if G is None or b is None:
        raise ValueError("rotation_mapping: the reference must have a matrix state map")
    d = G.shape[0]
    i, j = plane
    if not (0 <= i < d and 0 <= j < d and i != j):
        raise ValueError(f"rotation_mapping: plane must be two distinct target dims in [0, {d}); got {plane}")
    phi = math.radians(angle_deg)
    R = np.eye(d)
    R[i, i] = R[j, j] = math.cos(phi)
    R[i, j], R[j, i] = -math.sin(phi), math.sin(phi)
    c, D = np.asarray(center, dtype=np.float64), np.diag(np.asarray(scale, dtype=np.float64))
    M = D @ R @ np.linalg.inv(D)
    return HandCodedMapping(M @ G, reference.action_map_.copy(), source=reference.source_action_values_,
                            target=reference.target_action_values_, state_offset=c + M @ (b - c),
                            name=f"rotation {angle_deg:g}° in plane {plane}")


class FlipMapping:
    """χ* with target state dimension ``dim`` reflected about ``center`` (in s and s′ together) on the
    samples whose source state s lies in the region ``{s : direction · (χ*(s) − mean) / scale <
    threshold}`` — a mapping of triplets, like the paper's χ, read by ``assess`` through ``predict``.

    ``direction[dim]`` must be 0: membership does not depend on the reflected coordinate, so the
    reflection keeps the mapped distribution wherever that coordinate is symmetric about ``center``
    and independent of the others (PoleSwingUp's uniform box)."""

    def __init__(self, reference: HandCodedMapping, dim: int, center: float, direction: np.ndarray,
                 mean: np.ndarray, scale: np.ndarray, threshold: float, name: str = "flip") -> None:
        self.reference, self.dim, self.center = reference, int(dim), float(center)
        self.direction = np.asarray(direction, dtype=np.float64)
        if self.direction[self.dim] != 0.0:
            raise ValueError("FlipMapping: the region's direction must not involve the reflected dimension")
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.asarray(scale, dtype=np.float64)
        self.threshold, self.name = float(threshold), name
        self.n_features_in_, self.n_outputs_ = reference.n_features_in_, reference.n_outputs_
        self.target_action_values_ = reference.target_action_values_

    def region(self, source_states: np.ndarray) -> np.ndarray:
        """Boolean (n,): the source states whose correspondence is broken."""
        z = (self.reference.map_states(np.asarray(source_states, dtype=np.float64)) - self.mean) / self.scale
        return np.asarray(z @ self.direction < self.threshold)

    def predict(self, source_triplets: np.ndarray) -> np.ndarray:
        """χ*'s triplets, dimension ``dim`` of s and s′ reflected on the region's rows."""
        X = np.asarray(source_triplets, dtype=np.float64)
        Y = np.array(self.reference.predict(X), dtype=np.float64)
        rows = self.region(X[:, : self.reference.source_dim_])
        d_t = self.reference.target_dim_
        for col in (self.dim, d_t + 1 + self.dim):
            Y[rows, col] = 2.0 * self.center - Y[rows, col]
        return Y


def flip_mapping(reference: HandCodedMapping, dim: int, share: float, center: float,
                 source_states: np.ndarray, rng_seed: int = REGION_SEED) -> FlipMapping:
    """The flip family's member: the region is the half-space, in χ*'s standardised target
    coordinates other than ``dim``, of a fixed random direction, holding a share ``share`` of
    ``source_states`` (the seed's training source states)."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"flip_mapping: share must be in [0, 1]; got {share}")
    T = reference.map_states(np.asarray(source_states, dtype=np.float64))
    mean, scale = T.mean(axis=0), np.where(T.std(axis=0) > 1e-12, T.std(axis=0), 1.0)
    v = np.asarray(np.random.default_rng(rng_seed).normal(size=T.shape[1]), dtype=np.float64)
    v[dim] = 0.0
    v /= np.linalg.norm(v)
    proj = ((T - mean) / scale) @ v
    threshold = math.inf if share >= 1.0 else (-math.inf if share <= 0.0 else float(np.quantile(proj, share)))
    return FlipMapping(reference, dim, center, v, mean, scale, threshold, name=f"flip dim {dim} on share {share:g}")


# ---------------------------------------------------------------- running it
def _jobs(seeds: int, first_seed: int = 0) -> list[tuple[str, str, int, str, float]]:
    out: list[tuple[str, str, int, str, float]] = []
    for s in range(first_seed, first_seed + seeds):
        for p in PAIRS:
            out.append(("reference", p, s, "", 0.0))
            out += [("rotation", p, s, f"{i}-{j}", a) for i, j in combinations(range(4), 2) for a in ANGLES_DEG[1:]]
            out += [("flip", p, s, str(j), q) for j in range(4) for q in SHARES[1:]]
    return out


def _key(r: dict[str, Any]) -> tuple[str, str, int, str, float]:
    return (str(r["family"]), str(r["pair"]), int(r["seed"]), str(r["variant"]), float(r["level"]))


def run(args: argparse.Namespace) -> None:
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    v2 = bool(getattr(args, "v2", False))  # the held-out seeds, with the dimension-wise columns
    path = OUT / (RUNS_V2 if v2 else RUNS)
    done: set[tuple[str, str, int, str, float]] = set()
    if path.exists():
        with path.open() as f:
            done = {_key(r) for r in csv.DictReader(f)}
    jobs = [j for j in (_jobs(args.seeds, first_seed=V2_SEEDS[0]) if v2 else _jobs(args.seeds)) if j not in done]
    cache: dict[tuple[str, int], Any] = {}
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=V2_FIELDS if v2 else FIELDS)
        if new:
            w.writeheader()
        for family, pair_id, seed, variant, level in tqdm(jobs, desc="dynamics score vs ground truth"):
            if (pair_id, seed) not in cache:  # the benchmark's samples of this seed (bench_correspondence.run_one)
                pair = get_pair(pair_id)
                source, target = pair.collect(seed)
                held, _ = pair.collect(10_000 + seed, n_source=2000, n_target=2)
                ref = pair.reference_mapping()
                assert ref is not None
                cache = {(pair_id, seed): (pair, source, target, held, ref)}
            pair, source, target, held, ref = cache[(pair_id, seed)]
            t0 = time.process_time()
            mu = target.obs.mean(axis=0)
            sd = np.where(target.obs.std(axis=0) > 1e-12, target.obs.std(axis=0), 1.0)
            chi: Any
            if family == "reference":
                chi = ref
            elif family == "rotation":
                i, j = (int(x) for x in variant.split("-"))
                chi = rotation_mapping(ref, (i, j), level, mu, sd)
            else:
                chi = flip_mapping(ref, int(variant), level, float(mu[int(variant)]), source.obs)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rep = assess(chi, held, target, pair=pair, random_state=seed)
            assert rep.r2 is not None
            row = {"family": family, "pair": pair_id, "seed": seed, "variant": variant, "level": level,
                   "r2_min": float(np.nanmin(rep.r2)), "r2": json.dumps([round(float(x), 5) for x in rep.r2]),
                   "best_symmetry": rep.best_symmetry, "pairing_accuracy": rep.pairing_accuracy,
                   "dynamics_score": rep.dynamics_score, "state_distance_ratio": rep.state_distance_ratio,
                   "source_information": rep.source_information}
            if v2:
                row.update(_dimwise_columns(rep))
            w.writerow({**row, "cpu_s": round(time.process_time() - t0, 3)})
            f.flush()


def _dimwise_columns(rep: Any) -> dict[str, Any]:
    return {"dynamics_score_dimwise": rep.dynamics_score_dimwise,
            "dynamics_score_per_dim": json.dumps([float(x) for x in rep.dynamics_score_per_dim]),
            "dynamics_residual_per_dim": json.dumps([float(x) for x in rep.dynamics_residual_per_dim]),
            "dynamics_residual_random_per_dim": json.dumps([float(x) for x in rep.dynamics_residual_random_per_dim])}


def _refit_jobs(n_seeds: int = 10) -> list[tuple[str, str, int]]:
    """The references of every stored seed first (no fit), then the learners seed by seed."""
    return [("reference", p, s) for p in PAIRS for s in range(10)] + \
        [(m, p, s) for s in range(n_seeds) for m in REFIT_METHODS for p in PAIRS]


def refit(args: argparse.Namespace) -> None:
    """Refit stored fits (as ``bench_correspondence.run_one`` fits them; transfer efficiency not rerun)
    and assess them with both scores; resumable; stops starting fits at ``REFIT_CPU_BUDGET``."""
    import torch
    from tqdm import tqdm

    from gym_transfer.mapping import fit_mapping

    torch.set_num_threads(1)
    budget = float(getattr(args, "cpu_budget", REFIT_CPU_BUDGET))
    path = OUT / FITS_V2
    stored = {(r["pair"], r["method"], r["seed"]): r for r in load_fits(sorted(OUT.glob("runs_*.csv")))}
    done: set[tuple[str, str, int]] = set()
    spent = 0.0
    if path.exists():
        with path.open() as f:
            for r in csv.DictReader(f):
                done.add((r["method"], r["pair"], int(r["seed"])))
                spent += float(r["cpu_s"])
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FITS_FIELDS)
        if new:
            w.writeheader()
        for method, pair_id, seed in tqdm([j for j in _refit_jobs() if j not in done], desc="refit and rescore"):
            if method != "reference" and spent >= budget:
                print(f"refit: CPU budget reached ({spent:.0f} s of {budget:.0f} s); stopping before {method} "
                      f"{pair_id} seed {seed}")
                break
            t0 = time.process_time()
            pair = get_pair(pair_id)
            tgt_env = pair.make_target()
            source, target = pair.collect(seed)
            held, _ = pair.collect(10_000 + seed, n_source=2000, n_target=2)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if method == "reference":
                    ref = pair.reference_mapping(pair.make_source(), tgt_env)
                    assert ref is not None
                    chi: Any = ref.fit(source, target)
                else:
                    chi = fit_mapping(source, target, method=method, random_state=seed)
                rep = assess(chi, held, target, pair=pair, env=tgt_env, random_state=seed)
            assert rep.r2 is not None
            cpu = time.process_time() - t0
            spent += cpu
            old = stored.get((pair_id, method, seed), {})
            w.writerow({"pair": pair_id, "method": method, "seed": seed, "r2_min": float(np.nanmin(rep.r2)),
                        "r2": json.dumps([round(float(x), 5) for x in rep.r2]),
                        "pairing_accuracy": rep.pairing_accuracy, "dynamics_score": rep.dynamics_score,
                        "dynamics_score_dimwise": rep.dynamics_score_dimwise,
                        "dynamics_score_per_dim": json.dumps([float(x) for x in rep.dynamics_score_per_dim]),
                        "stored_r2_min": old.get("r2_min"), "stored_dynamics_score": old.get("dynamics_score"),
                        "cpu_s": round(cpu, 3)})
            f.flush()


# ------------------------------------------------------------------ aggregate
def _num(v: str) -> float:
    return float(v) if v not in ("", "None") else math.nan


def load_fits(paths: Sequence[Path]) -> list[dict[str, Any]]:
    """The stored fits of (a)–(c) from ``bench_correspondence``'s runs files (last row of a key wins)."""
    rows: dict[tuple[str, str, int], dict[str, Any]] = {}
    for p in paths:
        with p.open() as f:
            for r in csv.DictReader(f):
                if r["pair"] in PAIRS and r["method"] in METHODS:
                    rows[(r["pair"], r["method"], int(r["seed"]))] = {
                        "pair": r["pair"], "method": r["method"], "seed": int(r["seed"]),
                        "r2_min": _num(r["r2_min"]), "pairing_accuracy": _num(r["pairing_accuracy"]),
                        "dynamics_score": _num(r["dynamics_score"])}
    return sorted(rows.values(), key=lambda r: (PAIRS.index(r["pair"]), METHODS.index(r["method"]), r["seed"]))


def fits_section(fits: list[dict[str, Any]], rng: np.random.Generator) -> tuple[list[str], dict[str, Any]]:
    """Part 1's markdown and numbers."""
    def arr(rs: list[dict[str, Any]], k: str) -> np.ndarray:
        return np.array([r[k] for r in rs], dtype=np.float64)

    def fmt(t: tuple[float, float, float]) -> str:
        return "–" if not math.isfinite(t[0]) else f"{t[0]:+.2f} [{t[1]:+.2f}, {t[2]:+.2f}]"

    groups = [(PAIR_LABELS[p], [r for r in fits if r["pair"] == p]) for p in PAIRS if any(r["pair"] == p for r in fits)]
    groups.append(("pooled (a)–(c)", fits))
    lines = ["| fits | n | ρ(−score, min R²) | ρ(−score, pairing accuracy) | without a correspondence: n | "
             "ρ(−score, min R²) | ρ(−score, pairing accuracy) | one threshold on the score: fits misclassified | "
             "largest score with a correspondence | smallest without |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    numbers: dict[str, Any] = {}
    for label, rs in groups:
        # pooled: a seed is a (seed) across pairs — the fits of seed k on every pair are resampled together
        seeds = arr(rs, "seed")
        score, r2, acc = arr(rs, "dynamics_score"), arr(rs, "r2_min"), arr(rs, "pairing_accuracy")
        good = r2 >= R2_GOAL
        bad = [r for r, g in zip(rs, good, strict=True) if not g]
        bs, br2, bacc, bseed = arr(bad, "dynamics_score"), arr(bad, "r2_min"), arr(bad, "pairing_accuracy"), arr(bad, "seed")
        a_r2, a_acc = agreement_ci(score, r2, seeds, rng), agreement_ci(score, acc, seeds, rng)
        b_r2, b_acc = agreement_ci(bs, br2, bseed, rng), agreement_ci(bs, bacc, bseed, rng)
        sep = separation(score, good)
        numbers[label] = {"r2": a_r2, "pairing": a_acc, "without_r2": b_r2, "without_pairing": b_acc, "sep": sep,
                          "n": len(rs), "n_without": len(bad)}
        lines.append(f"| {label} | {len(rs)} | {fmt(a_r2)} | {fmt(a_acc)} | {len(bad)} | {fmt(b_r2)} | {fmt(b_acc)} | "
                     f"{sep['n_wrong']} of {sep['n']} | {sep['max_with']:.2g} | {sep['min_without']:.2g} |")
    return lines, numbers


def load_family(path: Path) -> list[dict[str, Any]]:
    with path.open() as f:
        return [{**r, "seed": int(r["seed"]), "level": float(r["level"]), "r2_min": _num(r["r2_min"]),
                 "pairing_accuracy": _num(r["pairing_accuracy"]), "dynamics_score": _num(r["dynamics_score"]),
                 **_v2_numbers(r)}
                for r in csv.DictReader(f)]


def _v2_numbers(r: dict[str, Any]) -> dict[str, float]:
    """The dimension-wise scores of a v2 row (its mean column, and the max of its per-dim list); {} for v1 rows."""
    if not r.get("dynamics_score_per_dim"):
        return {}
    per = np.array([math.nan if x is None else x for x in json.loads(r["dynamics_score_per_dim"])], dtype=np.float64)
    return {"dynamics_score_dimwise": _num(r["dynamics_score_dimwise"]),
            "dynamics_score_dimmax": float(np.nanmax(per)) if np.isfinite(per).any() else math.nan}


def with_score(rows: list[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    """The rows with ``key``'s values in ``dynamics_score``, so that every statistic of v1 applies to another score."""
    return [{**r, "dynamics_score": r[key]} for r in rows]


def variant_spread(st: dict[str, Any], level: float) -> float:
    """max ÷ min of the seed-mean score over a family's variants at one level (1 = the same score for
    every plane or dimension, as the ground truth's ideal min R² is); NaN if fewer than 2 or a zero."""
    sc = [v["dynamics_score"] for k, v in st["means"].items() if k[0] != "reference" and k[1] == level]
    if len(sc) < 2 or min(sc) <= 0:
        return math.nan
    return float(max(sc) / min(sc))


def family_members(rows: list[dict[str, Any]], pair: str, family: str) -> dict[tuple[str, float], list[dict[str, Any]]]:
    """The family's distinct mappings on ``pair`` → their rows over seeds; the reference is level 0."""
    out: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        if r["pair"] != pair:
            continue
        if r["family"] == family:
            out.setdefault((r["variant"], r["level"]), []).append(r)
        elif r["family"] == "reference":
            out.setdefault(("reference", 0.0), []).append(r)
    return out


def family_stats(rows: list[dict[str, Any]], pair: str, family: str) -> dict[str, Any]:
    """ρ over the family's mappings (seed means), per seed, per variant across levels, and monotonicity."""
    members = family_members(rows, pair, family)
    keys = sorted(members)
    mean = {k: {m: float(np.mean([r[m] for r in members[k]])) for m in ("dynamics_score", "r2_min",
                                                                         "pairing_accuracy")} for k in keys}
    sc, r2, acc = (np.array([mean[k][m] for k in keys]) for m in ("dynamics_score", "r2_min", "pairing_accuracy"))
    seeds = sorted({r["seed"] for k in keys for r in members[k]})
    per_seed = []
    for s in seeds:
        got = [(r["dynamics_score"], r["r2_min"]) for k in keys for r in members[k] if r["seed"] == s]
        per_seed.append(agreement(np.array([g[0] for g in got]), np.array([g[1] for g in got])))
    variants = sorted({k[0] for k in keys if k[0] != "reference"})
    ref = [r for r in members.get(("reference", 0.0), [])]
    mono, n_series, per_variant = 0, 0, {}
    for v in variants:
        lv = sorted(k[1] for k in keys if k[0] == v)
        vs = [0.0] + lv
        vsc = [mean[("reference", 0.0)]["dynamics_score"]] + [mean[(v, x)]["dynamics_score"] for x in lv]
        vr2 = [mean[("reference", 0.0)]["r2_min"]] + [mean[(v, x)]["r2_min"] for x in lv]
        per_variant[v] = (agreement(np.array(vsc), np.array(vr2)), strictly_increasing(vs, vsc))
        for s in seeds:
            r0 = [r for r in ref if r["seed"] == s]
            ss = [r0[0]["dynamics_score"]] + [next(r["dynamics_score"] for r in members[(v, x)] if r["seed"] == s)
                                              for x in lv]
            n_series += 1
            mono += strictly_increasing(vs, ss)
    return {"n_mappings": len(keys), "seeds": seeds, "rho_r2": agreement(sc, r2), "rho_pairing": agreement(sc, acc),
            "sep": separation(sc, r2 >= R2_GOAL),
            "per_seed": per_seed, "per_variant": per_variant, "monotone": (mono, n_series), "means": mean}


VARIANT_NAMES = {"psu-to-psu": ("x", "ẋ", "θ", "θ̇"), "cartpole-to-psu": ("x", "ẋ", "θ", "θ̇"),
                 "psu-to-psu-transformed": ("o0", "o1", "o2", "o3")}


def _variant_label(pair: str, family: str, v: str) -> str:
    n = VARIANT_NAMES[pair]
    return f"{n[int(v.split('-')[0])]}–{n[int(v.split('-')[1])]}" if family == "rotation" else n[int(v)]


def aggregate(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(0)
    fits = load_fits(sorted(OUT.glob("runs_*.csv")))
    if not fits:
        raise SystemExit("no stored fits under results/mapping/runs_*.csv (bench_correspondence.py)")
    fit_lines, fit_numbers = fits_section(fits, rng)
    lines = ["# Does the dynamics score rank mappings as the ground truth does? (benchmarks/bench_score_ranking.py)", "",
             "ρ = Spearman's rank correlation between −(dynamics score) and the ground truth: +1 = the lower the "
             "score, the better the ground truth, in the same order; 0 = unrelated. Ground truth: min R² over the "
             "target state dimensions (best symmetry) and pairing accuracy, both from `assess`.", "",
             "## 1. The stored fits (results/mapping/runs_*.csv; no refit)", "",
             f"Paper χ, GW + SPGP, dynamics-consistent and the reference, seeds 0–9 on each pair ({len(fits)} fits). "
             "95 % percentile bootstrap over seeds (2,000 resamples; a drawn seed brings all its fits, on every "
             "pair when pooled). \"With a correspondence\" = every R² ≥ 0.9. Descriptive: these numbers were seen "
             "(table.md) before this analysis, so nothing here is pre-registered.", ""] + fit_lines
    path = OUT / RUNS
    fam_numbers: dict[tuple[str, str], dict[str, Any]] = {}
    if path.exists():
        rows = load_family(path)
        cpu = sum(float(r["cpu_s"]) for r in rows)
        lines += ["", "## 2. Graded families of known quality (pre-registered: score_ranking_plan.md)", "",
                  f"{len(rows)} assessments ({cpu:.0f} CPU-s in `assess`), seeds "
                  f"{sorted({r['seed'] for r in rows})}. ρ over the family's distinct mappings (reference + variants × "
                  "levels, each the mean over seeds); per seed: ρ on that seed's assessments; monotone: the share of "
                  "(variant, seed) series in which the score rises strictly with the corruption.", "",
                  f"| pair | family | mappings | ρ(−score, min R²) (criterion ≥ {RHO_CRITERION}) | ρ per seed | "
                  "ρ(−score, pairing accuracy) | score strictly monotone in the corruption | ρ(−score, min R²) "
                  "across the levels of each variant | one threshold, R² ≥ 0.9 or not (beyond the plan): "
                  "misclassified; largest score with / smallest without |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for pair in PAIRS:
            for family in ("rotation", "flip"):
                if not family_members(rows, pair, family):
                    continue
                st = family_stats(rows, pair, family)
                fam_numbers[(pair, family)] = st
                pv = ", ".join(f"{_variant_label(pair, family, v)} {rho:+.2f}" for v, (rho, _) in st["per_variant"].items())
                lines.append(f"| {PAIR_LABELS[pair]} | {family} | {st['n_mappings']} | **{st['rho_r2']:+.3f}** | "
                             + ", ".join(f"{x:+.2f}" for x in st["per_seed"]) + f" | {st['rho_pairing']:+.3f} | "
                             f"{st['monotone'][0]}/{st['monotone'][1]} | {pv} | {st['sep']['n_wrong']} of "
                             f"{st['sep']['n']}; {st['sep']['max_with']:.2g} / {st['sep']['min_without']:.2g} |")
        met = [st["rho_r2"] >= RHO_CRITERION for st in fam_numbers.values()]
        lines += ["", f"**Pre-registered verdict**: ρ(−score, min R²) ≥ {RHO_CRITERION} on {sum(met)} of {len(met)} "
                  f"(pair, family) cells: the criterion is **{'met' if met and all(met) else 'not met'}**.", ""]
        lines += ["### Seed means per level (the score's range over the variants / min R² and pairing accuracy, "
                  "means over the variants)", "",
                  "| pair | family | " + " | ".join(f"level {i}" for i in range(len(ANGLES_DEG))) + " |",
                  "| --- | --- |" + " --- |" * len(ANGLES_DEG)]
        for (pair, family), st in fam_numbers.items():
            levels = ANGLES_DEG if family == "rotation" else SHARES
            cells = []
            for lv in levels:
                ks = [k for k in st["means"] if (k[1] == lv and k[0] != "reference") or (lv == 0 and k[0] == "reference")]
                if not ks:
                    cells.append("–")
                    continue
                m = {q: np.mean([st["means"][k][q] for k in ks]) for q in ("r2_min", "pairing_accuracy")}
                sc = [st["means"][k]["dynamics_score"] for k in ks]
                unit = "°" if family == "rotation" else ""
                rng_sc = f"{min(sc):.2g}" if len(sc) == 1 else f"{min(sc):.2g}–{max(sc):.2g}"
                cells.append(f"{lv:g}{unit}: {rng_sc} / {m['r2_min']:.2f} / {m['pairing_accuracy']:.2f}")
            lines.append(f"| {PAIR_LABELS[pair]} | {family} | " + " | ".join(cells) + " |")
        _plot(fits, rows, fam_numbers, fit_numbers)
    (OUT / "score_ranking.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def load_refits(path: Path) -> list[dict[str, Any]]:
    """The refit rows (``refit``), with numbers parsed and the dimension-wise max added."""
    with path.open() as f:
        return [{**r, "seed": int(r["seed"]), "r2_min": _num(r["r2_min"]), "pairing_accuracy": _num(r["pairing_accuracy"]),
                 "dynamics_score": _num(r["dynamics_score"]), "stored_r2_min": _num(r["stored_r2_min"]),
                 "stored_dynamics_score": _num(r["stored_dynamics_score"]), **_v2_numbers(r)}
                for r in csv.DictReader(f)]


def method_orders(fits: list[dict[str, Any]], key: str) -> dict[str, tuple[list[str], list[str]]]:
    """Per pair: the learners (not the reference) ordered best first by mean min R², and by mean ``key``
    (lower = better), over the fits given — table.md's literal ranking goal."""
    out: dict[str, tuple[list[str], list[str]]] = {}
    for pair in PAIRS:
        ms = [m for m in REFIT_METHODS if any(r["pair"] == pair and r["method"] == m for r in fits)]
        if len(ms) < 2:
            continue
        mean = {m: {q: float(np.mean([r[q] for r in fits if r["pair"] == pair and r["method"] == m]))
                    for q in ("r2_min", key)} for m in ms}
        out[pair] = (sorted(ms, key=lambda m: -mean[m]["r2_min"]), sorted(ms, key=lambda m: mean[m][key]))
    return out


#: The (c) flip family's premise (a reflection keeps the mapped distribution) fails on CartPole's states.
DOUBTFUL_CELL = ("cartpole-to-psu", "flip")


def v2_cells(rows: list[dict[str, Any]]) -> list[tuple[str, str, dict[str, dict[str, Any]]]]:
    """Per (pair, family) present in ``rows``: :func:`family_stats` under each score of ``SCORES``."""
    return [(pair, family, {k: family_stats(with_score(rows, k), pair, family) for k in SCORES})
            for pair in PAIRS for family in ("rotation", "flip") if family_members(rows, pair, family)]


def v2_summary(out: Path) -> list[str]:
    """One bullet for table.md's ranking section (empty without the v2 runs)."""
    path = out / RUNS_V2
    if not path.exists():
        return []
    cells = v2_cells(load_family(path))
    counted = [st["dynamics_score_dimwise"]["rho_r2"] >= RHO_CRITERION for p, f, st in cells if (p, f) != DOUBTFUL_CELL]
    seeds = sorted({r["seed"] for r in load_family(path)})
    text = ("- **A dimension-wise variant** (v2, an option: each target dimension's residual over its own random-pairing "
            "residual, mean over dimensions; pre-registered in `score_ranking_v2_plan.md`, held-out seeds "
            + ", ".join(map(str, seeds)) + "): ρ(−score, min R²) v1 → v2 "
            + ", ".join(f"{PAIR_LABELS[p][:3]} {f} {st['dynamics_score']['rho_r2']:+.2f} → "
                        f"{st['dynamics_score_dimwise']['rho_r2']:+.2f}" for p, f, st in cells)
            + f"; v2 ≥ {RHO_CRITERION} in {sum(counted)} of {len(counted)} counted cells ((c) flip: doubtful premise)")
    fpath = out / FITS_V2
    if fpath.exists():
        fits = load_refits(fpath)
        good = np.array([r["r2_min"] >= R2_GOAL for r in fits])
        s1 = separation(np.array([r["dynamics_score"] for r in fits]), good)
        s2 = separation(np.array([r["dynamics_score_dimwise"] for r in fits]), good)
        text += (f"; on {len(fits)} refit stored fits one threshold misclassifies {s1['n_wrong']} (v1) / "
                 f"{s2['n_wrong']} (v2)")
    ok = all(counted) and (not fpath.exists() or s2["n_wrong"] == 0)
    return [text + f": the pre-registered criterion is **{'met' if ok else 'not met'}**. Details: `score_ranking_v2.md`."]


def aggregate_v2() -> list[str]:
    """score_ranking_v2.md: v1 and the dimension-wise v2 side by side on the held-out seeds, and on the refits."""
    lines = ["# The dimension-wise dynamics score (v2) against today's (v1) (benchmarks/bench_score_ranking.py --v2)", "",
             "Pre-registered in `score_ranking_v2_plan.md`. v1 = `dynamics_score` (the ratio of the mean residual to the "
             "mean random-pairing residual, over all target dimensions); v2 = `dynamics_score_dimwise` (each target "
             "dimension's residual over its own random-pairing residual, then the mean over dimensions); v2-max (the "
             "max over dimensions) is reported beside them, not part of the verdict. Both come from the same `assess` "
             "call (the same residuals and random pairings). ρ = Spearman of −score with min R² (best symmetry).", ""]
    verdict: list[bool] = []
    all_cells: list[bool] = []
    path = OUT / RUNS_V2
    if path.exists():
        rows = load_family(path)
        cpu = sum(float(r["cpu_s"]) for r in rows)
        seeds = sorted({r["seed"] for r in rows})
        lines += [f"## 1. Graded families at the held-out seeds {seeds} ({len(rows)} assessments, {cpu:.0f} CPU-s)", "",
                  "The families and levels of `score_ranking_plan.md` (seeds 0–2 there; their v1 results were seen "
                  "before v2 was defined, so those seeds are not held out). Spread = max ÷ min of the score over the "
                  "family's variants (planes, dimensions) at one level, where the ground truth's ideal min R² is the "
                  "same for all (1 = no dependence on which dimension is corrupted): at 20° / p = 0.2 and at 10° / "
                  "p = 0.1. (c) flip: doubtful premise (CartPole's states are not a symmetric box, so the reflection "
                  "also moves the mapped distribution; reported, not counted).", "",
                  "| pair | family | mappings | ρ v1 | ρ v2 (criterion ≥ 0.9) | ρ v2-max | ρ per seed v1 / v2 | "
                  "monotone v1 / v2 | spread at 20° or 0.2: v1 / v2 | spread at 10° or 0.1: v1 / v2 | "
                  "one threshold R² ≥ 0.9: misclassified v1 / v2 |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for pair, family, st in v2_cells(rows):
            v1, v2, vm = st["dynamics_score"], st["dynamics_score_dimwise"], st["dynamics_score_dimmax"]
            doubtful = (pair, family) == DOUBTFUL_CELL
            all_cells.append(v2["rho_r2"] >= RHO_CRITERION)
            if not doubtful:
                verdict.append(v2["rho_r2"] >= RHO_CRITERION)
            l20, l10 = (20.0, 10.0) if family == "rotation" else (0.2, 0.1)
            lines.append(
                f"| {PAIR_LABELS[pair]} | {family}{' (doubtful premise)' if doubtful else ''} | {v1['n_mappings']} | "
                f"{v1['rho_r2']:+.3f} | **{v2['rho_r2']:+.3f}** | {vm['rho_r2']:+.3f} | "
                + ", ".join(f"{x:+.2f}" for x in v1["per_seed"]) + " / "
                + ", ".join(f"{x:+.2f}" for x in v2["per_seed"])
                + f" | {v1['monotone'][0]}/{v1['monotone'][1]} / {v2['monotone'][0]}/{v2['monotone'][1]} | "
                f"{variant_spread(v1, l20):.3g} / {variant_spread(v2, l20):.3g} | "
                f"{variant_spread(v1, l10):.3g} / {variant_spread(v2, l10):.3g} | "
                f"{v1['sep']['n_wrong']} / {v2['sep']['n_wrong']} of {v1['sep']['n']} |")
        lines += ["![v1 and v2 against the ground truth](score_ranking_v2.png)", ""]
        _plot_v2(rows)
    fpath = OUT / FITS_V2
    sep_ok: bool | None = None
    if fpath.exists():
        fits = load_refits(fpath)
        cpu = sum(float(r["cpu_s"]) for r in fits)
        learned = [r for r in fits if r["method"] != "reference"]
        same = [r for r in learned if r["stored_dynamics_score"] == r["dynamics_score"]]
        lines += [f"## 2. Stored fits, refit and rescored ({len(fits)} fits, {cpu:.0f} CPU-s)", "",
                  "The stored fits' mappings were not kept, so v2 needs a refit (`bench_correspondence.run_one`'s fit "
                  f"and assessment, seeds and samples; transfer efficiency not rerun). {len(learned)} learner fits "
                  f"(seed by seed, until the refit budget of {REFIT_CPU_BUDGET:.0f} CPU-s) and the reference of every "
                  f"seed. The refit reproduces the stored v1 score exactly in {len(same)} of {len(learned)} learner "
                  "fits" + ("." if len(same) == len(learned) else " (the others: see the table)."), "",
                  "| pair | method | seed | min R² (stored) | v1 (stored) | v2 | v2-max |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in learned:
            lines.append(f"| {PAIR_LABELS[r['pair']]} | {METHOD_LABELS[r['method']]} | {r['seed']} | "
                         f"{r['r2_min']:.4f} ({r['stored_r2_min']:.4f}) | {r['dynamics_score']:.3g} "
                         f"({r['stored_dynamics_score']:.3g}) | {r['dynamics_score_dimwise']:.3g} | "
                         f"{r['dynamics_score_dimmax']:.3g} |")
        ref = [r for r in fits if r["method"] == "reference"]
        if ref:
            lines.append(f"| (a)–(c) | reference, {len(ref)} fits | 0–9 | "
                         f"{min(r['r2_min'] for r in ref):.4f} (lowest) | ≤ {max(r['dynamics_score'] for r in ref):.2g} | "
                         f"≤ {max(r['dynamics_score_dimwise'] for r in ref):.2g} | "
                         f"≤ {max(r['dynamics_score_dimmax'] for r in ref):.2g} |")
        good = np.array([r["r2_min"] >= R2_GOAL for r in fits])
        lines += ["", "| score | fits | ρ(−score, min R²) pooled | one threshold: misclassified | largest with a "
                  "correspondence | smallest without |", "| --- | --- | --- | --- | --- | --- |"]
        for k in SCORES:
            sc = np.array([r[k] for r in fits], dtype=np.float64)
            sep = separation(sc, good)
            if k == "dynamics_score_dimwise":
                sep_ok = sep["n_wrong"] == 0
            lines.append(f"| {SCORES[k]} | {len(fits)} | {agreement(sc, np.array([r['r2_min'] for r in fits])):+.2f} | "
                         f"{sep['n_wrong']} of {sep['n']} | {sep['max_with']:.2g} | {sep['min_without']:.2g} |")
        orders = {k: method_orders(learned, k) for k in ("dynamics_score", "dynamics_score_dimwise")}
        if orders["dynamics_score"]:
            lines += ["", "Literal goal on these refits only (seeds " + ", ".join(
                str(s) for s in sorted({r["seed"] for r in learned})) + "; table.md uses 10 seeds' means): the "
                "learners' order by mean min R² and by mean score, best first.", "",
                "| pair | by min R² | by v1 | by v2 | v1 = R² | v2 = R² |", "| --- | --- | --- | --- | --- | --- |"]
            for pair, (by_r2, by_v1) in orders["dynamics_score"].items():
                by_v2 = orders["dynamics_score_dimwise"][pair][1]
                lines.append(f"| {PAIR_LABELS[pair]} | {' > '.join(by_r2)} | {' > '.join(by_v1)} | {' > '.join(by_v2)} | "
                             f"{'yes' if by_r2 == by_v1 else 'no'} | {'yes' if by_r2 == by_v2 else 'no'} |")
        lines += [""]
    if verdict:
        met = all(verdict) and sep_ok is not False
        lines += [f"**Pre-registered verdict**: v2's ρ(−score, min R²) ≥ {RHO_CRITERION} in {sum(verdict)} of "
                  f"{len(verdict)} counted cells ({sum(all_cells)} of {len(all_cells)} with (c) flip); separation of "
                  "the rescored fits "
                  + ("not measured" if sep_ok is None else ("0 wrong" if sep_ok else "not clean"))
                  + f": the criterion is **{'met' if met else 'not met'}**.", ""]
    (OUT / "score_ranking_v2.md").write_text("\n".join(lines) + "\n")
    return lines


def summary_lines(out: Path) -> list[str]:
    """The measurements in a few sentences, for the ranking section of ``bench_correspondence``'s
    table.md (the same numbers as ``score_ranking.md``: the same stored fits, runs and bootstrap seed)."""
    fits = load_fits(sorted(out.glob("runs_*.csv")))
    if not fits:
        return []
    _, num = fits_section(fits, np.random.default_rng(0))

    def ci(t: tuple[float, float, float]) -> str:
        return f"{t[0]:+.2f} [{t[1]:+.2f}, {t[2]:+.2f}]"

    pooled = num["pooled (a)–(c)"]
    per_pair = "; ".join(f"{lab} {ci(num[lab]['r2'])}" for lab in (PAIR_LABELS[p] for p in PAIRS) if lab in num)
    without = "; ".join(f"{lab} {ci(num[lab]['without_r2'])}" for lab in (PAIR_LABELS[p] for p in PAIRS) if lab in num)
    sep = pooled["sep"]
    lines = [f"- **Per fit** (all {pooled['n']} stored fits of (a)–(c): four methods × 10 seeds × 3 pairs; Spearman's ρ "
             "of −score with the ground truth, 95 % bootstrap over seeds): with min R² "
             f"{ci(pooled['r2'])} pooled ({per_pair}); with pairing accuracy {ci(pooled['pairing'])}. One threshold "
             f"on the score misclassifies **{sep['n_wrong']} of {sep['n']}** fits as with/without a correspondence "
             f"(every R² ≥ 0.9): the largest score with one is {sep['max_with']:.2g}, the smallest without "
             f"{sep['min_without']:.2g}.",
             f"- **Among the {pooled['n_without']} fits without a correspondence** the score does not follow R²: ρ "
             f"{ci(pooled['without_r2'])} pooled, {without} per pair: negative on every pair "
             f"(R² rewards a collapse towards the mean; table.md's note above); with pairing accuracy {ci(pooled['without_pairing'])}."]
    path = out / RUNS
    if path.exists():
        rows = load_family(path)
        cells = [(pair, fam, family_stats(rows, pair, fam)) for pair in PAIRS for fam in ("rotation", "flip")
                 if family_members(rows, pair, fam)]
        met = [st["rho_r2"] >= RHO_CRITERION for _, _, st in cells]
        lines.append(
            "- **Graded families** (pre-registered, `score_ranking_plan.md`: the reference rotated by φ in a "
            "target plane, or with one dimension reflected on a share p of the samples; 8 levels, 3 seeds): ρ(−score, "
            "min R²) " + ", ".join(f"{PAIR_LABELS[p][:3]} {fam} {st['rho_r2']:+.2f}" for p, fam, st in cells)
            + f"; the criterion ρ ≥ {RHO_CRITERION} in every cell is **{'met' if met and all(met) else 'not met'}** "
            f"({sum(met)} of {len(met)}). Within each variant (one plane, one dimension) the score rises strictly "
            f"with the corruption in {sum(st['monotone'][0] for *_, st in cells)} of "
            f"{sum(st['monotone'][1] for *_, st in cells)} (variant, seed) series; across variants its scale "
            "depends on which dimensions are corrupted, so it orders mappings of one kind by quality but not "
            "every mapping against every other. Details: `score_ranking.md`, `score_ranking.png`.")
    return lines + v2_summary(out)


def _plot(fits: list[dict[str, Any]], rows: list[dict[str, Any]], fam: dict[tuple[str, str], dict[str, Any]],
          fit_numbers: dict[str, Any]) -> None:
    """Log–log: the dynamics score against the ground truth's shortfall 1 − min R², per pair; the
    stored fits above, the graded families below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floor_x, floor_y = 1e-5, 1e-8  # exact values (the reference's R² = 1, score 0 or 1e-14) drawn on the floor
    fig, axes = plt.subplots(2, 3, figsize=(15, 9.5), sharex=True, sharey=True)
    colors = {"paper": "tab:gray", "gromov-wasserstein": "tab:orange", "dynamics": "tab:blue", "reference": "black"}
    markers = {"paper": "o", "gromov-wasserstein": "s", "dynamics": "D", "reference": "*"}

    def xy(r2: Sequence[float], score: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        return (np.maximum(1.0 - np.asarray(r2, dtype=np.float64), floor_x),
                np.maximum(np.asarray(score, dtype=np.float64), floor_y))

    for c, pair in enumerate(PAIRS):
        ax = axes[0, c]
        for m in METHODS:
            rs = [r for r in fits if r["pair"] == pair and r["method"] == m]
            x, y = xy([r["r2_min"] for r in rs], [r["dynamics_score"] for r in rs])
            ax.scatter(x, y, s=80 if m == "reference" else 28, marker=markers[m], color=colors[m], alpha=0.75,
                       edgecolor="k" if m == "reference" else "none", label=METHOD_LABELS[m], zorder=3)
        n = fit_numbers.get(PAIR_LABELS[pair])
        title = f"{PAIR_LABELS[pair]}: the stored fits (10 seeds a method)"
        if n is not None:
            title += (f"\nρ = {n['r2'][0]:+.2f} [{n['r2'][1]:+.2f}, {n['r2'][2]:+.2f}]; one threshold misclassifies "
                      f"{n['sep']['n_wrong']} of {n['sep']['n']}")
        ax.set_title(title, fontsize=9)
        ax2 = axes[1, c]
        for family, col, mk, unit in (("rotation", "tab:purple", "o", "rotated by φ = 2°…90° in one of 6 planes"),
                                      ("flip", "tab:green", "^", "one dim reflected on a share p = 0.02…1")):
            st = fam.get((pair, family))
            if st is None:
                continue
            ks = [k for k in st["means"] if k[0] != "reference"]
            x, y = xy([st["means"][k]["r2_min"] for k in ks], [st["means"][k]["dynamics_score"] for k in ks])
            ax2.scatter(x, y, s=22, marker=mk, color=col, alpha=0.6, label=f"{unit}: ρ = {st['rho_r2']:+.2f}", zorder=3)
            levels = ANGLES_DEG if family == "rotation" else SHARES
            lx, ly = [], []
            for lv in levels[1:]:
                kk = [k for k in ks if k[1] == lv]
                if not kk:
                    continue
                lx.append(np.mean([st["means"][k]["r2_min"] for k in kk]))
                ly.append(np.mean([st["means"][k]["dynamics_score"] for k in kk]))
            ax2.plot(*xy(lx, ly), color=col, lw=1.2, label=f"{family}: mean over its variants per level")
        st = fam.get((pair, "rotation")) or fam.get((pair, "flip"))
        if st is not None:
            r0 = st["means"][("reference", 0.0)]
            ax2.scatter(*xy([r0["r2_min"]], [r0["dynamics_score"]]), s=90, marker="*", color="black",
                        label="reference (level 0)", zorder=4)
        rhos = ", ".join(f"{f} {fam[(pair, f)]['rho_r2']:+.2f}" for f in ("rotation", "flip") if (pair, f) in fam)
        ax2.set_title(f"{PAIR_LABELS[pair]}: the reference corrupted by a known amount\n(a point = a mapping, mean "
                      f"over 3 seeds)\nρ: {rhos} (pre-registered: ≥ {RHO_CRITERION} each)", fontsize=9)
        for a in (ax, ax2):
            a.set_xscale("log")
            a.set_yscale("log")
            a.axvline(1 - R2_GOAL, color="tab:red", lw=0.8, ls="--")
            a.grid(alpha=0.3)
        ax2.set_xlabel("ground truth: 1 − min R² over the state dimensions\n(log; 0.1 = the goal R² 0.9, dashed; "
                       "1 = no better than the mean)", fontsize=8)
        if c == 0:
            ax2.legend(fontsize=7, loc="lower right")
    axes[0, 0].set_ylabel("dynamics score (log; 1 = random pairing)", fontsize=9)
    axes[1, 0].set_ylabel("dynamics score (log; 1 = random pairing)", fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Does the ground-truth-free dynamics score order mappings as the ground truth does?  ρ = Spearman of "
                 "−score with min R².  Exact values (R² = 1; score 0 or 1e-14) are drawn on the axes' floors "
                 f"({floor_x:g}, {floor_y:g}).", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(OUT / "score_ranking.png", dpi=110)
    plt.close(fig)


def _plot_v2(rows: list[dict[str, Any]]) -> None:
    """v1 (top) and v2 (bottom) against 1 − min R² on the held-out seeds' families, per pair; the
    rotations whose plane holds the cart position x (the slow dimension) apart from the others."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floor_x, floor_y = 1e-5, 1e-8
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), sharex=True, sharey=True)
    cells = {(p, f): st for p, f, st in v2_cells(rows)}
    xdim = {"psu-to-psu": 0, "cartpole-to-psu": 0, "psu-to-psu-transformed": 1}  # (b): x is observation o1
    for r, (key, name) in enumerate((("dynamics_score", "v1: today's dynamics score"),
                                     ("dynamics_score_dimwise", "v2: dimension-wise (mean of per-dim ratios)"))):
        for c, pair in enumerate(PAIRS):
            ax = axes[r, c]
            rho = []
            for family in ("rotation", "flip"):
                st = cells.get((pair, family))
                if st is None:
                    continue
                m = st[key]["means"]
                rho.append(f"{family} {st[key]['rho_r2']:+.2f}")
                ks = [k for k in m if k[0] != "reference"]
                groups = ([("rotation, plane with x", "tab:purple", "o",
                            [k for k in ks if str(xdim[pair]) in k[0].split("-")]),
                           ("rotation, plane without x", "tab:orange", "s",
                            [k for k in ks if str(xdim[pair]) not in k[0].split("-")])]
                          if family == "rotation" else [("flip (one dim reflected on a share p)", "tab:green", "^", ks)])
                for label, col, mk, kk in groups:
                    x = np.maximum(1.0 - np.array([m[k]["r2_min"] for k in kk]), floor_x)
                    y = np.maximum(np.array([m[k]["dynamics_score"] for k in kk]), floor_y)
                    ax.scatter(x, y, s=22, marker=mk, color=col, alpha=0.7, label=label, zorder=3)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.axvline(1 - R2_GOAL, color="tab:red", lw=0.8, ls="--")
            ax.grid(alpha=0.3)
            ax.set_title(f"{PAIR_LABELS[pair]} — {name}\nρ(−score, min R²): " + ", ".join(rho)
                         + ("  ((c) flip: doubtful premise)" if pair == "cartpole-to-psu" else ""), fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{name.split(':')[0]} score (log; 1 = random pairing)", fontsize=9)
            if r == 1:
                ax.set_xlabel("ground truth: 1 − min R² (log; dashed = the goal R² 0.9)", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Held-out seeds " + ", ".join(map(str, sorted({r["seed"] for r in rows}))) + ": the reference "
                 "corrupted by a known amount, each point a mapping (mean over the seeds). Pre-registered: ρ ≥ "
                 f"{RHO_CRITERION} in every cell.", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(OUT / "score_ranking_v2.png", dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    global OUT

    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0 … n−1 of the graded families (pre-registered: 3)")
    ap.add_argument("--fits", action="store_true", help="print part 1 (the stored fits) only")
    ap.add_argument("--aggregate", action="store_true", help="write score_ranking.md and score_ranking.png")
    ap.add_argument("--out", default=str(OUT), help="results folder (default results/mapping)")
    ap.add_argument("--v2", action="store_true", help=f"the families at the held-out seeds {V2_SEEDS} with the "
                    f"dimension-wise score (to {RUNS_V2}); with --aggregate: write score_ranking_v2.md only")
    ap.add_argument("--refit", action="store_true", help=f"refit and rescore stored fits (to {FITS_V2})")
    ap.add_argument("--cpu-budget", type=float, default=REFIT_CPU_BUDGET, help="--refit: CPU-s before no new fit")
    args = ap.parse_args(argv)
    OUT = Path(args.out)
    if args.aggregate and args.v2:
        print("\n".join(aggregate_v2()))
    elif args.refit:
        OUT.mkdir(parents=True, exist_ok=True)
        refit(args)
    elif args.fits:
        lines, _ = fits_section(load_fits(sorted(OUT.glob("runs_*.csv"))), np.random.default_rng(0))
        print("\n".join(lines))
    elif args.aggregate:
        aggregate(args)
    else:
        OUT.mkdir(parents=True, exist_ok=True)
        run(args)


if __name__ == "__main__":
    main()
