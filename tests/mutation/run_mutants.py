"""Run mutmut 3's own mutants of one module against its test selection, one forked pytest each.

``make mutation`` (``run_mutmut.py``) drives ``mutmut run``. On 2 shared cores that stalls: its
wall-clock limits come from per-function estimates that miss module fixtures, and a worker at
``nice 19`` gets no CPU beside other jobs (docs/testing.md, session 5). This runner measures the
same mutants without ``mutmut run``:

1. it copies the package (``envs/`` as ``gym_transfer/envs``, as installed), ``tests/`` and
   ``pyproject.toml`` into ``build/mutation_fork/<module>/`` and replaces the module by mutmut's
   own generator output (``mutate_file_contents``: every mutant behind its trampoline);
2. it imports the heavy libraries once, checks that the selection passes with no mutant active,
   then runs ``pytest -x`` on the module's selection (``run_mutmut.MODULES``) in a forked child
   per mutant with ``MUTANT_UNDER_TEST`` set. Exit status 1 = killed, 0 = survived; a child over
   its CPU-time limit (``RLIMIT_CPU``: CPU seconds, so a loaded machine does not turn slow kills
   into timeouts) = timeout;
3. it writes ``results.json`` there after every mutant (rerunning resumes), with the commit, the
   selection, the limit and each mutant's status.

With ``--by-file``, one more run first, in mutmut's ``"stats"`` mode, finds which of the selection's
test files reach each mutated function; each mutant then runs only those files' selected tests (in
the same order), and a mutant no selected test reaches is ``"no tests"`` (it would survive the whole
selection). Only a test whose file reaches the function in the clean run can see the mutant, since
the mutant changes nothing outside that function; the file, not the single test, is kept so that
module fixtures charged to another test still run.

With ``--collect-once`` (and ``--by-file``), the parent imports the selection's test modules once, in a
``--collect-only`` run, before forking, so that each child collects without importing them again (on
``mapping/projection``: the same 64 verdicts, about 2x less CPU). It is refused when the stats run saw a
function of the module run at collection time, whose mutant a once-only import would hide. With
``--fast-first`` (and ``--by-file``), each mutant's test files run in ascending order of their duration in
the stats run, so that under ``-x`` a kill costs the cheap files first; no verdict depends on the order.

Usage: ``python tests/mutation/run_mutants.py mapping/projection [--names FILE] [--cpu-limit S] [--by-file]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_mutmut import MODULES, _counts  # noqa: E402


def module_path(module: str) -> str:
    """The module's file inside the copy (``envs/<file>`` is installed as ``gym_transfer/envs``)."""
    return f"gym_transfer/{module}.py"


def build(module: str, dst: Path) -> list[str]:
    """Copy the package and tests into ``dst`` with ``module`` mutated; return the mutant names."""
    from mutmut.mutation.file_mutation import mutate_file_contents

    if dst.exists():
        shutil.rmtree(dst)
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "gym_transfer", dst / "gym_transfer", ignore=skip)
    shutil.copytree(ROOT / "envs", dst / "gym_transfer" / "envs", ignore=skip)
    shutil.copytree(ROOT / "tests", dst / "tests", ignore=skip)
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    rel = module_path(module)
    source = ROOT / (rel if not module.startswith("envs/") else f"{module}.py")
    cwd = os.getcwd()
    os.chdir(dst)  # mutmut reads its [tool.mutmut] from the working directory
    try:
        mutated = mutate_file_contents(rel, source.read_text())
    finally:
        os.chdir(cwd)
    (dst / rel).write_text(mutated.code)
    return [f"{dotted_module(rel)}.{name}" for name in mutated.mutant_names]


def build_dir(module: str, tag: str = "") -> Path:
    """``build/mutation_fork/<module with / as __>[__<tag>]``: a tag gives the same module a second copy."""
    name = module.replace("/", "__") + (f"__{tag}" if tag else "")
    return ROOT / "build" / "mutation_fork" / name


def dotted_module(rel: str) -> str:
    """The module name that mutmut's trampolines give a file's mutants (their ``__module__``):
    ``gym_transfer/envs/__init__.py`` is the package ``gym_transfer.envs``."""
    dotted = rel[:-3].replace("/", ".")
    return dotted.removesuffix(".__init__")


def _run_one(name: str, args: list[str], cpu_limit: int, plugins: list[object] | None = None) -> str:
    pid = os.fork()
    if pid == 0:  # the child: one pytest run with the mutant active
        os.environ["MUTANT_UNDER_TEST"] = name
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_limit, cpu_limit + 5))
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        import pytest

        os._exit(int(pytest.main(args, plugins=plugins or [])))
    _, status = os.waitpid(pid, 0)
    rc = os.waitstatus_to_exitcode(status)
    if rc == 1:
        return "killed"
    if rc == 0:
        return "survived"
    if rc in (-24, -9):  # SIGXCPU at the soft limit, SIGKILL at the hard one
        return "timeout"
    return f"exit {rc}"


