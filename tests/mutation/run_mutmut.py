"""Mutation testing of the core modules with mutmut 3, one module at a time.

``make mutation`` runs this (``MODULES="agents/trlspi sb3"`` to pick some). Too slow for
CI on 2 cores: a benchmark-like target. For each module it builds
``build/mutation/<module>/`` holding links to the package and the tests and a
``pyproject.toml`` whose ``[tool.mutmut]`` mutates only that module and selects only its
tests (the repository's own ``[tool.mutmut]`` covers the whole core, for ``mutmut run``
from the root), runs ``mutmut run`` there under ``nice``, and writes the counts to
``build/mutation/<module>/score.json`` and a table line to stdout. ``mutmut results`` /
``mutmut show <name>`` in that directory list and show the survivors.

mutmut 3 runs each mutant against only the tests that executed the mutated function
(found in one instrumented run of the selection), with ``-x``; a mutant whose function
no selected test reaches counts as "no tests" (not killed). That association misses
module-scoped fixtures: a fixture that fits a model runs inside the first test that uses
it, so mutmut credits ``fit`` to that test alone, and a mutant of ``fit`` would skip
every later test that checks the fitted model (false survivors: found on
``InterTaskMapping._fit_gp``). So mutmut is run through :func:`_mutmut_cli`, which
reruns the survivors of a first pass with each function's tests widened to every selected\ntest of the same test files (a killed mutant needs no second pass).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Cross-cutting test files (each under 7 s) that check several modules' loaders, input
#: errors and warnings; a module's own files do not repeat those checks, so without them
#: their mutants were false survivors.
_LOADERS = "tests/test_strict_loaders.py"
_INVALID = "tests/test_invalid_input.py"
_WARNINGS = "tests/test_warnings.py"
#: The selection of every envs/ module: tests/envs without its timing benchmark.
_ENV_TESTS = ["tests/envs", "-k", "not bench_envs_quick_runs"]

#: module (relative to gym_transfer/, without .py; "envs/<file>" is the top-level envs/
#: package, which the package installs as gym_transfer.envs) -> the tests that exercise it
#: (not slow ones).
MODULES: dict[str, list[str]] = {
    "agents/trlspi": ["tests/agents/test_trlspi.py", "tests/agents/test_trlspi_variants.py",
                      "tests/agents/test_trlspi_wiring.py", _WARNINGS, "tests/mapping/test_posterior.py"],
    "mapping/inter_task": ["tests/mapping/test_inter_task.py", "tests/mapping/test_inter_task_wiring.py",
                           "tests/mapping/test_inter_task_checks.py", "tests/mapping/test_inter_task_load.py",
                           "tests/mapping/test_inter_task_stages.py", "tests/mapping/test_transfer.py",
                           "tests/test_strict_mapping_loaders.py", "tests/mapping/test_correspondence_learners.py",
                           "tests/mapping/test_variants.py", _LOADERS, _INVALID, _WARNINGS,
                           "tests/mapping/test_estimator_conventions.py", "tests/mapping/test_posterior.py"],
    "mapping/transfer": ["tests/mapping/test_transfer.py", "tests/mapping/test_variants.py", _WARNINGS,
                         "tests/mapping/test_posterior.py",
                         "tests/test_doctests.py::test_doctests[gym_transfer.mapping.transfer]"],
    # (the example, benchmark and docstring tests left out: 12 s of the file's 15, and
    # they test other modules; session 1's "-k transfer" also left out every prefill test)
    "sb3": ["tests/test_sb3.py", "tests/test_sb3_transfer_sample.py", "tests/test_sb3_prefill_room.py",
            "tests/test_sb3_callback.py", "tests/test_sb3_learning_starts.py", "tests/test_sb3_transitions_checks.py",
            "tests/test_sb3_transfer_store.py", "tests/test_sb3_prefill_messages.py", _INVALID, _WARNINGS, "-k", "not example_runs and not benchmark_smoke and not docstring_examples"],
    "mapping/similarity": ["tests/mapping/test_similarity.py", "tests/mapping/test_similarity_rows.py",
                           "tests/mapping/test_variants.py"],
    "mapping/sparse_coding": ["tests/mapping/test_sparse_coding_solvers.py", "tests/mapping/test_sparse_coding.py",
                              "tests/mapping/test_inter_task_wiring.py"],
    "mapping/spgp": ["tests/mapping/test_spgp.py", "tests/mapping/test_inter_task_wiring.py", _LOADERS, _WARNINGS,
                     "tests/mapping/test_estimator_conventions.py", "tests/test_exceptions.py"],
    "mapping/projection": ["tests/mapping/test_projection.py", "tests/mapping/test_sparse_coding.py",
                           "tests/mapping/test_inter_task_wiring.py"],
    "agents/lstdq": ["tests/agents/test_lstdq.py", "tests/agents/test_lspi.py"],
    "agents/lspi": ["tests/agents/test_lspi.py", "tests/agents/test_lspi_load.py", "tests/agents/test_lspi_contract.py",
                    _LOADERS, _INVALID, _WARNINGS],
    "agents/sarsa": ["tests/agents/test_sarsa_contract.py", "tests/agents/test_sarsa_load.py",
                     "tests/agents/test_sarsa.py", "tests/agents/test_sarsa_logic.py", _LOADERS, _INVALID],
    "agents/basis": ["tests/agents/test_basis.py", "tests/agents/test_basis_round_trip.py",
                     "tests/agents/test_basis_reference.py", "tests/agents/test_basis_checks.py"],
    "agents/evaluation": ["tests/agents/test_evaluation.py", "tests/agents/test_evaluation_contract.py", _INVALID],
    "transitions": ["tests/test_transitions.py", _LOADERS, _INVALID, _WARNINGS],
    "experiments/records": ["tests/experiments/test_records.py", "tests/experiments/test_report_synthetic.py",
                            "tests/experiments/test_sweep_resume_false.py"],
    # the sweep's resume, locking and config checks (issue 15: "the sweep's records and resume")
    "experiments/sweep": ["tests/experiments/test_sweep_resume_false.py", "tests/experiments/test_sweep_safety.py",
                          "tests/experiments/test_cli_validation.py", "tests/test_atomic_reports.py",
                          "tests/experiments/test_sweep.py", "tests/experiments/test_sweep_contract.py"],
    # the top-level envs/ package, installed as gym_transfer.envs (see _prepare): every env
    # test but the timing benchmark (7 s for all of tests/envs; one file per env would miss
    # the registration, API and property tests that step every env)
    **{f"envs/{name}": [*_ENV_TESTS] for name in ("mountain_car", "pole_swing_up", "inverted_pendulum",
                                                   "mountain_car_3d", "wrappers", "_common", "__init__")},
}
#: The order of ``make mutation`` with no MODULES: highest risk first (issue 15).
DEFAULT_ORDER = ["mapping/inter_task", "mapping/transfer", "agents/trlspi", "agents/lspi", "agents/lstdq",
                 "mapping/spgp", "mapping/similarity", "mapping/sparse_coding", "transitions", "sb3"]


def _widen_to_test_files() -> None:
    """Give each mutated function every selected test of the files whose tests reach it."""
    from mutmut.state import state

    st = state()
    by_file: dict[str, set[str]] = {}
    for test in st.duration_by_test:
        by_file.setdefault(test.split("::", 1)[0], set()).add(test)
    for tests in st.tests_by_mangled_function_name.values():
        for file in {t.split("::", 1)[0] for t in tests}:
            tests |= by_file.get(file, set())


def _mutmut_cli(argv: list[str], widen: bool) -> None:
    """``mutmut``, with :func:`_widen_to_test_files` applied in memory after it has
    collected or loaded its stats when ``widen`` (mutmut forks its workers, so they see
    the widened map; the stats on disk stay mutmut's own)."""
    import mutmut.__main__ as mm

    collect = mm.collect_or_load_stats

    def collect_and_widen(*args: object, **kwargs: object) -> None:
        collect(*args, **kwargs)  # type: ignore[arg-type]
        if widen:
            _widen_to_test_files()

    mm.collect_or_load_stats = collect_and_widen
    sys.argv = ["mutmut", *argv]
    mm.cli()


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def _config(module: str, tests: list[str]) -> str:
    """A pyproject.toml with the repository's pytest settings and a per-module [tool.mutmut]."""
    pytest_ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    mutmut = {
        "source_paths": ["gym_transfer"],
        "only_mutate": [f"gym_transfer/{module}.py"],
        "pytest_add_cli_args_test_selection": [*tests, "-m", "not slow"],
        "pytest_add_cli_args": ["-p", "no:cacheprovider"],
        # torch is not fork-safe once its thread pool exists: fork workers from a clean server
        "process_isolation": "forkserver",
        # wall-clock limit per mutant = (estimated test time + 1 s) x this: on 2 shared cores
        # under nice a small factor turns load into false "timeouts" (which mutmut counts
        # as killed), so it is generous
        "timeout_multiplier": 40.0,
    }
    lines = ["[tool.pytest.ini_options]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in pytest_ini.items() if k != "testpaths"]
    lines += ["", "[tool.mutmut]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in mutmut.items()]
    return "\n".join(lines) + "\n"


def _mirror(src: Path, dst: Path) -> None:
    """``dst`` as a tree of real directories whose files link to ``src``'s ``.py`` and data files.

    mutmut walks ``source_paths`` without following linked directories and copies each file
    it finds (following the link) into ``mutants/``, so a mirror with real directories is
    copied whole.
    """
    dst.mkdir(parents=True, exist_ok=True)
    for entry in sorted(src.iterdir()):
        if entry.name == "__pycache__":
            continue
        if entry.is_dir():
            _mirror(entry, dst / entry.name)
        elif not (dst / entry.name).exists():
            (dst / entry.name).symlink_to(entry)


def _prepare(module: str, fresh: bool) -> Path:
    work = ROOT / "build" / "mutation" / module.replace("/", "__")
    if fresh and work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    if module.startswith("envs/"):
        # envs/ is installed as gym_transfer.envs (pyproject's package-dir), and the tests
        # import it so. mutmut names a mutant by its file's path under the build directory
        # and activates it by the function's __module__ at run time, so the two must agree:
        # the env files go to gym_transfer/envs/ of a mirrored package, whose mutated copy
        # (mutants/gym_transfer/envs/) is then found before the editable install's envs/.
        _mirror(ROOT / "gym_transfer", work / "gym_transfer")
        _mirror(ROOT / "envs", work / "gym_transfer" / "envs")
    names = ("tests",) if module.startswith("envs/") else ("gym_transfer", "envs", "tests")
    for name in names:
        link = work / name
        if not link.exists():
            link.symlink_to(ROOT / name, target_is_directory=True)
    (work / "pyproject.toml").write_text(_config(module, MODULES[module]))
    return work


def _mutant_prefix(module: str, function: str) -> str:
    """mutmut's name prefix of ``function``'s mutants: ``Class.method`` -> ``xǁClassǁmethod``,
    ``function`` -> ``x_function``, under the module's dotted name."""
    dotted = "gym_transfer." + module.replace("/", ".")
    cls, _, meth = function.rpartition(".")
    return f"{dotted}.x" + (f"ǁ{cls}ǁ{meth}" if cls else f"_{function}") + "__mutmut_"


def _statuses(work: Path) -> dict[str, str]:
    """mutant name -> status, from ``mutmut results --all true``."""
    out = subprocess.run([str(Path(sys.executable).parent / "mutmut"), "results", "--all", "true"], cwd=work,
                         capture_output=True, text=True, check=True).stdout
    return {name.strip(): status.strip() for name, _, status in (line.rpartition(":") for line in out.splitlines())
            if name.strip()}


def _function_of(mutant: str) -> str:
    """``...xǁClassǁmethod__mutmut_3`` -> ``Class.method``; ``...x_func__mutmut_3`` -> ``func``."""
    stem = mutant.rsplit(".", 1)[1].rsplit("__mutmut_", 1)[0]
    return stem[2:].replace("ǁ", ".") if stem.startswith("xǁ") else stem[2:]


def _counts(statuses: dict[str, str]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for status in statuses.values():
        counts[status] = counts.get(status, 0) + 1
    return counts


class _TreeCPU:
    """CPU seconds of a process and all its descendants, sampled from /proc (Linux).

    ``os.times().children_*`` misses mutmut's workers: they are forked by a forkserver
    that is never waited for, so their time never reaches this process. Each pid's own
    user + system time is sampled every ``period`` seconds and its largest value kept;
    the last ``period`` of each process's life is lost, so the total is a lower bound.
    """

    def __init__(self, period: float = 0.5) -> None:
        import threading

        self.period = period
        self.root = os.getpid()
        self.seen: dict[tuple[int, int], float] = {}  # (pid, start time) -> CPU s
        self._stop = threading.Event()
        self._tick = os.sysconf("SC_CLK_TCK")
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _sample(self) -> None:
        stats: dict[int, tuple[int, int, float]] = {}  # pid -> (ppid, start, cpu)
        for entry in os.scandir("/proc"):
            if not entry.name.isdigit():
                continue
            try:
                with open(f"/proc/{entry.name}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            # after "(comm)": state ppid ... utime(12) stime(13) ... starttime(20), 0-based from state
            stats[int(entry.name)] = (int(fields[1]), int(fields[19]), (int(fields[11]) + int(fields[12])) / self._tick)
        tree = {self.root}
        grew = True
        while grew:
            grew = False
            for pid, (ppid, _, _) in stats.items():
                if ppid in tree and pid not in tree:
                    tree.add(pid)
                    grew = True
        for pid in tree - {self.root}:
            _, start, cpu = stats[pid]
            key = (pid, start)
            self.seen[key] = max(self.seen.get(key, 0.0), cpu)

    def _loop(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()

    def __enter__(self) -> _TreeCPU:
        if os.path.isdir("/proc"):
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    @property
    def seconds(self) -> float:
        return sum(self.seen.values())


def _run_until(cmd: list[str], cwd: Path, env: dict[str, str], deadline: float | None) -> int:
    """Run ``cmd``; at ``deadline`` (time.monotonic) interrupt it as Ctrl-C would (mutmut
    then stops its workers and keeps the results it has)."""
    # its own process group: mutmut's forked workers outlived a kill of mutmut alone
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, start_new_session=True)
    try:
        return proc.wait(timeout=None if deadline is None else max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            return proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            return proc.wait()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # what is left of the group (forked workers)


def run(module: str, *, fresh: bool, max_children: int, functions: list[str] | None = None,
        nice: int = 19, budget_min: float | None = None, widen: bool = True) -> dict[str, object]:
    work = _prepare(module, fresh)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    t0 = time.perf_counter()
    cpu0 = os.times()
    tree_cpu = _TreeCPU().__enter__()
    prefixes = [_mutant_prefix(module, f) for f in functions or []]

    start = time.monotonic()
    deadline = None if budget_min is None else start + 60.0 * budget_min

    def mutmut(mode: str, names: list[str], until: float | None) -> int:
        cmd = ["nice", "-n", str(nice), sys.executable, str(Path(__file__).resolve()), mode, "run",
               "--max-children", str(max_children), *names]
        return _run_until(cmd, work, env, until)

    # 1. each mutant against the tests mutmut associates with its function (fast); 2. the
    # survivors again against every selected test of those tests' files (see the docstring).
    # With a budget, the first pass gets 70 % of it (mutants it does not reach stay "not checked").
    exit1 = mutmut("--mutmut-cli", [p + "*" for p in prefixes],
                   None if deadline is None else start + 0.7 * (deadline - start))
    first = _statuses(work)
    survivors = sorted(k for k, v in first.items() if v == "survived" and (not prefixes or k.startswith(tuple(prefixes))))
    # (without it, a survivor may be a false one of a module fixture; see the docstring)
    exit2 = mutmut("--mutmut-cli-widened", survivors, deadline) if survivors and widen else 0
    wall = time.perf_counter() - t0
    cpu1 = os.times()
    tree_cpu.__exit__()
    # the larger of the two: waited children's exact time, or the sampled tree's lower bound
    cpu = max((cpu1.children_user - cpu0.children_user) + (cpu1.children_system - cpu0.children_system),
              tree_cpu.seconds)
    statuses = _statuses(work)
    if prefixes:
        statuses = {k: v for k, v in statuses.items() if any(k.startswith(p) for p in prefixes)}
    # "not checked": not run (yet), e.g. a run stopped early: not part of the score
    tested = {k: v for k, v in statuses.items() if v != "not checked"}
    counts = _counts(statuses)
    by_function: dict[str, dict[str, int]] = {}
    for name, status in statuses.items():
        fc = by_function.setdefault(_function_of(name), {})
        fc[status] = fc.get(status, 0) + 1
    killed = sum(v == "killed" for v in tested.values())
    timeouts = sum(v == "timeout" for v in tested.values())
    total = len(tested)
    score = {"module": module, "functions": functions, "tests": MODULES[module], "counts": counts,
             "by_function": by_function, "killed": killed, "timeout": timeouts, "tested": total,
             "score_killed": killed / total if total else float("nan"),
             "survived": sorted(k for k, v in tested.items() if v == "survived"),
             "no_tests": sorted(k for k, v in tested.items() if v == "no tests"),
             "survived_first_pass": len(survivors), "budget_min": budget_min, "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
             "mutmut_exit": [exit1, exit2]}
    (work / "score.json").write_text(json.dumps(score, indent=2) + "\n")
    print(f"| {module} | {total} | {killed} | {timeouts} | {score['score_killed']:.1%} | {counts} | "
          f"{wall:.0f} s | {cpu:.0f} s |", flush=True)
    return score


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (["--mutmut-cli"], ["--mutmut-cli-widened"]):
        _mutmut_cli(argv[1:], widen=argv[0] == "--mutmut-cli-widened")
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help=f"modules to mutate (default {' '.join(DEFAULT_ORDER)})")
    parser.add_argument("--fresh", action="store_true", help="discard earlier results of these modules")
    parser.add_argument("--functions", nargs="*", default=None,
                        help="only these functions' mutants: 'Class.method' or 'function' (e.g. "
                             "'TrLSPI._learn' 'transfer_predictions')")
    parser.add_argument("--max-children", type=int, default=1,
                        help="parallel mutants (default 1: the machine's 2 cores are shared)")
    parser.add_argument("--no-widen", dest="widen", action="store_false",
                        help="skip the second pass (the survivors against every test of their files): "
                             "it runs each survivor's whole selection, the slow part on a loaded machine")
    parser.add_argument("--budget-min", type=float, default=None,
                        help="stop after this many minutes of wall time (unreached mutants stay 'not checked')")
    parser.add_argument("--nice", type=int, default=19, help="niceness of mutmut (default 19, the lowest priority)")
    args = parser.parse_args(argv)
    modules = args.modules or DEFAULT_ORDER
    unknown = [m for m in modules if m not in MODULES]
    if unknown:
        parser.error(f"unknown module(s) {unknown}; known: {sorted(MODULES)}")
    print("| module | tested | killed | timeout | killed/tested | statuses | wall | CPU |\n|---|---|---|---|---|---|---|---|")
    for m in modules:
        run(m, fresh=args.fresh, max_children=args.max_children, functions=args.functions, nice=args.nice,
            budget_min=args.budget_min, widen=args.widen)
    return 0


if __name__ == "__main__":
    sys.exit(main())
