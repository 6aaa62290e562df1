"""The SB3 DQN arm of the benchmark: bad input before any run, exact budgets and charges,
the prefill in the buffer, global RNGs left alone, n_jobs-independent and resumable rows."""

from __future__ import annotations

import dataclasses
import random
from typing import Any

import numpy as np
import pytest

import gym_transfer  # noqa: F401
from gym_transfer.benchmark import BenchmarkConfig, read_results, run_benchmark
from gym_transfer.benchmark import pairs as pairs_mod
from gym_transfer.benchmark.runs import KEY, build_mapping, empty_row

# train_freq 50 / gradient_steps 5 / learning_starts 100: the gradient steps of a run are
# countable by hand (see test_budget_charges_and_gradient_steps)
TINY_DQN = {"train_freq": 50, "gradient_steps": 5, "learning_starts": 100, "buffer_size": 2000,
            "policy_kwargs": {"net_arch": [16]}}
TINY = dict(pairs=("ip-to-cartpole",), regimes=("episodic",), learners=("dqn",), mappings=("reference",),
            dqn_grid=(330,), seeds=(0,), n_eval_episodes=2, n_source=80, n_target=80, dqn_prefill=100,
            dqn_kwargs=TINY_DQN)
_TIMES = {"learn_time_s", "sample_time_s", "chi_fit_time_s", "run_time_s", "cpu_time_s"}


# ------------------------------------------------------------------ bad input
def test_bad_dqn_input_is_refused_by_the_config(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="'dqn' runs the episodic regime only"):
        BenchmarkConfig(pairs=("cartpole-to-psu",), regimes=("generative",), learners=("dqn",))
    with pytest.raises(ValueError, match="'dqn_kwargs' parameter of BenchmarkConfig must be keys among"):
        BenchmarkConfig(learners=("dqn",), dqn_kwargs={"learning_rte": 1e-3})
    with pytest.raises(ValueError, match="'dqn_kwargs' parameter .* Got \\['seed'\\]"):
        BenchmarkConfig(learners=("dqn",), dqn_kwargs={"seed": 3})  # the benchmark derives it
    with pytest.raises(TypeError, match="'dqn_kwargs' parameter of BenchmarkConfig must be a JSON"):
        BenchmarkConfig(learners=("dqn",), dqn_kwargs={"learning_rate": object()})
    with pytest.raises(ValueError, match="'dqn_prefill' parameter .* at most dqn_kwargs\\['buffer_size'\\] = 1000"):
        BenchmarkConfig(learners=("dqn",), dqn_kwargs={"buffer_size": 1000}, dqn_prefill=1001)
    with pytest.raises(ValueError, match="'dqn_grid' parameter of BenchmarkConfig"):
        BenchmarkConfig(learners=("dqn",), dqn_grid=(100, 100))
    # a target DQN cannot act in, or cannot read
    cont = dataclasses.replace(pairs_mod.PAIRS["mc-to-psu"], id="mc-pendulum", target_env_id="Pendulum-v1")
    monkeypatch.setitem(pairs_mod.PAIRS, "mc-pendulum", cont)
    with pytest.raises(ValueError, match="Discrete action space; the target of 'mc-pendulum'"):
        BenchmarkConfig(pairs=("mc-pendulum",), learners=("dqn",))
    lake = dataclasses.replace(pairs_mod.PAIRS["mc-to-psu"], id="mc-lake", target_env_id="FrozenLake-v1")
    monkeypatch.setitem(pairs_mod.PAIRS, "mc-lake", lake)
    with pytest.raises(ValueError, match="'dqn' needs a 1-D Box observation space; the target of 'mc-lake'"):
        BenchmarkConfig(pairs=("mc-lake",), learners=("dqn",))
    BenchmarkConfig(pairs=("mc-lake",), learners=("lspi",))  # the observation check is DQN's own


def test_cli_refuses_dqn_before_any_run(tmp_path: Any, capsys: pytest.CaptureFixture[str]) -> None:
    from gym_transfer.cli import main

    with pytest.raises(SystemExit):
        main(["benchmark", "--pairs", "cartpole-to-psu", "--regime", "generative", "--learners", "dqn",
              "--out", str(tmp_path / "x")])
    assert "'dqn' runs the episodic regime only" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["benchmark", "--learners", "dqn", "--dqn-kwargs", '{"gama": 0.9}', "--out", str(tmp_path / "x")])
    assert "Got ['gama'] instead" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_dqn_arms_and_plan() -> None:
    cfg = BenchmarkConfig(pairs=("cartpole-to-psu", "mc-to-psu"), regimes=("generative", "episodic"),
                          learners=("lspi", "dqn"), grid=(500,), dqn_grid=(1000, 3000), seeds=(0,))
    assert cfg.arms("cartpole-to-psu", "episodic", "dqn") == ("online", "prefill:paper", "prefill:reference")
    assert cfg.arms("mc-to-psu", "episodic", "dqn") == ("online", "prefill:paper")
    assert cfg.arms("cartpole-to-psu", "generative", "dqn") == ()
    dqn = [s for s in cfg.plan() if s[2] == "dqn"]
    assert {s[1] for s in dqn} == {"episodic"} and {s[4] for s in dqn} == {1000, 3000} and len(dqn) == 10
    # the batch learners keep their arms and grid
    assert {s[3] for s in cfg.plan() if s[2] == "lspi" and s[1] == "generative"} == {
        "uniform", "simulate:paper", "simulate:reference", "nearest:paper", "nearest:reference"}
    assert {s[4] for s in cfg.plan() if s[2] == "lspi"} == {500}


