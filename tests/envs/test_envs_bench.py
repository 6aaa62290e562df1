"""The env benchmark runs (tiny sizes; its timings are not asserted, machines differ)."""

from __future__ import annotations

from pathlib import Path

from _scripts import load_script

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_envs.py"


def test_bench_envs_quick_runs(capsys) -> None:  # noqa: ANN001
    module = load_script(BENCH)
    result = module.main(["--quick"])
    out = capsys.readouterr().out
    assert "| **ratio** (goal >= 0.9) |" in out and "collect_transitions" in out
    assert result["ratio"] > 0 and set(result) >= {"PoleSwingUp-v0 uniform", "PoleSwingUp-v0 episodes"}
