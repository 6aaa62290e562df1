"""The paper's three conclusions for a sweep's transfer methods, against each random scheme apart.

``gym-transfer reproduce`` tests every transfer method against the *hardest* random scheme at
each sample count (``experiments/verdicts.py``). This script adds the same paired tests
against each baseline alone (uniform states, random-policy episodes), so a verdict "against
both random schemes" can be read scheme by scheme::

    .venv/bin/python benchmarks/verdicts_by_baseline.py results/learned_mappings

writes ``<dir>/verdicts_by_baseline.md``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gym_transfer.experiments import SweepConfig, conclusion_verdicts, read_rows
from gym_transfer.experiments.methods import available_methods
from gym_transfer.experiments.report import _p_text
from gym_transfer.experiments.sweep import CONFIG_NAME, CSV_NAME


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="sweep directory (results.csv, config.json)")
    args = ap.parse_args()
    out = Path(args.out)
    rows = [r for r in read_rows(out / CSV_NAME) if not r["error"]]
    cfg = SweepConfig.from_dict(json.loads((out / CONFIG_NAME).read_text())["config"])
    order = {m: i for i, m in enumerate(available_methods())}  # the package's method order, as the report
    baselines = sorted({r["method"] for r in rows if r["kind"] == "baseline"}, key=lambda m: (order.get(m, len(order)), m))
    transfers = [m for m in cfg.methods if any(r["method"] == m and r["kind"] == "transfer" for r in rows)]
    seeds = sorted({int(r["seed"]) for r in rows})
    grid = sorted({int(r["n_samples"]) for r in rows})
    lines = [f"# Verdicts against each random scheme apart ({out})", "",
             f"{len(rows)} error-free runs, seeds {seeds[0]}–{seeds[-1]} ({len(seeds)}), sample counts "
             f"{', '.join(map(str, grid))}. Paired bootstrap over seeds (95 %, 10,000 resamples), as "
             "`experiments/verdicts.py`, with one baseline at a time; p two-sided, floored at 2/2^k for k seeds "
             "as in table.md. Status: holds / reversed (interval on "
             "the other side of 0) / inconclusive.", ""]
    for base in baselines:
        sub = [r for r in rows if r["method"] == base or r["method"] in transfers]
        verdicts = conclusion_verdicts(sub, fixed_n_window=cfg.fixed_n_window, headline_methods=transfers)
        lines += [f"## Against `{base}`", "",
                  "| conclusion | method | transfer − baseline: mean [95 % CI] | p | seeds | status | note |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for v in verdicts:
            for mv in v.methods:
                t = mv.test
                lines.append(f"| {v.conclusion} | {mv.method} | {t.mean:+.4g} [{t.low:+.4g}, {t.high:+.4g}] | "
                             f"{_p_text(t.p_value, t.n_pairs)} | {t.n_pairs} | {mv.status} | {mv.note} |")
        lines.append("")
    lines += ["Conclusions: " + "; ".join(f"{c} = {claim}" for c, claim in
                                          ((v.conclusion, v.claim) for v in verdicts)), ""]
    (out / "verdicts_by_baseline.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
