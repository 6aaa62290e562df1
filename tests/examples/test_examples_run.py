"""The README's quickstart and the reproduction example run as written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_quickstart_runs_as_written(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "quickstart.py")],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "mc_to_psu.npz").exists()
    lines = proc.stdout.strip().splitlines()
    # last line: mean control steps of the TrLSPI policy, a number in [1, 3000]
    assert 1.0 <= float(lines[-1]) <= 3000.0
    assert "'n': 2000" in lines[-2]


def test_reproduce_example_help() -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "reproduce_paper.py"), "--help"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "--seeds" in proc.stdout
