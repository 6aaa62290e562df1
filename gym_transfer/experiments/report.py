"""A sweep's report: summary CSV, the paper's Fig. 5 as PNG, and a markdown table.

The table puts the paper's numbers (Section 6, read from its text) beside ours, each of
ours a mean over seeds with a 95% bootstrap interval and the number of seeds behind it
(a warning heads the report when there are fewer than :data:`MIN_SEEDS`), then the verdict on each of the
paper's three conclusions (:mod:`~gym_transfer.experiments.verdicts`) and the training-set
diagnostics of every method.
"""

from __future__ import annotations

import csv
import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gym_transfer._io import atomic_write
from gym_transfer.experiments.records import read_rows
from gym_transfer.experiments.stats import bootstrap_ci
from gym_transfer.experiments.verdicts import PAPER_TRANSFER_METHODS, Verdict, conclusion_verdicts

__all__ = [
    "PAPER",
    "METHOD_LABELS",
    "MIN_SEEDS",
    "method_label",
    "seed_warning",
    "summarise",
    "plot_results",
    "paper_table",
    "verdict_table",
    "diagnostics_table",
    "write_report",
    "ReportFiles",
]

Rows = Sequence[Mapping[str, Any]]

#: The paper's figures (Section 6, text and Fig. 5): (quantity, n or None, transfer, random).
PAPER: tuple[tuple[str, str, int | None, str, str], ...] = (
    ("control steps", "control_steps", 2000, "~600", "~400"),
    ("control steps", "control_steps", 4000, "~800", ""),
    ("control steps", "control_steps", 9000, "", "~800"),
    ("control steps", "control_steps", 20000, "~1,300", "~1,300"),
    ("samples to reach 800 steps", "n_to_800", None, "4,000", "9,000"),
    ("LSPI iterations", "lspi_iterations", 5000, "7", "12"),
    ("LSPI iterations", "lspi_iterations", 20000, "14", "~21"),
    ("LSPI time to an acceptable policy", "lspi_time_s", 20000, "17 min", "22.5 min"),
    ("χ fit time", "chi_fit_time_s", None, "3.7 min", ""),
)
_PAPER_CURVE = {  # points the text states, drawn on the plot for comparison
    "transfer": ((2000, 600), (4000, 800), (20000, 1300)),
    "random": ((2000, 400), (9000, 800), (20000, 1300)),
}
_PAPER_ITERATIONS = {  # LSPI iterations the text states
    "transfer": ((5000, 7), (20000, 14)),
    "random": ((5000, 12), (20000, 21)),
}
_SUMMARY_METRICS = ("control_steps", "lspi_iterations", "lspi_time_s", "converged")


def _ok(rows: Rows) -> list[Mapping[str, Any]]:
    return [r for r in rows if not r.get("error")]


def _methods(rows: Rows) -> list[str]:
    """Methods of the rows: baselines first, each group in registry order."""
    from gym_transfer.experiments.methods import available_methods

    order = {m: i for i, m in enumerate(available_methods())}
    kinds = {r["method"]: r["kind"] for r in rows}
    return sorted(kinds, key=lambda m: (kinds[m] != "baseline", order.get(m, len(order)), m))


def _values(rows: Rows, method: str, n: int | None, metric: str) -> np.ndarray:
    return np.array([
        float(r.get(metric, math.nan)) for r in rows
        if r["method"] == method and (n is None or int(r["n_samples"]) == n)
    ], dtype=np.float64)


