"""Figures of the benchmark (matplotlib, Agg): one per pair, and an aggregate one.

Per pair: one panel per (regime, learner), at most five curves a panel (the arms of the
regime), the seed-mean score against the *charged* target sample count with a 95 %
bootstrap band (``scipy.stats.bootstrap``), the evaluation cap drawn dashed. Aggregate:
per (regime, learner), the interquartile mean of the normalised score of each arm across
pairs with stratified-bootstrap intervals, and the probability of improvement over the
strongest baseline (``rliable``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gym_transfer.benchmark.metrics import aggregate, curves
from gym_transfer.benchmark.pairs import get_pair

__all__ = ["ARM_NAMES", "arm_label", "plot_pair", "plot_aggregate"]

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
_MAPPING_NAMES = {"paper": "paper's χ", "reference": "hand-coded χ"}
_LEARNER_NAMES = {"lspi": "LSPI / TrLSPI", "fqi": "FQI / TrFQI", "dqn": "DQN (SB3)"}
_STYLES = ["#444444", "#999999", "#1f77b4", "#d62728", "#2ca02c", "#9467bd"]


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


def plot_pair(rows: Sequence[dict[str, Any]], pair_id: str, path: str | os.PathLike[str]) -> Path:
    """The figure of one pair; returns the PNG path written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pair = get_pair(pair_id)
    mine = [r for r in rows if r["pair"] == pair_id]
    panels = sorted({(r["regime"], r["learner"]) for r in mine}, key=lambda k: (k[0] != "generative", k[1]))
    ncol = len(panels)
    fig, axes = plt.subplots(1, ncol, figsize=(4.6 * ncol, 4.2), squeeze=False, sharey=True)
    for ax, (regime, learner) in zip(axes[0], panels, strict=True):
        arms = sorted({r["arm"] for r in mine if (r["regime"], r["learner"]) == (regime, learner)},
                      key=lambda a: (":" in a, a))
        assert len(arms) <= 5, "at most five curves a panel"
        n_seeds = 0
        for k, arm in enumerate(arms):
            c = curves(mine, pair_id, regime, learner, arm)
            if c["score"].size == 0:
                continue
            n_seeds = max(n_seeds, c["seeds"].size)
            mean, lo, hi = _mean_band(c["score"])
            order = np.argsort(c["charged"], kind="stable")
            x = c["charged"][order]
            color = _STYLES[k % len(_STYLES)]
            if np.unique(x).size == 1 and x.size > 1:
                # every n is charged the same (χ's pool): the raw n cannot be placed on this
                # axis, so the points stand in a column at the pool size, without a line
                ax.errorbar(x, mean[order],
                            yerr=[mean[order] - lo[order], hi[order] - mean[order]], fmt="D", ms=4, color=color,
                            capsize=2, label=f"{arm_label(arm)}\n(n = {c['n'].min()}–{c['n'].max()}, all charged the pool)")
                continue
            style = "-" if ":" not in arm else "--" if arm.startswith("simulate") else "-."
            ax.plot(x, mean[order], style, marker="o", ms=3, color=color, label=arm_label(arm))
            ax.fill_between(x, lo[order], hi[order], color=color, alpha=0.15, lw=0)
        ax.axhline(pair.eval_cap, color="k", ls=":", lw=1)
        ax.text(ax.get_xlim()[1], pair.eval_cap, "evaluation cap ", ha="right", va="bottom", fontsize=8)
        ax.set_title(f"{regime} regime, {_LEARNER_NAMES.get(learner, learner)}\n({n_seeds} seeds, mean, 95 % CI)",
                     fontsize=10)
        ax.set_xlabel("target samples charged (incl. those that fit χ)")
        ax.set_ylim(0, pair.eval_cap * 1.08)
        ax.legend(fontsize=7, loc="center left", framealpha=0.8)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"{pair.score_name} (capped at {pair.eval_cap})")
    fig.suptitle(pair.name, fontsize=12)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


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
        arms = list(res["iqm"])
        for i, a in enumerate(arms):
            pt, lo, hi = res["iqm"][a]
            ax.errorbar(pt, i, xerr=[[pt - lo], [hi - pt]], fmt="o", color=_STYLES[i % len(_STYLES)], capsize=3)
        ax.set_yticks(range(len(arms)), [arm_label(a) for a in arms], fontsize=7)
        ax.set_xlim(0, 1)
        ax.set_xlabel("IQM of normalised score (score / cap), 95 % CI", fontsize=8)
        ax.set_title(f"{res['regime']}, {_LEARNER_NAMES.get(res['learner'], res['learner'])}\n"
                     f"{len(res['pairs'])} pairs × {res['n_seeds']} seeds", fontsize=10)
        ax.grid(alpha=0.3)
        ax = axes[1][j]
        tarms = list(res["poi"])
        for i, a in enumerate(tarms):
            pt, lo, hi = res["poi"][a]
            ax.errorbar(pt, i, xerr=[[pt - lo], [hi - pt]], fmt="o", color=_STYLES[(i + 2) % len(_STYLES)], capsize=3)
        ax.axvline(0.5, color="k", ls=":", lw=1)
        ax.set_yticks(range(len(tarms)), [arm_label(a) for a in tarms], fontsize=7)
        ax.set_xlim(0, 1)
        ax.set_xlabel(f"P(transfer > {arm_label(res.get('baseline') or '-')})", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("When does transfer help? Aggregate over pairs\n"
                 "(top: interquartile mean; bottom: probability of improvement; rliable)", fontsize=11)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out, results
