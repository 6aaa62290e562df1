"""SweepConfig, seeding and the bootstrap statistics (pure, synthetic data)."""

from __future__ import annotations

import numpy as np
import pytest

from gym_transfer.experiments import (
    PAPER_GRID,
    SweepConfig,
    bootstrap_ci,
    paired_bootstrap,
    parse_grid,
)
from gym_transfer.experiments.seeding import artefact_seeds, eval_seed, run_seed


def test_defaults_are_the_papers():
    cfg = SweepConfig()
    assert cfg.grid == PAPER_GRID == tuple(range(500, 20001, 500))
    assert (cfg.n_source, cfg.n_target, cfg.max_control_steps) == (5000, 2000, 3000)
    assert len(cfg.seeds) >= 10
    assert cfg.methods == ("random-uniform", "random-episodes", "trlspi-nearest", "trlspi-simulate")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid": ()}, "'grid' parameter of SweepConfig must be non-empty"),
        ({"grid": (500, 500)}, "free of duplicates"),
        ({"grid": (0,)}, r"'grid' parameter of SweepConfig must be an int >= 1"),
        ({"seeds": (-1,)}, r"'seeds' parameter of SweepConfig must be an int >= 0"),
        ({"chi_scheme": "grid"}, "'chi_scheme' parameter of SweepConfig must be one of"),
        ({"n_eval_episodes": 0}, "'n_eval_episodes' parameter of SweepConfig"),
        ({"fixed_n_window": (10, 5)}, "'fixed_n_window'"),
        ({"methods": ()}, "'methods' parameter of SweepConfig must be non-empty"),
    ],
)
def test_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SweepConfig(**kwargs)


def test_config_rejects_non_json_kwargs():
    with pytest.raises(TypeError, match="'lspi_kwargs' parameter of SweepConfig must be JSON-serialisable"):
        SweepConfig(lspi_kwargs={"basis": object()})


def test_config_round_trip_and_result_key():
    cfg = SweepConfig(grid=(1000, 500), seeds=(3, 1), lspi_kwargs={"max_iter": 7})
    assert cfg.grid == (500, 1000)  # sorted
    assert SweepConfig.from_dict(cfg.to_dict()) == cfg
    wider = cfg.replace(grid=(500, 1000, 1500), seeds=(1, 2, 3), methods=("random-uniform",))
    assert wider.result_key() == cfg.result_key()  # extending a sweep keeps its rows valid
    assert cfg.replace(n_eval_episodes=3).result_key() != cfg.result_key()
    with pytest.raises(ValueError, match="Unknown SweepConfig fields"):
        SweepConfig.from_dict({"grdi": [1]})


def test_parse_grid():
    assert parse_grid("500:20000:500") == PAPER_GRID
    assert parse_grid("4000, 2000") == (2000, 4000)
    for bad in ("500:100:1", "a:b:c", "1:2", "", "0,5", "5,5"):
        with pytest.raises(ValueError, match="grid"):
            parse_grid(bad)


def test_seeds_are_stable_and_distinct():
    assert run_seed(0, 1, 500, "trlspi-nearest") == run_seed(0, 1, 500, "trlspi-nearest")
    seeds = {run_seed(0, s, n, m) for s in range(3) for n in (500, 1000) for m in ("a", "b")}
    assert len(seeds) == 12
    assert eval_seed(0, 1, 500) != eval_seed(0, 1, 1000) != eval_seed(1, 1, 1000)
    a = artefact_seeds(0, 0)
    assert len(set(a.values())) == len(a) and a == artefact_seeds(0, 0) != artefact_seeds(0, 1)
    # a golden value: a change of the derivation would silently change every sweep
    assert run_seed(0, 0, 500, "random-uniform") == 4153358866


def test_bootstrap_ci_covers_the_mean():
    rng = np.random.default_rng(0)
    x = rng.normal(10.0, 2.0, size=200)
    ci = bootstrap_ci(x)
    assert ci.low < ci.mean < ci.high and ci.n == 200
    assert ci.mean == pytest.approx(x.mean())
    # standard error of the mean is 2/sqrt(200) ≈ 0.14: the 95% interval is about ±0.28
    assert 0.4 < ci.high - ci.low < 0.7
    assert bootstrap_ci(x) == ci  # seeded
    nan = bootstrap_ci([np.nan, np.nan])
    assert nan.n == 0 and np.isnan(nan.mean)
    assert bootstrap_ci([3.0]) == bootstrap_ci([3.0, np.nan])
    with pytest.raises(ValueError, match="'level' parameter of bootstrap_ci"):
        bootstrap_ci(x, level=1.0)


def test_paired_bootstrap_signs():
    rng = np.random.default_rng(1)
    assert paired_bootstrap(rng.normal(5.0, 1.0, size=10)).sign == 1
    assert paired_bootstrap(rng.normal(-5.0, 1.0, size=10)).sign == -1
    t = paired_bootstrap(rng.normal(0.0, 1.0, size=(10, 4)))
    assert t.sign == 0 and t.p_value > 0.05 and t.n_pairs == 10


def test_paired_bootstrap_resamples_seeds_as_units():
    # a seed effect shared across sample counts: resampling rows keeps it together,
    # so the interval is as wide as for the seed means alone
    seed_effect = np.array([-3.0, -1.0, 1.0, 3.0, 2.0, -2.0])
    d = seed_effect[:, None] + np.zeros((6, 5))
    t_rows = paired_bootstrap(d)
    t_means = paired_bootstrap(seed_effect)
    assert t_rows.low == pytest.approx(t_means.low) and t_rows.high == pytest.approx(t_means.high)
    # seeds with nothing measured are dropped, NaN cells ignored
    d2 = np.vstack([d, np.full((1, 5), np.nan)])
    d2[0, 0] = np.nan
    assert paired_bootstrap(d2).n_pairs == 6
    with pytest.raises(ValueError, match="1-D or 2-D"):
        paired_bootstrap(np.zeros((2, 2, 2)))