def test_the_verdict_compares_prefill_with_plain_dqn() -> None:
    from gym_transfer.benchmark.metrics import verdict_table

    rows = []
    for s in range(20):
        for n in (1000, 2000, 3000, 4000):
            common = dict(pair="ip-to-cartpole", regime="episodic", learner="dqn", n_samples=n, seed=s, error="")
            rows.append({**common, "arm": "online", "kind": "baseline", "score": n / 10, "charged_samples": n})
            # charged the 1,000-sample pool on top: at equal charge the baseline scores n/10 + 100
            rows.append({**common, "arm": "prefill:reference", "kind": "transfer", "score": n / 10 + 150 + s % 3,
                         "charged_samples": n + 1000})
    (m,) = verdict_table(rows)
    assert m["baseline"] == "online" and m["n_compared"] == 3 and m["n_seeds"] == 20
    assert m["total_reward"] == pytest.approx(50 + np.mean([s % 3 for s in range(20)]))
    assert m["verdict"] == "helps"


# ------------------------------------------------------------------ runs
def test_budget_charges_and_gradient_steps(tmp_path: Any, cheap_source_policy: Any) -> None:
    state = (random.getstate(), np.random.get_state())  # noqa: NPY002
    cfg = BenchmarkConfig(**TINY)
    rows = {r["arm"]: r for r in run_benchmark(cfg, tmp_path, verbose=0).rows}
    assert all(not r["error"] for r in rows.values()), [r["error"] for r in rows.values()]
    online, prefill = rows["online"], rows["prefill:reference"]
    assert online["algorithm"] == "DQN" and prefill["algorithm"] == "DQN-prefill"
    assert online["charged_samples"] == 330 and prefill["charged_samples"] == 330 + 80  # + χ's pool
    # exactly 330 env steps: the 330th is taken but not stored (SB3 stops before storing it)
    assert online["n_train"] == 329 and prefill["n_train"] == 100 + 329
    # SB3 trains after each 50 steps once past learning_starts: online after 150, ..., 300
    # (4 x 5 gradient steps); the prefilled run (learning_starts=0) after 50, ..., 300 (6 x 5).
    # Without the stop at 330 both would also train after 350.
    assert online["n_iter"] == 20 and prefill["n_iter"] == 30
    for r in rows.values():
        assert 0 < r["score"] <= 500 and r["eval_cap"] == 500
    # SB3 reseeds the global RNGs; the benchmark restores them
    assert random.getstate() == state[0]
    assert all(np.array_equal(a, b) for a, b in zip(np.random.get_state(), state[1], strict=True))  # noqa: NPY002


def test_prefilled_buffer_holds_the_transferred_pool_samples(tmp_path: Any, cheap_source_policy: Any) -> None:
    from gym_transfer.benchmark.dqn import train_dqn

    cfg = BenchmarkConfig(**TINY)
    spec = ("ip-to-cartpole", "episodic", "dqn", "prefill:reference", 330, 0)
    model, train = train_dqn(cfg, str(tmp_path), spec, empty_row(spec))
    chi, _ = build_mapping(cfg, str(tmp_path), "ip-to-cartpole", "episodic", "reference", 0)
    pool = np.round(chi.target_.obs, 5)
    first = np.round(train.obs[:100], 5)
    # "nearest" picks real pool samples: each prefilled state is one of the 80 pool states
    # (float32 in SB3's buffer), and the FIFO's own steps follow
    assert all((pool == row).all(axis=1).any() for row in first)
    assert np.array_equal(model.replay_buffer.observations[:100, 0], train.obs[:100].astype(np.float32))
    assert not all((pool == row).all(axis=1).any() for row in np.round(train.obs[100:], 5))
    with pytest.raises(ValueError, match="train_dqn runs"):
        train_dqn(cfg, str(tmp_path), ("ip-to-cartpole", "episodic", "dqn", "guided:reference", 330, 0), {})


def _strip(rows: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
    return {tuple(r[k] for k in KEY): {k: v for k, v in r.items() if k not in _TIMES} for r in rows}


@pytest.mark.slow
def test_dqn_rows_equal_for_n_jobs_1_and_2_and_resume(tmp_path: Any) -> None:
    # MC's π*_s (SARSA) is cheap to learn in each worker; the paper's χ goes through stage 1
    cfg = BenchmarkConfig(**{**TINY, "pairs": ("mc-to-cartpole",), "mappings": ("paper",), "seeds": (0, 1),
                             "dqn_grid": (200, 330), "n_source": 200, "n_target": 200})
    r1 = run_benchmark(cfg, tmp_path / "a", n_jobs=1, verbose=0)
    r2 = run_benchmark(cfg, tmp_path / "b", n_jobs=2, verbose=0)
    assert r1.n_failed == 0 and r1.n_executed == cfg.n_runs == len(r1.rows) == 8
    a, b = _strip(r1.rows), _strip(r2.rows)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == pytest.approx(b[k], nan_ok=True), k
    # the two arms differ (the prefill is in effect), though they share the DQN seed
    assert any(a[k]["score"] != a[(*k[:3], "online", *k[4:])]["score"] for k in a if k[3] == "prefill:paper")
    r3 = run_benchmark(cfg, tmp_path / "a", n_jobs=1, verbose=0)
    assert r3.n_executed == 0 and r3.n_skipped == cfg.n_runs
    back = _strip(read_results(tmp_path / "a" / "results.csv"))
    assert back.keys() == a.keys() and all(back[k] == pytest.approx(a[k], nan_ok=True) for k in a)
    with pytest.raises(ValueError, match="other settings \\(differing: dqn_kwargs\\)"):
        run_benchmark(dataclasses.replace(cfg, dqn_kwargs={**TINY_DQN, "gamma": 0.9}), tmp_path / "a", verbose=0)
