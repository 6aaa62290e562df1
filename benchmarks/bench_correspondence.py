"""Mapping benchmark: every learner of ``fit_mapping`` on the task pairs with a known answer.

For each registered pair (``gym_transfer.pairs``), method (``MAPPING_METHODS``) and seed:
collect the pair's samples (5,000 source + 2,000 target, its access regimes), fit χ,
time the fit, and score it with :func:`gym_transfer.mapping.assess` on 2,000 held-out
source samples: R² per target state dimension against the reference (best over the
target's symmetry group), the ground-truth-free dynamics score, the distance of the
mapped states to the pool, action balance, and — on the pairs with a reference where
TrLSPI runs — the transfer efficiency (TrLSPI's control steps with χ ÷ with the
reference, same held-out source samples). The reference mapping itself is scored too
(the calibration row of the dynamics score).

Resumable and shardable (rows are appended to ``runs_<shard>.csv`` as they finish; done
runs are skipped), so two shards use the two cores:

    nice -n 19 .venv/bin/python benchmarks/bench_correspondence.py --shard 0/2 &
    nice -n 19 .venv/bin/python benchmarks/bench_correspondence.py --shard 1/2
    .venv/bin/python benchmarks/bench_correspondence.py --aggregate

``--aggregate`` writes ``results/mapping/results.csv`` (all runs), ``table.md`` (means with
95 % bootstrap intervals over seeds), ``speed.md`` (fit seconds; GW+SPGP ÷ paper on the
same pair and seeds, fit in the same runs) and ``correspondence.png``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.mapping import MAPPING_METHODS, assess, fit_mapping
from gym_transfer.mapping.base import Mapping
from gym_transfer.pairs import get_pair

PAIRS = ("psu-to-psu", "psu-to-psu-transformed", "cartpole-to-psu", "mc-to-mc3d", "mc-to-psu")
PAIR_LABELS = {"psu-to-psu": "(a) PSU → PSU", "psu-to-psu-transformed": "(b) PSU → PSU transformed",
               "cartpole-to-psu": "(c) CartPole → PSU", "mc-to-mc3d": "(d) MC → MC3D",
               "mc-to-psu": "MC → PSU (paper)"}
METHOD_LABELS = {"paper": "paper χ (sparse coding + SPGP)", "gromov-wasserstein": "GW pairing + SPGP",
                 "dynamics": "dynamics-consistent", "reference": "reference mapping"}
#: Pairs on which transfer efficiency is measured (TrLSPI on PoleSwingUp; the goal's pairs).
EFFICIENCY_PAIRS = ("psu-to-psu", "psu-to-psu-transformed", "cartpole-to-psu")
OUT = Path("results/mapping")
FIELDS = ["pair", "method", "seed", "fit_seconds", "r2_min", "r2_mean", "r2", "best_symmetry", "action_accuracy",
          "pairing_accuracy", "dynamics_score", "state_distance_ratio", "action_balance", "source_information",
          "transfer_steps", "reference_steps", "transfer_efficiency", "transfer_mode", "fit_times", "options"]


def run_one(pair_id: str, method: str, seed: int, held_out: int, options: dict[str, Any] | None = None
            ) -> dict[str, Any]:
    """Fit (unless the reference) and assess one (pair, method, seed); ``options`` go to ``fit_mapping``."""
    pair = get_pair(pair_id)
    src_env, tgt_env = pair.make_source(), pair.make_target()
    source, target = pair.collect(seed)
    held, _ = pair.collect(10_000 + seed, n_source=held_out, n_target=2)
    t0 = time.perf_counter()
    chi: Mapping
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ConvergenceWarnings of the paper's stages are known (docs/mapping.md)
        if method == "reference":
            ref = pair.reference_mapping(src_env, tgt_env)
            assert ref is not None  # run() adds the reference only on pairs that have one
            chi = ref.fit(source, target)
        else:
            chi = fit_mapping(source, target, method=method, random_state=seed, **(options or {}))
    fit_s = time.perf_counter() - t0
    eff = pair.has_reference and pair_id in EFFICIENCY_PAIRS and method != "reference"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = assess(chi, held, target, pair=pair, env=tgt_env, transfer_efficiency=eff, random_state=seed)
    r2 = rep.r2
    return {
        "pair": pair_id, "method": method, "seed": seed, "fit_seconds": round(fit_s, 3),
        "r2_min": None if r2 is None else float(np.nanmin(r2)), "r2_mean": None if r2 is None else float(np.nanmean(r2)),
        "r2": None if r2 is None else json.dumps([round(float(x), 4) for x in r2]),
        "best_symmetry": rep.best_symmetry, "action_accuracy": rep.action_accuracy,
        "pairing_accuracy": rep.pairing_accuracy, "dynamics_score": rep.dynamics_score,
        "state_distance_ratio": rep.state_distance_ratio, "action_balance": rep.action_balance,
        "source_information": rep.source_information, "transfer_steps": rep.transfer_steps,
        "reference_steps": rep.reference_steps, "transfer_efficiency": rep.transfer_efficiency,
        "transfer_mode": rep.transfer_mode,
        "fit_times": json.dumps({k: round(float(v), 3) for k, v in getattr(chi, "fit_times_", {}).items()}),
        "options": json.dumps(options or {}, sort_keys=True) if method != "reference" else "",
    }


def _done(paths: list[Path]) -> set[tuple[str, str, int]]:
    out = set()
    for p in paths:
        if p.exists():
            with p.open() as f:
                out |= {(r["pair"], r["method"], int(r["seed"])) for r in csv.DictReader(f)}
    return out


def run(args: argparse.Namespace) -> None:
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    k, n = (int(x) for x in args.shard.split("/"))
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / f"runs_{k}.csv"
    methods = list(args.methods) + ["reference"]
    jobs = [(p, m, s) for s in range(args.seeds) for p in args.pairs for m in methods
            if not (m == "reference" and not get_pair(p).has_reference)]
    # The learner the goals rest on (and the reference rows) first over all seeds, then the
    # slower paper's χ and GW: an interrupted run still has every seed of the former.
    jobs.sort(key=lambda j: (j[1] not in ("dynamics", "reference"), j[2]))
    jobs = jobs[k::n]
    done = _done(sorted(OUT.glob("runs_*.csv")))
    jobs = [j for j in jobs if j not in done]
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        for p, m, s in tqdm(jobs, desc=f"shard {k}/{n}"):
            w.writerow(run_one(p, m, s, args.held_out, json.loads(args.options)))
            f.flush()


# ------------------------------------------------------------------ aggregate
def _ci(x: np.ndarray, rng: np.random.Generator, n_boot: int = 2000) -> tuple[float, float, float]:
    """Mean and 95 % percentile-bootstrap interval over seeds."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    boots = rng.choice(x, size=(n_boot, x.size), replace=True).mean(axis=1)
    return float(x.mean()), float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975))


