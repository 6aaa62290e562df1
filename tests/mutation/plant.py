"""Plant mutmut mutants by hand, one at a time, and run tests against each.

Confirms that new tests kill the survivors of a mutmut run without rerunning mutmut:

    .venv/bin/python tests/mutation/plant.py build/mutation/agents__trlspi NAME [NAME ...] \\
        -- tests/agents/test_trlspi_wiring.py -k "constructor_errors"

(``NAME`` may also be ``@file``, a file of names, one a line.) It copies this checkout's
``gym_transfer`` (with ``envs/`` as ``gym_transfer/envs/``, as the package installs it)
and ``tests`` to a scratch directory. For each mutant it applies the diff that
``mutmut show NAME`` prints in the build directory (read only), runs pytest there with
``-x``, restores the file, and prints ``KILLED`` (pytest exit status 1), ``SURVIVED`` (0),
``ERROR <status>``, ``TIMEOUT`` (``--timeout``, default 300 s) or ``NOPATCH`` (the diff does
not match the current code).

``mutmut show`` prints the mutated function alone, dedented, with line numbers counted from
it, and a docstring keeps its own indentation, so ``patch`` cannot apply the diff. The hunk
is found by its stripped lines instead (:func:`apply_hunk`).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def apply_hunk(text: str, diff: str) -> str | None:
    """``text`` with the one-hunk ``diff`` of ``mutmut show`` applied, or None if the
    hunk's old lines (compared stripped) do not occur exactly once.

    The new lines are re-indented by the offset between the first removed line in
    ``text`` and in the diff.
    """
    hunk = [line for line in diff.splitlines()
            if line[:1] in (" ", "-", "+") and not line.startswith(("--- ", "+++ "))]
    old = [line[1:] for line in hunk if line[:1] in (" ", "-")]
    lines = text.split("\n")
    hits = [i for i in range(len(lines) - len(old) + 1)
            if all(lines[i + j].strip() == old[j].strip() for j in range(len(old)))]
    minus = [j for j, line in enumerate(hunk) if line[:1] == "-"]
    if len(hits) != 1 or not minus:
        return None
    start = hits[0]
    first = lines[start + minus[0]]  # context and removed lines come before the added ones
    delta = (len(first) - len(first.lstrip())) - (len(old[minus[0]]) - len(old[minus[0]].lstrip()))
    out, k = [], start
    for line in hunk:
        if line[:1] == " ":
            out.append(lines[k])
            k += 1
        elif line[:1] == "-":
            k += 1
        else:
            body = line[1:]
            out.append(" " * delta + body if body.strip() else body)
    return "\n".join([*lines[:start], *out, *lines[start + len(old):]])


def _scratch(root: Path) -> Path:
    work = Path(tempfile.mkdtemp(prefix="plant-"))
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(root / "gym_transfer", work / "gym_transfer", ignore=skip)
    shutil.copytree(root / "envs", work / "gym_transfer" / "envs", ignore=skip)
    shutil.copytree(root / "tests", work / "tests", ignore=skip)
    shutil.copy2(root / "pyproject.toml", work / "pyproject.toml")
    for other in root.iterdir():  # the rest (examples, benchmarks, results, ...) linked
        if not (work / other.name).exists() and other.name not in (".git", ".venv", "build"):
            (work / other.name).symlink_to(other)
    return work


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    split = argv.index("--") if "--" in argv else len(argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build_dir", type=Path, help="a mutmut build directory (build/mutation/<module>)")
    parser.add_argument("names", nargs="+", help="mutant names, or @file of names")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per mutant (then TIMEOUT)")
    args = parser.parse_args(argv[:split])
    tests = argv[split + 1:]
    names = [n for a in args.names for n in (Path(a[1:]).read_text().split() if a.startswith("@") else [a])]
    mutmut = str(Path(sys.executable).parent / "mutmut")
    work = _scratch(ROOT)
    # `python -m pytest` puts its working directory first on sys.path: the scratch copy
    # is imported, not the editable install
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    try:
        for name in names:
            diff = subprocess.run([mutmut, "show", name], cwd=args.build_dir, capture_output=True, text=True).stdout
            rel = next((line[4:].strip() for line in diff.splitlines() if line.startswith("--- ")), None)
            target = work / rel if rel else None
            new = apply_hunk(target.read_text(), diff) if target and target.exists() else None
            if target is None or new is None:
                print(f"NOPATCH {name}", flush=True)
                continue
            orig = target.read_text()
            target.write_text(new)
            try:
                r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests],
                                   cwd=work, env=env, capture_output=True, text=True, timeout=args.timeout)
            except subprocess.TimeoutExpired:
                print(f"TIMEOUT {name} (after {args.timeout:g} s)", flush=True)
                continue
            finally:
                target.write_text(orig)
            status = {1: "KILLED", 0: "SURVIVED"}.get(r.returncode, f"ERROR {r.returncode}")
            failed = next((line for line in r.stdout.splitlines() if line.startswith("FAILED")), "")
            print(f"{status} {name} {failed}".rstrip(), flush=True)
    finally:
        shutil.rmtree(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
