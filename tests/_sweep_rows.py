"""Rows of two sweeps compared without their timing columns, which differ between identical runs."""

from __future__ import annotations

from gym_transfer.experiments import COLUMNS

#: The wall-time columns of a row; every other column must not depend on how a sweep ran.
TIMING = {"lspi_time_s", "sample_time_s", "chi_fit_time_s", "eval_time_s", "run_time_s"}


def comparable(rows):
    """The rows' non-timing cells, in a canonical order (sorted by method, n_samples, seed)."""
    return sorted(
        (tuple((k, r[k]) for k in COLUMNS if k not in TIMING) for r in rows), key=lambda t: t[:3]
    )