def summarise(rows: Rows, *, level: float = 0.95) -> list[dict[str, Any]]:
    """Per (method, n): runs, and mean with bootstrap interval of each key metric.

    Returns
    -------
    list of dict
        Keys ``method, kind, n_samples, n_runs, n_failed`` and, for each metric in
        control_steps / lspi_iterations / lspi_time_s / converged, ``<metric>``,
        ``<metric>_low``, ``<metric>_high``.
    """
    out = []
    ok = _ok(rows)
    for m in _methods(rows):
        kind = next(r["kind"] for r in rows if r["method"] == m)
        for n in sorted({int(r["n_samples"]) for r in rows if r["method"] == m}):
            rec: dict[str, Any] = {
                "method": m, "kind": kind, "n_samples": n,
                "n_runs": len(_values(ok, m, n, "control_steps")),
                "n_failed": sum(1 for r in rows if r["method"] == m and int(r["n_samples"]) == n and r.get("error")),
            }
            for metric in _SUMMARY_METRICS:
                ci = bootstrap_ci(_values(ok, m, n, metric), level=level)
                rec[metric], rec[f"{metric}_low"], rec[f"{metric}_high"] = ci.mean, ci.low, ci.high
            out.append(rec)
    return out


#: Human names of the registered methods, for figures and tables (ids stay in the CSV).
METHOD_LABELS: dict[str, str] = {
    "random-uniform": "Random, uniform states",
    "random-episodes": "Random, episodes",
    "trlspi-nearest": "TrLSPI, nearest",
    "trlspi-simulate": "TrLSPI, simulate",
    "trlspi-simulate-allactions": "TrLSPI, simulate, both actions",
    "trlspi-simulate-allactions-mix50": "TrLSPI, simulate, both actions + 50% random",
    "trlspi-nearest-unique-mix50": "TrLSPI, nearest, no repeats + 50% random",
    "trlspi-simulate-posterior-allactions": "TrLSPI, simulate from χ's posterior, both actions",
    "trlspi-gw-nearest": "TrLSPI, nearest, GW χ",
    "trlspi-gw-simulate": "TrLSPI, simulate, GW χ",
    "trlspi-dynamics-nearest": "TrLSPI, nearest, dynamics χ",
    "trlspi-dynamics-simulate": "TrLSPI, simulate, dynamics χ",
}

#: Fewer seeds than this and the report warns (:func:`seed_warning`). A nominal 95%
#: percentile-bootstrap interval of a mean covers less than 95% on few seeds: measured
#: (1,000 trials of :func:`~gym_transfer.experiments.stats.bootstrap_ci`, normal data)
#: 75% at 3 seeds, 85% at 5, 90% at 10, 94% at 20; bimodal data like Pole Swing-Up's
#: (≈3,000 steps or < 200) gave 76%, 94%, 91%, 94%.
MIN_SEEDS = 10

#: Measured coverage of a nominal 95% interval at a few seed counts (normal data, above).
_COVERAGE_95 = {3: 0.75, 5: 0.85, 10: 0.90, 20: 0.94}

#: Curves per panel of :func:`plot_results`, at most.
MAX_CURVES = 5


def method_label(method: str) -> str:
    """The human name of a method id (the id itself for a method without one)."""
    return METHOD_LABELS.get(method, method)


def _seeds_text(counts: Sequence[int]) -> str:
    lo, hi = min(counts), max(counts)
    return f"{hi} seed{'s' if hi != 1 else ''}" if lo == hi else f"{lo}–{hi} seeds"


def seed_warning(n_seeds: int, *, level: float = 0.95) -> str | None:
    """A warning for intervals from too few seeds, or None when there are enough.

    Parameters
    ----------
    n_seeds : int
        Seeds behind the intervals (the smallest count, if they differ).
    level : float

    Returns
    -------
    str or None
    """
    if n_seeds >= MIN_SEEDS:
        return None
    known = max((k for k in _COVERAGE_95 if k <= n_seeds), default=None)
    measured = (f" (about {_COVERAGE_95[known]:.0%} at {known} seeds for a 95% interval, measured)"
                if known is not None else "")
    return (
        f"Only {n_seeds} seed{'s' if n_seeds != 1 else ''}: a {level:.0%} bootstrap interval from fewer "
        f"than {MIN_SEEDS} seeds covers the true mean less often than {level:.0%}{measured}, and no "
        f"p-value below {_p_floor(n_seeds):.2g} can be supported. Treat the intervals and tests as "
        "indicative; rerun with more seeds (--seeds) for conclusions."
    )


