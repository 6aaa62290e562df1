"""Write what a benchmark found: figures, a metrics CSV and the "when transfer helps" table."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gym_transfer._io import atomic_write
from gym_transfer.benchmark.metrics import verdict_table
from gym_transfer.benchmark.pairs import get_pair
from gym_transfer.benchmark.plots import arm_label, plot_aggregate, plot_pair

__all__ = ["write_report", "verdict_markdown", "summary_markdown"]

_METRIC_COLUMNS = (
    "pair", "regime", "learner", "arm", "baseline", "n_seeds", "n_compared", "compared_n", "jumpstart", "asymptotic",
    "total_reward", "total_reward_low", "total_reward_high", "transfer_ratio", "time_to_threshold",
    "baseline_time_to_threshold", "charged_min", "charged_max", "verdict",
)


def _fmt(v: Any, digits: int = 0) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{v:,.{digits}f}" if isinstance(v, float) else str(v)


def verdict_markdown(table: Sequence[dict[str, Any]]) -> str:
    """The "when transfer helps" table: pair × regime × learner × arm → verdict with the
    paired interval of the total-reward gap against the strongest baseline."""
    lines = [
        "| pair | regime | learner | transfer arm | vs. baseline | seeds | total-reward gap [95 % CI] "
        "| jumpstart | asymptotic | transfer ratio | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in table:
        if m.get("n_seeds", 0) == 0:
            lines.append(f"| {get_pair(m['pair']).name} | {m['regime']} | {m['learner']} | {arm_label(m['arm'])} "
                         f"| {arm_label(m.get('baseline') or '-')} | 0 | – | – | – | – | not measured |")
            continue
        gap = f"{_fmt(m['total_reward'])} [{_fmt(m['total_reward_low'])}, {_fmt(m['total_reward_high'])}]"
        lines.append(
            f"| {get_pair(m['pair']).name} | {m['regime']} | {m['learner']} | {arm_label(m['arm'])} "
            f"| {arm_label(m['baseline'])} | {m['n_seeds']} | {gap} | {_fmt(m['jumpstart'])} "
            f"| {_fmt(m['asymptotic'])} | {_fmt(m['transfer_ratio'], 2)} | {m['verdict']} |"
        )
    return "\n".join(lines) + "\n"


def summary_markdown(table: Sequence[dict[str, Any]]) -> str:
    """One line per pair × regime × learner: its best transfer arm (highest total-reward
    gap against the strongest baseline) with its interval and verdict, and how the other
    arms fell. The per-arm detail is :func:`verdict_markdown`'s table."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for m in table:
        if m.get("n_seeds", 0) > 0 and not math.isnan(m["total_reward"]):
            groups.setdefault((m["pair"], m["regime"], m["learner"]), []).append(m)
    lines = [
        "| pair | regime | learner | best transfer arm | vs. baseline | seeds × counts | total-reward gap [95 % CI] "
        "| verdict | the other arms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (pair, regime, learner), ms in sorted(groups.items(), key=lambda kv: (get_pair(kv[0][0]).name, kv[0][1:])):
        best = max(ms, key=lambda m: m["total_reward"])
        rest = [m for m in ms if m is not best]
        counts: dict[str, int] = {}
        for m in rest:
            counts[m["verdict"]] = counts.get(m["verdict"], 0) + 1
        others = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) if rest else "–"
        gap = f"{_fmt(best['total_reward'])} [{_fmt(best['total_reward_low'])}, {_fmt(best['total_reward_high'])}]"
        lines.append(
            f"| {get_pair(pair).name} | {regime} | {learner} | {arm_label(best['arm'])} | {arm_label(best['baseline'])} "
            f"| {best['n_seeds']} × {best['n_compared']} | {gap} | {best['verdict']} | {others} |"
        )
    return "\n".join(lines) + "\n"


def write_report(out_dir: str | os.PathLike[str], rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Write ``pair_<id>.png`` per pair, ``aggregate.png``, ``metrics.csv``,
    ``verdicts.md`` and ``summary.md`` into ``out_dir``; return their paths and the
    aggregate numbers."""
    out = Path(out_dir)
    ok = [r for r in rows if not r["error"]]
    files: dict[str, Any] = {"pairs": []}
    for p in sorted({r["pair"] for r in ok}):
        files["pairs"].append(plot_pair(ok, p, out / f"pair_{p}.png"))
    files["aggregate"], files["aggregate_numbers"] = plot_aggregate(ok, out / "aggregate.png")
    table = verdict_table(ok)
    path = out / "metrics.csv"
    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(_METRIC_COLUMNS)
        for m in table:
            w.writerow([m.get(c, "") for c in _METRIC_COLUMNS])
    files["metrics"] = path
    md = out / "verdicts.md"
    with atomic_write(md, "w") as fh:
        fh.write(verdict_markdown(table))
    files["verdicts"] = md
    summary = out / "summary.md"
    with atomic_write(summary, "w") as fh:
        fh.write(summary_markdown(table))
    files["summary"] = summary
    files["table"] = table
    return files
