"""The fork-per-mutant runner's verdicts (``tests/mutation/run_mutants.py``).

Each case runs a small test file in a forked child exactly as a mutant's run is: killed, survived
and timeout must come from the child's own outcome, not from the parent's state.
"""

from __future__ import annotations

import json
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


def test_a_package_init_is_named_as_its_package_as_trampolines_name_it():
    # (found by H15m, session 7: with ".__init__" in the names no mutant of envs/__init__ was ever
    # active, and --by-file called all 11 "no tests")
    assert run_mutants.dotted_module("gym_transfer/envs/__init__.py") == "gym_transfer.envs"
    assert run_mutants.dotted_module("gym_transfer/envs/mountain_car.py") == "gym_transfer.envs.mountain_car"
    assert run_mutants.dotted_module("gym_transfer/__init__.py") == "gym_transfer"


def test_a_tag_gives_the_module_a_second_copy():
    base = run_mutants.ROOT / "build" / "mutation_fork"
    assert run_mutants.build_dir("mapping/inter_task") == base / "mapping__inter_task"
    assert run_mutants.build_dir("mapping/inter_task", "rev") == base / "mapping__inter_task__rev"


def test_a_mutants_function_is_the_name_trampolines_record():
    assert run_mutants.function_of("gym_transfer.agents.basis.xǁPolynomialBasisǁ__init____mutmut_13") == \
        "gym_transfer.agents.basis.xǁPolynomialBasisǁ__init__"
    assert run_mutants.function_of("gym_transfer.sb3.x__check_model__mutmut_1") == "gym_transfer.sb3.x__check_model"


@pytest.fixture
def two_files(tmp_path, monkeypatch):
    """Two probe files that record "hits" in a stand-in for mutmut's state, as trampolines do in
    its stats mode: a.py's test hits f, b.py's tests hit g (one through a module fixture) and b.py
    hits h at import (collection); b.py's second test fails under the mutant 'bad'."""
    import types

    class _State:
        _stats: set[str] = set()

    fake = types.ModuleType("mutmut.state")
    fake.state = lambda: _State  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "mutmut", types.ModuleType("mutmut"))
    monkeypatch.setitem(sys.modules, "mutmut.state", fake)
    (tmp_path / "test_a.py").write_text(
        "from mutmut.state import state\n"
        "def test_a():\n"
        "    state()._stats.add('f')\n"
    )
    (tmp_path / "test_b.py").write_text(
        "import os\n"
        "import pytest\n"
        "from mutmut.state import state\n"
        "state()._stats.add('h')\n"
        "@pytest.fixture(scope='module')\n"
        "def fit():\n"
        "    state()._stats.add('g')\n"
        "def test_b1(fit):\n"
        "    pass\n"
        "def test_b2(fit):\n"
        "    assert os.environ['MUTANT_UNDER_TEST'] != 'bad'\n"
    )
    return tmp_path, ["-q", "-p", "no:cacheprovider", "-p", "no:randomly", "--rootdir", str(tmp_path),
                      str(tmp_path / "test_a.py"), str(tmp_path / "test_b.py")]


def test_the_stats_run_charges_each_hit_to_its_tests_file_and_collection_hits_to_every_file(two_files):
    tmp_path, args = two_files
    reached = run_mutants.files_reached(args, tmp_path / "reached.json")
    # g is hit only in test_b1's setup of the module fixture, yet test_b2 (which would see the
    # mutant) is in the same file, so the file is kept
    assert reached == {"f": ["test_a.py"], "g": ["test_b.py"], "h": ["*"]}


def test_a_mutant_runs_only_the_files_that_reach_its_function(two_files):
    _, args = two_files
    assert run_mutants._run_one("bad", args, 60, [run_mutants._OnlyFiles(["test_a.py"])]) == "survived"
    assert run_mutants._run_one("bad", args, 60, [run_mutants._OnlyFiles(["test_b.py"])]) == "killed"
    assert run_mutants._run_one("bad", args, 60, [run_mutants._OnlyFiles(["*"])]) == "killed"
    assert run_mutants._run_one("good", args, 60, [run_mutants._OnlyFiles(["test_b.py"])]) == "survived"


