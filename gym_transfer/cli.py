"""Command line of gym-transfer: ``gym-transfer <command>`` or ``python -m gym_transfer``.

Commands
--------
reproduce     run (or resume) the paper's Section 6 sweep and write CSV, PNG and table
report        rewrite the report of an existing sweep directory
fit-mapping   fit χ (MountainCar -> PoleSwingUp) on random samples and save it
evaluate      evaluate a saved LSPI / SARSA(λ) agent

Examples::

    python -m gym_transfer reproduce --seeds 10 --out results/ --n-jobs 2
    gym-transfer reproduce --seeds 3 --grid 1000:4000:1000 --eval-episodes 5 --out results/small
    gym-transfer reproduce --backend dask --scheduler tcp://10.0.0.5:8786 --out /shared/results
    gym-transfer fit-mapping --out chi_mc_psu --seed 0
    gym-transfer evaluate lspi_agent.npz --episodes 20
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import warnings
from collections.abc import Sequence
from typing import Any

__all__ = ["main", "build_parser"]


# ------------------------------------------------------------------ argument types
def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return v


def _n_jobs(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-zero integer (-1 = all cores), got {text!r}") from None
    if v == 0:
        raise argparse.ArgumentTypeError("expected a non-zero integer (-1 = all cores), got 0")
    return v


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers such as -1,0.5, got {text!r}") from None


def _grid(text: str) -> tuple[int, ...]:
    from gym_transfer.experiments.config import parse_grid

    try:
        return parse_grid(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _methods(text: str) -> tuple[str, ...]:
    from gym_transfer.experiments.methods import available_methods

    known = available_methods()
    if text.strip() == "all":
        return tuple(known)
    names = tuple(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise argparse.ArgumentTypeError(
            f"unknown method(s) {', '.join(map(repr, unknown)) or repr(text)}; choose from "
            f"{', '.join(known)} (comma-separated) or 'all'"
        )
    return names


def _json_dict(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"max_iter\": 30}}', got {text!r} ({exc.msg})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"max_iter\": 30}}', got {text!r}")
    return value


def _backend(text: str) -> str:
    from gym_transfer.experiments.sweep import available_backends

    if text not in available_backends():
        raise argparse.ArgumentTypeError(f"unknown backend {text!r}; choose from {', '.join(available_backends())}")
    return text


# ------------------------------------------------------------------ parser
class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows a flag's default, except where there is none to show: a required flag, a
    default of None (its help says what happens), a plain switch, or a help text that
    names its default already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (action.required or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS or "default" in text):
            return text
        return super()._get_help_string(action) or text


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``gym-transfer`` (every flag documented in ``--help``)."""
    from gym_transfer.experiments.config import DEFAULT_METHODS

    parser = argparse.ArgumentParser(
        prog="gym-transfer",
        description="Transfer between RL tasks with a learned sparse-coded inter-task mapping "
        "(Bou Ammar et al.): reproduce the paper's experiment, fit χ, evaluate agents.",
        formatter_class=_Formatter,
    )
    from gym_transfer import __version__

    parser.add_argument("--version", action="version", version=f"gym-transfer {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    _add_benchmark_parser(sub)
    _add_assess_mapping_parser(sub)

    # reproduce ---------------------------------------------------------------
    rep = sub.add_parser(
        "reproduce", formatter_class=_Formatter,
        help="run or resume the paper's Fig. 5 sweep and write results.csv, fig5.png and table.md",
        description="Run (or resume) the sweep of the paper's Section 6: for each sample count n "
        "and seed, LSPI on n random PoleSwingUp samples against TrLSPI on n samples of π*_s mapped "
        "by χ. Rows are appended to OUT/results.csv as runs finish; running the same command again "
        "skips finished runs. Per-seed π*_s, χ and source pool are cached in OUT/artefacts/.",
    )
    rep.add_argument("--seeds", type=_positive_int, metavar="N", default=10, help="number of seeds")
    rep.add_argument("--first-seed", type=_nonneg_int, metavar="K", default=0,
                     help="first seed index (seeds are FIRST..FIRST+SEEDS-1); pick unused ones to tune settings")
    rep.add_argument("--out", default="results", metavar="DIR", help="sweep directory (created if missing)")
    rep.add_argument("--grid", type=_grid, metavar="SPEC", default="500:20000:500",
                     help="sample counts: start:stop:step (inclusive) or a comma-separated list")
    rep.add_argument("--methods", type=_methods, metavar="LIST", default=",".join(DEFAULT_METHODS),
                     help="comma-separated registered methods, or 'all'")
    rep.add_argument("--n-jobs", type=_n_jobs, metavar="N", default=1, help="parallel runs (-1: all cores; Dask: LocalCluster workers)")
    rep.add_argument("--backend", type=_backend, metavar="NAME", default=None,
                     help="joblib backend (loky, threading, multiprocessing, sequential, dask, or any registered); "
                     "default: joblib's own (loky when --n-jobs != 1)")
    rep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="address of a running Dask scheduler (with --backend dask); without it a LocalCluster is "
                     "started. The workers must see OUT on a shared filesystem")
    rep.add_argument("--eval-episodes", type=_positive_int, metavar="N", default=10, help="evaluation episodes per learned policy")
    rep.add_argument("--max-steps", type=_positive_int, metavar="N", default=3000, help="cap of control steps per evaluation episode")
    rep.add_argument("--source-samples", type=_positive_int, metavar="N", default=5000,
                     help="random MountainCar samples that fit χ")
    rep.add_argument("--target-samples", type=_positive_int, metavar="N", default=2000,
                     help="random PoleSwingUp samples that fit χ (TrLSPI's 'nearest' pool)")
    rep.add_argument("--chi-scheme", choices=("uniform", "episodes"), default="uniform",
                     help="how χ's random samples are drawn: one step from uniform states, or random episodes")
    rep.add_argument("--source-pool-scheme", choices=("episodes", "uniform"), default="episodes",
                     help="how π*_s's source samples are drawn: greedy episodes, or π*_s at uniform states")
    rep.add_argument("--sarsa-episodes", type=_positive_int, metavar="N", default=300,
                     help="SARSA(λ) training episodes for π*_s on MountainCar")
    rep.add_argument("--base-seed", type=_nonneg_int, metavar="N", default=0, help="SeedSequence entropy all seeds derive from")
    rep.add_argument("--lspi-kwargs", type=_json_dict, metavar="JSON", default={}, help="JSON of extra LSPI arguments (also TrLSPI's)")
    rep.add_argument("--trlspi-kwargs", type=_json_dict, metavar="JSON", default={}, help="JSON of extra TrLSPI arguments")
    rep.add_argument("--mapping-kwargs", type=_json_dict, metavar="JSON", default={}, help="JSON of InterTaskMapping arguments")
    rep.add_argument("--sarsa-kwargs", type=_json_dict, metavar="JSON", default={}, help="JSON of SarsaLambda arguments")
    rep.add_argument("--threads-per-run", type=_positive_int, metavar="N", default=1, help="deprecated, no effect: every computation runs on one BLAS / torch thread, so results do not depend on it")
    rep.add_argument("--no-resume", action="store_true",
                     help="recompute every run (an existing results.csv is moved to results.csv.<time>.bak)")
    rep.add_argument("--quiet", action="store_true", help="no progress bars, no table on stdout")

    # report ------------------------------------------------------------------
    rpt = sub.add_parser(
        "report", formatter_class=_Formatter,
        help="rewrite summary.csv, fig5.png and table.md of a sweep directory",
        description="Rewrite the report of a sweep directory from its results.csv.",
    )
    rpt.add_argument("--out", default="results", metavar="DIR", help="sweep directory holding results.csv")
    rpt.add_argument("--quiet", action="store_true", help="do not print the table")

    # fit-mapping -------------------------------------------------------------
    fit = sub.add_parser(
        "fit-mapping", formatter_class=_Formatter,
        help="fit χ on random samples of both tasks and save it",
        description="Fit the inter-task mapping χ (Section 4) on random source and target samples and "
        "save it in the mapping's own format (no pickle).",
    )
    fit.add_argument("--out", required=True, metavar="PATH", help="path to save χ to")
    fit.add_argument("--seed", type=_nonneg_int, metavar="N", default=0, help="seed of the samples and of the fit")
    fit.add_argument("--source-env", metavar="ID", default="gym_transfer/MountainCar-v0", help="source task id")
    fit.add_argument("--target-env", metavar="ID", default="PoleSwingUp-v0", help="target task id")
    fit.add_argument("--source-samples", type=_positive_int, metavar="N", default=5000, help="random source samples")
    fit.add_argument("--target-samples", type=_positive_int, metavar="N", default=2000, help="random target samples")
    fit.add_argument("--scheme", choices=("uniform", "episodes"), default="uniform",
                     help="how the random samples are drawn: one step from each uniformly drawn state "
                     "(needs sampling bounds and reset(options={'state': s}); an env without bounds "
                     "falls back to episodes, with a note) or random-policy episodes")
    for role in ("source", "target"):
        fit.add_argument(f"--{role}-low", type=_floats, metavar="X,Y,..", default=None,
                         help=f"lower corner of the {role} task's uniform-sampling box (with --{role}-high)")
        fit.add_argument(f"--{role}-high", type=_floats, metavar="X,Y,..", default=None,
                         help=f"upper corner of the {role} task's uniform-sampling box (with --{role}-low)")
    fit.add_argument("--mapping-kwargs", type=_json_dict, metavar="JSON", default={}, help="JSON of InterTaskMapping arguments")
    fit.add_argument("--quiet", action="store_true", help="no progress output")

    # evaluate ----------------------------------------------------------------
    ev = sub.add_parser(
        "evaluate", formatter_class=_Formatter,
        help="evaluate a saved agent (LSPI, TrLSPI or SARSA(λ))",
        description="Load an agent saved with .save() and report control steps (episode lengths) and returns.",
    )
    ev.add_argument("agent", help="path of the saved agent (.npz)")
    ev.add_argument("--env", metavar="ID", default=None,
                    help=f"task id to evaluate on (default: {DEFAULT_EVAL_ENV}; give the task a SARSA(λ) "
                    "source policy was trained on, e.g. gym_transfer/MountainCar-v0)")
    ev.add_argument("--episodes", type=_positive_int, metavar="N", default=10, help="evaluation episodes")
    ev.add_argument("--seed", type=_nonneg_int, metavar="N", default=0, help="seed of the first reset")
    ev.add_argument("--max-steps", type=_positive_int, metavar="N", default=None, help="episode cap (default: the env's time limit)")
    ev.add_argument("--json", action="store_true", help="print the result as JSON")
    return parser