def _p_floor(n_pairs: int) -> float:
    """The smallest two-sided p-value an exact paired (sign-flip) test can give on n pairs."""
    return min(1.0, 2.0 / 2.0 ** n_pairs) if n_pairs > 0 else 1.0


def _learner_of(methods: Sequence[str]) -> dict[str, str]:
    """The learner of each learned-mapping method among ``methods`` (:data:`.learned.LEARNED`)."""
    from gym_transfer.experiments.learned import LEARNED

    return {m: str(LEARNED[m][0].params["learner"]) for m in methods if m in LEARNED}


#: Column titles of :func:`plot_results` for the learned-mapping methods, by learner.
_LEARNER_TITLES = {
    "gromov-wasserstein": "TrLSPI through a Gromov–Wasserstein χ (beyond the paper)",
    "dynamics": "TrLSPI through a dynamics-consistent affine χ (beyond the paper)",
}


def _panel_groups(methods: Sequence[str], kinds: Mapping[str, str]) -> list[list[str]]:
    """Methods per column of :func:`plot_results`, at most :data:`MAX_CURVES` each.

    All methods in one column when they fit. Otherwise one column per family of transfer
    methods, in this order: the paper's own transfer modes; the learned-mapping methods of
    each learner (:data:`~gym_transfer.experiments.learned.LEARNED`), one learner per
    column; the variants (:data:`~gym_transfer.experiments.variants.VARIANTS`). A column
    shows every baseline beside its family when they fit, else the first baseline as the
    reference. The first column always holds every baseline.
    """
    if len(methods) <= MAX_CURVES:
        return [list(methods)]
    base = [m for m in methods if kinds[m] == "baseline"]
    if len(base) >= MAX_CURVES - 1:  # many baselines: plain chunks
        ms = list(methods)
        return [ms[i:i + MAX_CURVES] for i in range(0, len(ms), MAX_CURVES)]
    from gym_transfer.experiments.variants import VARIANTS

    learner = _learner_of(methods)
    transfer = [m for m in methods if kinds[m] != "baseline"]
    families = [[m for m in transfer if m not in VARIANTS and m not in learner]]
    families += [[m for m in transfer if learner.get(m) == name] for name in dict.fromkeys(learner.values())]
    families = [f for f in families if f]
    others = [m for m in transfer if not any(m in f for f in families)]
    groups: list[list[str]] = []
    for fam in [*families, others]:
        ref = base if not groups or len(base) + len(fam) <= MAX_CURVES else base[:1]
        step = MAX_CURVES - len(ref)
        groups += [ref + fam[i:i + step] for i in range(0, len(fam), step)]
    return groups or [base]


def _panel_title(group: Sequence[str], kinds: Mapping[str, str]) -> str:
    """What a column of :func:`plot_results` compares, named from the methods it holds."""
    from gym_transfer.experiments.variants import VARIANTS

    transfer = [m for m in group if kinds[m] != "baseline"]
    learners = set(_learner_of(transfer).values())
    if not transfer:
        return "random sampling"
    if len(learners) == 1 and len(_learner_of(transfer)) == len(transfer):
        return _LEARNER_TITLES.get(next(iter(learners)), "TrLSPI through a learned χ (beyond the paper)")
    if all(m in PAPER_TRANSFER_METHODS for m in transfer):
        return "the paper's comparison: random samples vs TrLSPI through its χ"
    if all(m in VARIANTS for m in transfer):
        return "the paper's TrLSPI with options beyond the paper (docs/variants.md)"
    return "random samples vs transfer"


