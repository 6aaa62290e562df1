"""The tidy CSV of a sweep: one row per (method, n_samples, seed) run.

Rows are appended (and flushed) as runs finish, so an interrupted sweep loses at most the
runs in flight; :func:`read_rows` reads them back with their types, and
:func:`finished_keys` tells a resumed sweep what to skip. A file written with an older
column list is read with the missing columns empty (NaN) and rewritten in the current
schema on the next append.

Another table (the benchmark's) reuses the same functions with its own ``schema`` (a
dict like :data:`COLUMN_DOCS`) and ``key`` (its identity columns).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from gym_transfer._io import atomic_write

Schema = Mapping[str, tuple[type, str]]

__all__ = ["COLUMNS", "COLUMN_DOCS", "RunKey", "append_rows", "read_rows", "finished_keys", "run_key"]

RunKey = tuple[str, int, int]

# name -> (type, meaning). The order is the CSV's column order; docs/experiments.md
# reproduces this table.
COLUMN_DOCS: dict[str, tuple[type, str]] = {
    "method": (str, "method name in the registry (e.g. 'trlspi-nearest')"),
    "kind": (str, "'baseline' (LSPI on random samples) or 'transfer' (TrLSPI)"),
    "n_samples": (int, "samples given to LSPI / TrLSPI"),
    "seed": (int, "seed index (pairs runs across methods)"),
    "control_steps": (float, "mean control steps over the evaluation episodes, capped at max_control_steps"),
    "control_steps_std": (float, "standard deviation of control steps over the evaluation episodes"),
    "control_steps_median": (float, "median control steps over the evaluation episodes"),
    "capped_frac": (float, "fraction of evaluation episodes that reached the cap"),
    "mean_return": (float, "mean undiscounted return of the evaluation episodes"),
    "eval_episodes": (int, "number of evaluation episodes"),
    "lspi_iterations": (int, "LSPI policy iterations (n_iter_)"),
    "converged": (bool, "LSPI met its tolerance before max_iter"),
    "lspi_time_s": (float, "wall time of the LSPI fit alone (the paper's convergence time)"),
    "sample_time_s": (float, "wall time of collecting / transferring the training samples"),
    "chi_fit_time_s": (float, "wall time of fitting χ for this seed (NaN for baselines)"),
    "eval_time_s": (float, "wall time of the evaluation"),
    "run_time_s": (float, "wall time of the whole run"),
    "n_train": (int, "training transitions LSPI saw"),
    "diag_n_distinct": (int, "distinct (s, a, s') training triplets"),
    "diag_distinct_fraction": (float, "diag_n_distinct / n_train"),
    "diag_action_share_min": (float, "share of the least used action (0.5 is balanced for 2 actions)"),
    "diag_box_spread_mean": (float, "mean over state dims of std(train states) / std(uniform sampling box)"),
    "diag_box_spread_min": (float, "min over state dims of the same ratio"),
    "diag_pool_share": (float, "fraction of χ's target pool present, exactly, in the training set (transfer only)"),
    "diag_chi_std_mean": (float, "mean SPGP predictive std of χ on the mapped source triplets, relative to the target pool's std per dim"),
    "params": (str, "JSON of the method's parameters (variants beyond the paper)"),
    "error": (str, "empty, or the exception of a failed run (such runs are retried on resume)"),
    "version": (str, "gym_transfer version that produced the row"),
}
COLUMNS: tuple[str, ...] = tuple(COLUMN_DOCS)
#: Columns of CSVs written before the diagnostics vocabulary was unified -> today's names
#: (:func:`read_rows` reads an old file under the new names).
RENAMED_COLUMNS: dict[str, str] = {
    "diag_distinct_frac": "diag_distinct_fraction",
    "diag_state_spread_mean": "diag_box_spread_mean",
    "diag_state_spread_min": "diag_box_spread_min",
    "diag_pool_coverage": "diag_pool_share",
}
KEY_COLUMNS: tuple[str, ...] = ("method", "n_samples", "seed")


def run_key(row: Mapping[str, Any], key: Sequence[str] = KEY_COLUMNS) -> Any:
    """The identity of a run: ``(method, n_samples, seed)``, or the ``key`` columns."""
    if tuple(key) == KEY_COLUMNS:
        return (str(row["method"]), int(row["n_samples"]), int(row["seed"]))
    return tuple(row[c] for c in key)


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


_KIND_NAMES = {int: "an integer", float: "a number", bool: "a bool"}


def _parse(text: str, typ: type) -> Any:
    if typ is str:
        return text
    if text == "":
        return math.nan if typ is not bool else False
    if typ is bool:
        return text in ("1", "True", "true")
    if typ is int:
        return int(float(text))
    return float(text)


def _header(path: Path) -> list[str] | None:
    if not path.exists() or path.stat().st_size == 0:
        return None
    with path.open(newline="", encoding="utf-8") as fh:
        return next(csv.reader(fh), None)


def append_rows(
    path: str | os.PathLike[str], rows: Iterable[Mapping[str, Any]], *, schema: Schema = COLUMN_DOCS
) -> None:
    """Append rows to the CSV at ``path`` (creating it with a header), then flush.

    Keys outside the schema (default :data:`COLUMNS`) are a ``ValueError``; missing
    keys are written empty.
    """
    path = Path(path)
    rows = list(rows)
    columns = list(schema)
    for row in rows:
        extra = set(row) - set(columns)
        if extra:
            raise ValueError(f"Row has columns outside the CSV schema: {sorted(extra)}.")
    header = _header(path)
    if header is not None and header != columns:
        # an older schema: migrate before appending
        _rewrite(path, read_rows(path, latest_only=False, schema=schema, key=()), columns)
        header = columns
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", newline="", encoding="utf-8") as fh:  # as _rewrite: χ, → whatever the locale
        writer = csv.writer(fh)
        if header is None:
            writer.writerow(columns)
        for row in rows:
            writer.writerow([_format(row.get(c)) for c in columns])
        fh.flush()
        os.fsync(fh.fileno())


def _rewrite(path: Path, rows: list[dict[str, Any]], columns: Sequence[str] = COLUMNS) -> None:
    with atomic_write(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_format(row.get(c)) for c in columns])


def read_rows(
    path: str | os.PathLike[str],
    *,
    latest_only: bool = True,
    schema: Schema = COLUMN_DOCS,
    key: Sequence[str] = KEY_COLUMNS,
) -> list[dict[str, Any]]:
    """Read a sweep CSV back with typed values.

    Parameters
    ----------
    path : path-like
        The CSV. A missing file gives ``[]``.
    latest_only : bool
        Keep only the last row of each ``(method, n_samples, seed)`` (a failed run retried
        on resume appears twice).
    schema : dict, optional
        Column name -> (type, meaning); default the sweep's :data:`COLUMN_DOCS`.
    key : sequence of str, optional
        The identity columns (default the sweep's).

    Raises
    ------
    ValueError
        If the file lacks the identity columns (not a sweep CSV).
    """
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        fields = reader.fieldnames or []
        missing = set(key) - set(fields)
        if missing:
            raise ValueError(f"{path} is not a sweep CSV: it lacks columns {sorted(missing)}.")
        # an older CSV: its renamed columns are read under today's names
        name = {c: old for old, c in RENAMED_COLUMNS.items() if c in schema and c not in fields and old in fields}
        rows = []
        for raw in reader:
            row: dict[str, Any] = {}
            for c, (typ, _) in schema.items():
                text = raw.get(name.get(c, c)) or ""
                try:
                    row[c] = _parse(text, typ)
                except ValueError:
                    raise ValueError(
                        f"{path} is not a valid sweep CSV: line {reader.line_num}, column {c!r} holds "
                        f"{text!r}, not {_KIND_NAMES.get(typ, typ.__name__)}."
                    ) from None
            rows.append(row)
    if not latest_only:
        return rows
    last: dict[Any, dict[str, Any]] = {}
    for row in rows:
        last[run_key(row, key)] = row
    return list(last.values())


def finished_keys(
    path: str | os.PathLike[str], *, schema: Schema = COLUMN_DOCS, key: Sequence[str] = KEY_COLUMNS
) -> set[Any]:
    """Runs with a row and no error: a resumed sweep skips these."""
    return {run_key(r, key) for r in read_rows(path, schema=schema, key=key) if not r["error"]}
