"""The mutation runner's own logic (names of mutants, the widened test map)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
from _scripts import load_script

run_mutmut = load_script(Path(__file__).with_name("run_mutmut.py"))


def test_mutant_names_of_methods_and_functions():
    p = run_mutmut._mutant_prefix("agents/trlspi", "TrLSPI._learn")
    assert p == "gym_transfer.agents.trlspi.xǁTrLSPIǁ_learn__mutmut_"
    q = run_mutmut._mutant_prefix("mapping/transfer", "_check_options")
    assert q == "gym_transfer.mapping.transfer.x__check_options__mutmut_"
    assert run_mutmut._function_of(p + "12") == "TrLSPI._learn"
    assert run_mutmut._function_of(q + "3") == "_check_options"
    assert set(run_mutmut.DEFAULT_ORDER) <= set(run_mutmut.MODULES)


def test_widening_gives_each_function_its_files_tests(monkeypatch):
    state_mod = pytest.importorskip("mutmut.state")

    class State:
        duration_by_test = {"a.py::t1": 1.0, "a.py::t2": 1.0, "b.py::t3": 1.0, "c.py::t4": 1.0}
        tests_by_mangled_function_name = {"f": {"a.py::t1"}, "g": {"b.py::t3", "c.py::t4"}, "h": set()}

    monkeypatch.setattr(state_mod, "state", lambda: State)
    run_mutmut._widen_to_test_files()
    assert State.tests_by_mangled_function_name == {
        "f": {"a.py::t1", "a.py::t2"}, "g": {"b.py::t3", "c.py::t4"}, "h": set()}


def test_config_mutates_one_module_against_its_tests():
    import tomllib

    cfg = tomllib.loads(run_mutmut._config("agents/lspi", run_mutmut.MODULES["agents/lspi"]))["tool"]["mutmut"]
    assert cfg["only_mutate"] == ["gym_transfer/agents/lspi.py"]
    assert cfg["pytest_add_cli_args_test_selection"] == [*run_mutmut.MODULES["agents/lspi"], "-m", "not slow"]
    assert cfg["process_isolation"] == "forkserver"


def test_envs_keys_cover_every_env_file_and_name_its_import():
    root = run_mutmut.ROOT
    keys = {m for m in run_mutmut.MODULES if m.startswith("envs/")}
    assert keys == {f"envs/{p.stem}" for p in (root / "envs").glob("*.py")}
    for key in keys:
        # the mutant names' module (_mutant_prefix) is the one the tests import the file as
        name = run_mutmut._mutant_prefix(key, "f").removesuffix(".x_f__mutmut_")
        spec = importlib.util.find_spec(name.removesuffix(".__init__"))
        assert spec is not None and spec.origin is not None
        assert Path(spec.origin).resolve() == (root / f"{key}.py").resolve()
        assert run_mutmut.MODULES[key] == ["tests/envs", "-k", "not bench_envs_quick_runs"]


def test_envs_build_dir_mirrors_the_package_with_envs_inside(tmp_path, monkeypatch):
    import tomllib

    root = tmp_path / "repo"
    for rel in ("gym_transfer/__init__.py", "gym_transfer/mapping/spgp.py", "gym_transfer/py.typed",
                "gym_transfer/__pycache__/x.pyc", "envs/__init__.py", "envs/mountain_car.py", "tests/t.py"):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(rel)
    (root / "pyproject.toml").write_text((run_mutmut.ROOT / "pyproject.toml").read_text())
    monkeypatch.setattr(run_mutmut, "ROOT", root)

    work = run_mutmut._prepare("envs/mountain_car", fresh=True)
    assert work == root / "build" / "mutation" / "envs__mountain_car"
    pkg = work / "gym_transfer"
    # real directories (mutmut does not walk linked ones), files linking to the repository's
    for d in (pkg, pkg / "mapping", pkg / "envs"):
        assert d.is_dir() and not d.is_symlink()
    for rel, target in (("__init__.py", "gym_transfer/__init__.py"), ("mapping/spgp.py", "gym_transfer/mapping/spgp.py"),
                        ("py.typed", "gym_transfer/py.typed"), ("envs/mountain_car.py", "envs/mountain_car.py"),
                        ("envs/__init__.py", "envs/__init__.py")):
        assert (pkg / rel).is_symlink() and (pkg / rel).resolve() == (root / target).resolve()
    assert not (pkg / "__pycache__").exists() and not (work / "envs").exists()
    assert (work / "tests").resolve() == (root / "tests").resolve()
    cfg = tomllib.loads((work / "pyproject.toml").read_text())["tool"]["mutmut"]
    assert cfg["source_paths"] == ["gym_transfer"]
    assert cfg["only_mutate"] == ["gym_transfer/envs/mountain_car.py"]
    assert cfg["pytest_add_cli_args_test_selection"] == ["tests/envs", "-k", "not bench_envs_quick_runs",
                                                         "-m", "not slow"]
    # again without --fresh: the existing mirror is kept as it is
    assert run_mutmut._prepare("envs/mountain_car", fresh=False) == work
    assert (pkg / "envs" / "mountain_car.py").resolve() == (root / "envs/mountain_car.py").resolve()

    # other modules keep the linked package
    other = run_mutmut._prepare("agents/lspi", fresh=True)
    assert (other / "gym_transfer").is_symlink() and (other / "envs").is_symlink()


@pytest.mark.parametrize(("argv", "passes"), [(["sb3"], ["--mutmut-cli", "--mutmut-cli-widened"]),
                                              (["sb3", "--no-widen"], ["--mutmut-cli"])])
def test_no_widen_skips_the_second_pass_only(tmp_path, monkeypatch, capsys, argv, passes):
    # a survivor of the first pass goes to the widened pass unless --no-widen
    calls = []
    monkeypatch.setattr(run_mutmut, "_prepare", lambda module, fresh: tmp_path)
    monkeypatch.setattr(run_mutmut, "_run_until", lambda cmd, cwd, env, deadline: calls.append(cmd) or 0)
    monkeypatch.setattr(run_mutmut, "_statuses", lambda work: {
        "gym_transfer.sb3.x__check_model__mutmut_1": "survived", "gym_transfer.sb3.x__check_model__mutmut_2": "killed"})
    assert run_mutmut.main(argv) == 0
    modes = [cmd[cmd.index(str(Path(run_mutmut.__file__).resolve())) + 1] for cmd in calls]
    assert modes == passes
    if len(calls) == 2:  # only the survivor is rerun
        assert calls[1][-1:] == ["gym_transfer.sb3.x__check_model__mutmut_1"]
    score = json.loads((tmp_path / "score.json").read_text())
    assert (score["killed"], score["survived"]) == (1, ["gym_transfer.sb3.x__check_model__mutmut_1"])


def _load_plant():
    return load_script(Path(__file__).with_name("plant.py"))


def test_plant_applies_mutmuts_dedented_hunk_at_the_methods_indentation():
    plant = _load_plant()
    source = (
        "class A:\n"
        "    def f(self, x):\n"
        "        \"\"\"Doc.\n"
        "\n"
        "        More.\n"
        "        \"\"\"\n"
        "        if x > 0:\n"
        "            return 1\n"
        "        return 2\n"
        "\n"
        "    def g(self, x):\n"
        "        if x > 0:\n"
        "            return 3\n"
    )
    # what `mutmut show` prints for a mutant of A.f: the method dedented, its docstring not
    diff = (
        "--- m.py\n+++ m.py\n@@ -3,6 +3,6 @@\n"
        "         More.\n"
        "         \"\"\"\n"
        "-    if x > 0:\n"
        "+    if x >= 0:\n"
        "         return 1\n"
        "     return 2\n"
    )
    got = plant.apply_hunk(source, diff)
    assert got == source.replace("        if x > 0:\n            return 1", "        if x >= 0:\n            return 1")
    assert "    def g(self, x):\n        if x > 0:" in got  # the other method untouched
    # a hunk whose old lines occur twice, or not at all, is not applied
    assert plant.apply_hunk(source, "--- m.py\n+++ m.py\n@@ -1 +1 @@\n-    if x > 0:\n+    if x < 0:\n") is None
    assert plant.apply_hunk(source, "--- m.py\n+++ m.py\n@@ -1 +1 @@\n-    if y:\n+    if not y:\n") is None