def plot_results(
    rows: Rows, path: str | os.PathLike[str], *, title: str | None = None,
    max_control_steps: float | None = None, level: float = 0.95,
) -> Path:
    """The paper's Fig. 5 as small multiples, saved as PNG (matplotlib Agg).

    Top row: control steps (mean over seeds, log scale) against samples, with the episode
    cap drawn; bottom row: LSPI iterations. Each column holds at most
    :data:`MAX_CURVES` methods (see :func:`_panel_groups`); each method keeps its colour
    in every panel, baselines are dashed, the shaded band is the 95% bootstrap interval
    over seeds and the legend gives each method's number of seeds. The paper's stated
    points (Section 6) are drawn in the first column, in the colour of the method they
    correspond to (random sampling → uniform states, transfer → TrLSPI nearest), and only
    where the data's sample range reaches them.

    Parameters
    ----------
    rows : sequence of dict
        Sweep rows (``results.csv``).
    path : path-like
    title : str, optional
    max_control_steps : float, optional
        The evaluation's episode cap, drawn as a dotted line.
    level : float
        Interval level.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    summ = summarise(rows, level=level)
    methods = [m for m in _methods(rows) if any(s["method"] == m and s["n_runs"] > 0 for s in summ)]
    kinds = {r["method"]: r["kind"] for r in rows}
    groups = _panel_groups(methods, kinds) or [[]]
    palette = [plt.get_cmap("tab10")(i) for i in range(10)]
    colour = {m: palette[i % len(palette)] for i, m in enumerate(methods)}
    xs_all = [s["n_samples"] for s in summ if s["n_runs"] > 0]
    x_lo, x_hi = (min(xs_all), max(xs_all)) if xs_all else (0, 1)
    pad = 0.03 * max(x_hi - x_lo, 1)

    ncol = len(groups)
    if ncol == 1:  # control steps beside iterations, as in the paper
        fig, pair = plt.subplots(1, 2, figsize=(12, 6.2))
        axes = np.asarray(pair).reshape(2, 1)
    else:  # small multiples: one column per group, the two metrics one above the other
        fig, axes = plt.subplots(2, ncol, figsize=(6.2 * ncol, 8.4), squeeze=False, sharex=True)
    steps_all: list[float] = []
    iters_all: list[float] = []
    seed_counts: list[int] = []
    for col, group in enumerate(groups):
        handles: list[Any] = []
        for m in group:
            pts = [s for s in summ if s["method"] == m and s["n_runs"] > 0]
            x = np.array([p["n_samples"] for p in pts])
            style = "--" if kinds[m] == "baseline" else "-"
            seeds = [int(p["n_runs"]) for p in pts]
            seed_counts += seeds
            for row, metric in ((0, "control_steps"), (1, "lspi_iterations")):
                ax = axes[row, col]
                y = np.array([p[metric] for p in pts], dtype=float)
                lo = np.array([p[f"{metric}_low"] for p in pts], dtype=float)
                hi = np.array([p[f"{metric}_high"] for p in pts], dtype=float)
                (line,) = ax.plot(x, y, style, marker="o", ms=2.5, lw=1.4, color=colour[m],
                                  label=f"{method_label(m)} ({_seeds_text(seeds)})")
                ax.fill_between(x, lo, hi, color=colour[m], alpha=0.15, linewidth=0)
                (steps_all if row == 0 else iters_all).extend(v for v in np.r_[lo, hi] if np.isfinite(v))
                if row == 0:
                    handles.append(line)
        if col == 0:
            paper_colour = {
                # the paper's TrLSPI in its own method's colour; black when the sweep ran neither of its modes
                "transfer": colour.get("trlspi-nearest", next((colour[m] for m in group if m in PAPER_TRANSFER_METHODS),
                                                              "k")),
                "random": colour.get("random-uniform", next((colour[m] for m in group if kinds[m] == "baseline"), "k")),
            }
            # random first, so that the transfer star stays visible where both are stated (n = 20,000)
            for kind, marker, text, ms in (("random", "X", "random sampling", 13), ("transfer", "*", "TrLSPI", 11)):
                pts_c = [(n, v) for n, v in _PAPER_CURVE[kind] if x_lo - pad <= n <= x_hi + pad]
                pts_i = [(n, v) for n, v in _PAPER_ITERATIONS[kind] if x_lo - pad <= n <= x_hi + pad]
                for row, pts_p in ((0, pts_c), (1, pts_i)):
                    if pts_p:
                        px, py = zip(*pts_p, strict=True)
                        axes[row, 0].plot(px, py, linestyle="none", marker=marker, ms=ms, color=paper_colour[kind],
                                          markeredgecolor="k", markeredgewidth=0.8, zorder=5)
                        (steps_all if row == 0 else iters_all).extend(py)
                if pts_c or pts_i:
                    handles.append(Line2D([], [], linestyle="none", marker=marker, ms=10, color=paper_colour[kind],
                                          markeredgecolor="k", markeredgewidth=0.8, label=f"paper (Section 6, Fig. 5): {text}"))
        if ncol == 1:
            fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9, frameon=False)
        else:
            axes[1, col].legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1,
                                fontsize=9, frameon=False)
    # shared y ranges matched to the data (and the cap)
    top = max([*steps_all, *([max_control_steps] if max_control_steps else [])], default=10.0)
    bottom = min([v for v in steps_all if v > 0], default=1.0)
    it_top = max(iters_all, default=1.0)
    letters = "abcdefghijklmnopqrstuvwxyz"
    for col in range(ncol):
        ax = axes[0, col]
        ax.set_yscale("log")
        ax.set_ylim(max(bottom / 1.5, 0.5), top * 1.6)
        if max_control_steps:
            ax.axhline(max_control_steps, color="0.35", linestyle=":", linewidth=1.2)
            ax.text(x_lo, max_control_steps * 1.08, f"episode cap: {max_control_steps:,.0f} steps",
                    fontsize=8.5, color="0.3", va="bottom")
        ax.set_ylabel("control steps (mean over seeds, log scale)")
        axes[1, col].set_ylim(0, it_top * 1.08)
        axes[1, col].set_ylabel("LSPI iterations (mean over seeds)")
        for row in (0, 1) if ncol == 1 else (1,):
            axes[row, col].set_xlabel("samples n")
            axes[row, col].set_xlim(x_lo - pad, x_hi + pad)
        for row in range(2):
            axes[row, col].grid(alpha=0.3, which="major")
            axes[row, col].set_title(f"({letters[row * ncol + col]})", loc="left", fontweight="bold")
    if ncol > 1:
        for col, group in enumerate(groups):
            axes[0, col].set_title(_panel_title(group, kinds), loc="center", fontsize=10)
    n_min = min(seed_counts, default=0)
    sub = f"mean over seeds, shaded: {level:.0%} bootstrap interval over seeds"
    warn = seed_warning(n_min, level=level) if seed_counts else None
    if warn:
        sub += f"\nonly {n_min} seed{'s' if n_min != 1 else ''}: too few for the bands to mean much"
    fig.suptitle((title or "Pole Swing-Up: LSPI on random vs transferred samples") + f"\n{sub}", fontsize=11)
    n_legend_rows = math.ceil(len(handles) / 3) if ncol == 1 else 0
    fig.tight_layout(rect=(0, 0.035 * n_legend_rows + 0.01, 1, 1))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _fmt(v: float, unit: str = "") -> str:
    if not math.isfinite(v):
        return "–"
    if unit == "min":
        return f"{v / 60:.2f} min" if v >= 6 else f"{v:.2f} s"
    return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"


def _cell(rows: Rows, method: str, n: int | None, metric: str) -> str:
    unit = "min" if metric.endswith("_s") else ""
    ci = bootstrap_ci(_values(rows, method, n, metric))
    return _ci_text(ci, unit)


def _ci_text(ci: Any, unit: str = "") -> str:
    """``mean [low, high] (k)``: the interval with the number of seeds behind it."""
    if ci.n == 0:
        return "–"
    return f"{_fmt(ci.mean, unit)} [{_fmt(ci.low, unit)}, {_fmt(ci.high, unit)}] ({ci.n})"


def _nearest(ns: Sequence[int], n: int) -> int | None:
    """The grid's sample count nearest ``n``, if within 25% of it."""
    if not ns:
        return None
    g = min(ns, key=lambda g: (abs(g - n), g))
    return g if abs(g - n) <= 0.25 * n else None


