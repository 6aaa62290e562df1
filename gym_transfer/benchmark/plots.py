"""Figures of the benchmark (matplotlib, Agg): one per pair, and an aggregate one.

Per pair: one panel per (regime, learner), at most five curves a panel (the arms of the
regime), the seed-mean score against the *charged* target sample count with a 95 %
bootstrap band (``scipy.stats.bootstrap``), the evaluation cap drawn dashed. Aggregate:
per (regime, learner), the interquartile mean of the normalised score of each arm across
pairs with stratified-bootstrap intervals, and the probability of improvement over the
strongest baseline (``rliable``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gym_transfer.benchmark.metrics import aggregate, curves
from gym_transfer.benchmark.pairs import get_pair

__all__ = ["ARM_NAMES", "ARM_STYLES", "arm_label", "arm_style", "plot_pair", "plot_aggregate"]

#: Human names of the arms.
ARM_NAMES = {
    "uniform": "random, uniform states",
    "random-episodes": "random-policy episodes",
    "eps-greedy": "ε-greedy episodes",
    "simulate": "χ-mapped π*_s, simulated",
    "nearest": "χ-mapped π*_s, nearest real",
    "guided": "χ-guided episodes",
    "online": "plain DQN (empty buffer)",
    "prefill": "χ-mapped π*_s prefilled into DQN's buffer",
}
_MAPPING_NAMES = {"paper": "paper's χ", "reference": "hand-coded χ", "dynamics": "dynamics-learned χ"}
_LEARNER_NAMES = {"lspi": "LSPI / TrLSPI", "fqi": "FQI / TrFQI", "dqn": "DQN (SB3)"}
#: One colour and marker per arm, the same in every panel and figure (baselines dark,
#: transfer arms coloured; the paper's χ squares, the hand-coded χ circles, the
#: dynamics-learned χ diamonds).
ARM_STYLES: dict[str, tuple[str, str]] = {
    "uniform": ("#222222", "o"),
    "random-episodes": ("#666666", "v"),
    "eps-greedy": ("#8c564b", "^"),
    "simulate:paper": ("#ff7f0e", "s"),
    "simulate:reference": ("#d62728", "o"),
    "nearest:paper": ("#17becf", "s"),
    "nearest:reference": ("#1f77b4", "o"),
    "guided:reference": ("#2ca02c", "o"),
    "simulate:dynamics": ("#bcbd22", "D"),
    "nearest:dynamics": ("#9edae5", "D"),
    "guided:dynamics": ("#98df8a", "D"),
    "online": ("#222222", "o"),
    "prefill:paper": ("#e377c2", "s"),
    "prefill:reference": ("#9467bd", "o"),
    "prefill:dynamics": ("#8c6d31", "D"),
}
_SPARE = ["#7f7f7f", "#aec7e8", "#c49c94", "#f7b6d2"]


def arm_style(arm: str) -> tuple[str, str]:
    """``(colour, marker)`` of an arm: fixed for the known arms, and for any other arm a
    spare colour chosen by its name (so it, too, is the same in every panel)."""
    if arm in ARM_STYLES:
        return ARM_STYLES[arm]
    return _SPARE[sum(arm.encode("utf-8")) % len(_SPARE)], "D"


def arm_label(arm: str) -> str:
    """``"nearest:paper"`` → ``"χ-mapped π*_s, nearest real (paper's χ)"``."""
    if ":" not in arm:
        return ARM_NAMES.get(arm, arm)
    how, m = arm.split(":")
    return f"{ARM_NAMES.get(how, how)} ({_MAPPING_NAMES.get(m, m)})"


def _mean_band(score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from scipy.stats import bootstrap

    mean = np.nanmean(score, axis=0)
    lo, hi = np.full_like(mean, np.nan), np.full_like(mean, np.nan)
    for j in range(score.shape[1]):
        v = score[:, j][~np.isnan(score[:, j])]
        if v.size >= 3 and np.ptp(v) > 0:
            res = bootstrap((v,), np.mean, n_resamples=2000, method="percentile", rng=np.random.default_rng(j))
            lo[j], hi[j] = res.confidence_interval.low, res.confidence_interval.high
        elif v.size:
            lo[j] = hi[j] = v.mean()
    return mean, lo, hi


def _arm_order(arm: str) -> tuple[int, int, str]:
    known = list(ARM_STYLES)
    return (":" in arm, known.index(arm) if arm in known else len(known), arm)


def _pack_arms(arms: list[str], most: int = 5) -> list[list[str]]:
    """Split one (regime, learner)'s arms (baselines first, as :func:`_arm_order` sorts)
    into panels of at most ``most`` curves: every panel repeats the baselines, and the
    transfer arms of one χ stay together, packed in order."""
    base = [a for a in arms if ":" not in a]
    by_chi: dict[str, list[str]] = {}
    for a in arms:
        if ":" in a:
            by_chi.setdefault(a.split(":")[1], []).append(a)
    if len(arms) <= most or not by_chi:
        return [arms]
    packs: list[list[str]] = []
    for group in by_chi.values():
        if packs and len(base) + len(packs[-1]) + len(group) <= most:
            packs[-1].extend(group)
        else:
            packs.append(list(group))
    return [base + p for p in packs]


def plot_pair(rows: Sequence[dict[str, Any]], pair_id: str, path: str | os.PathLike[str]) -> Path:
    """The figure of one pair; returns the PNG path written.

    One panel per (regime, learner), at most five curves a panel, the seed-mean score
    against the charged target samples with a 95 % bootstrap band. An arm charged the same
    for every n ("nearest": χ's pool) is one point at that charge: its score averaged over
    the grid, with the 95 % interval over seeds (bar) and the range of its per-n means
    (thin line). One legend for the figure, below the panels, so no curve is hidden.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pair = get_pair(pair_id)
    mine = [r for r in rows if r["pair"] == pair_id]
    groups = sorted({(r["regime"], r["learner"]) for r in mine}, key=lambda k: (k[0] != "generative", k[1]))
    # one row of panels per (regime, learner); a row holds several panels where its arms
    # are more than five curves: the baselines in each, the transfer arms packed by χ
    layout = [[(regime, learner, arms) for arms in _pack_arms(
        sorted({r["arm"] for r in mine if (r["regime"], r["learner"]) == (regime, learner)}, key=_arm_order))]
        for regime, learner in groups]
    packed = any(len(row) > 1 for row in layout)
    if not packed:  # the groups side by side, as one row
        layout = [[row[0] for row in layout]]
    nrow, ncol = len(layout), max(len(row) for row in layout)
    fig, axes = plt.subplots(nrow, ncol, figsize=(max(7.5, 5.0 * ncol), 6.0 + 4.0 * (nrow - 1)), squeeze=False,
                             sharey=True)
    panels = [(axes[i][j], spec) for i, row in enumerate(layout) for j, spec in enumerate(row)]
    for i, row in enumerate(layout):
        for j in range(len(row), ncol):
            axes[i][j].set_visible(False)
    handles: dict[str, Any] = {}
    pool_note = ""
    thin: set[str] = set()
    x_max = 0.0
    for ax, (regime, learner, arms) in panels:
        assert len(arms) <= 5, "at most five curves a panel"
        n_seeds: set[int] = set()
        columns = [a for a in arms if np.unique(curves(mine, pair_id, regime, learner, a)["charged"]).size == 1]
        for arm in arms:
            c = curves(mine, pair_id, regime, learner, arm)
            if c["score"].size == 0:
                continue
            # a partly run grid: only the counts that every seed of the arm has are drawn
            per_count = np.sum(~np.isnan(c["score"]), axis=0)
            full = per_count == per_count.max()
            if not full.all():
                thin.add(f"{regime}, {_LEARNER_NAMES.get(learner, learner)}: {int((~full).sum())} of {full.size}")
                c = {"n": c["n"][full], "charged": c["charged"][full], "seeds": c["seeds"],
                     "score": c["score"][:, full]}
            n_seeds.add(int(per_count.max()))
            color, marker = arm_style(arm)
            order = np.argsort(c["charged"], kind="stable")
            x = c["charged"][order]
            x_max = max(x_max, float(np.nanmax(x)))
            if arm in columns and x.size > 1:
                # every n is charged the same (χ's pool): one point at that charge
                per_seed = np.nanmean(c["score"], axis=1)[:, None]
                m, lo, hi = _mean_band(per_seed)
                per_n = np.nanmean(c["score"], axis=0)
                dx = (columns.index(arm) - (len(columns) - 1) / 2) * 0.03 * max(x_max, float(x[0]))
                xx = float(x[0]) + dx
                ax.vlines(xx, np.nanmin(per_n), np.nanmax(per_n), color=color, lw=0.8, alpha=0.6)
                h = ax.errorbar([xx], m, yerr=[m - lo, hi - m], fmt=marker, ms=6, color=color, capsize=3, lw=2)
                handles.setdefault(arm, (h, f"{arm_label(arm)} ¹"))
                pool_note = (f"¹ every n draws from χ's pool of {int(x[0]):,} target samples, so every n is charged "
                             f"{int(x[0]):,}: one point, the mean over the arm's sample counts "
                             "(bar: 95 % CI over seeds; thin line: range of the per-n means)")
                continue
            mean, lo, hi = _mean_band(c["score"])
            style = "-" if ":" not in arm else "--"
            (h,) = ax.plot(x, mean[order], style, marker=marker, ms=4, color=color, lw=1.6)
            ax.fill_between(x, lo[order], hi[order], color=color, alpha=0.15, lw=0)
            handles.setdefault(arm, (h, arm_label(arm)))
        ax.axhline(pair.eval_cap, color="k", ls=":", lw=1)
        seeds_txt = "/".join(str(k) for k in sorted(n_seeds)) or "0"
        chis = sorted({a.split(":")[1] for a in arms if ":" in a},
                      key=lambda m: (list(_MAPPING_NAMES).index(m) if m in _MAPPING_NAMES else len(_MAPPING_NAMES), m))
        chi_txt = f", {' / '.join(_MAPPING_NAMES.get(m, m) for m in chis)}" if packed else ""
        ax.set_title(f"{regime} regime, {_LEARNER_NAMES.get(learner, learner)}{chi_txt}\n"
                     f"({seeds_txt} seeds; seed mean, 95 % CI)", fontsize=10)
        ax.set_xlabel("target samples charged (incl. those that fit χ)")
        ax.set_ylim(0, pair.eval_cap * 1.1)
        ax.grid(alpha=0.3)
    for ax, _ in panels:
        ax.set_xlim(0, x_max * 1.05 if x_max > 0 else 1)
        ax.text(0.99, pair.eval_cap / (pair.eval_cap * 1.1), "evaluation cap", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8)
    better = "lower is better" if pair.goal_task else "higher is better"
    for i in range(nrow):
        axes[i][0].set_ylabel(f"{pair.score_name} (capped at {pair.eval_cap:,}; {better})")
    arms_all = sorted(handles, key=_arm_order)
    if thin:
        pool_note = (pool_note + "; " if pool_note else "") + (
            "not drawn: sample counts run for fewer seeds than the rest (" + "; ".join(sorted(thin)) + ")")
    note_lines: list[str] = []
    if pool_note:
        import textwrap

        note_lines = textwrap.wrap(pool_note, 150 if ncol > 1 else 110)
        fig.text(0.5, 0.005, "\n".join(note_lines), ha="center", va="bottom", fontsize=7, color="#333333")
    note_h = 0.022 * len(note_lines) * (6.0 / fig.get_figheight())
    fig.legend([handles[a][0] for a in arms_all], [handles[a][1] for a in arms_all], loc="lower center",
               bbox_to_anchor=(0.5, note_h + 0.01), ncol=1 if ncol == 1 else 2, fontsize=8, frameon=False)
    fig.suptitle(pair.name, fontsize=12)
    n_rows = math.ceil(len(arms_all) / (1 if ncol == 1 else 2))
    fig.tight_layout(rect=(0, (0.04 + 0.033 * n_rows) * (6.0 / fig.get_figheight()) + note_h, 1, 1))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _agg_label(arm: str, res: dict[str, Any], n_pairs: int) -> str:
    """The arm's name, with its own pair count where it covers fewer pairs than the panel."""
    k = len(res.get("arm_pairs", {}).get(arm, res["pairs"]))
    return arm_label(arm) if k == n_pairs else f"{arm_label(arm)}\n({k} of {n_pairs} pairs)"


def plot_aggregate(rows: Sequence[dict[str, Any]], path: str | os.PathLike[str]) -> tuple[Path, list[dict[str, Any]]]:
    """The aggregate figure across pairs; returns the path and the numbers plotted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({(r["regime"], r["learner"]) for r in rows}, key=lambda k: (k[0] != "generative", k[1]))
    results = []
    for regime, learner in groups:
        pairs = sorted({r["pair"] for r in rows if (r["regime"], r["learner"]) == (regime, learner)})
        agg = aggregate(rows, regime, learner, pairs)
        results.append({"regime": regime, "learner": learner, **agg})
    fig, axes = plt.subplots(2, len(groups), figsize=(max(8.0, 5.5 * len(groups)), 7.0), squeeze=False)
    for j, res in enumerate(results):
        ax = axes[0][j]
        arms = sorted(res["iqm"], key=_arm_order, reverse=True)  # baselines at the top
        for i, a in enumerate(arms):
            pt, lo, hi = res["iqm"][a]
            color, marker = arm_style(a)
            ax.errorbar(pt, i, xerr=[[pt - lo], [hi - pt]], fmt=marker, color=color, capsize=3, ms=6)
        n_pairs = len(res["pairs"])
        ax.set_yticks(range(len(arms)), [_agg_label(a, res, n_pairs) for a in arms], fontsize=7)
        ax.set_xlim(0, 1)
        ax.set_xlabel("IQM of normalised score (score / cap)\nover each arm's raw grid, 95 % CI", fontsize=8)
        ax.set_title(f"{res['regime']}, {_LEARNER_NAMES.get(res['learner'], res['learner'])}\n"
                     f"{len(res['pairs'])} pair{'s' if len(res['pairs']) != 1 else ''} × {res['n_seeds']} seeds", fontsize=10)
        ax.grid(alpha=0.3)
        ax = axes[1][j]
        tarms = sorted(res["poi"], key=_arm_order, reverse=True)
        for i, a in enumerate(tarms):
            pt, lo, hi = res["poi"][a]
            color, marker = arm_style(a)
            ax.errorbar(pt, i, xerr=[[pt - lo], [hi - pt]], fmt=marker, color=color, capsize=3, ms=6)
        ax.axvline(0.5, color="k", ls=":", lw=1)
        ax.set_yticks(range(len(tarms)), [_agg_label(a, res, n_pairs) for a in tarms], fontsize=7)
        ax.set_xlim(0, 1)
        ax.set_xlabel(f"P(transfer > {arm_label(res.get('baseline') or '-')})\nat equal charged samples", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("When does transfer help? Aggregate over pairs\n"
                 "(top: interquartile mean; bottom: probability of improvement; rliable)", fontsize=11)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out, results