class _FilesReached:
    """A pytest plugin for mutmut's ``"stats"`` run: which test files reach each mutated function.

    With ``MUTANT_UNDER_TEST="stats"`` every trampoline records its function in mutmut's
    ``state()._stats``. What was recorded while a test ran (its fixtures' setup included) is
    charged to the test's file; what was recorded before the first test (collection, e.g. a
    parametrisation computed at import) is charged to every file, as ``"*"``.
    """

    def __init__(self) -> None:
        self.files: dict[str, set[str]] = {}
        self.durations: dict[str, float] = {}
        self.started = False

    def _charge(self, file: str) -> None:
        from mutmut.state import state

        for function in state()._stats:
            self.files.setdefault(function, set()).add(file)
        state()._stats.clear()

    def pytest_runtest_logstart(self, nodeid: str, location: object) -> None:
        if not self.started:
            self._charge("*")
            self.started = True

    def pytest_runtest_teardown(self, item: Any, nextitem: object) -> None:
        self._charge(str(item.nodeid).split("::", 1)[0])

    def pytest_runtest_logreport(self, report: Any) -> None:
        self.durations[report.nodeid] = self.durations.get(report.nodeid, 0.0) + float(report.duration)


def files_reached(args: list[str], out: Path) -> dict[str, list[str]]:
    """Run the selection once in a forked child in mutmut's ``"stats"`` mode; return, per mutated
    function (``module.function`` as mutmut's trampolines name it), the test files that reach it
    (``"*"``: every file). Also written to ``out``; each test's duration in that run (setup, call and
    teardown, in seconds) goes to ``test_durations.json`` beside it, for ``--fast-first``."""
    pid = os.fork()
    if pid == 0:
        os.environ["MUTANT_UNDER_TEST"] = "stats"
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        import pytest

        plugin = _FilesReached()
        rc = int(pytest.main(args, plugins=[plugin]))
        out.write_text(json.dumps({f: sorted(files) for f, files in plugin.files.items()}, indent=1))
        (out.parent / "test_durations.json").write_text(json.dumps(plugin.durations, indent=1))
        os._exit(rc)
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit("the selection does not pass in mutmut's stats mode: fix that first")
    return json.loads(out.read_text())


class _OnlyFiles:
    """A pytest plugin that deselects every collected test outside ``files`` (``"*"``: keep all),
    so a mutant runs the selection's own tests of the files that reach it.

    With ``durations`` (test id -> seconds, from the stats run) the kept files run fastest first (by
    the sum of their tests' durations), each file's tests in the order pytest collected them: under
    ``-x`` a kill then costs the cheap files before the first failing test, not whatever the random
    order put first. Whole files, not single tests, are ordered, since interleaving the tests of
    several files sets their module fixtures up again (on ``mapping/projection`` that doubled the
    time). The order changes no verdict: a mutant is killed when any kept test fails. Files the stats
    run did not time go last.
    """

    def __init__(self, files: list[str], durations: dict[str, float] | None = None) -> None:
        self.files = set(files)
        self.durations = durations

    @pytest.hookimpl(trylast=True)
    def pytest_collection_modifyitems(self, config: Any, items: list[Any]) -> None:
        if "*" not in self.files:
            keep = [item for item in items if item.nodeid.split("::", 1)[0] in self.files]
            drop = [item for item in items if item.nodeid.split("::", 1)[0] not in self.files]
            if drop:
                config.hook.pytest_deselected(items=drop)
                items[:] = keep
        if self.durations is not None:
            per_file: dict[str, float] = {}
            for nodeid, seconds in self.durations.items():
                file = nodeid.split("::", 1)[0]
                per_file[file] = per_file.get(file, 0.0) + seconds
            items.sort(key=lambda item: per_file.get(item.nodeid.split("::", 1)[0], float("inf")))


def check_collect_once(reached: dict[str, list[str]] | None) -> None:
    """Refuse ``--collect-once`` without the stats run, or when a function of the module runs while the
    tests are collected (charged to ``"*"``): importing the tests once, with no mutant active, would
    then hide the mutant from that import."""
    if reached is None:
        raise SystemExit("--collect-once needs --by-file (its stats run tells what runs at collection)")
    at_collection = sorted(f for f, files in reached.items() if "*" in files)
    if at_collection:
        raise SystemExit("--collect-once: these functions of the module run while the tests are collected, so "
                         f"each mutant's run must import the tests itself: {at_collection}")


def collect_once(args: list[str]) -> None:
    """Import the selection's test modules in this process (a ``--collect-only`` run), so that each
    forked child finds them imported and collects in a fraction of the time.

    Only for a module whose functions the stats run saw none of at collection time (``"*"``): then no
    test module's import runs the mutated code, and importing it once with no mutant active is the
    same as importing it in each child with the mutant active.
    """
    import pytest

    saved = os.dup(1), os.dup(2)
    fd = os.open(os.devnull, os.O_WRONLY)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    try:
        rc = int(pytest.main([*args, "--collect-only"]))
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
    if rc != 0:
        raise SystemExit(f"collecting the selection failed (pytest exit {rc}): fix that first")