# ------------------------------------------------------------------ commands
COMMAND_NAME = "command.txt"
DEFAULT_EVAL_ENV = "PoleSwingUp-v0"


def _user_errors() -> tuple[type[BaseException], ...]:
    import gymnasium as gym

    # param_error raises ValueError / TypeError; gym.make an unknown id gym.error.Error
    from gym_transfer.experiments import SweepLockedError

    return (ValueError, TypeError, FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError,
            SweepLockedError, gym.error.Error)


def _cmd_reproduce(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from pathlib import Path

    from gym_transfer.experiments import SweepConfig, run_sweep, write_report

    grid = args.grid if isinstance(args.grid, tuple) else _grid(args.grid)
    methods = args.methods if isinstance(args.methods, tuple) else _methods(args.methods)
    config = SweepConfig(
        grid=grid, seeds=tuple(range(args.first_seed, args.first_seed + args.seeds)), methods=methods,
        n_eval_episodes=args.eval_episodes, max_control_steps=args.max_steps,
        n_source=args.source_samples, n_target=args.target_samples, chi_scheme=args.chi_scheme,
        source_pool_scheme=args.source_pool_scheme, sarsa_episodes=args.sarsa_episodes,
        sarsa_kwargs=args.sarsa_kwargs, lspi_kwargs=args.lspi_kwargs, mapping_kwargs=args.mapping_kwargs,
        trlspi_kwargs=args.trlspi_kwargs, base_seed=args.base_seed,
    )
    result = run_sweep(
        config, args.out, n_jobs=args.n_jobs, backend=args.backend, scheduler=args.scheduler,
        resume=not args.no_resume, threads_per_run=args.threads_per_run, verbose=0 if args.quiet else 1,
    )
    command = "gym-transfer " + shlex.join(argv)
    # kept beside the CSV so that `gym-transfer report` can quote it again
    (Path(args.out) / COMMAND_NAME).write_text(command + "\n", encoding="utf-8")
    files = write_report(args.out, result.rows, fixed_n_window=config.fixed_n_window, command=command)
    if not args.quiet:
        print(files.markdown)
    print(
        f"{result.n_executed} runs computed, {result.n_skipped} reused, {result.n_failed} failed, "
        f"in {result.wall_time_s:.1f} s. Wrote {result.csv_path}, {files.summary_csv}, {files.plot_png}, {files.table_md}."
    )
    return 1 if result.n_failed else 0


def _cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from gym_transfer.experiments import SweepConfig, write_report
    from gym_transfer.experiments.sweep import CONFIG_NAME, CSV_NAME

    out = Path(args.out)
    if not (out / CSV_NAME).exists():
        print(f"gym-transfer report: error: no {CSV_NAME} in {out}", file=sys.stderr)
        return 2
    window = SweepConfig().fixed_n_window
    cfg_path = out / CONFIG_NAME
    if cfg_path.exists():
        window = SweepConfig.from_dict(json.loads(cfg_path.read_text())["config"]).fixed_n_window
    cmd_path = out / COMMAND_NAME
    command = cmd_path.read_text(encoding="utf-8").strip() if cmd_path.exists() else None
    files = write_report(out, fixed_n_window=window, command=command)
    if not args.quiet:
        print(files.markdown)
    print(f"Wrote {files.summary_csv}, {files.plot_png}, {files.table_md}.")
    return 0


def _fit_samples(env: Any, role: str, args: argparse.Namespace, seed: int) -> Any:
    """The random samples of one task for ``fit-mapping``: uniform where bounds exist or are
    given, else random-policy episodes (with a note on stderr)."""
    from gym_transfer.env_protocol import sampling_bounds
    from gym_transfer.transitions import collect_transitions

    low, high = getattr(args, f"{role}_low"), getattr(args, f"{role}_high")
    if (low is None) != (high is None):
        raise ValueError(f"--{role}-low and --{role}-high go together; got only one of them.")
    scheme = args.scheme
    env_id = getattr(args, f"{role}_env")
    if scheme == "uniform" and low is None and sampling_bounds(env) is None:
        print(f"gym-transfer fit-mapping: note: {env_id} has no sampling_bounds, so its samples come from "
              f"random-policy episodes (as --scheme episodes). To sample it uniformly instead, give "
              f"--{role}-low/--{role}-high (the env must accept reset(options={{'state': s}})).",
              file=sys.stderr)
        scheme = "episodes"
    if scheme == "episodes" and low is not None:
        raise ValueError(f"--{role}-low/--{role}-high are the bounds of --scheme uniform; got --scheme episodes.")
    n = args.source_samples if role == "source" else args.target_samples
    return collect_transitions(env, n, seed=seed, states=scheme, low=low, high=high)


def _cmd_fit_mapping(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import gymnasium as gym

    from gym_transfer.mapping import InterTaskMapping

    # everything the save needs is checked before the fit, not after minutes of it
    out = Path(args.out)
    if not out.parent.is_dir():
        raise FileNotFoundError(f"--out {args.out}: the directory {str(out.parent)!r} does not exist")
    if out.is_dir():
        raise IsADirectoryError(f"--out {args.out} is a directory; give a file path such as {out / 'chi.npz'}")
    mapping = InterTaskMapping(random_state=args.seed, verbose=0 if args.quiet else 1, **args.mapping_kwargs)
    mapping._validate_params()
    source_env, target_env = gym.make(args.source_env), gym.make(args.target_env)
    src = _fit_samples(source_env, "source", args, args.seed)
    tgt = _fit_samples(target_env, "target", args, args.seed + 1)
    t0 = time.perf_counter()
    mapping.fit(src, tgt)
    seconds = time.perf_counter() - t0
    path = mapping.save(args.out)
    print(f"Fitted χ ({args.source_env} → {args.target_env}) in {seconds:.1f} s; saved to {path}.")
    return 0


def _saved_class(path: str) -> str | None:
    """The class that wrote a saved agent (its metadata's ``class``), None if unreadable."""
    import numpy as np

    from gym_transfer._io import resolve_npz

    try:
        with np.load(resolve_npz(path, "agent"), allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
        fmt = str(meta.get("format", ""))
        return str(meta.get("class") or fmt.rsplit(".", 1)[-1])
    except (OSError, ValueError, KeyError):
        return None


def _matching_env_ids(obs_dim: int, n_actions: int) -> list[str]:
    """The package's registered task ids with this observation width and action count."""
    import gymnasium as gym

    ids = []
    for env_id in sorted(gym.registry):
        if not str(gym.registry[env_id].entry_point).startswith(("gym_transfer", "envs")):
            continue
        try:
            env = gym.make(env_id)
        except Exception:  # noqa: BLE001 - an id that needs arguments is simply not suggested
            continue
        shape, space = env.observation_space.shape, env.action_space
        if shape == (obs_dim,) and getattr(space, "n", None) == n_actions:
            ids.append(env_id)
        env.close()
    return ids


def _load_agent(path: str, env: Any, env_given: bool) -> Any:
    """Load a saved LSPI, TrLSPI or SarsaLambda agent for ``env``, by the class that saved it."""
    import re

    import gym_transfer.agents as agents

    kind = _saved_class(path)
    classes: dict[str, Any] = {"LSPI": agents.LSPI, "TrLSPI": agents.TrLSPI, "SarsaLambda": agents.SarsaLambda}
    if kind not in classes:
        from gym_transfer._io import resolve_npz

        resolve_npz(path, "agent")  # FileNotFoundError for a missing file
        raise ValueError(f"{path!r} is not a saved LSPI, TrLSPI or SarsaLambda agent"
                         + (f" (it was written by {kind})." if kind else "."))
    try:
        return classes[kind].load(path, env=env)
    except ValueError as exc:
        m = re.search(r"obs_dim=(\d+), (?:n_actions=(\d+)|action_values=\[([^\]]*)\])", str(exc))
        if env_given or "'env' parameter" not in str(exc) or m is None:
            raise
        n_actions = int(m.group(2)) if m.group(2) else len(m.group(3).split(","))
        ids = _matching_env_ids(int(m.group(1)), n_actions)
        hint = (" (one of the package's tasks of that shape: " + ", ".join(f"--env {i}" for i in ids[:4]) + ")") if ids else ""
        raise ValueError(
            f"{path!r} is a {kind} agent for a task with {m.group(1)} state dimensions and {n_actions} actions; "
            f"the default --env {env.spec.id if env.spec else env} does not match it. Pass --env with the task "
            f"it was trained on{hint}."
        ) from None


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import gymnasium as gym

    from gym_transfer.agents import evaluate

    env_given = args.env is not None
    env_id = args.env if env_given else DEFAULT_EVAL_ENV
    env = gym.make(env_id)
    agent = _load_agent(args.agent, env, env_given)
    res = evaluate(agent, env, n_episodes=args.episodes, seed=args.seed, max_steps=args.max_steps)
    out = {
        "agent": args.agent, "env": env_id, "episodes": args.episodes,
        "mean_length": float(res.mean_length), "mean_return": float(res.mean_return),
        "lengths": [int(x) for x in res.lengths],
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{type(agent).__name__} on {env_id}: mean control steps {out['mean_length']:.1f}, "
              f"mean return {out['mean_return']:.2f} over {args.episodes} episodes")
    return 0


# ------------------------------------------------------------------ benchmark
def _str_list(text: str) -> tuple[str, ...]:
    values = tuple(v.strip() for v in text.split(",") if v.strip())
    if not values:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
    return values


def _add_benchmark_parser(sub: Any) -> None:
    bench = sub.add_parser(
        "benchmark", formatter_class=_Formatter,
        help="when does transfer help? run or resume the benchmark of pairs x regimes x learners",
        description="Run (or resume) the transfer benchmark: for each task pair, access "
        "regime and learner, baselines and transfer arms over a grid of sample counts and seeds, every "
        "target sample charged (including those that fit χ). Writes results.csv, a figure per pair, "
        "aggregate.png, metrics.csv (Taylor & Stone's metrics) and verdicts.md into --out. Pairs: "
        "mc-to-psu, mc-to-cartpole, ip-to-cartpole, acrobot-to-cartpole, cartpole-to-psu, mc-to-mc3d.",
    )
    bench.add_argument("--pairs", type=_str_list, default=("ip-to-cartpole", "cartpole-to-psu"),
                       help="comma-separated pair ids")
    bench.add_argument("--regime", type=_str_list, default=("episodic",),
                       help="comma-separated access regimes: generative, episodic")
    bench.add_argument("--learners", type=_str_list, default=("lspi",),
                       help="comma-separated: lspi, fqi, dqn (SB3 DQN: episodic regime, n = env steps)")
    bench.add_argument("--mappings", type=_str_list, default=("paper", "reference"),
                       help="χ of the transfer arms: paper (InterTaskMapping), reference (hand-coded), "
                            "dynamics (DynamicsConsistentMapping)")
    bench.add_argument("--grid", type=_grid, default=tuple(range(500, 5001, 500)),
                       help="raw sample counts: start:stop:step or a comma list")
    bench.add_argument("--fqi-grid", type=_grid, default=None, help="sub-grid of the FQI family (default --grid)")
    bench.add_argument("--dqn-grid", type=_grid, default=None, help="env-step budgets of the DQN arms (default --grid)")
    bench.add_argument("--dqn-prefill", type=_positive_int, default=5000,
                       help="transferred samples the DQN prefill arm writes into the replay buffer")
    bench.add_argument("--dqn-kwargs", type=_json_dict, default={},
                       help="JSON of SB3 DQN arguments over the benchmark's (rl-zoo CartPole-v1, [64, 64] network)")
    bench.add_argument("--seeds", type=_positive_int, default=20, help="number of seeds")
    bench.add_argument("--first-seed", type=_nonneg_int, default=0, help="first seed index")
    bench.add_argument("--eval-episodes", type=_positive_int, default=10, help="evaluation episodes per policy")
    bench.add_argument("--source-samples", type=_positive_int, default=5000, help="random source samples fitting χ")
    bench.add_argument("--target-samples", type=_positive_int, default=2000,
                       help="random target samples fitting χ (also the pool of 'nearest')")
    bench.add_argument("--base-seed", type=_nonneg_int, default=0, help="entropy of every derived seed")
    bench.add_argument("--out", default="results/benchmark", help="output directory")
    bench.add_argument("--n-jobs", type=_n_jobs, default=1, help="parallel runs (-1: all cores)")
    bench.add_argument("--backend", type=_backend, default=None, help="joblib backend or dask")
    bench.add_argument("--no-resume", action="store_true", help="recompute every run")
    bench.add_argument("--quiet", action="store_true", help="no progress bars")


def _cmd_benchmark(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from gym_transfer.benchmark import BenchmarkConfig, read_results, run_benchmark
    from gym_transfer.benchmark.report import write_report

    try:  # every bad pair / regime / learner is reported before any run starts
        config = BenchmarkConfig(
            pairs=args.pairs, regimes=args.regime, learners=args.learners, mappings=args.mappings,
            grid=args.grid, fqi_grid=args.fqi_grid, dqn_grid=args.dqn_grid, dqn_prefill=args.dqn_prefill,
            dqn_kwargs=args.dqn_kwargs,
            seeds=tuple(range(args.first_seed, args.first_seed + args.seeds)),
            n_eval_episodes=args.eval_episodes, n_source=args.source_samples, n_target=args.target_samples,
            base_seed=args.base_seed,
        )
    except (ValueError, TypeError) as exc:
        parser.error(str(exc))
    result = run_benchmark(config, args.out, n_jobs=args.n_jobs, backend=args.backend,
                           resume=not args.no_resume, verbose=0 if args.quiet else 1)
    # the report covers every row of the directory, also those of earlier invocations
    files = write_report(args.out, read_results(result.csv_path))
    if not args.quiet:
        print(files["verdicts"].read_text(encoding="utf-8"))
    print(f"{result.n_executed} runs computed, {result.n_skipped} reused, {result.n_failed} failed, "
          f"in {result.wall_time_s:.1f} s. Wrote {result.csv_path}, {files['aggregate']}, {files['verdicts']}.")
    return 1 if result.n_failed else 0


# ------------------------------------------------------------ assess-mapping
def _add_assess_mapping_parser(sub: Any) -> None:
    am = sub.add_parser(
        "assess-mapping", formatter_class=_Formatter,
        help="score a saved mapping on a registered task pair (R² against the reference, dynamics score, ...)",
        description="Map fresh random source samples of a registered task pair (gym_transfer.pairs) with a "
        "saved mapping and report gym_transfer.mapping.assess: symmetry-aware R² per target state dimension "
        "and pairing accuracy against the pair's reference mapping (where it has one), the dynamics score, "
        "the distance of the mapped states to the target pool, action balance and, with --transfer-efficiency, "
        "TrLSPI's control steps against the reference's.",
    )
    am.add_argument("mapping", help="path of a saved mapping (.npz: InterTaskMapping or HandCodedMapping), or "
                    "'reference' for the pair's own reference mapping")
    am.add_argument("--pair", required=True, metavar="ID", help="registered pair id (gym_transfer.pairs.list_pairs())")
    am.add_argument("--seed", type=_nonneg_int, metavar="N", default=0, help="seed of the samples and of the scores")
    am.add_argument("--source-samples", type=_positive_int, metavar="N", default=None,
                    help="fresh source samples to map; None: the pair's budget")
    am.add_argument("--target-samples", type=_positive_int, metavar="N", default=None,
                    help="fresh target samples, the pool of the scores; None: the pair's budget")
    am.add_argument("--transfer-efficiency", action="store_true",
                    help="also run TrLSPI with the mapping and with the reference (two LSPI runs)")
    am.add_argument("--episodes", type=_positive_int, metavar="N", default=10,
                    help="evaluation episodes of --transfer-efficiency")
    am.add_argument("--out", metavar="DIR", default=None,
                    help="write assessment.md, assessment.json and assessment.png there (created if missing)")
    am.add_argument("--json", action="store_true", help="print the scores as JSON instead of the table")


def _load_mapping(path: str) -> Any:
    from gym_transfer.mapping import HandCodedMapping, InterTaskMapping

    errors = []
    for cls in (HandCodedMapping, InterTaskMapping):
        try:
            return cls.load(path)
        except ValueError as exc:  # another format: try the next class
            errors.append(f"{cls.__name__}: {exc}")
    raise ValueError(f"{path!r} is not a saved HandCodedMapping or InterTaskMapping ({'; '.join(errors)}).")


def _cmd_assess_mapping(args: argparse.Namespace) -> int:
    from pathlib import Path

    from gym_transfer.mapping import assess
    from gym_transfer.pairs import get_pair, list_pairs

    prog = "gym-transfer assess-mapping"
    if args.pair not in list_pairs():
        print(f"{prog}: error: unknown pair {args.pair!r}; choose from {', '.join(list_pairs())}", file=sys.stderr)
        return 2
    pair = get_pair(args.pair)
    if args.mapping == "reference":
        if not pair.has_reference:
            print(f"{prog}: error: pair {pair.id!r} has no reference mapping", file=sys.stderr)
            return 2
        mapping = pair.reference_mapping()
    else:
        try:
            mapping = _load_mapping(args.mapping)
        except (ValueError, FileNotFoundError) as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 2
    if args.transfer_efficiency and not pair.has_reference:
        print(f"{prog}: error: --transfer-efficiency needs a pair with a reference mapping", file=sys.stderr)
        return 2
    source, target = pair.collect(args.seed, n_source=args.source_samples, n_target=args.target_samples)
    try:
        report = assess(mapping, source, target, pair=pair, transfer_efficiency=args.transfer_efficiency,
                        n_eval_episodes=args.episodes, random_state=args.seed)
    except ValueError as exc:  # e.g. a mapping of another pair's widths
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(report.to_dict()))
    else:
        print(report.table())
    if args.out is not None:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "assessment.md").write_text(report.table() + "\n", encoding="utf-8")
        (out / "assessment.json").write_text(json.dumps(report.to_dict(), indent=2) + "\n", encoding="utf-8")
        report.plot(out / "assessment.png")
        if not args.json:
            print(f"Wrote {out / 'assessment.md'}, {out / 'assessment.json'}, {out / 'assessment.png'}.")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gym-transfer`` / ``python -m gym_transfer``; returns the exit code."""
    import gym_transfer  # noqa: F401  (registers the environments)

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "scheduler", None) and args.backend != "dask":
        parser.error("--scheduler needs --backend dask")
    # Warnings as one line naming the command, not an internal file and line: under the
    # command line, the user's call is the command itself.
    formatwarning = warnings.formatwarning
    warnings.formatwarning = lambda message, category, *_args, **_kw: (
        f"gym-transfer {args.command}: {category.__name__}: {message}\n"
    )
    try:
        return _dispatch(args, argv, parser)
    except _user_errors() as exc:
        if os.environ.get("GYM_TRANSFER_TRACEBACK"):
            raise
        # A user error (a bad argument, a missing file, a directory of other settings):
        # one line, no traceback. GYM_TRANSFER_TRACEBACK=1 shows the traceback.
        print(f"gym-transfer {args.command}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        warnings.formatwarning = formatwarning


def _dispatch(args: argparse.Namespace, argv: Sequence[str], parser: argparse.ArgumentParser) -> int:
    if args.command == "benchmark":
        return _cmd_benchmark(args, parser)
    if args.command == "assess-mapping":
        return _cmd_assess_mapping(args)
    if args.command == "reproduce":
        return _cmd_reproduce(args, argv)
    if args.command == "report":
        return _cmd_report(args)
    if args.command == "fit-mapping":
        return _cmd_fit_mapping(args)
    return _cmd_evaluate(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
