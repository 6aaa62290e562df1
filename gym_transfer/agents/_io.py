"""Save/load of the agents without pickle: one ``.npz`` with a JSON ``__meta__`` entry.

The metadata carries ``"format"`` (which class wrote it) and ``"version"``; arrays are
plain numeric arrays read with ``allow_pickle=False``. Files are written to a temporary
name and renamed (``os.replace``), so a failed save leaves nothing half-written.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["save_npz", "load_npz", "npz_path"]


def npz_path(path: str | os.PathLike[str]) -> Path:
    """``path`` with a ``.npz`` suffix appended when it has none."""
    p = Path(path)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


def save_npz(
    path: str | os.PathLike[str], fmt: str, version: int, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> Path:
    """Write ``arrays`` and JSON ``meta`` (plus format/version) atomically; returns the path."""
    out = npz_path(path)
    if "__meta__" in arrays:
        raise ValueError("'__meta__' is a reserved array name.")
    header = json.dumps({"format": fmt, "version": int(version), **meta})
    tmp = out.with_name(out.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            payload: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
            np.savez(fh, __meta__=np.array(header), **payload)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def load_npz(
    path: str | os.PathLike[str], fmt: str, max_version: int
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file written by :func:`save_npz` with the given format.

    Raises
    ------
    FileNotFoundError
        If neither ``path`` nor ``path + ".npz"`` exists.
    ValueError
        If the file is corrupt, not a gym_transfer file, of another format, or newer.
    """
    p = Path(path)
    if not p.exists() and npz_path(p).exists():
        p = npz_path(p)
    if not p.exists():
        raise FileNotFoundError(f"No {fmt} file at {str(p)!r}.")
    try:
        with np.load(p, allow_pickle=False) as data:
            if "__meta__" not in data.files:
                raise ValueError("it has no gym_transfer metadata")
            meta = json.loads(str(data["__meta__"]))
            if not isinstance(meta, dict) or meta.get("format") != fmt:
                got = meta.get("format") if isinstance(meta, dict) else meta
                raise ValueError(f"its format is {got!r}, not {fmt!r}")
            if int(meta.get("version", -1)) > max_version:
                raise ValueError(f"its format version {meta.get('version')} is newer than {max_version}")
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"{str(p)!r} is not a valid {fmt} file: {exc}") from exc
    return meta, arrays
