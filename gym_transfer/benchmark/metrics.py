"""Transfer metrics (Taylor & Stone, JMLR 2009), paired verdicts, aggregate statistics.

For one ``(pair, regime, learner)`` a transfer arm is compared with the *strongest* fair
baseline of its regime (the baseline of highest mean score over the grid), seed by seed,
**at the same charged sample count**: the baseline's curve (score against n, where its
charged count is n) is interpolated linearly at the transfer run's charged count; a
charged count beyond the baseline's grid is not compared (NaN). The counts compared are
those every paired seed has (a partly run grid is compared on its common counts). With ``Δ_s(n)`` the
paired gap of seed s at raw count n:

- **jumpstart**: ``Δ`` at the smallest n (NaN where it is not compared);
- **asymptotic performance**: ``Δ`` at the largest n (NaN where it is not compared);
- **total reward**: the mean of ``Δ_s(n)`` over the compared grid (the area between the two
  curves over the raw grid, divided by its width; the verdict statistic);
- **transfer ratio**: ``Σ_n T_s(n) / Σ_n B_s(c_n)`` (the ratio of the areas under the
  curves);
- **time to threshold**: the smallest charged count at which the seed-mean curve
  reaches the pair's threshold (NaN when it never does), for the arm and the baseline.

Scores are "higher is better": for goal tasks (steps to the goal) the sign is flipped
before any difference. Intervals are 95 % stratified-bootstrap intervals over seeds
(``rliable``, Agarwal et al., NeurIPS 2021); the aggregate across pairs uses their
interquartile mean and probability of improvement.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from gym_transfer.benchmark.config import baseline_arms
from gym_transfer.benchmark.pairs import get_pair

__all__ = [
    "MIN_SEEDS",
    "curves",
    "strongest_baseline",
    "transfer_metrics",
    "bootstrap_mean_ci",
    "verdict_table",
    "aggregate",
]

#: Fewest seeds with a paired comparison for which a verdict is given.
MIN_SEEDS = 20  # bimodal per-seed outcomes need >= 20 seeds a point
_REPS = 2000


def _rliable() -> Any:
    try:
        from rliable import library, metrics
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError('The benchmark statistics need rliable: pip install "gym-transfer[bench]"') from exc
    return library, metrics


@contextlib.contextmanager
def _quiet_arch(seed: int = 0) -> Iterator[None]:
    """Silence arch's deprecation of ``random_state`` and make rliable's bootstrap seeded.

    rliable 1.2's ``StratifiedBootstrap.update_indices`` draws its resamples with the
    global ``np.random.choice``, ignoring the ``random_state`` it is given, so the same
    scores gave intervals whose endpoints moved from call to call. The global legacy RNG is
    seeded for the duration of the call and the caller's state restored afterwards.
    """
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002  (rliable reads the global RNG; restored below)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def curves(rows: Sequence[dict[str, Any]], pair: str, regime: str, learner: str, arm: str) -> dict[str, np.ndarray]:
    """Per-seed curves of one arm: ``n`` (k,), ``charged`` (k,), ``seeds`` (s,) and
    ``score`` (s, k) with NaN where a run is missing or failed."""
    sel = [r for r in rows if (r["pair"], r["regime"], r["learner"], r["arm"]) == (pair, regime, learner, arm)
           and not r["error"]]
    ns = np.array(sorted({int(r["n_samples"]) for r in sel}), dtype=np.int64)
    seeds = np.array(sorted({int(r["seed"]) for r in sel}), dtype=np.int64)
    score = np.full((seeds.size, ns.size), np.nan)
    charged = np.full(ns.size, np.nan)
    for r in sel:
        i, j = int(np.searchsorted(seeds, r["seed"])), int(np.searchsorted(ns, r["n_samples"]))
        score[i, j] = float(r["score"])
        charged[j] = float(r["charged_samples"])
    return {"n": ns, "charged": charged, "seeds": seeds, "score": score}


def _signed(score: np.ndarray, goal_task: bool) -> np.ndarray:
    return -score if goal_task else score


def strongest_baseline(rows: Sequence[dict[str, Any]], pair: str, regime: str, learner: str) -> str | None:
    """The baseline arm of the regime with the highest mean (signed) score over its grid."""
    goal = get_pair(pair).goal_task
    best, best_val = None, -math.inf
    for arm in baseline_arms(regime, learner):
        c = curves(rows, pair, regime, learner, arm)
        if c["score"].size == 0 or np.all(np.isnan(c["score"])):
            continue
        val = float(np.nanmean(_signed(c["score"], goal)))
        if val > best_val:
            best, best_val = arm, val
    return best


def _paired(base: dict[str, np.ndarray], arm: dict[str, np.ndarray], goal: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds in both, the arm's signed scores (s, k) and the baseline's interpolated at
    the arm's charged counts (s, k); NaN beyond the baseline's grid."""
    seeds = np.intersect1d(base["seeds"], arm["seeds"])
    ib = np.searchsorted(base["seeds"], seeds)
    ia = np.searchsorted(arm["seeds"], seeds)
    t = _signed(arm["score"][ia], goal)
    b_src = _signed(base["score"][ib], goal)
    b = np.full_like(t, np.nan)
    lo, hi = base["n"].min(), base["n"].max()
    for j, c in enumerate(arm["charged"]):
        if not (lo <= c <= hi):
            continue
        for i in range(seeds.size):
            ok = ~np.isnan(b_src[i])
            if ok.sum() >= 1 and base["n"][ok].min() <= c <= base["n"][ok].max():
                b[i, j] = np.interp(c, base["n"][ok], b_src[i, ok])
    return seeds, t, b


