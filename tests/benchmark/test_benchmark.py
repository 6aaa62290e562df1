"""The transfer benchmark: bad input before any run, charged counts, n_jobs-independent
and resumable runs, Taylor & Stone metrics on hand-made curves, the CLI."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

import gym_transfer  # noqa: F401
from gym_transfer.benchmark import BenchmarkConfig, read_results, run_benchmark
from gym_transfer.benchmark import pairs as pairs_mod
from gym_transfer.benchmark.metrics import transfer_metrics, verdict_table
from gym_transfer.benchmark.runs import KEY, _GuidedPolicy

TINY = dict(pairs=("ip-to-cartpole",), regimes=("episodic",), learners=("lspi",), mappings=("reference",),
            grid=(60, 120), seeds=(0, 1), n_eval_episodes=2, n_source=80, n_target=80)
_TIMES = {"learn_time_s", "sample_time_s", "chi_fit_time_s", "run_time_s", "cpu_time_s"}


# ------------------------------------------------------------------ bad input
def test_unknown_pair_regime_learner_mapping() -> None:
    with pytest.raises(ValueError, match="Unknown pair 'nope'. Known pairs: mc-to-psu"):
        BenchmarkConfig(pairs=("nope",))
    with pytest.raises(ValueError, match="'regimes' parameter of BenchmarkConfig"):
        BenchmarkConfig(regimes=("offline",))
    with pytest.raises(ValueError, match="'learners' parameter of BenchmarkConfig"):
        BenchmarkConfig(learners=("ppo",))
    with pytest.raises(ValueError, match="'mappings' parameter of BenchmarkConfig"):
        BenchmarkConfig(mappings=("oracle",))
    with pytest.raises(ValueError, match="'grid' parameter of BenchmarkConfig"):
        BenchmarkConfig(grid=(100, 100))


def test_generative_regime_refused_on_cartpole() -> None:
    with pytest.raises(ValueError, match="'ip-to-cartpole' cannot run the 'generative' regime: its target CartPole-v1"):
        BenchmarkConfig(pairs=("ip-to-cartpole",), regimes=("generative", "episodic"))
    BenchmarkConfig(pairs=("cartpole-to-psu",), regimes=("generative", "episodic"))  # PSU can


def test_unregistered_env_and_continuous_actions(monkeypatch: pytest.MonkeyPatch) -> None:
    if "gym_transfer/MountainCar3D-v0" not in __import__("gymnasium").registry:
        with pytest.raises(ValueError, match="needs the env 'gym_transfer/MountainCar3D-v0'"):
            BenchmarkConfig(pairs=("mc-to-mc3d",))
    cont = dataclasses.replace(pairs_mod.PAIRS["mc-to-psu"], id="mc-pendulum", target_env_id="Pendulum-v1")
    monkeypatch.setitem(pairs_mod.PAIRS, "mc-pendulum", cont)
    with pytest.raises(ValueError, match="need a Discrete action space; the target of 'mc-pendulum'"):
        BenchmarkConfig(pairs=("mc-pendulum",))


def test_arms_guided_needs_an_invertible_mapping() -> None:
    cfg = BenchmarkConfig(pairs=("cartpole-to-psu", "mc-to-psu"), regimes=("generative", "episodic"))
    assert cfg.arms("cartpole-to-psu", "episodic") == (
        "random-episodes", "eps-greedy", "nearest:paper", "nearest:reference", "guided:reference")
    assert cfg.arms("cartpole-to-psu", "generative") == (
        "uniform", "simulate:paper", "simulate:reference", "nearest:paper", "nearest:reference")
    # no reference mapping for MC -> PSU, and the paper's χ is not invertible: no guided arm
    assert cfg.arms("mc-to-psu", "episodic") == ("random-episodes", "eps-greedy", "nearest:paper")


# ------------------------------------------------------------------ runs
def _strip(rows: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
    return {tuple(r[k] for k in KEY): {k: v for k, v in r.items() if k not in _TIMES} for r in rows}


@pytest.mark.slow
def test_rows_equal_for_n_jobs_1_and_2_and_resume(tmp_path: Any) -> None:
    # MC's π*_s (SARSA) is cheap to learn in each worker; the paper's χ goes through stage 1
    cfg = BenchmarkConfig(**{**TINY, "pairs": ("mc-to-psu",), "mappings": ("paper",), "n_source": 200,
                             "n_target": 200})
    r1 = run_benchmark(cfg, tmp_path / "a", n_jobs=1, verbose=0)
    r2 = run_benchmark(cfg, tmp_path / "b", n_jobs=2, verbose=0)
    assert r1.n_failed == 0 and r1.n_executed == cfg.n_runs == len(r1.rows)
    a, b = _strip(r1.rows), _strip(r2.rows)
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == pytest.approx(b[k], nan_ok=True), k
    # resume: nothing recomputed, the CSV reads back the same rows
    r3 = run_benchmark(cfg, tmp_path / "a", n_jobs=1, verbose=0)
    assert r3.n_executed == 0 and r3.n_skipped == cfg.n_runs
    assert _strip(read_results(tmp_path / "a" / "results.csv")).keys() == a.keys()
    # another setting in the same directory is refused
    with pytest.raises(ValueError, match="other settings \\(differing: n_target\\)"):
        run_benchmark(dataclasses.replace(cfg, n_target=190), tmp_path / "a", verbose=0)


@pytest.mark.slow
def test_a_directory_extends_with_another_pair_and_regime(tmp_path: Any, cheap_source_policy: Any) -> None:
    import json

    first = BenchmarkConfig(**{**TINY, "seeds": (0,), "grid": (60,)})
    run_benchmark(first, tmp_path, verbose=0)
    # a generative-only pair on top of an episodic-only one: their union is no valid config
    second = BenchmarkConfig(**{**TINY, "pairs": ("cartpole-to-psu",), "regimes": ("generative",),
                                "seeds": (0,), "grid": (60,)})
    res = run_benchmark(second, tmp_path, verbose=0)
    assert res.n_executed == len(second.plan()) and res.n_failed == 0
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["config"]["pairs"] == ["cartpole-to-psu"] and saved["previous"][0]["pairs"] == ["ip-to-cartpole"]
    assert {r["pair"] for r in read_results(tmp_path / "results.csv")} == {"ip-to-cartpole", "cartpole-to-psu"}


def test_charged_counts_and_kinds(tmp_path: Any, cheap_source_policy: Any) -> None:
    cfg = BenchmarkConfig(**{**TINY, "seeds": (0,), "grid": (60,)})
    rows = {r["arm"]: r for r in run_benchmark(cfg, tmp_path, verbose=0).rows}
    assert set(rows) == {"random-episodes", "eps-greedy", "nearest:reference", "guided:reference"}
    assert all(not r["error"] for r in rows.values()), [r["error"] for r in rows.values()]
    assert rows["random-episodes"]["charged_samples"] == 60 and rows["random-episodes"]["algorithm"] == "LSPI"
    assert rows["eps-greedy"]["charged_samples"] == 60
    # "nearest" re-uses the 80-sample pool: it is charged the pool, whatever n
    assert rows["nearest:reference"]["charged_samples"] == 80 and rows["nearest:reference"]["algorithm"] == "TrLSPI"
    assert rows["nearest:reference"]["n_distinct"] <= 80
    # the hand-coded χ costs no target samples: guided is charged its n real samples
    assert rows["guided:reference"]["charged_samples"] == 60 and rows["guided:reference"]["n_train"] == 60
    for r in rows.values():
        assert 0 < r["score"] <= 500 and r["eval_cap"] == 500


class _Swap:
    def inverse_states(self, x: np.ndarray) -> np.ndarray:
        return x[:, ::-1]

    def map_actions(self, a: np.ndarray) -> np.ndarray:
        return 1 - a


class _SignOfFirst:
    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.asarray(int(obs[0] > 0)), None


def test_guided_policy_maps_there_and_back() -> None:
    pol = _GuidedPolicy(_Swap(), _SignOfFirst(), 2, epsilon=0.0, seed=0)
    # target (a, b) -> source (b, a); π*_s acts on b's sign; action map flips it
    assert pol(np.array([-5.0, 1.0])) == 0 and pol(np.array([5.0, -1.0])) == 1
    explore = _GuidedPolicy(_Swap(), _SignOfFirst(), 2, epsilon=1.0, seed=0)
    acts = [explore(np.array([-5.0, 1.0])) for _ in range(200)]
    assert 0.3 < np.mean(acts) < 0.7


# ------------------------------------------------------------------ metrics
def _row(arm: str, n: int, seed: int, score: float, charged: int) -> dict[str, Any]:
    return dict(pair="cartpole-to-psu", regime="episodic", learner="lspi", arm=arm, n_samples=n, seed=seed,
                kind="transfer" if ":" in arm else "baseline", score=score, charged_samples=charged, error="")


def test_metrics_on_hand_made_curves() -> None:
    grid, seeds = (500, 1000, 1500, 2000), range(20)
    rows = []
    for s in seeds:
        for n in grid:
            rows.append(_row("random-episodes", n, s, float(n), n))  # score = n
            rows.append(_row("eps-greedy", n, s, float(n) / 2, n))  # weaker
            rows.append(_row("guided:reference", n, s, float(n) + 100 + s % 6, n))  # +100..105
            # charged 500 more than its n: at equal charge the baseline scores n + 500
            rows.append(_row("nearest:reference", n, s, float(n) + 500, n + 500))
    m = {x["arm"]: x for x in verdict_table(rows)}
    g = m["guided:reference"]
    gain = np.mean([100 + s % 6 for s in seeds])
    assert g["baseline"] == "random-episodes" and g["n_seeds"] == 20
    assert g["jumpstart"] == pytest.approx(gain) and g["asymptotic"] == pytest.approx(gain)
    assert g["total_reward"] == pytest.approx(gain) and 100 <= g["total_reward_low"] < g["total_reward_high"] <= 105
    assert g["verdict"] == "helps"
    assert g["transfer_ratio"] == pytest.approx(np.median([(5000 + 400 + 4 * (s % 6)) / 5000 for s in seeds]))
    assert g["time_to_threshold"] == 1500 and g["baseline_time_to_threshold"] == 1500  # threshold 1300
    n = m["nearest:reference"]
    # only n = 500, 1000, 1500 are compared (charged 2,000 is the grid's end; 2,500 is beyond)
    assert n["n_compared"] == 3 and n["total_reward"] == pytest.approx(0.0)
    assert n["verdict"] == "no detectable difference" and math.isnan(n["asymptotic"])


def test_metrics_need_enough_seeds_and_flag_harm() -> None:
    rows = [_row("random-episodes", n, s, 100.0, n) for s in range(19) for n in (500, 1000)]
    rows += [_row("guided:reference", n, s, 50.0, n) for s in range(19) for n in (500, 1000)]
    out = transfer_metrics(rows, "cartpole-to-psu", "episodic", "lspi", "guided:reference")
    assert out["verdict"].startswith("not measured (paired seeds 19 < 20)")
    rows += [_row("random-episodes", n, s, 100.0, n) for s in range(19, 22) for n in (500, 1000)]
    rows += [_row("guided:reference", n, s, 50.0 - s, n) for s in range(19, 22) for n in (500, 1000)]
    assert transfer_metrics(rows, "cartpole-to-psu", "episodic", "lspi", "guided:reference")["verdict"] == "hurts"


# ------------------------------------------------------------------ CLI
def test_cli_refuses_bad_input_before_any_run(tmp_path: Any, capsys: pytest.CaptureFixture[str]) -> None:
    from gym_transfer.cli import main

    with pytest.raises(SystemExit):
        main(["benchmark", "--pairs", "ip-to-cartpole", "--regime", "generative", "--out", str(tmp_path / "x")])
    assert "cannot run the 'generative' regime" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_cli_tiny_run_writes_the_report(tmp_path: Any, cheap_source_policy: Any) -> None:
    from gym_transfer.cli import main

    out = tmp_path / "bench"
    code = main(["benchmark", "--pairs", "ip-to-cartpole", "--mappings", "reference", "--grid", "60,120",
                 "--seeds", "5", "--eval-episodes", "2", "--target-samples", "80", "--source-samples", "80",
                 "--out", str(out), "--quiet"])
    assert code == 0
    for name in ("results.csv", "config.json", "pair_ip-to-cartpole.png", "aggregate.png", "metrics.csv", "verdicts.md"):
        assert (out / name).exists(), name
    text = (out / "verdicts.md").read_text()
    assert "Inverted Pendulum → CartPole" in text and "χ-guided episodes (hand-coded χ)" in text


def test_dynamics_learned_mapping_arms_charges_and_artefact(tmp_path: Any, cheap_source_policy: Any) -> None:
    # The dynamics-consistent χ is learned (fit_mapping, once per pair, regime and seed,
    # saved), invertible (so it has a guided arm) and charged its target samples in every
    # arm, unlike the hand-coded χ.
    from gym_transfer.benchmark.runs import build_mapping, mapping_path

    cfg = BenchmarkConfig(**{**TINY, "mappings": ("dynamics",), "seeds": (0,), "grid": (60,)})
    assert cfg.arms("ip-to-cartpole", "episodic") == ("random-episodes", "eps-greedy", "nearest:dynamics",
                                                      "guided:dynamics")
    assert BenchmarkConfig(pairs=("mc-to-psu",), mappings=("paper", "dynamics")).arms("mc-to-psu", "episodic") == (
        "random-episodes", "eps-greedy", "nearest:paper", "nearest:dynamics", "guided:dynamics")
    rows = {r["arm"]: r for r in run_benchmark(cfg, tmp_path, verbose=0).rows}
    assert all(not r["error"] for r in rows.values()), [r["error"] for r in rows.values()]
    assert rows["nearest:dynamics"]["charged_samples"] == 80  # the pool, which also fit χ
    assert rows["guided:dynamics"]["charged_samples"] == 60 + 80 and rows["guided:dynamics"]["n_train"] == 60
    assert rows["guided:dynamics"]["chi_fit_time_s"] > 0
    path = mapping_path(tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0)
    assert path.exists() and path.with_suffix(".json").exists()
    # loaded back: the same map, with its pool attached again for "nearest"
    loaded, _ = build_mapping(cfg, tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0)
    path.unlink()
    refit, _ = build_mapping(cfg, tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0)
    x = np.random.default_rng(0).uniform(-1, 1, size=(7, 2))
    np.testing.assert_allclose(loaded.map_states(x), refit.map_states(x), rtol=0, atol=1e-12)
    assert len(loaded.target_) == 80 and np.array_equal(loaded.action_map_, refit.action_map_)


def test_a_saved_chi_is_refitted_when_the_mapping_code_changes(tmp_path: Any, cheap_source_policy: Any,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    # A saved χ is keyed by the settings that fit it and by the mapping code's checksum:
    # with the same code it is loaded (not refitted), after a change it is fitted again
    # (stale fits were silently reused after a learner change).
    import json

    from gym_transfer.benchmark import runs
    from gym_transfer.benchmark.runs import build_mapping, mapping_path

    cfg = BenchmarkConfig(**{**TINY, "mappings": ("dynamics",), "seeds": (0,), "grid": (60,)})
    build_mapping(cfg, tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0)
    meta = mapping_path(tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0).with_suffix(".json")
    first = json.loads(meta.read_text())
    assert first["code"] == runs.code_revision() and len(first["code"]) == 8
    fits: list[int] = []
    import gym_transfer.mapping as mapping_pkg  # build_mapping imports fit_mapping from here when it fits

    original = mapping_pkg.fit_mapping
    monkeypatch.setattr(mapping_pkg, "fit_mapping", lambda *a, **k: (fits.append(1), original(*a, **k))[1])
    build_mapping(cfg, tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0)
    assert fits == []  # same code: loaded
    monkeypatch.setattr(runs, "code_revision", lambda: "0badc0de")
    build_mapping(cfg, tmp_path, "ip-to-cartpole", "episodic", "dynamics", 0)
    assert fits == [1] and json.loads(meta.read_text())["code"] == "0badc0de"