def _ratio_of_means(ts: np.ndarray, rs: np.ndarray, rng: np.random.Generator,
                    n_boot: int = 2000) -> tuple[float, float, float]:
    """Σ steps with χ ÷ Σ steps with the reference over seeds, seeds resampled jointly."""
    ok = np.isfinite(ts) & np.isfinite(rs)
    if not ok.any():
        return math.nan, math.nan, math.nan
    ts, rs = ts[ok], rs[ok]
    b = rng.integers(0, ts.size, size=(n_boot, ts.size))
    boots = ts[b].sum(1) / np.maximum(rs[b].sum(1), 1e-12)
    return float(ts.sum() / rs.sum()), float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975))


def aggregate(args: argparse.Namespace) -> None:
    rows: list[dict[str, Any]] = []
    provenance: dict[str, int] = {}
    for p in sorted(OUT.glob("runs_*.csv")):
        with p.open() as f:
            got = list(csv.DictReader(f))
        rows += got
        provenance[p.name] = len(got)
    if not rows:
        raise SystemExit("no runs found under results/mapping/")
    rows.sort(key=lambda r: (PAIRS.index(r["pair"]), (list(MAPPING_METHODS) + ["reference"]).index(r["method"]),
                             int(r["seed"])))
    with (OUT / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)

    def col(pair: str, method: str, key: str) -> np.ndarray:
        return np.array([float(r[key]) if r[key] not in ("", "None") else math.nan
                         for r in rows if r["pair"] == pair and r["method"] == method])

    rng = np.random.default_rng(0)
    metrics = [("r2_min", "min R² over state dims"), ("r2_mean", "mean R²"),
               ("dynamics_score", "dynamics score (0 best, 1 random)"),
               ("pairing_accuracy", "pairing accuracy"), ("source_information", "source information"),
               ("transfer_efficiency", "transfer efficiency"), ("state_distance_ratio", "state distance ratio"),
               ("action_balance", "action balance"), ("fit_seconds", "fit s")]
    lines = ["# Mapping benchmark (benchmarks/bench_correspondence.py)", "",
             "Mean over seeds [95 % bootstrap interval]; n = seeds run. R² against the pair's reference, best over "
             "its symmetry group (identity/mirror); dynamics score 0 = consistent with the target's dynamics, "
             "1 = no better than random pairing; transfer efficiency = TrLSPI steps with χ ÷ with the reference per seed "
             "(mean of ratios), and the ratio of the mean steps over seeds (bootstrap over seeds).", "",
             "Rows per file: " + ", ".join(f"{k} {v}" for k, v in provenance.items())
             + (". runs_prev.csv holds rows of an earlier run of the same code for runs this run did not reach "
                "(see its note in docs/correspondence.md)" if "runs_prev.csv" in provenance else "") + ".", "",
             "| pair | method | n | " + " | ".join(lab for _, lab in metrics)
             + " | efficiency of means (mean steps χ / reference) | seeds with every R² ≥ 0.9 |",
             "| --- | --- | --- |" + " --- |" * (len(metrics) + 2)]
    summary: dict[str, dict[str, dict[str, float]]] = {}
    for pair in PAIRS:
        for method in list(MAPPING_METHODS) + ["reference"]:
            n = len(col(pair, method, "seed"))
            if n == 0:
                continue
            cells = []
            for key, _ in metrics:
                m, lo, hi = _ci(col(pair, method, key), rng)
                summary.setdefault(pair, {}).setdefault(method, {})[key] = m
                cells.append("–" if not math.isfinite(m) else (f"{m:.3g}" if key == "fit_seconds"
                                                               else f"{m:.3f} [{lo:.3f}, {hi:.3f}]"))
            ts, rs = col(pair, method, "transfer_steps"), col(pair, method, "reference_steps")
            rom, lo, hi = _ratio_of_means(ts, rs, rng)
            summary[pair][method]["efficiency_of_means"] = rom
            cells.append("–" if not math.isfinite(rom) else
                         f"{rom:.3f} [{lo:.3f}, {hi:.3f}] ({np.nanmean(ts):.0f} / {np.nanmean(rs):.0f} steps)")
            r2m = col(pair, method, "r2_min")
            ok = "–" if not np.isfinite(r2m).any() else f"{int((r2m >= 0.9).sum())}/{n}"
            lines.append(f"| {PAIR_LABELS[pair]} | {METHOD_LABELS[method]} | {n} | " + " | ".join(cells) + f" | {ok} |")
    lines += ["", "## Does the ground-truth-free dynamics score rank the learners as the ground truth does?", "",
              "Orders of the learners' means (best first). R² rewards shrinking towards the mean: a constant "
              "prediction of the mean scores 0, a spread-out map in a wrong symmetry of a uniform box about −1, so "
              "between two mappings without a correspondence it prefers the collapsed one. Pairing accuracy (is "
              "χ's triplet nearest its own true image?) is the ground truth's other view, blind to that.", "",
              "| pair | by mean min-R² | by pairing accuracy | by dynamics score | dynamics = R² | "
              "dynamics = pairing |",
              "| --- | --- | --- | --- | --- | --- |"]
    literal: dict[str, bool] = {}
    for pair in PAIRS:
        s = {m: v for m, v in summary.get(pair, {}).items() if m != "reference"}
        if not s or not all(math.isfinite(v.get("r2_min", math.nan)) for v in s.values()):
            continue
        by_r2 = sorted(s, key=lambda m: -s[m]["r2_min"])
        by_pair = sorted(s, key=lambda m: -s[m]["pairing_accuracy"])
        by_dyn = sorted(s, key=lambda m: s[m]["dynamics_score"])
        literal[pair] = by_r2 == by_dyn
        lines.append(f"| {PAIR_LABELS[pair]} | {' > '.join(by_r2)} | {' > '.join(by_pair)} | {' > '.join(by_dyn)} | "
                     f"{'yes' if by_r2 == by_dyn else 'no'} | {'yes' if by_pair == by_dyn else 'no'} |")
    goal = [p for p in EFFICIENCY_PAIRS if p in literal]
    if goal:
        failed = [PAIR_LABELS[p][:3] for p in goal if not literal[p]]
        lines += ["", "**The goal as written** (the dynamics score orders the methods as min R² does on (a)–(c)) is "
                  + ("**met**." if not failed else f"**not met**: the orders differ on {', '.join(failed)}.")
                  + " With three methods a pair it tests one pair of ranks, the order of the two methods without a "
                  "correspondence, which is noise. What answers its purpose (`benchmarks/bench_score_ranking.py` → "
                  "`score_ranking.md`):", ""]
        lines += _score_ranking_summary()
    (OUT / "table.md").write_text("\n".join(lines) + "\n")

    speed = ["# Fit time (seconds, same runs as table.md; 2 shared cores, one thread per run)", "",
             "| pair | paper χ | GW + SPGP | GW ÷ paper (median of per-seed ratios) | dynamics-consistent |",
             "| --- | --- | --- | --- | --- |"]
    for pair in PAIRS:
        t_p, t_g, t_d = (col(pair, m, "fit_seconds") for m in ("paper", "gromov-wasserstein", "dynamics"))
        k = min(len(t_p), len(t_g))
        ratio = f"{np.median(t_g[:k] / t_p[:k]):.2f}" if k else "–"
        speed.append(f"| {PAIR_LABELS[pair]} | {np.median(t_p):.1f} | {np.median(t_g):.1f} | {ratio} | "
                     f"{np.median(t_d):.1f} (max {np.max(t_d):.1f}) |" if len(t_p) and len(t_g) and len(t_d) else
                     f"| {PAIR_LABELS[pair]} | – | – | – | – |")
    (OUT / "speed.md").write_text("\n".join(speed) + "\n")
    _plot(summary, col, rng)
    print((OUT / "table.md").read_text())
    print((OUT / "speed.md").read_text())


