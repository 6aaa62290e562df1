"""A sweep's report: summary CSV, the paper's Fig. 5 as PNG, and a markdown table.

The table puts the paper's numbers (Section 6, read from its text) beside ours, each of
ours a mean over seeds with a 95% bootstrap interval, then the verdict on each of the
paper's three conclusions (:mod:`~gym_transfer.experiments.verdicts`) and the training-set
diagnostics of every method.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gym_transfer.experiments.records import read_rows
from gym_transfer.experiments.stats import bootstrap_ci
from gym_transfer.experiments.verdicts import Verdict, conclusion_verdicts

__all__ = [
    "PAPER",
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


def plot_results(rows: Rows, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """The paper's Fig. 5: control steps against samples, one line per method with its 95%
    bootstrap band, beside LSPI iterations against samples; the paper's stated points are
    drawn as markers. Saved as PNG (matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    summ = summarise(rows)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.2))
    for ax, metric, label in (
        (axes[0], "control_steps", "control steps (mean over seeds)"),
        (axes[1], "lspi_iterations", "LSPI iterations"),
    ):
        for m in _methods(rows):
            pts = [s for s in summ if s["method"] == m and s["n_runs"] > 0]
            if not pts:
                continue
            x = np.array([p["n_samples"] for p in pts])
            y = np.array([p[metric] for p in pts])
            style = "-" if pts[0]["kind"] == "transfer" else "--"
            (line,) = ax.plot(x, y, style, marker="o", ms=3, label=m)
            ax.fill_between(x, [p[f"{metric}_low"] for p in pts], [p[f"{metric}_high"] for p in pts],
                            color=line.get_color(), alpha=0.2, linewidth=0)
        ax.set_xlabel("samples")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for kind, marker in (("transfer", "*"), ("random", "x")):
        xs, ys = zip(*_PAPER_CURVE[kind], strict=True)
        axes[0].plot(xs, ys, linestyle="none", marker=marker, ms=10, color="k", label=f"paper: {kind}")
    # one legend for both panels, below them, so it never hides a curve
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(5, len(labels)), fontsize=8, frameon=False)
    fig.suptitle(title or "Pole Swing-Up: LSPI on random vs transferred samples (95% bootstrap bands over seeds)")
    fig.tight_layout(rect=(0, 0.06 + 0.04 * ((len(labels) - 1) // 5), 1, 1))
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
    if ci.n == 0:
        return "–"
    return f"{_fmt(ci.mean, unit)} [{_fmt(ci.low, unit)}, {_fmt(ci.high, unit)}]"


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
    head = "| quantity | paper: transfer | paper: random | " + " | ".join(f"ours: {m}" for m in methods) + " |"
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
                cells.append("–" if ci.n == 0 else f"{_fmt(ci.mean, 'min')} [{_fmt(ci.low, 'min')}, {_fmt(ci.high, 'min')}]")
            name = label + " (per seed)"
        else:
            assert n is not None
            g = _nearest(ns, n)
            cells = [_cell(ok, m, g, metric) if g is not None else "not in grid" for m in methods]
            name = f"{label} at n = {n:,}" + ("" if g == n or g is None else f" (ours at {g:,})")
        lines.append(f"| {name} | {p_tr or '–'} | {p_rand or '–'} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "Ours: mean over seeds [95% percentile-bootstrap interval]. The paper's numbers are from its "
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
            p = "–" if not math.isfinite(t.p_value) else ("< 1e-3" if t.p_value < 1e-3 else f"{t.p_value:.3g}")
            lines.append(f"| {v.conclusion} | {mv.method} | {est} | {p} | {t.n_pairs} | {mv.status} | {mv.note} |")
    return "\n".join(lines)


_DIAG = (
    ("diag_distinct_frac", "distinct samples (fraction)"),
    ("diag_action_share_min", "least-used action share"),
    ("diag_state_spread_mean", "state spread / uniform box (mean over dims)"),
    ("diag_state_spread_min", "state spread (min over dims)"),
    ("diag_pool_coverage", "share of χ's target pool used (exact members)"),
    ("diag_chi_std_mean", "χ predictive std (mean)"),
    ("converged", "LSPI converged (fraction)"),
)


def diagnostics_table(rows: Rows) -> str:
    """Markdown: each method's training-set diagnostics, mean over all its runs."""
    ok = _ok(rows)
    methods = _methods(rows)
    lines = ["| diagnostic | " + " | ".join(methods) + " |", "|" + "---|" * (1 + len(methods))]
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
    tmp = summary_path.with_name(summary_path.name + ".tmp")
    with tmp.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(summ[0]))
        writer.writeheader()
        writer.writerows(summ)
    os.replace(tmp, summary_path)
    plot_path = plot_results(rows, out / "fig5.png")
    seeds = sorted({int(r["seed"]) for r in rows})
    verdicts = conclusion_verdicts(rows, fixed_n_window=fixed_n_window)
    parts = ["# Reproduction of Bou Ammar et al., Section 6 (MountainCar → PoleSwingUp)", ""]
    if command:
        parts += [f"Command: `{command}`", ""]
    parts += [
        f"{len(rows)} runs, {len(seeds)} seeds, methods: {', '.join(_methods(rows))}.", "",
        "## The paper's numbers beside ours", "", paper_table(rows), "",
        "## The paper's conclusions", "", verdict_table(verdicts), "",
        "## Training-set diagnostics (mean over all runs of a method)", "", diagnostics_table(rows), "",
        f"![Fig. 5 reproduced]({plot_path.name})", "",
    ]
    markdown = "\n".join(parts)
    table_path = out / "table.md"
    tmp = table_path.with_name(table_path.name + ".tmp")
    tmp.write_text(markdown)
    os.replace(tmp, table_path)
    return ReportFiles(summary_path, plot_path, table_path, markdown)
