"""conclusion_verdicts lists methods in the registry's order, whatever order the runs finished in."""

from __future__ import annotations

import math

import numpy as np

from gym_transfer.experiments import conclusion_verdicts

REGISTRY_ORDER = ["trlspi-nearest", "trlspi-simulate", "trlspi-gw-nearest", "trlspi-dynamics-nearest",
                  "trlspi-dynamics-simulate"]


def _rows() -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for seed in range(6):
        for n in (1000, 20000):
            # completion order: the reverse of the registry's (a sweep with --n-jobs 2 finishes in any order)
            for i, method in enumerate(["random-episodes", "random-uniform", *REGISTRY_ORDER[::-1]]):
                kind = "baseline" if method.startswith("random") else "transfer"
                rows.append({"method": method, "kind": kind, "n_samples": n, "seed": seed,
                             "control_steps": 300 + 10 * i + rng.normal(0, 5), "lspi_iterations": 12 + i % 3,
                             "lspi_time_s": 10.0 + rng.normal(0, 0.1), "converged": True,
                             "chi_fit_time_s": 5.0 if kind == "transfer" else math.nan, "error": ""})
    return rows


def test_methods_in_registry_order_not_completion_order() -> None:
    rows = _rows()
    verdicts = conclusion_verdicts(rows, n_boot=500)
    for v in verdicts:
        assert [mv.method for mv in v.methods] == REGISTRY_ORDER
    assert "[random-uniform / random-episodes]" in verdicts[0].test  # baselines, too
    # the same rows in another order give the same tables
    shuffled = [rows[i] for i in np.random.default_rng(1).permutation(len(rows))]
    again = conclusion_verdicts(shuffled, n_boot=500)
    assert [(mv.method, mv.status, round(mv.test.mean, 9)) for v in again for mv in v.methods] == \
        [(mv.method, mv.status, round(mv.test.mean, 9)) for v in verdicts for mv in v.methods]
