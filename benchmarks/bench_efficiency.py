"""Transfer efficiency of the dynamics-consistent mapping, measured against LSPI's own noise.

Transfer efficiency (issue goal: ≥ 0.9) is TrLSPI's control steps with the learned
mapping χ ÷ with the reference mapping χ*, on the same source samples. Per seed that
ratio is dominated by LSPI: its outcomes on PoleSwingUp are bimodal (≈ 3,000 steps or
< 200), and LSPI's first policy (greedy on w = 0: always the first action) is not
mirror-symmetric, so even χ* against the equally right mirror∘χ* on the same samples
gave per-seed ratios of 0.06, 13 and 1.0. This benchmark therefore:

- fits χ once per (pair, seed) (``fit_mapping(method="dynamics")`` on the pair's 5,000 +
  2,000 samples, as ``bench_correspondence.py`` does) and reads from
  :func:`~gym_transfer.mapping.assess` the symmetry T that χ chose (``best_symmetry``);
- compares χ with **T ∘ χ*** (the reference composed with that symmetry), not with χ*;
- runs ``--reps`` independent held-out source sets per seed (2,000 source samples each,
  the pair's regime: uniform PoleSwingUp states or random CartPole episodes), every arm on
  the same set with the same TrLSPI and evaluation seeds (paired), in both TrLSPI modes;
- reports ratios of means and of IQMs over seeds (each seed's mean over its replicates),
  with a paired BCa bootstrap over seeds (``scipy.stats.bootstrap``, seeded);
- and two controls on the same samples:

  * **exact**: T′ ∘ χ*, the other member of the symmetry group — an exactly right
    mapping. Its ratio to T ∘ χ* is what a perfect learner would get under this noise;
  * **wrong**: T ∘ χ* ∘ R, with R flipping the *source* pole angle θ. The mapped states
    have the same distribution (θ is symmetric in every pair's source samples) and the
    actions the same marginal, but each sample's state-action correspondence is broken.
    Its ratio shows what efficiency a wrong mapping that spreads states gets: under
    ``"simulate"`` the target env supplies the true successor, so with random source
    actions the transferred set is statistically the same as the reference's.

Resumable (``efficiency_fits.csv`` keeps each fitted χ's matrices, ``efficiency_runs.csv``
one row per TrLSPI run; done rows are skipped) and shardable. Rows carry the commit that
produced them and the last commit of ``gym_transfer/mapping`` (``learner_rev``); rows of an
older learner are ignored and refit/rerun::

    nohup setsid nice -n 19 .venv/bin/python benchmarks/bench_efficiency.py --shard 0/2 > /work/logs/eff0.log 2>&1 &
    nohup setsid nice -n 19 .venv/bin/python benchmarks/bench_efficiency.py --shard 1/2 > /work/logs/eff1.log 2>&1 &
    .venv/bin/python benchmarks/bench_efficiency.py --aggregate

``--aggregate`` writes ``results/mapping/efficiency.md``, ``efficiency.csv`` (one row per
pair, mode and ratio) and ``efficiency.png``.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import gym_transfer  # noqa: E402,F401  (registers the envs)
from gym_transfer.mapping import HandCodedMapping, assess, fit_mapping  # noqa: E402
from gym_transfer.pairs import Symmetry, TaskPair, get_pair  # noqa: E402

PAIRS = ("psu-to-psu", "psu-to-psu-transformed", "cartpole-to-psu")
PAIR_LABELS = {"psu-to-psu": "(a) PSU → PSU", "psu-to-psu-transformed": "(b) PSU → PSU transformed",
               "cartpole-to-psu": "(c) CartPole → PSU"}
MODES = ("simulate", "nearest")
ARMS = ("learned", "comparator", "exact", "wrong", "contracted")
ARM_LABELS = {"learned": "learned χ (dynamics-consistent)", "comparator": "T ∘ χ* (reference, χ's symmetry)",
              "exact": "T′ ∘ χ* (reference, other symmetry)", "wrong": "T ∘ χ* ∘ (source θ flipped)",
              "contracted": "T ∘ χ* with χ's spread"}
#: ratio name -> (numerator arm, label); the denominator is always the comparator
RATIOS = {"efficiency": ("learned", "learned χ ÷ T∘χ* (the efficiency)"),
          "control_exact": ("exact", "exact control T′∘χ* ÷ T∘χ*"),
          "control_wrong": ("wrong", "wrong control T∘χ*∘R ÷ T∘χ*"),
          "control_contracted": ("contracted", "T∘χ* with χ's spread ÷ T∘χ*")}
THETA = 2  # the pole angle's index in both source tasks (PoleSwingUp and CartPole: x, ẋ, θ, θ̇)
N_HELD = 2000
N_EVAL = 10
#: How often the efficiency goal was judged on a pair with the current learner's fits (on (c): 20 and
#: 40 seeds, sets 16–79, seeds 40–99; efficiency.md). A fresh seed block's row also gives the
#: efficiency's interval at 1 − 0.05 / looks (Bonferroni over those looks).
LOOKS = {"cartpole-to-psu": 4}
CAP = 3000  # PoleSwingUp-v0's max_episode_steps: a run at CAP balanced in every evaluation episode
METHOD = "dynamics"
OUT = Path("results/mapping")
#: The dynamics learner's code: a commit touching these makes a fit stale (it is refit).
LEARNER_FILES = ("gym_transfer/mapping/dynamics_consistent.py", "gym_transfer/mapping/gromov_wasserstein.py",
                 "gym_transfer/mapping/fit.py")
FITS = OUT / "efficiency_fits.csv"
TAG = ""  # suffix of the aggregate's files (--tag)
FIT_FIELDS = ["pair", "seed", "method", "learner_rev", "commit", "fit_cpu_s", "state_matrix", "state_offset",
              "action_map", "best_symmetry", "r2", "r2_min", "dynamics_score"]
RUN_FIELDS = ["pair", "seed", "rep", "mode", "arm", "mapping_digest", "learner_rev", "commit", "symmetry", "control_steps",
              "lspi_iterations", "converged", "distinct_frac", "action_share_min", "cpu_s"]


def _git(*args: str) -> str:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def revisions() -> tuple[str, str]:
    """(HEAD commit, last commit touching the learner's files), '+dirty' when uncommitted changes exist."""
    head = _git("rev-parse", "--short", "HEAD")
    learner = _git("log", "-1", "--format=%h", "--", *LEARNER_FILES)
    if _git("status", "--porcelain", "--", *LEARNER_FILES):
        learner += "+dirty"
    if _git("status", "--porcelain", "--untracked-files=no"):
        head += "+dirty"
    return head, learner


def _read(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def _append(path: Path, fields: list[str], rows: list[dict[str, Any]]) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        if new:
            w.writeheader()
        w.writerows(rows)
        f.flush()
        os.fsync(f.fileno())


def digest(fit: dict[str, Any]) -> str:
    """Short hash of a fitted χ and its chosen symmetry: the runs depend on nothing else of the fit."""
    import hashlib

    text = json.dumps([fit["pair"], int(fit["seed"]), fit["state_matrix"], fit["state_offset"], fit["action_map"],
                       fit["best_symmetry"]])
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def unit_seeds(pair_id: str, seed: int, rep: int) -> tuple[int, int]:
    """(held-out collection seed, TrLSPI + evaluation seed) of one replicate, from a SeedSequence."""
    ss = np.random.SeedSequence([20261214, PAIRS.index(pair_id), seed, rep])
    a, b = ss.generate_state(2)
    return int(a) % (2**31 - 1), int(b) % (2**31 - 1)


# ------------------------------------------------------------------ one (pair, seed)
def fit_one(pair: TaskPair, seed: int, head: str, learner: str) -> dict[str, Any]:
    """Fit χ on the pair's samples of ``seed`` and read its best symmetry off ``assess``."""
    import torch

    torch.set_num_threads(1)
    source, target = pair.collect(seed)
    held, _ = pair.collect(10_000 + seed, n_source=N_HELD, n_target=2)  # bench_correspondence's held-out set
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chi: Any = fit_mapping(source, target, method=METHOD, random_state=seed)
    cpu = time.process_time() - t0
    tgt_env = pair.make_target()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = assess(chi, held, target, pair=pair, env=tgt_env, random_state=seed)
    assert rep.r2 is not None
    return {"pair": pair.id, "seed": seed, "method": METHOD, "learner_rev": learner, "commit": head,
            "fit_cpu_s": round(cpu, 3), "state_matrix": json.dumps(np.asarray(chi.state_matrix_).tolist()),
            "state_offset": json.dumps(np.asarray(chi.state_offset_).tolist()),
            "action_map": json.dumps(np.asarray(chi.action_map_).tolist()), "best_symmetry": rep.best_symmetry,
            "r2": json.dumps([float(x) for x in rep.r2]), "r2_min": float(np.nanmin(rep.r2)),
            "dynamics_score": rep.dynamics_score}


def arms(pair: TaskPair, fit: dict[str, str]) -> tuple[dict[str, HandCodedMapping], str, Any]:
    """The mappings of a (pair, seed) (:data:`ARMS`), each fitted on the seed's target pool ("nearest")."""
    src_env, tgt_env = pair.make_source(), pair.make_target()
    source, target = pair.collect(int(fit["seed"]))
    ref = pair.reference_mapping(src_env, tgt_env)
    assert ref is not None
    group = pair.symmetry_group(tgt_env)
    best: Symmetry = next(s for s in group if s.name == fit["best_symmetry"])
    other: Symmetry = next(s for s in group if s.name != fit["best_symmetry"])
    learned = HandCodedMapping(np.array(json.loads(fit["state_matrix"])), np.array(json.loads(fit["action_map"])),
                               source=ref.source_action_values_, target=ref.target_action_values_,
                               state_offset=np.array(json.loads(fit["state_offset"])), name="learned")
    comparator = best.compose(ref)
    assert comparator.state_matrix_ is not None
    flip = np.eye(ref.source_dim_)
    flip[THETA, THETA] = -1.0
    wrong = HandCodedMapping(comparator.state_matrix_ @ flip, comparator.action_map_,
                             source=ref.source_action_values_, target=ref.target_action_values_,
                             state_offset=comparator.state_offset_, name="wrong")
    # T∘χ* with the learned χ's spread: each target dimension contracted (or stretched) about the
    # mean mapped state by the ratio of χ's mapped-state std to T∘χ*'s, over the seed's fit samples
    Yl, Yc = learned.map_states(source.obs), comparator.map_states(source.obs)
    ratio = Yl.std(axis=0) / np.maximum(Yc.std(axis=0), 1e-12)
    mu = Yc.mean(axis=0)
    contracted = HandCodedMapping(ratio[:, None] * comparator.state_matrix_, comparator.action_map_,
                                  source=ref.source_action_values_, target=ref.target_action_values_,
                                  state_offset=ratio * (comparator.state_offset_ - mu) + mu, name="contracted")
    maps = {"learned": learned, "comparator": comparator, "exact": other.compose(ref), "wrong": wrong,
            "contracted": contracted}
    return {k: m.fit(target=target) for k, m in maps.items()}, best.name, tgt_env


def run_unit(pair: TaskPair, fit: dict[str, str], built: tuple[dict[str, HandCodedMapping], str, Any], rep: int,
             todo: set[tuple[str, str]], head: str, learner: str) -> list[dict[str, Any]]:
    """Every (mode, arm) of ``todo`` on replicate ``rep``'s held-out source set (``built``: :func:`arms`)."""
    from gym_transfer.agents import TrLSPI, evaluate

    seed = int(fit["seed"])
    maps, sym, tgt_env = built
    collect_seed, run_seed = unit_seeds(pair.id, seed, rep)
    held, _ = pair.collect(collect_seed, n_source=N_HELD, n_target=2)
    rows = []
    for mode, arm in sorted(todo):
        t0 = time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            agent = TrLSPI(tgt_env, maps[arm], source_samples=held, n_transfer=N_HELD, mode=mode,  # type: ignore[arg-type]
                           random_state=run_seed).learn()
            ev = evaluate(agent, tgt_env, n_episodes=N_EVAL, seed=run_seed)
        d = agent.diagnostics_ or {}
        rows.append({"pair": pair.id, "seed": seed, "rep": rep, "mode": mode, "arm": arm,
                     "mapping_digest": digest(fit), "learner_rev": learner,
                     "commit": head, "symmetry": sym, "control_steps": float(np.mean(ev.lengths)),
                     "lspi_iterations": agent.n_iter_, "converged": int(agent.converged_),
                     "distinct_frac": d.get("distinct_fraction", math.nan),
                     "action_share_min": d.get("action_share_min", math.nan),
                     "cpu_s": round(time.process_time() - t0, 3)})
    return rows


def run(args: argparse.Namespace) -> None:
    from tqdm import tqdm

    global OUT, FITS
    OUT, FITS = Path(args.out), Path(args.out) / FITS.name
    OUT.mkdir(parents=True, exist_ok=True)
    head, learner = revisions()
    k, n = (int(x) for x in args.shard.split("/"))
    units = [(p, s) for s in range(args.seeds) for p in args.pairs][k::n]
    # Fits of this learner revision only (an older learner's are stale); runs of exactly that χ.
    fits: dict[tuple[str, int], dict[str, str]] = {}
    for p, s in tqdm(units, desc=f"shard {k}/{n}: fits (learner {learner})"):
        got = [r for r in _read(FITS) if r["pair"] == p and int(r["seed"]) == s and r["learner_rev"] == learner]
        if not got:
            _append(FITS, FIT_FIELDS, [fit_one(get_pair(p), s, head, learner)])
            got = [r for r in _read(FITS) if r["pair"] == p and int(r["seed"]) == s and r["learner_rev"] == learner]
        fits[(p, s)] = got[0]
    # Replicate-major: every (pair, seed) gets replicate r before any gets r + 1, so a run stopped
    # early leaves the seeds with equal numbers of replicates (within one).
    digests = {u: digest(f) for u, f in fits.items()}
    done = {(r["pair"], int(r["seed"]), int(r["rep"]), r["mode"], r["arm"])
            for path in sorted(OUT.glob("efficiency_runs_*.csv")) for r in _read(path)
            if digests.get((r["pair"], int(r["seed"]))) == r["mapping_digest"]}
    built: dict[tuple[str, int], Any] = {}
    bar = tqdm(total=args.reps * len(units), desc=f"shard {k}/{n}: replicates")
    for rep in range(args.reps):
        for p, s in units:
            todo = {(m, a) for m in args.modes for a in ARMS if (p, s, rep, m, a) not in done}
            if todo:
                pair = get_pair(p)
                if (p, s) not in built:
                    built[(p, s)] = arms(pair, fits[(p, s)])
                _append(OUT / f"efficiency_runs_{k}.csv", RUN_FIELDS,
                        run_unit(pair, fits[(p, s)], built[(p, s)], rep, todo, head, learner))
            bar.update()
            bar.set_postfix_str(f"replicate {rep}, {PAIR_LABELS[p]}, seed {s}")
    bar.close()


# ------------------------------------------------------------------ aggregate
def _iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    from scipy.stats import trim_mean

    return trim_mean(x, 0.25, axis=axis)  # type: ignore[no-any-return]


def ratio_ci(num: np.ndarray, den: np.ndarray, stat: str, seed: int = 0,
             level: float = 0.95) -> tuple[float, float, float]:
    """Ratio of means (or IQMs) of per-seed values, with a paired BCa bootstrap over seeds (``level``: 95 %)."""
    from scipy.stats import bootstrap

    f = np.mean if stat == "mean" else _iqm

    def ratio(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
        return f(a, axis=axis) / np.maximum(f(b, axis=axis), 1e-12)  # type: ignore[no-any-return]

    point = float(ratio(num, den))
    if num.size < 3 or np.all(num == num[0]) and np.all(den == den[0]):
        return point, math.nan, math.nan
    with warnings.catch_warnings():  # BCa's degenerate-data warning: handled by the fallback below
        warnings.simplefilter("ignore")
        res = bootstrap((num, den), ratio, paired=True, vectorized=True, n_resamples=9999, confidence_level=level,
                        method="BCa", random_state=np.random.default_rng(seed))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(lo) and math.isfinite(hi)):  # BCa degenerates on ties: fall back to percentile
        res = bootstrap((num, den), ratio, paired=True, vectorized=True, n_resamples=9999, confidence_level=level,
                        method="percentile", random_state=np.random.default_rng(seed))
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return point, lo, hi


def load_runs() -> tuple[list[dict[str, str]], list[dict[str, str]]]:
    """The run and fit rows of the newest learner revision present in the fits file."""
    fits = _read(FITS)
    if not fits:
        raise SystemExit(f"no fits in {FITS}")
    runs = [r for p in sorted(OUT.glob("efficiency_runs_*.csv")) for r in _read(p)]
    return fits, runs


def paired_means(runs: list[dict[str, str]], pair: str, mode: str, arms: tuple[str, ...] = ARMS,
                 seeds: set[int] | None = None) -> tuple[list[int], dict[str, np.ndarray]]:
    """Each seed's mean control steps per arm, paired across the arms.

    Only the seeds that every arm has, and on each seed only the held-out sets that every
    arm has, so that the arms' values of a seed come from the same source samples.

    Parameters
    ----------
    runs : list of dict
        Rows of ``efficiency_runs_*.csv``.
    pair, mode : str
    arms : tuple of str, default=ARMS
    seeds : set of int, optional
        Restrict to these seeds (default: all).

    Returns
    -------
    seeds : list of int
        Ascending.
    means : dict
        Arm -> ndarray of shape (len(seeds),), aligned on ``seeds``.
    """
    paired = paired_runs(runs, pair, mode, arms, seeds)
    kept = sorted(paired)
    return kept, {a: np.array([float(np.mean(paired[s][a])) for s in kept]) for a in arms}


def paired_runs(runs: list[dict[str, str]], pair: str, mode: str, arms: tuple[str, ...] = ARMS,
                seeds: set[int] | None = None) -> dict[int, dict[str, np.ndarray]]:
    """Each seed's control steps per arm on the held-out sets every arm has (the pairing of :func:`paired_means`).

    Returns
    -------
    dict
        Seed -> arm -> ndarray of shape (sets,), the sets in ascending order, the same for every
        arm of the seed. Only seeds that every arm has, with at least one common set.
    """
    vals: dict[tuple[str, int], dict[int, float]] = {}
    for r in runs:
        s = int(r["seed"])
        if r["pair"] == pair and r["mode"] == mode and r["arm"] in arms and (seeds is None or s in seeds):
            vals.setdefault((r["arm"], s), {})[int(r["rep"])] = float(r["control_steps"])
    common = set.intersection(*({s for (a, s) in vals if a == arm} for arm in arms))
    out: dict[int, dict[str, np.ndarray]] = {}
    for s in sorted(common):
        reps = sorted(set.intersection(*(set(vals[(a, s)]) for a in arms)))
        if reps:
            out[s] = {a: np.array([vals[(a, s)][k] for k in reps]) for a in arms}
    return out


def ratio_rows(runs: list[dict[str, str]], pair: str, mode: str, seeds: set[int] | None = None,
               stats: tuple[str, ...] = ("mean", "iqm")) -> list[dict[str, Any]]:
    """Every ratio of :data:`RATIOS` to the comparator T∘χ* on ``pair``/``mode`` ([] without data).

    One row per (ratio, statistic): the point, the paired 95 % BCa interval over seeds, the
    number of seeds and of held-out sets per seed, and both arms' mean steps.
    """
    used, M = paired_means(runs, pair, mode, seeds=seeds)
    if not used:
        return []
    sets = sets_per_seed([r for r in runs if int(r["seed"]) in set(used)], pair, mode)
    rows = []
    for name, (arm, label) in RATIOS.items():
        for stat in stats:
            pt, lo, hi = ratio_ci(M[arm], M["comparator"], stat)
            rows.append({"pair": pair, "mode": mode, "ratio": name, "statistic": stat, "value": pt,
                         "ci_low": lo, "ci_high": hi, "n_seeds": len(used), "reps_per_seed": sets,
                         "numerator_mean_steps": float(M[arm].mean()),
                         "comparator_mean_steps": float(M["comparator"].mean()), "label": label})
    return rows


def aggregate(args: argparse.Namespace) -> None:
    global OUT, FITS, TAG
    OUT, FITS, TAG = Path(args.out), Path(args.out) / FITS.name, args.tag
    fits, runs = load_runs()
    all_fits = fits
    # per pair, the newest learner revision fitted for it (or the one asked for)
    newest = {f["pair"]: f["learner_rev"] for f in fits}
    fits = [f for f in fits if f["learner_rev"] == (args.learner_rev or newest[f["pair"]])]
    learner = ", ".join(f"{PAIR_LABELS[p]} `{newest[p]}`" for p in PAIRS if p in newest) if not args.learner_rev \
        else f"`{args.learner_rev}`"
    digests = {digest(f) for f in fits}
    runs = [r for r in runs if r["mapping_digest"] in digests]
    commits = sorted({r["commit"] for r in runs} | {f["commit"] for f in fits})
    table: list[dict[str, Any]] = []
    steps: dict[tuple[str, str, str], tuple[float, float, float, int]] = {}
    for pair in PAIRS:
        for mode in MODES:
            seeds, M = paired_means(runs, pair, mode)
            if not seeds:
                continue
            rng = np.random.default_rng(1)
            for a in ARMS:
                b = rng.choice(M[a], size=(4000, M[a].size)).mean(axis=1)
                steps[(pair, mode, a)] = (float(M[a].mean()), float(np.quantile(b, 0.025)),
                                          float(np.quantile(b, 0.975)), len(seeds))
            table += [{**row, "learner_rev": newest.get(pair, "")} for row in ratio_rows(runs, pair, mode)]
    if not table:
        raise SystemExit("no complete (pair, mode) yet")
    with (OUT / f"efficiency{TAG}.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    _write_md(table, steps, fits, runs, learner, commits, all_fits)
    _plot(table, steps)
    print((OUT / f"efficiency{TAG}.md").read_text())


def sets_per_seed(runs: list[dict[str, str]], pair: str, mode: str) -> str:
    """Held-out sets each seed has in every arm: "k", or "k–m" while a run is incomplete."""
    have: dict[tuple[int, str], set[int]] = {}
    for r in runs:
        if r["pair"] == pair and r["mode"] == mode:
            have.setdefault((int(r["seed"]), r["arm"]), set()).add(int(r["rep"]))
    per_seed_min: dict[int, int] = {}
    for (seed, _), reps in have.items():
        per_seed_min[seed] = min(per_seed_min.get(seed, len(reps)), len(reps))
    lo, hi = min(per_seed_min.values(), default=0), max(per_seed_min.values(), default=0)
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def narrowing(runs: list[dict[str, str]], mode: str = "simulate") -> list[dict[str, Any]]:
    """The efficiency and the exact control on the first r held-out sets of every seed, for growing r.

    What the design's interval does as sets are added (same seeds, same runs): the measured
    answer to "how many sets does it take to resolve 0.9".
    """
    out = []
    for pair in PAIRS:
        reps_have = sorted({int(r["rep"]) for r in runs if r["pair"] == pair and r["mode"] == mode})
        if not reps_have:
            continue
        top = len(reps_have)
        for r_max in sorted({x for x in (1, 2, 4, 8, 16, 32, 64, top) if x <= top}):  # the first r_max sets of each seed
            sub = [r for r in runs if int(r["rep"]) < r_max]
            seeds, M = paired_means(sub, pair, mode, arms=("learned", "comparator", "exact"))
            if len(seeds) < 3:
                continue
            row: dict[str, Any] = {"pair": pair, "mode": mode, "sets_per_seed": sets_per_seed(sub, pair, mode),
                                   "n_seeds": len(seeds)}
            for name, arm in (("efficiency", "learned"), ("control_exact", "exact")):
                row[name] = ratio_ci(M[arm], M["comparator"], "mean")
            out.append(row)
    return out


def cap_shares(runs: list[dict[str, str]], pair: str, mode: str = "simulate",
               seeds: set[int] | None = None) -> dict[str, tuple[int, float, float]]:
    """Per arm, how much of its mean comes from runs at the cap (every evaluation episode balanced).

    On the paired runs (the seeds and, per seed, the sets every arm has; see :func:`paired_means`).

    Returns
    -------
    dict
        Arm -> (number of runs, share of runs with ``control_steps >= CAP``, share of the arm's
        total control steps that those runs carry). Empty without data.
    """
    paired = paired_runs(runs, pair, mode, seeds=seeds)
    if not paired:
        return {}
    out: dict[str, tuple[int, float, float]] = {}
    for arm in ARMS:
        x = np.concatenate([paired[s][arm] for s in sorted(paired)])
        at = x >= CAP
        out[arm] = (int(x.size), float(at.mean()), float(x[at].sum() / max(x.sum(), 1e-12)))
    return out


def _fmt(pt: float, lo: float, hi: float) -> str:
    return f"{pt:.2f} [{lo:.2f}, {hi:.2f}]" if math.isfinite(lo) else f"{pt:.2f}"


def kept_sections(md: str, prefix: str = "## Pre-registered") -> list[str]:
    """The sections of an earlier efficiency.md whose heading starts with ``prefix``, verbatim.

    A plan written before a run lives in the results file it is about, and survives its
    regeneration.
    """
    out: list[str] = []
    for block in ("\n" + md).split("\n## ")[1:]:
        if ("## " + block).startswith(prefix):
            out.append(("## " + block).rstrip("\n"))
    return out


def by_seed_count(runs: list[dict[str, str]], first: int = 20, mode: str = "simulate") -> list[dict[str, Any]]:
    """Ratios of means on seeds ``0 … first − 1`` and on every seed present, per pair (pre-registered view)."""
    out = []
    for pair in PAIRS:
        have = sorted({int(r["seed"]) for r in runs if r["pair"] == pair and r["mode"] == mode})
        subsets = [set(range(first)) & set(have)] + ([set(have)] if len(have) > first else [])
        for sub in subsets:
            if not sub:
                continue
            rows = {r["ratio"]: r for r in ratio_rows(runs, pair, mode, seeds=sub, stats=("mean",))}
            if rows:
                out.append({"pair": pair, "seeds": f"{min(sub)}–{max(sub)}", **rows})
    return out


def _split_view(runs: list[dict[str, str]], key: str, first: int, mode: str,
                seeds: set[int] | None) -> list[dict[str, Any]]:
    """Rows of :func:`by_seed_block` (``key="seed"``) and :func:`by_set_range` (``key="rep"``)."""
    label = "seeds" if key == "seed" else "sets"
    out = []
    for pair in PAIRS:
        have = {int(r[key]) for r in runs if r["pair"] == pair and r["mode"] == mode
                and (seeds is None or int(r["seed"]) in seeds)}
        if not have or max(have) < first:
            continue
        top = max(have) + 1
        for lo, hi in ((0, first), (first, top), (0, top)):
            sub = [r for r in runs if lo <= int(r[key]) < hi]
            rows = {r["ratio"]: r for r in ratio_rows(sub, pair, mode, seeds=seeds, stats=("mean",))}
            if rows:
                out.append({"pair": pair, label: f"{lo}–{hi - 1}", "fresh": lo >= first, **rows})
    return out


def by_seed_block(runs: list[dict[str, str]], first: int = 40, mode: str = "simulate") -> list[dict[str, Any]]:
    """Ratios of means on seeds ``0 … first − 1``, on the seeds after them, and on all.

    The pre-registered view of a pair extended by new seeds (new fits, new held-out sets):
    the seeds ``first …`` are fresh data, so a criterion applied to them alone is not another
    look at the first ones. Only pairs with seeds beyond ``first`` get rows.

    Returns
    -------
    list of dict
        One per (pair, block): ``pair``, ``seeds`` ("0–39", "40–99", "0–99"), ``fresh`` (True
        for the seeds after the first ``first``) and, per ratio of :data:`RATIOS`, its
        :func:`ratio_rows` row (statistic "mean").
    """
    return _split_view(runs, "seed", first, mode, None)


def by_set_range(runs: list[dict[str, str]], first: int = 16, mode: str = "simulate",
                 seeds: set[int] | None = None) -> list[dict[str, Any]]:
    """Ratios of means on held-out sets ``0 … first − 1``, on the sets after them, and on all.

    The pre-registered view of a pair extended by more sets on the same fits: its sets
    ``first …`` are fresh data, so a criterion applied to them alone is not a second look at
    the first ones. Only pairs with more than ``first`` sets get rows. ``seeds`` restricts the
    view to the seeds that plan extended (default: all).

    Returns
    -------
    list of dict
        One per (pair, range): ``pair``, ``sets`` ("0–15", "16–79", "0–79"), ``fresh`` (True
        for the sets after the first ``first``) and, per ratio of :data:`RATIOS`, its
        :func:`ratio_rows` row (statistic "mean").
    """
    return _split_view(runs, "rep", first, mode, seeds)


def reproduced(fits: list[dict[str, str]], all_fits: list[dict[str, str]]) -> dict[str, dict[str, tuple[int, int]]]:
    """Pair -> older revision -> (seeds whose χ is identical by digest, seeds fitted at both revisions)."""
    out: dict[str, dict[str, tuple[int, int]]] = {}
    for pair in PAIRS:
        mine = {int(f["seed"]): digest(f) for f in fits if f["pair"] == pair}
        for f in all_fits:
            if f["pair"] == pair and f["learner_rev"] not in {g["learner_rev"] for g in fits if g["pair"] == pair} \
                    and int(f["seed"]) in mine:
                k, n = out.setdefault(pair, {}).get(f["learner_rev"], (0, 0))
                out[pair][f["learner_rev"]] = (k + (digest(f) == mine[int(f["seed"])]), n + 1)
    return out


def _write_md(table: list[dict[str, Any]], steps: dict[Any, Any], fits: list[dict[str, str]],
              runs: list[dict[str, str]], learner: str, commits: list[str],
              all_fits: list[dict[str, str]] | None = None) -> None:
    md = OUT / f"efficiency{TAG}.md"
    kept = kept_sections(md.read_text()) if md.exists() else []
    cpu_fit = sum(float(f["fit_cpu_s"]) for f in fits)
    cpu_runs = sum(float(r["cpu_s"]) for r in runs)
    lines = [
        "# Transfer efficiency of the dynamics-consistent mapping (benchmarks/bench_efficiency.py)", "",
        f"Learner: `fit_mapping(method=\"dynamics\")` at the last commit of its files: {learner}; rows "
        f"from commit(s) {', '.join(f'`{c}`' for c in commits)}. CPU: {cpu_fit / 60:.1f} min fitting "
        f"{len(fits)} mappings, {cpu_runs / 60:.1f} min in {len(runs)} TrLSPI runs (fit + evaluation).", "",
        "Per (pair, seed): χ fit once on the pair's 5,000 + 2,000 samples; T = the symmetry χ chose (assess's "
        "best_symmetry); then, on each of several held-out sets of 2,000 source samples (the pair's regime), "
        "TrLSPI with five mappings on the same samples and seeds, 10 greedy evaluation episodes (cap 3,000). "
        "A seed's value is its mean over the replicates (those every arm has); the ratios are of means (or IQMs) over seeds, with a "
        "paired 95 % BCa bootstrap over seeds. The **exact** control is an exactly right mapping in place of χ "
        "(what a perfect learner gets under LSPI's noise); the **wrong** control keeps χ*'s state distribution "
        "but breaks every sample's correspondence (source pole angle flipped); **T∘χ* with χ's spread** is the "
        "exact mapping with each target dimension scaled about its mean by the learned χ's spread (std of "
        "its mapped states ÷ T∘χ*'s, over the seed's fit samples): it isolates what χ's contraction alone costs.",
        "",
    ]
    same = reproduced(fits, all_fits or fits)
    if same:
        lines += ["Refits of the same seeds at older learner revisions, identical χ (digest of matrices, offset, "
                  "action map and symmetry; runs are matched to fits by that digest): " + "; ".join(
                      f"{PAIR_LABELS[p]} " + ", ".join(f"{k} of {n} at `{rev}`" for rev, (k, n) in d.items())
                      for p, d in same.items()) + ".", ""]
    for sec in kept:
        lines += [sec, ""]
    lines += [
        "## Ratios to T ∘ χ* (goal: efficiency ≥ 0.9)", "",
        "| pair | TrLSPI mode | seeds × reps | " + " | ".join(f"{RATIOS[r][1]}: mean | IQM" for r in RATIOS) + " |",
        "| --- | --- | --- |" + " --- | --- |" * len(RATIOS),
    ]
    idx = {(r["pair"], r["mode"], r["ratio"], r["statistic"]): r for r in table}
    for pair in PAIRS:
        for mode in MODES:
            if (pair, mode, "efficiency", "mean") not in idx:
                continue
            e = idx[(pair, mode, "efficiency", "mean")]
            cells = [_fmt(idx[(pair, mode, r, s)]["value"], idx[(pair, mode, r, s)]["ci_low"],
                          idx[(pair, mode, r, s)]["ci_high"]) for r in RATIOS for s in ("mean", "iqm")]
            lines.append(f"| {PAIR_LABELS[pair]} | {mode} | {e['n_seeds']} × {e['reps_per_seed']} | "
                         + " | ".join(cells) + " |")
    lines += ["", "Against the goal, from the 95 % interval of the ratio of means: **shown** (interval above 0.9), "
              "**not excluded** (it contains 0.9), **below** (interval below 0.9). The exact control says whether "
              "this design can show it for a perfect mapping.", "",
              "| pair | TrLSPI mode | learned χ: efficiency ≥ 0.9 | exact control ≥ 0.9 |", "| --- | --- | --- | --- |"]

    def status(r: dict[str, Any]) -> str:
        if not math.isfinite(r["ci_low"]):
            return "–"
        return "shown" if r["ci_low"] >= 0.9 else ("below" if r["ci_high"] < 0.9 else "not excluded")

    for pair in PAIRS:
        for mode in MODES:
            if (pair, mode, "efficiency", "mean") in idx:
                lines.append(f"| {PAIR_LABELS[pair]} | {mode} | {status(idx[(pair, mode, 'efficiency', 'mean')])} | "
                             f"{status(idx[(pair, mode, 'control_exact', 'mean')])} |")
    lines += ["", "## Mean control steps per arm (mean over seeds of the per-seed means, 95 % bootstrap)", "",
              "| pair | TrLSPI mode | " + " | ".join(ARM_LABELS[a] for a in ARMS) + " |",
              "| --- | --- |" + " --- |" * len(ARMS)]
    for pair in PAIRS:
        for mode in MODES:
            if (pair, mode, "learned") in steps:
                lines.append(f"| {PAIR_LABELS[pair]} | {mode} | " + " | ".join(
                    "{:.0f} [{:.0f}, {:.0f}]".format(*steps[(pair, mode, a)][:3]) for a in ARMS) + " |")
    split = by_seed_count(runs)
    if any(int(r["seeds"].split("–")[1]) >= 20 for r in split) and len({r["seeds"] for r in split}) > 1:
        lines += ["", "## The first 20 seeds and all seeds side by side (TrLSPI simulate)", "",
                  "Ratio of means [95 % paired BCa bootstrap over seeds]; the same runs, restricted by seed.", "",
                  "| pair | seeds | seeds × sets | " + " | ".join(RATIOS[k][1] for k in RATIOS) + " |",
                  "| --- | --- | --- |" + " --- |" * len(RATIOS)]
        for r in split:
            e = r["efficiency"]
            lines.append(f"| {PAIR_LABELS[r['pair']]} | {r['seeds']} | {e['n_seeds']} × {e['reps_per_seed']} | "
                         + " | ".join(_fmt(r[k]["value"], r[k]["ci_low"], r[k]["ci_high"]) for k in RATIOS) + " |")
    lines += _split_table(
        by_set_range(runs, seeds=set(range(40))), "sets", status,
        "## The first 16 held-out sets and the sets added after them (TrLSPI simulate, seeds 0–39)",
        "Ratio of means [95 % paired BCa bootstrap over seeds] on the same fits and seeds, restricted by held-out "
        "set. The sets after the first 16 are fresh data: a plan that adds them judges the goal on them alone (the "
        "row marked *fresh*). Seeds 0–39 only, the seeds that plan extended.")
    lines += _split_table(
        by_seed_block(runs), "seeds", status,
        "## The first 40 seeds and the seeds added after them (TrLSPI simulate)",
        "Ratio of means [95 % paired BCa bootstrap over seeds], restricted by seed. The seeds after the first 40 are "
        "fresh data (new fits, new held-out sets): a plan that adds them judges the goal on them alone (the row "
        "marked *fresh*). The rows with seeds 0–39 include data looked at before. The last column is the fresh "
        "row's efficiency interval at 1 − 0.05 / k, Bonferroni over the k times the goal was judged on the pair "
        "with these fits (`LOOKS`).", runs=runs)
    cap_rows = []
    for pair in PAIRS:
        have = {int(r["seed"]) for r in runs if r["pair"] == pair and r["mode"] == "simulate"}
        spans = [(0, 40), (40, max(have) + 1)] if have and max(have) >= 40 else []
        for first, stop in [(0, max(have, default=-1) + 1), *spans]:
            got = cap_shares(runs, pair, seeds=set(range(first, stop)) & have)
            if got:
                cap_rows.append(f"| {PAIR_LABELS[pair]} | {first}–{stop - 1} | " + " | ".join(
                    f"{100 * got[a][1]:.1f} % ({100 * got[a][2]:.0f} %)" for a in ARMS) + f" | {got[ARMS[0]][0]} |")
    if cap_rows:
        lines += ["", "## Runs at the cap (TrLSPI simulate)", "",
                  f"Share of each arm's runs that balanced for all {N_EVAL} evaluation episodes ({CAP:,} steps), and "
                  "in brackets the share of the arm's total control steps those runs carry. Descriptive, on the "
                  "paired runs; not part of any criterion.", "",
                  "| pair | seeds | " + " | ".join(ARM_LABELS[a] for a in ARMS) + " | runs per arm |",
                  "| --- | --- |" + " --- |" * len(ARMS) + " --- |", *cap_rows]
    lines += ["", "## The learned mappings", "",
              "| pair | seeds | min R² over state dims (mean, min) | symmetry chosen | fit CPU s (median) |",
              "| --- | --- | --- | --- | --- |"]
    for pair in PAIRS:
        f = [x for x in fits if x["pair"] == pair]
        if not f:
            continue
        r2 = np.array([float(x["r2_min"]) for x in f])
        syms = {s: sum(x["best_symmetry"] == s for x in f) for s in sorted({x["best_symmetry"] for x in f})}
        lines.append(f"| {PAIR_LABELS[pair]} | {len(f)} | {r2.mean():.3f}, {r2.min():.3f} | "
                     f"{', '.join(f'{k} {v}' for k, v in syms.items())} | "
                     f"{np.median([float(x['fit_cpu_s']) for x in f]):.1f} |")
    lines += ["", "## How the interval narrows with held-out sets (TrLSPI simulate)", "",
              "The same seeds and runs, using only each seed's first r held-out sets: the ratio of means "
              "[95 % paired BCa bootstrap over seeds] and the interval's width. Nearly all the spread is "
              "LSPI's run-to-run noise within a seed (its outcomes are bimodal), so the width falls about as "
              "1/√(seeds × sets).", "",
              "| pair | seeds × sets | learned χ ÷ T∘χ* | width | exact control T′∘χ* ÷ T∘χ* | width |",
              "| --- | --- | --- | --- | --- | --- |"]
    for row in narrowing(runs):
        e, c = row["efficiency"], row["control_exact"]
        lines.append(f"| {PAIR_LABELS[row['pair']]} | {row['n_seeds']} × {row['sets_per_seed']} | {_fmt(*e)} | "
                     f"{e[2] - e[1]:.2f} | {_fmt(*c)} | {c[2] - c[1]:.2f} |")
    lines += ["", f"![transfer efficiency](efficiency{TAG}.png)", ""]
    md.write_text("\n".join(lines) + "\n")


def _split_table(rows: list[dict[str, Any]], label: str, status: Callable[[dict[str, Any]], str], title: str,
                 intro: str,
                 runs: list[dict[str, str]] | None = None) -> list[str]:
    """A :func:`by_set_range` or :func:`by_seed_block` view as markdown ([] without rows).

    With ``runs``, a last column gives each fresh row's efficiency at the Bonferroni level of
    :data:`LOOKS` (recomputed from ``runs`` on that row's seeds).
    """
    if not rows:
        return []
    extra = runs is not None
    lines = ["", title, "", intro, "",
             f"| pair | {label} | seeds × sets | " + " | ".join(RATIOS[k][1] for k in RATIOS) + " | efficiency ≥ 0.9 |"
             + (" efficiency, Bonferroni over the looks |" if extra else ""),
             "| --- | --- | --- |" + " --- |" * len(RATIOS) + " --- |" + (" --- |" if extra else "")]
    for r in rows:
        e = r["efficiency"]
        line = (f"| {PAIR_LABELS[r['pair']]} | {r[label]}{' (*fresh*)' if r['fresh'] else ''} | "
                f"{e['n_seeds']} × {e['reps_per_seed']} | "
                + " | ".join(_fmt(r[k]["value"], r[k]["ci_low"], r[k]["ci_high"]) for k in RATIOS)
                + f" | {status(e)} |")
        if runs is not None:
            k = LOOKS.get(r["pair"], 1)
            cell = "–"
            if r["fresh"]:
                lo, hi = (int(x) for x in r[label].split("–"))
                _, M = paired_means(runs, r["pair"], "simulate", seeds=set(range(lo, hi + 1)))
                level = 1 - 0.05 / k
                cell = f"{100 * level:.2f} % ({k} looks): " + _fmt(*ratio_ci(M["learned"], M["comparator"], "mean",
                                                                             level=level))
            line += f" {cell} |"
        lines.append(line)
    return lines


def _tick(idx: dict[Any, dict[str, Any]], pair: str, mode: str) -> str:
    """A mode's tick label with its design (seeds × held-out sets per seed)."""
    r = idx.get((pair, mode, "efficiency", "mean"))
    return f"TrLSPI {mode}" + (f"\n{r['n_seeds']} seeds × {r['reps_per_seed']} sets" if r else "")


def _plot(table: list[dict[str, Any]], steps: dict[Any, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), sharey="row")
    idx = {(r["pair"], r["mode"], r["ratio"], r["statistic"]): r for r in table}
    colors = {"efficiency": "tab:blue", "control_exact": "tab:green", "control_wrong": "tab:red",
              "control_contracted": "tab:orange"}
    arm_colors = {"learned": "tab:blue", "comparator": "black", "exact": "tab:green", "wrong": "tab:red",
                  "contracted": "tab:orange"}
    x = np.arange(len(MODES))
    for j, pair in enumerate(PAIRS):
        ax = axes[0, j]
        for i, name in enumerate(RATIOS):
            pts: list[float] = []
            err: list[list[float]] = [[], []]
            for mode in MODES:
                r = idx.get((pair, mode, name, "mean"))
                v, lo, hi = (r["value"], r["ci_low"], r["ci_high"]) if r else (math.nan,) * 3
                pts.append(v)
                err[0].append(v - lo if math.isfinite(lo) else 0)
                err[1].append(hi - v if math.isfinite(hi) else 0)
            w = 0.8 / len(RATIOS)
            ax.errorbar(x + (i - (len(RATIOS) - 1) / 2) * w, pts, yerr=err, fmt="o", ms=7, capsize=4, lw=1.5,
                        color=colors[name], label=RATIOS[name][1])
        ax.axhline(1.0, color="gray", lw=1)
        ax.axhline(0.9, color="tab:green", lw=1, ls="--", label="goal 0.9")
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(matplotlib.ticker.FixedLocator([0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30]))
        ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlim(-0.5, len(MODES) - 0.5)
        ax.set_xticks(x)
        ax.set_xticklabels([_tick(idx, pair, m) for m in MODES])
        ax.set_title(PAIR_LABELS[pair])
        ax.grid(axis="y", alpha=0.3)
        if j == 0:
            ax.set_ylabel("ratio of mean control steps to T ∘ χ*\n(log scale; 95 % paired bootstrap)")
        ax = axes[1, j]
        for i, arm in enumerate(ARMS):
            vals = [steps.get((pair, m, arm), (math.nan,) * 4) for m in MODES]
            w = 0.8 / len(ARMS)
            ax.bar(x + (i - (len(ARMS) - 1) / 2) * w, [v[0] for v in vals], w,
                   yerr=[[v[0] - v[1] if math.isfinite(v[1]) else 0 for v in vals],
                         [v[2] - v[0] if math.isfinite(v[2]) else 0 for v in vals]],
                   capsize=3, color=arm_colors[arm], label=ARM_LABELS[arm])
        ax.set_xticks(x)
        ax.set_xticklabels([_tick(idx, pair, m) for m in MODES])  # each mode's seeds × sets
        ax.set_title(f"{PAIR_LABELS[pair]}: mean control steps")
        ax.grid(axis="y", alpha=0.3)
        if j == 0:
            ax.set_ylabel("mean control steps (cap 3,000)")
    h0, l0 = axes[0, 0].get_legend_handles_labels()
    h1, l1 = axes[1, 0].get_legend_handles_labels()
    fig.legend(h0, l0, loc="upper center", ncol=4, fontsize=9, frameon=False, bbox_to_anchor=(0.5, 0.955))
    fig.legend(h1, l1, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle("Transfer efficiency on 2,000 source samples: the learned χ against the reference χ* composed with "
                 "χ's symmetry T, and three controls", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.92))
    fig.savefig(OUT / f"efficiency{TAG}.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--reps", type=int, default=5, help="held-out source sets per seed")
    ap.add_argument("--pairs", nargs="+", default=list(PAIRS), choices=PAIRS)
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    ap.add_argument("--shard", default="0/1", help="k/n: every n-th (pair, seed) starting at k")
    ap.add_argument("--aggregate", action="store_true", help="only aggregate into efficiency.md/.csv/.png")
    ap.add_argument("--out", default=str(OUT), help="results folder (default results/mapping)")
    ap.add_argument("--learner-rev", default=None, help="aggregate this learner revision (default the newest fit)")
    ap.add_argument("--tag", default="", help="suffix of the aggregate's files, e.g. _2db5fec -> efficiency_2db5fec.md")
    args = ap.parse_args()
    if args.aggregate:
        aggregate(args)
    else:
        run(args)


if __name__ == "__main__":
    main()
