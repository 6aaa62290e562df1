"""CSV records, verdicts and the report on synthetic rows (pure helpers, no RL)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from gym_transfer.experiments import COLUMNS, conclusion_verdicts, read_rows
from gym_transfer.experiments.records import append_rows, finished_keys
from gym_transfer.experiments.report import (
    diagnostics_table,
    paper_table,
    plot_results,
    write_report,
)


def _rows(transfer_gain: float, iter_gain: float, time_gain: float, seeds: int = 8) -> list[dict]:
    """Rows of two baselines and two transfer modes; 'trlspi-simulate' has no effect."""
    rng = np.random.default_rng(0)
    rows = []
    for seed in range(seeds):
        seed_effect = rng.normal(0, 50)
        for n in (1000, 2000, 4000, 20000):
            base = 300 + n / 20 + seed_effect
            for method, kind, steps, iters, secs in (
                ("random-uniform", "baseline", base, 12, 10.0),
                ("random-episodes", "baseline", base - 100, 14, 11.0),
                ("trlspi-nearest", "transfer", base + transfer_gain, 12 + iter_gain, 10.0 + time_gain),
                ("trlspi-simulate", "transfer", base, 12, 10.0),
            ):
                noise = rng.normal(0, 5)
                rows.append({
                    "method": method, "kind": kind, "n_samples": n, "seed": seed,
                    "control_steps": steps + noise, "lspi_iterations": iters + rng.integers(-1, 2),
                    "lspi_time_s": secs + rng.normal(0, 0.1), "converged": True,
                    "chi_fit_time_s": 5.0 if kind == "transfer" else math.nan,
                    "diag_distinct_frac": 1.0, "error": "",
                })
    return rows


def test_records_round_trip(tmp_path):
    path = tmp_path / "r.csv"
    rows = _rows(100, -3, -2, seeds=2)
    append_rows(path, rows[:5])
    append_rows(path, rows[5:])
    with path.open() as fh:
        assert next(csv.reader(fh)) == list(COLUMNS)
    back = read_rows(path)
    assert len(back) == len(rows)
    assert back[0]["control_steps"] == pytest.approx(rows[0]["control_steps"])
    assert isinstance(back[0]["n_samples"], int) and back[0]["converged"] is True
    assert math.isnan(back[0]["chi_fit_time_s"]) and back[0]["params"] == ""
    with pytest.raises(ValueError, match="outside the CSV schema"):
        append_rows(path, [{"method": "x", "n_samples": 1, "seed": 0, "bogus": 1}])


def test_failed_runs_are_not_finished_and_latest_row_wins(tmp_path):
    path = tmp_path / "r.csv"
    append_rows(path, [{"method": "m", "n_samples": 5, "seed": 0, "error": "boom"}])
    assert finished_keys(path) == set()
    append_rows(path, [{"method": "m", "n_samples": 5, "seed": 0, "control_steps": 7.0}])
    assert finished_keys(path) == {("m", 5, 0)}
    assert len(read_rows(path)) == 1 and len(read_rows(path, latest_only=False)) == 2


def test_old_schema_is_migrated(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("method,n_samples,seed,control_steps\nm,5,0,12.5\n")
    append_rows(path, [{"method": "m", "n_samples": 10, "seed": 0, "control_steps": 3.0}])
    rows = read_rows(path)
    assert [r["control_steps"] for r in rows] == [12.5, 3.0]
    with path.open() as fh:
        assert next(csv.reader(fh)) == list(COLUMNS)
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a sweep CSV"):
        read_rows(tmp_path / "bad.csv")


def test_verdicts_holds_only_in_the_mode_that_helps():
    v1, v2, v3 = conclusion_verdicts(_rows(transfer_gain=150, iter_gain=-4, time_gain=-3), n_boot=2000)
    assert v1.verdict == "holds only in mode nearest"
    assert v2.verdict == "holds only in mode nearest"
    assert v3.verdict == "holds only in mode nearest"
    statuses = {(v.conclusion, m.method): m.status for v in (v1, v2, v3) for m in v.methods}
    assert statuses[(1, "trlspi-simulate")] == "inconclusive"
    assert "paired bootstrap over seeds" in v1.test


def test_verdicts_reversed_and_against_the_harder_baseline():
    v1, v2, _ = conclusion_verdicts(_rows(transfer_gain=-150, iter_gain=+4, time_gain=0), n_boot=2000)
    assert v1.verdict.startswith("does not hold (reversed: trlspi-nearest")
    assert v2.verdict.startswith("does not hold")
    # +60 steps beats random-episodes (-100 below uniform) but not random-uniform, the harder one
    v1, _, _ = conclusion_verdicts(_rows(transfer_gain=-60, iter_gain=0, time_gain=0), n_boot=2000)
    assert {m.method: m.status for m in v1.methods}["trlspi-nearest"] == "reversed"


def test_faster_to_a_worse_policy_does_not_count():
    rows = _rows(transfer_gain=-300, iter_gain=0, time_gain=-3)
    v3 = conclusion_verdicts(rows, n_boot=2000)[2]
    nearest = next(m for m in v3.methods if m.method == "trlspi-nearest")
    assert nearest.status == "inconclusive" and "worse policy" in nearest.note


def test_report_files_and_paper_numbers(tmp_path):
    rows = _rows(100, -3, -2)
    files = write_report(tmp_path, rows)
    assert files.plot_png.stat().st_size > 10_000
    assert files.plot_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = files.table_md.read_text()
    for paper_figure in ("~600", "~400", "4,000", "9,000", "~1,300", "| 7 | 12 |", "| 14 | ~21 |", "17 min", "22.5 min", "3.7 min"):
        assert paper_figure in text
    assert "not in grid" in text  # 5,000 and 9,000 are not in this grid
    assert "**holds only in mode nearest**" in text
    with files.summary_csv.open() as fh:
        summ = list(csv.DictReader(fh))
    assert len(summ) == 4 * 4 and {"control_steps_low", "control_steps_high", "n_runs"} <= set(summ[0])
    with pytest.raises(ValueError, match="No rows"):
        write_report(tmp_path / "empty", [])


def test_tables_and_plot_tolerate_missing_values(tmp_path):
    rows = _rows(0, 0, 0, seeds=2)
    rows[0]["error"] = "boom"
    assert "Failed runs are excluded (1 of" in paper_table(rows)
    assert "| share of χ's target pool used (exact members) | – |" in diagnostics_table(rows)
    assert plot_results(rows, tmp_path / "p.png").exists()
