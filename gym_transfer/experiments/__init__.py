"""Reproduction of the paper's experiment (Section 6, Fig. 5) and its three conclusions.

- :mod:`.config` — :class:`SweepConfig`, what a sweep runs (the paper's defaults).
- :mod:`.methods` — the method registry: two random baselines, two TrLSPI modes, the
  variants of :mod:`.variants` (registered by the registry itself on first use) and
  whatever you register under new names.
- :mod:`.pipeline` — per-seed shared artefacts (π*_s by SARSA(λ), χ, the source pool),
  built once and cached in the sweep directory.
- :mod:`.runs` — one (method, n, seed) run -> one CSV row.
- :mod:`.sweep` — all runs in parallel through joblib (any backend, Dask included),
  resumable, deterministic per run.
- :mod:`.stats`, :mod:`.verdicts`, :mod:`.report` — bootstrap intervals, paired tests of
  the conclusions, the CSV / PNG / markdown report.

>>> from gym_transfer.experiments import SweepConfig, run_sweep, write_report
>>> cfg = SweepConfig(grid=(500, 1000), seeds=(0,), methods=("random-uniform",))
>>> result = run_sweep(cfg, "results/tiny", n_jobs=1)   # doctest: +SKIP
>>> print(write_report("results/tiny").markdown)        # doctest: +SKIP
"""

from __future__ import annotations

from gym_transfer.experiments.config import DEFAULT_METHODS, PAPER_GRID, SweepConfig, parse_grid  # noqa: F401
from gym_transfer.experiments.diagnostics import training_diagnostics  # noqa: F401  (not public API)
from gym_transfer.experiments.methods import (
    MethodSpec,
    RunContext,
    Trained,
    available_methods,
    get_method,
    random_method,
    register_method,
    trlspi_method,
)
from gym_transfer.experiments.pipeline import (  # noqa: F401  (not public API: the sweep's per-seed steps)
    build_seed_artefacts,
    fit_mapping,
    load_seed_artefacts,
)
from gym_transfer.experiments.records import COLUMNS, read_rows
from gym_transfer.experiments.report import plot_results, summarise, write_report
from gym_transfer.experiments.runs import execute_run  # noqa: F401  (not public API: one run of the sweep)
from gym_transfer.experiments.stats import bootstrap_ci, paired_bootstrap
from gym_transfer.experiments.sweep import (  # noqa: F401
    SweepLockedError,
    SweepResult,
    available_backends,
    plan_runs,
    run_sweep,
)
from gym_transfer.experiments.verdicts import conclusion_verdicts

# The public API: configure and run a sweep, register methods, read and report its
# results. The sweep's own steps (parse_grid, the per-seed artefacts, execute_run,
# plan_runs, training_diagnostics) stay importable from here and from their modules,
# but are not part of it.
__all__ = [
    "SweepConfig",
    "PAPER_GRID",
    "DEFAULT_METHODS",
    "MethodSpec",
    "RunContext",
    "Trained",
    "register_method",
    "get_method",
    "available_methods",
    "random_method",
    "trlspi_method",
    "run_sweep",
    "available_backends",
    "SweepResult",
    "SweepLockedError",
    "COLUMNS",
    "read_rows",
    "bootstrap_ci",
    "paired_bootstrap",
    "conclusion_verdicts",
    "summarise",
    "plot_results",
    "write_report",
]