def _compared(gap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The seeds (s,) with any comparison and the sample counts (k,) compared for *every*
    one of them, from the paired gaps ``gap`` (s, k; NaN where not compared): a partly run
    grid (more counts for some seeds than for others) is compared on its common counts, so
    that each seed's mean averages the same counts."""
    valid = ~np.isnan(gap)
    has = valid.any(axis=1)
    cols = valid[has].all(axis=0) if has.any() else np.zeros(gap.shape[1], dtype=bool)
    if not cols.any():
        has = np.zeros_like(has)
    return has, cols


def bootstrap_mean_ci(values: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """Mean of ``values`` (n,) and its 95 % stratified-bootstrap interval (rliable)."""
    library, _ = _rliable()
    v = np.asarray(values, dtype=np.float64)
    v = v[~np.isnan(v)]
    if v.size == 0:
        return math.nan, math.nan, math.nan
    with _quiet_arch(seed):
        point, interval = library.get_interval_estimates(
            {"x": v[:, None]}, lambda x: np.array([np.mean(x)]), reps=_REPS,
            random_state=np.random.RandomState(seed),  # rliable takes a legacy RandomState
        )
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def transfer_metrics(rows: Sequence[dict[str, Any]], pair: str, regime: str, learner: str, arm: str,
                     baseline: str | None = None) -> dict[str, Any]:
    """Taylor & Stone's metrics of ``arm`` against ``baseline`` (default the strongest),
    paired by seed at equal charged sample count (see the module docstring)."""
    p = get_pair(pair)
    baseline = baseline or strongest_baseline(rows, pair, regime, learner)
    out: dict[str, Any] = {"pair": pair, "regime": regime, "learner": learner, "arm": arm, "baseline": baseline}
    a = curves(rows, pair, regime, learner, arm)
    if baseline is None or a["score"].size == 0:
        return {**out, "n_seeds": 0}
    b = curves(rows, pair, regime, learner, baseline)
    seeds, t, bb = _paired(b, a, p.goal_task)
    gap = t - bb
    has, cols = _compared(gap)
    per_seed = np.full(gap.shape[0], np.nan)
    per_seed[has] = gap[has][:, cols].mean(axis=1)
    n_seeds = int(np.sum(has))
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.array([np.sum(tt[cols]) / np.sum(bv[cols]) if h and np.sum(bv[cols]) != 0 else np.nan
                          for tt, bv, h in zip(t, bb, has, strict=True)])
    def time_to_threshold(curve: dict[str, np.ndarray]) -> float:
        mean = np.nanmean(_signed(curve["score"], p.goal_task), axis=0) if curve["score"].size else np.array([])
        thr = -p.threshold if p.goal_task else p.threshold
        hit = np.nonzero(mean >= thr)[0]
        return float(curve["charged"][hit[0]]) if hit.size else math.nan

    total, lo, hi = bootstrap_mean_ci(per_seed)
    out.update(
        n_seeds=n_seeds,
        n_compared=int(cols.sum()),
        compared_n=",".join(str(int(n)) for n in a["n"][cols]),
        jumpstart=float(np.mean(gap[has, 0])) if n_seeds and cols[0] else math.nan,
        asymptotic=float(np.mean(gap[has, -1])) if n_seeds and cols[-1] else math.nan,
        total_reward=total, total_reward_low=lo, total_reward_high=hi,
        transfer_ratio=float(np.nanmedian(ratio)) if np.any(~np.isnan(ratio)) else math.nan,
        time_to_threshold=time_to_threshold(a), baseline_time_to_threshold=time_to_threshold(b),
        charged_min=float(np.nanmin(a["charged"])), charged_max=float(np.nanmax(a["charged"])),
    )
    if n_seeds < MIN_SEEDS:
        out["verdict"] = f"not measured (paired seeds {n_seeds} < {MIN_SEEDS})"
    elif lo > 0:
        out["verdict"] = "helps"
    elif hi < 0:
        out["verdict"] = "hurts"
    else:
        out["verdict"] = "no detectable difference"
    return out


def verdict_table(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`transfer_metrics` of every transfer arm present in ``rows``."""
    keys = sorted({(r["pair"], r["regime"], r["learner"], r["arm"]) for r in rows if r["kind"] == "transfer"})
    return [transfer_metrics(rows, *k) for k in keys]


def _equal_charge_means(rows: Sequence[dict[str, Any]], pair: str, regime: str, learner: str, arm: str,
                        baseline: str) -> dict[int, tuple[float, float]]:
    """Per seed, the normalised mean score of ``arm`` and of ``baseline`` over the same
    *charged* counts: the baseline's curve is interpolated at the arm's charged counts, as
    :func:`transfer_metrics` does, on the counts every paired seed has. ``{seed: (arm,
    baseline)}``; seeds without a comparison are left out."""
    p = get_pair(pair)
    seeds, t, bb = _paired(curves(rows, pair, regime, learner, baseline),
                           curves(rows, pair, regime, learner, arm), p.goal_task)
    has, cols = _compared(t - bb)
    shift = 1.0 if p.goal_task else 0.0  # signed / cap + 1 = 1 - steps / cap for goal tasks

    def norm(v: np.ndarray) -> float:
        return float(np.mean(v[cols])) / p.eval_cap + shift

    return {int(s): (norm(t[i]), norm(bb[i])) for i, s in enumerate(seeds) if has[i]}


def aggregate(rows: Sequence[dict[str, Any]], regime: str, learner: str, pairs: Sequence[str]) -> dict[str, Any]:
    """IQM of the normalised mean score over the grid (score / cap; 1 − score / cap for goal
    tasks) per arm across ``pairs``, with stratified-bootstrap intervals, and each transfer
    arm's probability of improvement over the strongest baseline (rliable).

    The IQM describes each arm's own curve over its raw grid. The probability of
    improvement compares at equal *charged* samples, as the verdicts do: per pair and seed,
    the arm's mean normalised score over its compared counts against the strongest
    baseline's, interpolated at the same charged counts (:func:`_equal_charge_means`).

    Only pairs whose baselines have at least :data:`MIN_SEEDS` seeds enter. Each arm is
    aggregated over the entered pairs where it has at least :data:`MIN_SEEDS` seeds
    (``"arm_pairs"``: a pair without a reference mapping has no reference arms), on the
    seeds common to that arm and the baselines there (rliable needs a full runs × tasks
    matrix); its probability of improvement is against the strongest baseline on *its*
    pairs and seeds. Returns ``{"iqm": {arm: (point, low, high)}, "poi": {arm: (point,
    low, high)}, "baseline": str | None, "n_seeds": int (fewest seeds of an arm),
    "pairs": [...], "arm_pairs": {arm: [...]}, "arm_seeds": {arm: int}}``.
    """
    library, metrics = _rliable()
    arms = sorted({r["arm"] for r in rows if r["regime"] == regime and r["learner"] == learner
                   and r["pair"] in pairs}, key=lambda a: (":" in a, a))
    per_arm: dict[str, dict[str, dict[int, float]]] = {}
    for arm in arms:
        per_arm[arm] = {}
        for p in pairs:
            c = curves(rows, p, regime, learner, arm)
            if c["score"].size == 0:
                continue
            cap = get_pair(p).eval_cap
            norm = c["score"] / cap
            if get_pair(p).goal_task:
                norm = 1.0 - norm
            seeds_p = {int(s): float(np.nanmean(v)) for s, v in zip(c["seeds"], norm, strict=True)
                       if not np.all(np.isnan(v))}
            if len(seeds_p) >= MIN_SEEDS:
                per_arm[arm][p] = seeds_p
    baselines = [a for a in arms if ":" not in a]
    used_pairs = [p for p in pairs if baselines and all(p in per_arm[a] for a in baselines)]
    empty: dict[str, Any] = {"iqm": {}, "poi": {}, "baseline": None, "n_seeds": 0, "pairs": used_pairs,
                             "arm_pairs": {}, "arm_seeds": {}}
    if not used_pairs:
        return empty

    def matrix(arm: str, on: list[str], seeds: list[int]) -> np.ndarray:
        return np.array([[per_arm[arm][p][s] for p in on] for s in seeds])

    def common_seeds(on: list[str], with_arms: list[str]) -> list[int]:
        sets = [set(per_arm[a][p]) for a in with_arms for p in on]
        return sorted(set.intersection(*sets)) if sets else []

    rs = np.random.RandomState(0)  # rliable takes a legacy RandomState
    iqm: dict[str, tuple[float, float, float]] = {}
    arm_pairs: dict[str, list[str]] = {}
    arm_seeds: dict[str, int] = {}
    base_seeds = common_seeds(used_pairs, baselines)
    for arm in arms:
        on = used_pairs if ":" not in arm else [p for p in used_pairs if p in per_arm[arm]]
        seeds = base_seeds if ":" not in arm else common_seeds(on, [arm, *baselines])
        if not on or len(seeds) < MIN_SEEDS:
            continue
        with _quiet_arch():
            point, interval = library.get_interval_estimates(
                {"x": matrix(arm, on, seeds)}, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=_REPS,
                random_state=rs,
            )
        iqm[arm] = (float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0]))
        arm_pairs[arm], arm_seeds[arm] = on, len(seeds)
    if not any(a in iqm for a in baselines):
        return {**empty, "iqm": iqm, "arm_pairs": arm_pairs, "arm_seeds": arm_seeds}
    best = max((a for a in baselines if a in iqm), key=lambda a: iqm[a][0])
    poi: dict[str, tuple[float, float, float]] = {}
    for arm in iqm:
        if ":" not in arm:
            continue
        on = arm_pairs[arm]
        charged = {p: _equal_charge_means(rows, p, regime, learner, arm, best) for p in on}
        seeds = sorted(set.intersection(*(set(charged[p]) for p in on)))
        if len(seeds) < MIN_SEEDS:
            continue
        x = [np.array([[charged[p][s][k] for p in on] for s in seeds]) for k in (0, 1)]
        with _quiet_arch():
            pt, iv = library.get_interval_estimates(
                {"x": x}, metrics.probability_of_improvement, reps=_REPS, random_state=rs,
            )
        poi[arm] = (float(np.ravel(pt["x"])[0]), float(np.ravel(iv["x"])[0]), float(np.ravel(iv["x"])[1]))
    return {"iqm": iqm, "poi": poi, "baseline": best, "n_seeds": min(arm_seeds.values()), "pairs": used_pairs,
            "arm_pairs": arm_pairs, "arm_seeds": arm_seeds}
