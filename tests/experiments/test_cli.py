"""The command line: parsing, rejection of bad flags, and the commands end to end (tiny)."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import pytest

from gym_transfer.agents import LSPI
from gym_transfer.cli import build_parser, main


def _fails(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_reproduce_defaults_are_the_papers():
    args = build_parser().parse_args(["reproduce"])
    assert args.grid == tuple(range(500, 20001, 500))
    assert args.seeds == 10 and args.eval_episodes == 10 and args.max_steps == 3000
    assert args.methods == ("random-uniform", "random-episodes", "trlspi-nearest", "trlspi-simulate")
    assert (args.source_samples, args.target_samples, args.chi_scheme) == (5000, 2000, "uniform")
    args = build_parser().parse_args(
        ["reproduce", "--seeds", "3", "--grid", "1000,2000", "--methods", "random-uniform,trlspi-nearest",
         "--n-jobs", "-1", "--backend", "dask", "--lspi-kwargs", '{"max_iter": 20}']
    )
    assert args.grid == (1000, 2000) and args.methods == ("random-uniform", "trlspi-nearest")
    assert args.n_jobs == -1 and args.backend == "dask" and args.lspi_kwargs == {"max_iter": 20}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["reproduce", "--seeds", "0"], "argument --seeds: expected a positive integer, got '0'"),
        (["reproduce", "--seeds", "ten"], "argument --seeds: expected a positive integer, got 'ten'"),
        (["reproduce", "--grid", "500:100:10"], "argument --grid: A grid range needs 1 <= start <= stop"),
        (["reproduce", "--grid", "a,b"], "argument --grid: The grid must be comma-separated integers"),
        (["reproduce", "--methods", "random-uniform,magic"], "argument --methods: unknown method(s) 'magic'; choose from random-uniform"),
        (["reproduce", "--n-jobs", "0"], "argument --n-jobs: expected a non-zero integer"),
        (["reproduce", "--backend", "mpi"], "argument --backend: unknown backend 'mpi'; choose from"),
        (["reproduce", "--chi-scheme", "grid"], "argument --chi-scheme: invalid choice: 'grid'"),
        (["reproduce", "--lspi-kwargs", "{max_iter: 3}"], "argument --lspi-kwargs: expected a JSON object"),
        (["reproduce", "--lspi-kwargs", "[1]"], "argument --lspi-kwargs: expected a JSON object"),
        (["reproduce", "--scheduler", "tcp://h:8786"], "--scheduler needs --backend dask"),
        (["reproduce", "--bogus"], "unrecognized arguments: --bogus"),
        (["fit-mapping"], "the following arguments are required: --out"),
        (["evaluate"], "the following arguments are required: agent"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        ([], "the following arguments are required: COMMAND"),
    ],
)
def test_bad_flags_are_rejected_with_a_clear_message(argv, message, capsys):
    assert message in _fails(argv, capsys)


def test_help_documents_every_flag(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():  # type: ignore[attr-defined]
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"{name} {action.option_strings} has no help"
        with pytest.raises(SystemExit):
            main([name, "--help"])
        assert "usage: gym-transfer " + name in capsys.readouterr().out


def test_reproduce_and_report_end_to_end(tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["reproduce", "--seeds", "1", "--grid", "200,400", "--methods", "random-uniform",
            "--eval-episodes", "2", "--max-steps", "300", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    assert "2 runs computed, 0 reused, 0 failed" in capsys.readouterr().out
    assert {"results.csv", "fig5.png", "table.md", "summary.csv", "config.json"} <= {p.name for p in out.iterdir()}
    assert "Command: `gym-transfer reproduce --seeds 1" in (out / "table.md").read_text()
    assert main(argv) == 0
    assert "0 runs computed, 2 reused" in capsys.readouterr().out
    assert main(["report", "--out", str(out)]) == 0
    assert "| quantity | paper: transfer |" in capsys.readouterr().out
    assert main(["report", "--out", str(tmp_path / "missing")]) == 2
    assert "no results.csv" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore::gym_transfer.agents.ConvergenceWarning")
def test_evaluate_a_saved_agent(tmp_path, capsys):
    env = gym.make("PoleSwingUp-v0")
    path = LSPI(env, n_samples=300, random_state=0).learn().save(tmp_path / "agent")
    assert main(["evaluate", str(path), "--episodes", "2", "--max-steps", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 2 and len(out["lengths"]) == 2 and 1 <= out["mean_length"] <= 50
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert main(["evaluate", str(tmp_path / "junk.npz")]) == 2
    assert "is not a saved LSPI, TrLSPI or SarsaLambda agent" in capsys.readouterr().err


def test_python_dash_m_entry_point():
    res = subprocess.run([sys.executable, "-m", "gym_transfer", "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "reproduce" in res.stdout and "fit-mapping" in res.stdout