def _n_to_reach(rows: Rows, method: str, steps: float) -> str:
    """Smallest n whose mean control steps (over seeds) reach ``steps``."""
    ns = sorted({int(r["n_samples"]) for r in rows if r["method"] == method})
    for n in ns:
        v = _values(rows, method, n, "control_steps")
        if v.size and np.mean(v) >= steps:
            return f"{n:,}"
    return f"not reached (≤ {ns[-1]:,})" if ns else "–"


def paper_table(rows: Rows) -> str:
    """Markdown: the paper's numbers beside ours, per method, mean [95% bootstrap interval].

    A quantity the paper states at n is shown at the grid's nearest n (named when not
    equal)."""
    ok = _ok(rows)
    methods = _methods(rows)
    ns = sorted({int(r["n_samples"]) for r in ok})
    head = "| quantity | paper: transfer | paper: random | " + " | ".join(f"ours: {method_label(m)}" for m in methods) + " |"
    lines = [head, "|" + "---|" * (3 + len(methods))]
    for label, metric, n, p_tr, p_rand in PAPER:
        if metric == "n_to_800":
            cells = [_n_to_reach(ok, m, 800.0) for m in methods]
            name = label
        elif metric == "chi_fit_time_s":
            cells = []
            for m in methods:
                # one χ per seed: average over seeds, not over runs
                per_seed = {int(r["seed"]): float(r[metric]) for r in ok if r["method"] == m}
                vals = np.array([v for v in per_seed.values() if math.isfinite(v)])
                ci = bootstrap_ci(vals)
                cells.append(_ci_text(ci, "min"))
            name = label + " (per seed)"
        else:
            assert n is not None
            g = _nearest(ns, n)
            cells = [_cell(ok, m, g, metric) if g is not None else "not in grid" for m in methods]
            name = f"{label} at n = {n:,}" + ("" if g == n or g is None else f" (ours at {g:,})")
        lines.append(f"| {name} | {p_tr or '–'} | {p_rand or '–'} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "Ours: mean over seeds [95% percentile-bootstrap interval] (number of seeds); on few seeds such an "
        "interval is too narrow (measured coverage of a nominal 95%: 85% at 5 seeds, 90% at 10, 94% at 20). "
        "The paper's numbers are from its "
        "text (Section 6); its times are on a 2.8 GHz Core i7. Failed runs are excluded "
        f"({sum(1 for r in rows if r.get('error'))} of {len(rows)})."
    )
    return "\n".join(lines)


