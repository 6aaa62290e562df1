"""Load a script of the repository (an example, a benchmark, a tool) as a module, by path.

``examples/``, ``benchmarks/`` and ``tests/mutation/`` are not packages; the tests of their
scripts import them with this (``tests/`` is on ``sys.path`` through ``tests/conftest.py``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_script(path: str | Path, name: str | None = None) -> ModuleType:
    """The module executed from ``path`` (relative to the repository root, or absolute)."""
    file = ROOT / path
    spec = importlib.util.spec_from_file_location(name or file.stem, file)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
