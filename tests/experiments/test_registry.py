"""The method registry registers its built-in methods itself, on first use, not as a side
effect of importing a package: the same names in the same order as when
``gym_transfer/experiments/__init__.py`` imported ``variants`` for its registrations."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: The registry of main at 947e9be (``available_methods()`` after ``import gym_transfer.experiments``),
#: then the learned-mapping methods.
BUILTIN = [
    "random-uniform", "random-episodes", "trlspi-nearest", "trlspi-simulate",
    "trlspi-simulate-allactions", "trlspi-simulate-allactions-mix50",
    "trlspi-nearest-unique-mix50", "trlspi-simulate-posterior-allactions",
    # experiments/learned.py: TrLSPI through fit_mapping's other learners
    "trlspi-gw-nearest", "trlspi-gw-simulate", "trlspi-dynamics-nearest", "trlspi-dynamics-simulate",
]


def _run(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_does_not_import_variants_and_first_lookup_registers_builtins():
    got = _run(
        "import json, sys\n"
        "import gym_transfer, gym_transfer.experiments, gym_transfer.experiments.methods as m\n"
        "before = 'gym_transfer.experiments.variants' in sys.modules\n"
        "names = m.available_methods()\n"
        "after = 'gym_transfer.experiments.variants' in sys.modules\n"
        "print(json.dumps({'before': before, 'after': after, 'names': names}))\n"
    )
    assert got["before"] is False
    assert got["names"] == BUILTIN
    assert got["after"] is True  # the registry read VARIANTS when it was first used


@pytest.mark.parametrize("first", ["register", "get", "cli"])
def test_every_entry_point_sees_the_builtins_first(first):
    # Whichever registry call comes first, the built-ins are there and come first; a name
    # registered by hand goes after them and cannot silently shadow one of them.
    calls = {
        "register": "m.register_method('mine', m.random_method('uniform'), kind='baseline', description='d')",
        "get": "m.get_method('trlspi-simulate-posterior-allactions')",
        "cli": "from gym_transfer.cli import _methods; assert list(_methods('all')) == m.available_methods()",
    }
    got = _run(
        "import json\n"
        "import gym_transfer.experiments.methods as m\n"
        f"{calls[first]}\n"
        "m.register_method('mine', m.random_method('uniform'), kind='baseline', description='d', overwrite=True)\n"
        "try:\n"
        "    m.register_method('trlspi-nearest', m.random_method('uniform'), kind='baseline', description='d')\n"
        "    clash = ''\n"
        "except ValueError as exc:\n"
        "    clash = str(exc)\n"
        "print(json.dumps({'names': m.available_methods(), 'clash': clash}))\n"
    )
    assert got["names"] == BUILTIN + ["mine"]
    assert "'trlspi-nearest' is already registered" in got["clash"]


def test_builtin_specs():
    from gym_transfer.experiments import get_method
    from gym_transfer.experiments.learned import LEARNED
    from gym_transfer.experiments.variants import VARIANTS

    assert list(VARIANTS) == BUILTIN[4:8]
    assert list(LEARNED) == BUILTIN[8:]
    for name in BUILTIN:
        spec = get_method(name)
        assert spec.name == name and spec.description
        assert spec.kind == ("baseline" if name.startswith("random-") else "transfer")
        assert spec.needs_artefacts is (spec.kind == "transfer")
    assert dict(get_method("random-episodes").params) == {"states": "episodes"}
    assert dict(get_method("trlspi-simulate").params) == {"mode": "simulate"}
    assert dict(get_method("trlspi-nearest-unique-mix50").params) == {
        "mode": "nearest", "mapping_changes": {}, "replace": False, "mix_fraction": 0.5}
    assert get_method("trlspi-simulate-allactions").build is VARIANTS["trlspi-simulate-allactions"][0]


def test_a_failed_builtin_registration_leaves_nothing_and_is_retried():
    got = _run(
        "import json\n"
        "import gym_transfer.experiments.methods as m\n"
        "real = m._builtin_methods\n"
        "m._builtin_methods = lambda: real() + [('bad,name', m.random_method('uniform'), 'baseline', 'd')]\n"
        "try:\n"
        "    m.available_methods()\n"
        "    error = ''\n"
        "except ValueError as exc:\n"
        "    error = str(exc)\n"
        "left = list(m._REGISTRY)\n"
        "m._builtin_methods = real\n"
        "print(json.dumps({'error': error, 'left': left, 'names': m.available_methods()}))\n"
    )
    assert "'name' parameter of register_method" in got["error"]
    assert got["left"] == []  # all or nothing
    assert got["names"] == BUILTIN