def _score_ranking_summary() -> list[str]:
    """bench_score_ranking.py's summary of the per-fit and graded-family measurements (empty without them)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_score_ranking", Path(__file__).with_name("bench_score_ranking.py"))
    if spec is None or spec.loader is None:
        return []
    module: Any = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return list(module.summary_lines(OUT))


def _plot(summary: dict[str, Any], col: Any, rng: np.random.Generator) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("r2_min", "min R² over the state dimensions\n(vs. reference, best symmetry; floored at −1)", (-1.0, 1.05)),
              ("dynamics_score", "dynamics score\n(0 consistent, 1 random pairing)", (0.0, None)),
              ("transfer_efficiency", "crude transfer efficiency: TrLSPI-simulate mean steps with χ ÷ with\n"
               "the reference (1 held-out set per seed; log scale)", (None, None))]
    methods = list(MAPPING_METHODS) + ["reference"]
    colors = {"paper": "tab:gray", "gromov-wasserstein": "tab:orange", "dynamics": "tab:blue",
              "reference": "black"}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    x = np.arange(len(PAIRS))
    width = 0.2
    for ax, (key, title, ylim) in zip(axes, panels, strict=True):
        for i, m in enumerate(methods):
            means, los, his = [], [], []
            for pair in PAIRS:
                if key == "transfer_efficiency":
                    mm, lo, hi = _ratio_of_means(col(pair, m, "transfer_steps"), col(pair, m, "reference_steps"), rng)
                else:
                    mm, lo, hi = _ci(col(pair, m, key), rng)
                means.append(mm)
                los.append(mm - lo if math.isfinite(mm) else 0)
                his.append(hi - mm if math.isfinite(mm) else 0)
            if not np.isfinite(means).any():
                continue
            vals = np.array(means)
            if ylim[0] is not None:  # R² below −1 drawn at the axis floor, without its interval (see table.md)
                below = vals < ylim[0]
                vals = np.maximum(vals, ylim[0])
                los = [0 if b else v for b, v in zip(below, los, strict=True)]
                his = [0 if b else v for b, v in zip(below, his, strict=True)]
            ax.bar(x + (i - 1.5) * width, vals, width, yerr=[los, his], capsize=2, color=colors[m],
                   label=METHOD_LABELS[m])
        if key == "r2_min":
            ax.axhline(0.9, color="tab:green", lw=1, ls="--", label="goal 0.9")
        if key == "transfer_efficiency":
            ax.axhline(0.9, color="tab:green", lw=1, ls="--")
            ax.axhline(1.0, color="gray", lw=0.8)
            ax.set_yscale("log")
            _plot_controlled_efficiency(ax, x + 1.5 * width)  # the reference slot: it has no bar here
        ax.set_title(title, fontsize=10)
        ax.set_xticks(x)
        ax.set_xticklabels([PAIR_LABELS[p].replace(" → ", "→\n", 1) for p in PAIRS], fontsize=8)
        ax.set_ylim(*ylim)
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    h2, l2 = axes[2].get_legend_handles_labels()
    handles += [h for h, lab in zip(h2, l2, strict=True) if lab not in labels]
    labels += [lab for lab in l2 if lab not in labels]
    fig.legend(handles, labels, loc="lower center", ncol=6, fontsize=9, frameon=False)
    fig.suptitle("Mapping learners on task pairs with a known correspondence (mean over seeds, 95 % bootstrap "
                 "interval)", fontsize=11)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    fig.savefig(OUT / "correspondence.png", dpi=110)
    plt.close(fig)


def _plot_controlled_efficiency(ax: Any, xs: np.ndarray) -> None:
    """The dynamics learner's efficiency from bench_efficiency.py (``efficiency.csv``), beside its crude bar.

    That design compares χ with the reference composed with χ's own symmetry, over several
    held-out sets per seed; the crude bar compares with the plain reference on one set.
    """
    path = OUT / "efficiency.csv"
    if not path.exists():
        return
    with path.open() as f:
        rows = {r["pair"]: r for r in csv.DictReader(f)
                if r["mode"] == "simulate" and r["ratio"] == "efficiency" and r["statistic"] == "mean"}
    pts = [(xs[i], float(rows[p]["value"]), float(rows[p]["ci_low"]), float(rows[p]["ci_high"]),
            f"{rows[p]['n_seeds']} × {rows[p]['reps_per_seed']}") for i, p in enumerate(PAIRS) if p in rows]
    if not pts:
        return
    px, v, lo, hi, design = zip(*pts, strict=True)
    ax.errorbar(px, v, yerr=[np.subtract(v, lo), np.subtract(hi, v)], fmt="D", ms=6, capsize=3, color="tab:blue",
                markeredgecolor="k", label="dynamics-consistent, controlled design (efficiency.md)")
    for x, y, d in zip(px, v, design, strict=True):  # each pair's seeds × held-out sets, beside its diamond
        ax.annotate(d, (x, y), xytext=(5, 5), textcoords="offset points", fontsize=7)


_METHOD_ORDER = [*MAPPING_METHODS, "reference"]


def summary(dirs: list[str]) -> str:
    """A table of the learned methods' runs in ``dirs`` (one row per pair, method and options): min R²
    [95 % bootstrap over seeds], the seeds whose every R² is ≥ 0.9, the dynamics score, and each seed's
    min R² — for option studies, which write their runs to folders of their own (``--out``)."""
    rows: dict[tuple[str, str, str, int], dict[str, str]] = {}  # the last row of a (pair, method, options, seed)
    for d in (d for d in dirs if Path(d).is_dir()):  # a shell glob may name files too
        for p in sorted(Path(d).glob("runs_*.csv")) or [Path(d) / "results.csv"]:
            with p.open() as f:
                for r in csv.DictReader(f):
                    rows[(r["pair"], r["method"], r.get("options") or "{}", int(r["seed"]))] = r
    groups: dict[tuple[str, str, str], list[dict[str, str]]] = {}
    for (pair, method, opts, _), r in rows.items():
        groups.setdefault((pair, method, opts), []).append(r)
    lines = ["| pair | method | options | seeds | min R² over state dims | seeds with every R² ≥ 0.9 | "
             "dynamics score (0 best, 1 random): mean [95 %]; median | fit s (median) | min R² per seed |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (pair, method, opts), g in sorted(groups.items(), key=lambda kv: (PAIRS.index(kv[0][0]), _METHOD_ORDER.index(kv[0][1]), kv[0][2] != "{}", kv[0][2])):
        g = sorted(g, key=lambda r: int(r["seed"]))
        r2 = np.array([float(r["r2_min"]) if r["r2_min"] not in ("", "None") else math.nan for r in g])
        dyn = np.array([float(r["dynamics_score"]) for r in g])
        m, lo, hi = _ci(r2, np.random.default_rng(0))
        dm, dlo, dhi = _ci(dyn, np.random.default_rng(0))
        lines.append(f"| {PAIR_LABELS[pair]} | {METHOD_LABELS[method]} | `{opts}` | {len(g)} | "
                     f"{m:.2f} [{lo:.2f}, {hi:.2f}] | {int((r2 >= 0.9).sum())}/{len(g)} | "
                     f"{dm:.3f} [{dlo:.3f}, {dhi:.3f}]; {np.median(dyn):.3f} | "
                     f"{np.median([float(r['fit_seconds']) for r in g]):.1f} | "
                     + ", ".join(f"{x:.2f}" for x in r2) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    global OUT

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--pairs", nargs="+", default=list(PAIRS), choices=PAIRS)
    ap.add_argument("--methods", nargs="+", default=list(MAPPING_METHODS), choices=MAPPING_METHODS)
    ap.add_argument("--held-out", type=int, default=2000, help="held-out source samples assessed")
    ap.add_argument("--shard", default="0/1", help="k/n: run every n-th job starting at k")
    ap.add_argument("--aggregate", action="store_true", help="only aggregate the runs into tables and a figure")
    ap.add_argument("--options", default="{}", help="JSON of options for the learners' fit_mapping, e.g. "
                    "'{\"forward_loss\": \"huber\"}' (use with --out: the runs are keyed by pair, method and seed)")
    ap.add_argument("--out", default=str(OUT), help="results folder (default results/mapping)")
    ap.add_argument("--summary", nargs="+", metavar="DIR", help="print a table of the learned methods' runs in these "
                    "folders (min R², seeds with every R² ≥ 0.9, dynamics score), one row per pair, method, options")
    args = ap.parse_args()
    OUT = Path(args.out)
    if not isinstance(json.loads(args.options), dict):
        raise SystemExit(f"--options must be a JSON object; got {args.options!r}")
    if args.summary:
        print(summary(args.summary), end="")
    elif args.aggregate:
        aggregate(args)
    else:
        run(args)


if __name__ == "__main__":
    main()
