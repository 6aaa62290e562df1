"""Each package's ``__all__`` is its public API: every name resolves and is documented,
solver and pipeline internals are left out, and what was left out stays importable."""

from __future__ import annotations

import importlib
import inspect

import pytest

PACKAGES = ("gym_transfer", "gym_transfer.agents", "gym_transfer.envs", "gym_transfer.mapping",
            "gym_transfer.experiments", "gym_transfer.benchmark")

#: names importable from the package but not part of its public API
INTERNAL = {
    "gym_transfer": ("SparseGP", "register_envs", "__version__"),
    "gym_transfer.agents": ("ConvergenceWarning", "NotFittedError", "TileCoder", "transfer_diagnostics"),
    "gym_transfer.mapping": ("sparse_project", "lasso", "learn_dictionary", "solver_penalties", "fitc_nlml",
                             "assign_nearest", "nearest_indices", "pair_by_similarity"),
    "gym_transfer.experiments": ("parse_grid", "training_diagnostics", "build_seed_artefacts", "fit_mapping",
                                 "load_seed_artefacts", "execute_run", "plan_runs"),
    "gym_transfer.benchmark": ("PAIRS", "regimes_of"),
}


@pytest.mark.parametrize("name", PACKAGES)
def test_all_is_documented_public_api(name):
    module = importlib.import_module(name)
    names = list(module.__all__)
    assert len(names) == len(set(names)), "duplicates in __all__"
    for attr in names:
        assert not attr.startswith("_"), attr
        obj = getattr(module, attr)
        if callable(obj):
            assert inspect.getdoc(obj), f"{name}.{attr} has no docstring"
    for attr in INTERNAL.get(name, ()):
        assert attr not in names, f"{name}.__all__ exports the internal {attr!r}"
        getattr(module, attr)  # still importable: trimming __all__ breaks no import


def test_star_import_gives_the_public_api_only():
    ns: dict[str, object] = {}
    exec("from gym_transfer.experiments import *", ns)  # noqa: S102
    assert {"SweepConfig", "run_sweep", "register_method", "write_report"} <= set(ns)
    assert not {"execute_run", "plan_runs", "fit_mapping"} & set(ns)