def verdict_table(verdicts: Sequence[Verdict]) -> str:
    """Markdown: one verdict per conclusion, then each transfer method's test."""
    lines = ["| conclusion | claim | verdict | test |", "|---|---|---|---|"]
    for v in verdicts:
        lines.append(f"| {v.conclusion} | {v.claim} | **{v.verdict}** | {v.test} |")
    lines += ["", "| conclusion | method | transfer − baseline: mean [95% CI] | p (two-sided) | seeds | status | note |",
              "|---|---|---|---|---|---|---|"]
    for v in verdicts:
        for mv in v.methods:
            t = mv.test
            unit = " s" if mv.metric.endswith("_s") else ""
            est = "–" if t.n_pairs == 0 else f"{t.mean:+.3g}{unit} [{t.low:+.3g}, {t.high:+.3g}]"
            lines.append(f"| {v.conclusion} | {method_label(mv.method)} | {est} | {_p_text(t.p_value, t.n_pairs)} "
                         f"| {t.n_pairs} | {mv.status} | {mv.note} |")
    lines += ["", "p: the paired bootstrap's two-sided p-value, but never below 2/2^k for k seeds, the smallest "
              "an exact paired (sign-flip) test on k seeds can give; \"(floor)\" marks a bootstrap p-value that "
              "was smaller and was raised to it."]
    return "\n".join(lines)


def _p_text(p: float, n_pairs: int) -> str:
    """A p-value that does not claim more than ``n_pairs`` seeds can show."""
    if not math.isfinite(p):
        return "–"
    floor = _p_floor(n_pairs)
    if p < floor:
        return f"{floor:.2g} (floor)"
    return f"{p:.3g}"


