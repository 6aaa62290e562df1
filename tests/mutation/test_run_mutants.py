"""The fork-per-mutant runner's verdicts (``tests/mutation/run_mutants.py``).

Each case runs a small test file in a forked child exactly as a mutant's run is: killed, survived
and timeout must come from the child's own outcome, not from the parent's state.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_mutants  # noqa: E402

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


@pytest.fixture
def probe(tmp_path):
    path = tmp_path / "test_probe.py"
    path.write_text(
        "import os\n"
        "def test_probe():\n"
        "    name = os.environ['MUTANT_UNDER_TEST']\n"
        "    if name == 'spin':\n"
        "        while True:\n"
        "            pass\n"
        "    assert name != 'bad'\n"
    )
    return ["-q", "-p", "no:cacheprovider", "--rootdir", str(tmp_path), str(path)]


def test_a_failing_run_is_killed_and_a_passing_one_survived(probe):
    assert run_mutants._run_one("bad", probe, 60) == "killed"
    assert run_mutants._run_one("good", probe, 60) == "survived"
    assert os.environ.get("MUTANT_UNDER_TEST") != "bad"  # set in the child only


def test_a_run_over_its_cpu_limit_is_a_timeout(probe):
    assert run_mutants._run_one("spin", probe, 1) == "timeout"


def test_a_collection_error_is_neither_killed_nor_survived(tmp_path):
    broken = tmp_path / "test_broken.py"
    broken.write_text("import a_module_that_does_not_exist\n")
    assert run_mutants._run_one("x", ["-q", "-p", "no:cacheprovider", str(broken)], 60) == "exit 2"


def test_envs_modules_are_mutated_where_the_package_installs_them():
    assert run_mutants.module_path("envs/mountain_car") == "gym_transfer/envs/mountain_car.py"
    assert run_mutants.module_path("mapping/projection") == "gym_transfer/mapping/projection.py"
