"""The mutation runner's own logic (names of mutants, the widened test map)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("run_mutmut", Path(__file__).with_name("run_mutmut.py"))
assert _spec is not None and _spec.loader is not None
run_mutmut = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(run_mutmut)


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
