"""Safe save/load shared by every saveable object: one ``.npz`` of arrays + JSON metadata.

The metadata is a JSON string stored as a 0-d unicode array under ``__meta__``. It carries
``"format"`` (which class wrote the file) and ``"version"``. Arrays are plain numeric
arrays, read back with ``np.load(..., allow_pickle=False)``. A file is written under a
temporary name and renamed (``os.replace``), so a failed save never leaves half a file. A
corrupt, truncated or foreign file raises ``ValueError`` that names the path and the reason.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["npz_path", "write_npz", "read_npz"]

#: What a damaged or foreign file can raise while it is opened and read.
_READ_ERRORS = (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError, KeyError, TypeError)


def npz_path(path: str | os.PathLike[str]) -> Path:
    """``path`` with a ``.npz`` suffix appended when it has none."""
    p = Path(path)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


def write_npz(
    path: str | os.PathLike[str],
    fmt: str,
    version: int,
    meta: dict[str, Any],
    arrays: dict[str, np.ndarray],
    *,
    compressed: bool = False,
) -> Path:
    """Write ``arrays`` and JSON ``meta`` (plus format and version) atomically.

    Returns
    -------
    Path
        The path written (``.npz`` appended when missing).
    """
    out = npz_path(path)
    if "__meta__" in arrays:
        raise ValueError("'__meta__' is a reserved array name.")
    header = json.dumps({"format": fmt, "version": int(version), **meta})
    payload: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
    save = np.savez_compressed if compressed else np.savez
    tmp = out.with_name(out.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            save(fh, __meta__=np.array(header), **payload)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def resolve_npz(path: str | os.PathLike[str], name: str) -> Path:
    """The existing file ``path`` or ``path + ".npz"``; FileNotFoundError naming ``name``."""
    p = Path(path)
    if not p.exists() and npz_path(p).exists():
        p = npz_path(p)
    if not p.exists():
        raise FileNotFoundError(f"No {name} file at {str(p)!r}.")
    return p


def read_npz(
    path: str | os.PathLike[str],
    fmt: str,
    max_version: int,
    required: tuple[str, ...] = (),
    *,
    name: str | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file written by :func:`write_npz`, checking format, version and arrays.

    Parameters
    ----------
    path : path-like
        The file (``.npz`` may be left off).
    fmt : str
        The format the caller expects, e.g. ``"gym_transfer.LSPI"``.
    max_version : int
        The newest format version the caller understands.
    required : tuple of str
        Arrays that must be present.
    name : str, optional
        How the messages name the file kind (default ``fmt``).

    Returns
    -------
    meta : dict
    arrays : dict of str to ndarray

    Raises
    ------
    FileNotFoundError
        If neither ``path`` nor ``path + ".npz"`` exists.
    ValueError
        If the file is corrupt or truncated, is not a gym_transfer file, is of another
        format or a newer version, or lacks a required array.
    """
    name = fmt if name is None else name
    p = resolve_npz(path, name)
    try:
        with np.load(p, allow_pickle=False) as data:
            if "__meta__" not in data.files:
                raise ValueError("it has no gym_transfer metadata")
            meta = json.loads(str(data["__meta__"]))
            if not isinstance(meta, dict):
                raise ValueError("its metadata is not a JSON object")
            if meta.get("format") != fmt:
                raise ValueError(f"its format is {meta.get('format')!r}, not {fmt!r}")
            if int(meta.get("version", -1)) > max_version:
                raise ValueError(
                    f"its format version {meta.get('version')} is newer than {max_version}; upgrade gym-transfer"
                )
            missing = [k for k in required if k not in data.files]
            if missing:
                raise ValueError(f"arrays {missing} are missing")
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
    except _READ_ERRORS as exc:
        raise ValueError(f"{str(p)!r} is not a valid {name} file: {exc}") from exc
    return meta, arrays
