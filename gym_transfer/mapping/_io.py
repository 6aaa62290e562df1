"""Safe save/load for fitted mappings: one ``.npz`` of arrays + JSON metadata, no pickle.

The metadata (a JSON string stored as a 0-d unicode array under ``__meta__``) carries a
``format`` and a ``version`` key; a file is written to a temporary name and renamed
(``os.replace``), so a failed save never leaves half a file. Loading uses
``np.load(..., allow_pickle=False)``; a corrupt, truncated or foreign file raises
``ValueError`` naming the path and the reason.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_npz", "read_npz"]


def _npz_path(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


def write_npz(path: str | os.PathLike[str], fmt: str, version: int, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` and ``meta`` atomically; returns the path written (``.npz`` added)."""
    path = _npz_path(path)
    header = json.dumps({"format": fmt, "version": version, **meta})
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **{"__meta__": np.array(header), **arrays})  # type: ignore[arg-type]
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_npz(path: str | os.PathLike[str], fmt: str, version: int, required: tuple[str, ...]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file written by :func:`write_npz`, checking format, version and arrays.

    Raises
    ------
    FileNotFoundError
        If neither ``path`` nor ``path.npz`` exists.
    ValueError
        If the file is corrupt, truncated, of another format or of a newer version.
    """
    p = Path(path)
    if not p.exists() and _npz_path(p).exists():
        p = _npz_path(p)
    if not p.exists():
        raise FileNotFoundError(f"No {fmt} file at {str(p)!r}.")
    try:
        with np.load(p, allow_pickle=False) as data:
            if "__meta__" not in data.files:
                raise ValueError("it has no gym_transfer metadata")
            meta = json.loads(str(data["__meta__"]))
            if not isinstance(meta, dict) or meta.get("format") != fmt:
                raise ValueError(f"its format is {meta.get('format') if isinstance(meta, dict) else None!r}, not {fmt!r}")
            if int(meta.get("version", -1)) > version:
                raise ValueError(f"its format version {meta.get('version')} is newer than {version}; upgrade gym-transfer")
            missing = [k for k in required if k not in data.files]
            if missing:
                raise ValueError(f"arrays {missing} are missing")
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"{str(p)!r} is not a valid {fmt} file: {exc}") from exc
    return meta, arrays