def test_collect_once_imports_the_tests_once_and_verdicts_still_come_from_the_child(tmp_path):
    log = tmp_path / "imports.log"
    path = tmp_path / "test_counted_import_probe.py"
    path.write_text(
        "import os\n"
        f"with open({str(log)!r}, 'a') as f:\n"
        "    f.write('import\\n')\n"
        "def test_probe():\n"
        "    assert os.environ['MUTANT_UNDER_TEST'] != 'bad'\n"
    )
    args = ["-q", "-p", "no:cacheprovider", "--rootdir", str(tmp_path), str(path)]
    assert run_mutants._run_one("good", args, 60) == "survived"
    assert log.read_text().count("import") == 1  # without collect_once, each run imports the file
    try:
        run_mutants.collect_once(args)
        assert log.read_text().count("import") == 2
        assert run_mutants._run_one("bad", args, 60) == "killed"
        assert run_mutants._run_one("good", args, 60) == "survived"
        assert log.read_text().count("import") == 2  # the children found it imported
    finally:
        sys.modules.pop("test_counted_import_probe", None)


def test_collect_once_is_refused_without_the_stats_run_or_when_collection_runs_the_module():
    run_mutants.check_collect_once({"f": ["test_a.py"], "g": ["test_b.py"]})  # nothing at collection: fine
    with pytest.raises(SystemExit, match=r"needs --by-file"):
        run_mutants.check_collect_once(None)
    with pytest.raises(SystemExit, match=r"run while the tests are collected.*\['h'\]"):
        run_mutants.check_collect_once({"f": ["test_a.py"], "h": ["*"]})


@pytest.fixture
def fake_mutmut_state(monkeypatch):
    """A stand-in for mutmut's state, as in ``two_files``, with nothing recorded."""
    import types

    class _State:
        _stats: set[str] = set()

    fake = types.ModuleType("mutmut.state")
    fake.state = lambda: _State  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "mutmut", types.ModuleType("mutmut"))
    monkeypatch.setitem(sys.modules, "mutmut.state", fake)


def test_fast_first_runs_the_kept_files_by_their_stats_run_durations(tmp_path, fake_mutmut_state):
    order = tmp_path / "order.log"
    for name, keys in (("slow", "ab"), ("quick", "cd"), ("untimed", "e")):
        (tmp_path / f"test_{name}_probe.py").write_text(
            "import os\n"
            "import pytest\n"
            f"@pytest.mark.parametrize('k', {list(keys)!r})\n"
            "def test_k(k):\n"
            f"    open({str(order)!r}, 'a').write(k)\n"
            "    assert not (k == 'a' and os.environ['MUTANT_UNDER_TEST'] == 'bad')\n"
        )
    files = [f"test_{name}_probe.py" for name in ("slow", "quick", "untimed")]
    args = ["-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly", "--rootdir", str(tmp_path),
            *(str(tmp_path / f) for f in files)]
    reached = run_mutants.files_reached(args, tmp_path / "reached.json")
    durations = json.loads((tmp_path / "test_durations.json").read_text())
    ids = [f"{f}::test_k[{k}]" for f, keys in zip(files, ("ab", "cd", "e"), strict=True) for k in keys]
    assert sorted(durations) == sorted(ids) and all(v >= 0 for v in durations.values())
    assert reached == {}  # no trampolines here: the stats run still times every test
    # file totals: slow 1 + 2 = 3, quick 4 + 0.5 = 4.5 -> slow first; untimed last. Within quick, d is
    # faster than c but the file's own order (c, d) is kept
    fake = {ids[0]: 1.0, ids[1]: 2.0, ids[2]: 4.0, ids[3]: 0.5}
    fake_swapped = {ids[0]: 3.0, ids[1]: 2.0, ids[2]: 4.0, ids[3]: 0.5}  # slow 5 > quick 4.5
    order.write_text("")
    assert run_mutants._run_one("good", args, 60, [run_mutants._OnlyFiles(files, fake)]) == "survived"
    assert order.read_text() == "abcde"
    order.write_text("")
    assert run_mutants._run_one("good", args, 60, [run_mutants._OnlyFiles(files, fake_swapped)]) == "survived"
    assert order.read_text() == "cdabe"
    order.write_text("")
    assert run_mutants._run_one("bad", args, 60, [run_mutants._OnlyFiles(files, fake_swapped)]) == "killed"
    assert order.read_text() == "cda"  # -x stops at the first failure, after the faster file only
    order.write_text("")
    args_reversed = [*args[:-3], *(str(tmp_path / f) for f in reversed(files))]
    assert run_mutants._run_one("good", args_reversed, 60, [run_mutants._OnlyFiles(files, fake)]) == "survived"
    assert order.read_text() == "abcde"  # the durations, not the order given, decide
