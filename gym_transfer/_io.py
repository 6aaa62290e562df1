"""Safe save/load shared by every saveable object: one ``.npz`` of arrays + JSON metadata.

The metadata is a JSON string stored as a 0-d unicode array under ``__meta__``. It carries
``"format"`` (which class wrote the file) and ``"version"``. Arrays are plain numeric
arrays, read back with ``np.load(..., allow_pickle=False)``. Every file is written by
:func:`atomic_write`: a temporary file of its own in the same directory, flushed to disk,
then renamed (``os.replace``) — so a failed save never leaves half a file, two processes
saving the same path never share a temporary file, and a reader sees the old file or the
new one, never a mix. A corrupt, truncated or foreign file raises ``ValueError`` that
names the path and the reason.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["npz_path", "write_npz", "read_npz", "atomic_write", "FileFormatError", "loading", "check_array"]

# mkstemp creates files 0600; saved files get the usual 0666 & ~umask (0644 under umask 022)
# so that workers running as another user (a Dask cluster) can read them. Read once: the
# umask can only be read by setting it, which is not safe once threads run.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb", *, newline: str | None = None) -> Iterator[IO[Any]]:
    """Open a file that replaces ``path`` in one step when the block ends without error.

    The data go to a unique temporary file in ``path``'s directory (``tempfile.mkstemp``),
    are flushed and fsync'ed, get mode ``0666 & ~umask``, and the file is renamed onto
    ``path`` (``os.replace``, atomic on POSIX and Windows). On an exception the temporary
    file is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : path-like
        The final path; its directory must exist.
    mode : {"wb", "w"}
        Text mode writes UTF-8.
    newline : str, optional
        As for :func:`open` (text mode only).
    """
    final = Path(path)
    fd, tmp = tempfile.mkstemp(dir=final.parent, prefix=f".{final.name}.", suffix=".tmp")
    try:
        encoding = None if "b" in mode else "utf-8"  # text (χ, →) whatever the locale
        with os.fdopen(fd, mode, newline=newline, encoding=encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise

class FileFormatError(ValueError):
    """A saved file is corrupt, truncated, foreign or tampered with (the message names it)."""


def invalid_file(path: str | os.PathLike[str], name: str, reason: str) -> FileFormatError:
    """``FileFormatError("'<path>' is not a valid <name> file: <reason>")``."""
    return FileFormatError(f"{str(path)!r} is not a valid {name} file: {reason}")


#: What rebuilding an object from a damaged file can raise in its constructors.
_REBUILD_ERRORS = (
    KeyError, TypeError, ValueError, IndexError, AttributeError, RuntimeError, AssertionError, OverflowError,
)


@contextlib.contextmanager
def loading(path: str | os.PathLike[str], name: str) -> Iterator[None]:
    """Rebuild an object from a file's contents: what goes wrong is the file's fault.

    Inside the block, constructors and :func:`check_array` validate every field as
    strictly as for user input; any error they raise (a KeyError for a removed key, a
    torch RuntimeError for a wrong width, ...) comes out as one :class:`FileFormatError`
    naming ``path``. A loader is as strict as a constructor.
    """
    try:
        yield
    except FileFormatError:
        raise
    except _REBUILD_ERRORS as exc:
        from gym_transfer.exceptions import InvalidParameterError

        # the project's own messages say what is wrong; a bare KeyError('gp') needs its name
        plain = isinstance(exc, ValueError | InvalidParameterError)
        reason = str(exc) if plain else f"{type(exc).__name__}: {exc}"
        raise invalid_file(path, name, reason) from exc


def check_array(
    arrays: dict[str, np.ndarray],
    key: str,
    shape: tuple[int | None, ...] | None = None,
    *,
    kind: str = "f",
    positive: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> np.ndarray:
    """``arrays[key]`` checked for a loader (use inside :func:`loading`).

    Parameters
    ----------
    arrays : dict of str to ndarray
    key : str
    shape : tuple of int or None, optional
        The expected shape; None entries match any length.
    kind : {"f", "i", "b"}
        Float (checked finite), integer or bool.
    positive : bool
        Every entry must be > 0.
    low, high : float, optional
        Inclusive bounds of every entry.

    Raises
    ------
    ValueError
        Naming ``key`` and what is wrong.
    """
    if key not in arrays:
        raise ValueError(f"array {key!r} is missing")
    a = np.asarray(arrays[key])
    ok_kind = {"f": "fiu", "i": "iu", "b": "b"}[kind]
    if a.dtype.kind not in ok_kind:
        raise ValueError(f"array {key!r} has dtype {a.dtype}, expected {'float' if kind == 'f' else 'int' if kind == 'i' else 'bool'}")
    if shape is not None and (a.ndim != len(shape) or any(e is not None and e != g for e, g in zip(shape, a.shape, strict=False))):
        want = "(" + ", ".join("n" if e is None else str(e) for e in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"array {key!r} has shape {a.shape}, expected {want}")
    if kind == "f":
        a = a.astype(np.float64, copy=False)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"array {key!r} has non-finite entries (NaN or inf)")
    if a.size and positive and not np.all(a > 0):
        raise ValueError(f"array {key!r} must be > 0 everywhere; its minimum is {a.min().item()!r}")
    if a.size and low is not None and a.min() < low:
        raise ValueError(f"array {key!r} must be >= {low}; its minimum is {a.min().item()!r}")
    if a.size and high is not None and a.max() > high:
        raise ValueError(f"array {key!r} must be <= {high}; its maximum is {a.max().item()!r}")
    return a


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
    with atomic_write(out) as fh:
        save(fh, __meta__=np.array(header), **payload)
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
    fmt: str | tuple[str, ...],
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
    fmt : str or tuple of str
        The format the caller expects, e.g. ``"gym_transfer.LSPI"``; or several, the
        current one first, then older names that the caller still reads.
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
    formats = (fmt,) if isinstance(fmt, str) else tuple(fmt)
    name = formats[0] if name is None else name
    p = resolve_npz(path, name)
    try:
        with np.load(p, allow_pickle=False) as data:
            if "__meta__" not in data.files:
                raise ValueError("it has no gym_transfer metadata")
            meta = json.loads(str(data["__meta__"]))
            if not isinstance(meta, dict):
                raise ValueError("its metadata is not a JSON object")
            if meta.get("format") not in formats:
                raise ValueError(f"its format is {meta.get('format')!r}, not {formats[0]!r}")
            version = meta.get("version")
            if isinstance(version, bool) or not isinstance(version, int) or version < 1:
                raise ValueError(f"its format version is {version!r}, not an integer >= 1")
            if version > max_version:
                raise ValueError(
                    f"its format version {version} is newer than {max_version}; upgrade gym-transfer"
                )
            missing = [k for k in required if k not in data.files]
            if missing:
                raise ValueError(f"arrays {missing} are missing")
            arrays = {k: data[k] for k in data.files if k != "__meta__"}
    except _READ_ERRORS as exc:
        raise invalid_file(p, name, str(exc)) from exc
    return meta, arrays