_DIAG = (
    ("diag_distinct_fraction", "distinct samples (fraction)"),
    ("diag_action_share_min", "least-used action share"),
    ("diag_box_spread_mean", "state spread / uniform box (mean over dims)"),
    ("diag_box_spread_min", "state spread (min over dims)"),
    ("diag_pool_share", "share of χ's target pool used (exact members)"),
    ("diag_chi_std_mean", "χ predictive std (mean)"),
    ("converged", "LSPI converged (fraction)"),
)


def diagnostics_table(rows: Rows) -> str:
    """Markdown: each method's training-set diagnostics, mean over all its runs."""
    ok = _ok(rows)
    methods = _methods(rows)
    lines = ["| diagnostic | " + " | ".join(method_label(m) for m in methods) + " |", "|" + "---|" * (1 + len(methods))]
    for col, label in _DIAG:
        cells = []
        for m in methods:
            v = _values(ok, m, None, col)
            v = v[np.isfinite(v)]
            cells.append(f"{v.mean():.3g}" if v.size else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


@dataclass(frozen=True)
class ReportFiles:
    """Paths written by :func:`write_report`."""

    summary_csv: Path
    plot_png: Path
    table_md: Path
    markdown: str


def write_report(
    out_dir: str | os.PathLike[str], rows: Rows | None = None, *,
    fixed_n_window: tuple[int, int] = (1000, 10000), command: str | None = None,
    max_control_steps: float | None = None,
) -> ReportFiles:
    """Write ``summary.csv``, ``fig5.png`` and ``table.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path-like
        A sweep directory (its ``results.csv`` is read when ``rows`` is None).
    rows : sequence of dict, optional
    fixed_n_window : (int, int)
        Conclusion 1's sample-count window (``SweepConfig.fixed_n_window``).
    command : str, optional
        The command that produced the sweep, quoted in the table.
    max_control_steps : float, optional
        The episode cap drawn on the figure; by default the one of ``out_dir``'s
        ``config.json`` (none drawn without it).

    Returns
    -------
    ReportFiles
        With the markdown text.
    """
    out = Path(out_dir)
    if rows is None:
        rows = read_rows(out / "results.csv")
    if not rows:
        raise ValueError(f"No rows to report in {out}.")
    summ = summarise(rows)
    summary_path = out / "summary.csv"
    with atomic_write(summary_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(summ[0]))
        writer.writeheader()
        writer.writerows(summ)
    if max_control_steps is None:
        max_control_steps = _config_cap(out)
    plot_path = plot_results(rows, out / "fig5.png", max_control_steps=max_control_steps)
    seeds = sorted({int(r["seed"]) for r in rows})
    ok_seeds = [s["n_runs"] for s in summ if s["n_runs"] > 0]
    warn = seed_warning(min(ok_seeds)) if ok_seeds else None
    if warn:
        warnings.warn(warn, UserWarning, stacklevel=2)
    verdicts = conclusion_verdicts(rows, fixed_n_window=fixed_n_window)
    parts = ["# Reproduction of Bou Ammar et al., Section 6 (MountainCar → PoleSwingUp)", ""]
    if command:
        parts += [f"Command: `{command}`", ""]
    if warn:
        parts += [f"> **Warning.** {warn}", ""]
    parts += [
        f"{len(rows)} runs, {len(seeds)} seeds, methods: "
        + ", ".join(f"{method_label(m)} (`{m}`)" for m in _methods(rows)) + ".", "",
        "## The paper's numbers beside ours", "", paper_table(rows), "",
        "## The paper's conclusions", "", verdict_table(verdicts), "",
        "## Training-set diagnostics (mean over all runs of a method)", "", diagnostics_table(rows), "",
        f"![Fig. 5 reproduced]({plot_path.name})", "",
    ]
    markdown = "\n".join(parts)
    table_path = out / "table.md"
    with atomic_write(table_path, "w") as fh:
        fh.write(markdown)
    return ReportFiles(summary_path, plot_path, table_path, markdown)


def _config_cap(out: Path) -> float | None:
    """``max_control_steps`` of a sweep directory's ``config.json``, if there is one."""
    path = out / "config.json"
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))["config"]
        return float(cfg["max_control_steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
