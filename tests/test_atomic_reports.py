"""The sweep report and the benchmark's config file are written through ``_io.atomic_write``
(a temporary file of their own), not a fixed ``<file>.tmp`` that two writers would share."""

from __future__ import annotations

import csv
import warnings

import pytest

from gym_transfer.benchmark import BenchmarkConfig
from gym_transfer.benchmark.runner import _check_config_file
from gym_transfer.experiments.report import write_report


def _rows() -> list[dict]:
    rows = []
    for seed in range(2):
        for n in (500, 1000):
            for method, kind in (("random-uniform", "baseline"), ("trlspi-nearest", "transfer")):
                rows.append({"method": method, "kind": kind, "n_samples": n, "seed": seed,
                             "control_steps": 100.0 + n / 10 + seed + (kind == "transfer"),
                             "lspi_iterations": 7, "lspi_time_s": 1.0, "converged": True, "error": "",
                             "chi_fit_time_s": 5.0 if kind == "transfer" else float("nan")})
    return rows


def test_report_ignores_a_foreign_tmp_and_a_failed_write_leaves_the_old_files(tmp_path, monkeypatch):
    # Another writer's '<file>.tmp' (here a directory, so that opening it fails) was in
    # the way of the fixed temporary path; atomic_write uses one of its own.
    for name in ("summary.csv.tmp", "table.md.tmp"):
        (tmp_path / name).mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # 2 seeds
        files = write_report(tmp_path, _rows())
    summary, table = files.summary_csv.read_text(), files.table_md.read_text()
    with files.summary_csv.open() as fh:
        assert len(list(csv.DictReader(fh))) == 4  # 2 methods x 2 n
    assert "Reproduction of Bou Ammar" in table
    before = sorted(p.name for p in tmp_path.iterdir())

    def boom(self, rows):
        raise RuntimeError("disk full")

    monkeypatch.setattr(csv.DictWriter, "writerows", boom)
    with pytest.raises(RuntimeError, match="disk full"), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        write_report(tmp_path, _rows()[:4])
    assert files.summary_csv.read_text() == summary  # the old summary, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary left behind


def test_benchmark_config_file_is_written_atomically(tmp_path):
    (tmp_path / "config.json.tmp").mkdir()  # in the way of a fixed temporary path
    config = BenchmarkConfig(pairs=("ip-to-cartpole",), regimes=("episodic",), learners=("lspi",),
                             mappings=("reference",), grid=(60,), seeds=(0,))
    _check_config_file(tmp_path, config)
    _check_config_file(tmp_path, config)  # the same settings: accepted again
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "config.json.tmp"]
    with pytest.raises(ValueError, match="holds a benchmark run with other settings"):
        _check_config_file(tmp_path, config.__class__(**{**config.to_dict(), "n_source": 100}))