def function_of(mutant: str) -> str:
    """The function key of a mutant's name, as mutmut's trampolines record it
    (``pkg.mod.x_f__mutmut_3`` -> ``pkg.mod.x_f``)."""
    return mutant.partition("__mutmut_")[0]


def main(argv: list[str] | None = None) -> dict[str, object]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("module", choices=sorted(MODULES))
    parser.add_argument("--names", type=Path, help="a file of mutant names (one per line) to run; default: all")
    parser.add_argument("--cpu-limit", type=int, default=120, help="CPU seconds a mutant's run may use (default 120)")
    parser.add_argument("--rebuild", action="store_true", help="build the copy again (forgets the results)")
    parser.add_argument("--by-file", action="store_true",
                        help="run each mutant on the selection's test files that reach its function (found by one "
                             "run in mutmut's stats mode), not on the whole selection; a mutant no selected test "
                             "reaches is 'no tests'")
    parser.add_argument("--fast-first", action="store_true",
                        help="with --by-file: run each mutant's test files fastest first (their durations in the stats run)")
    parser.add_argument("--collect-once", action="store_true",
                        help="with --by-file: import the test modules once, before forking, instead of in each "
                             "mutant's run (refused when a function of the module runs at collection time)")
    parser.add_argument("--tag", default="",
                        help="a second copy of the module under build/mutation_fork/<module>__<tag>/, with its own "
                             "results.json (e.g. a second core running the same module with --reverse)")
    parser.add_argument("--reverse", action="store_true", help="run the mutants from the last to the first")
    opts = parser.parse_args(argv)
    dst = build_dir(opts.module, opts.tag)
    out = dst / "results.json"
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True, check=False).stdout.strip()
    if opts.rebuild or not out.exists():
        names = build(opts.module, dst)
        state: dict = {"module": opts.module, "commit": commit, "selection": MODULES[opts.module],
                       "cpu_limit_s": opts.cpu_limit, "mutants": len(names), "status": {n: None for n in names}}
    else:
        state = json.loads(out.read_text())
    todo = [n for n, s in state["status"].items() if s is None]
    if opts.names is not None:
        wanted = {line.split()[0] for line in opts.names.read_text().splitlines() if line.strip()}
        todo = [n for n in todo if n in wanted]
    if opts.reverse:
        todo.reverse()
    args = ["-x", "-q", "-p", "no:cacheprovider", "-m", "not slow", *MODULES[opts.module]]
    os.chdir(dst)
    sys.path.insert(0, str(dst))
    os.environ.update(OMP_NUM_THREADS="1", MPLBACKEND="Agg", MUTANT_UNDER_TEST="")
    import gymnasium  # noqa: F401  (the heavy imports once, before forking)
    import numpy  # noqa: F401
    import sklearn  # noqa: F401
    import torch  # noqa: F401

    import gym_transfer

    if not gym_transfer.__file__.startswith(str(dst)):
        raise SystemExit(f"gym_transfer was imported from {gym_transfer.__file__}, not from the copy in {dst}")
    clean = _run_one("", args, opts.cpu_limit * 4)
    if clean != "survived":
        raise SystemExit(f"the selection does not pass with no mutant active ({clean}): fix that first")
    reached: dict[str, list[str]] | None = None
    durations: dict[str, float] | None = None
    if opts.by_file:
        reached = files_reached(args, dst / "files_reached.json")
        state["by_file"] = True
        if opts.fast_first:
            durations = json.loads((dst / "test_durations.json").read_text())
            state["fast_first"] = True
    if opts.collect_once:
        check_collect_once(reached)
        collect_once(args)
        state["collect_once"] = True
        if _run_one("", args, opts.cpu_limit * 4) != "survived":
            raise SystemExit("the selection does not pass with its test modules imported once: run without "
                             "--collect-once")
    for i, name in enumerate(todo, 1):
        t0 = time.time()
        if reached is None:
            state["status"][name] = _run_one(name, args, opts.cpu_limit)
        elif function_of(name) not in reached:
            state["status"][name] = "no tests"
        else:
            plugin = _OnlyFiles(reached[function_of(name)], durations)
            state["status"][name] = _run_one(name, args, opts.cpu_limit, [plugin])
        tmp = out.with_suffix(".tmp")
        tmp.write_text(json.dumps(state, indent=1))
        tmp.replace(out)
        print(f"[{i}/{len(todo)}] {state['status'][name]} {name} {time.time() - t0:.1f}s", flush=True)
    counts = _counts({name: str(s) for name, s in state["status"].items()})
    print(json.dumps({"module": opts.module, "commit": state["commit"], "mutants": state["mutants"], **counts}))
    return counts


if __name__ == "__main__":
    main()
