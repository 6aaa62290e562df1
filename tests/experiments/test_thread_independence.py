"""Same seed, same result whatever the caller's threads, n_jobs or process placement (issue 12)."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
import torch
from _sweep_rows import TIMING
from threadpoolctl import threadpool_limits

from gym_transfer.experiments import COLUMNS, SweepConfig, read_rows, run_sweep
from gym_transfer.experiments.pipeline import artefact_dir
from gym_transfer.mapping.spgp import SparseGP


@contextlib.contextmanager
def caller_threads(n: int):
    """What a user's process may have set: n BLAS / OpenMP threads and n torch threads."""
    prev = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        with threadpool_limits(limits=n):
            yield
    finally:
        torch.set_num_threads(prev)


def test_sparse_gp_does_not_depend_on_the_callers_threads():
    # 100 pseudo-inputs, 100 L-BFGS steps: with 4 threads torch's sums split differently
    # and the fit drifted by ~2e-5 before the fit pinned its threads
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 5))
    Y = np.sin(X @ rng.normal(size=(5, 9))) + 0.1 * rng.normal(size=(500, 9))
    preds = []
    for n in (1, 4):
        with caller_threads(n):
            gp = SparseGP(n_pseudo_inputs=100, max_iter=100, random_state=0).fit(X, Y)
            preds.append(gp.predict(X[:50], return_std=True))
    np.testing.assert_array_equal(preds[0][0], preds[1][0])
    np.testing.assert_array_equal(preds[0][1], preds[1][1])


def _cells(rows):
    return {
        (r["method"], int(r["n_samples"]), int(r["seed"])): {k: r[k] for k in COLUMNS if k not in TIMING}
        for r in rows
    }


def _same(x, y) -> bool:
    return x == y or (isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y))


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_sweep_rows_and_artefacts_do_not_depend_on_n_jobs(tmp_path):
    # n_jobs=1 computes in this process with the caller's 4 threads, n_jobs=2 in two loky
    # workers (joblib gives each cpu_count // 2 threads); before the fix, the per-seed χ
    # (built outside any thread limit) differed and so did the transfer rows
    cfg = SweepConfig(
        methods=("random-uniform", "trlspi-nearest"), grid=(200, 400), seeds=(0, 1), n_eval_episodes=3,
        max_control_steps=400, n_source=300, n_target=500, sarsa_episodes=20,
        mapping_kwargs={"n_atoms": 20, "n_pseudo_inputs": 100, "gp_max_iter": 100, "sc_max_iter": 5},
    )
    with caller_threads(4):
        one = run_sweep(cfg, tmp_path / "one", n_jobs=1, verbose=0)
    two = run_sweep(cfg, tmp_path / "two", n_jobs=2, backend="loky", verbose=0)
    assert one.n_failed == two.n_failed == 0
    a, b = _cells(read_rows(one.csv_path)), _cells(read_rows(two.csv_path))
    assert a.keys() == b.keys() and len(a) == cfg.n_runs == 8
    differing = [(key, col, a[key][col], b[key][col]) for key in a for col in a[key] if not _same(a[key][col], b[key][col])]
    assert differing == []
    for seed in cfg.seeds:
        with np.load(artefact_dir(one.out_dir, seed) / "mapping.npz") as x, np.load(
            artefact_dir(two.out_dir, seed) / "mapping.npz"
        ) as y:
            arrays = [k for k in x.files if k != "__meta__"]
            assert arrays and set(arrays) == set(y.files) - {"__meta__"}
            for k in arrays:
                np.testing.assert_array_equal(x[k], y[k], err_msg=f"seed {seed}, {k}")


def test_threads_per_run_is_deprecated(tmp_path):
    cfg = SweepConfig(methods=("random-uniform",), grid=(200,), seeds=(0,), n_eval_episodes=2, max_control_steps=50)
    with pytest.warns(FutureWarning, match="'threads_per_run' parameter of run_sweep has no effect") as rec:
        res = run_sweep(cfg, tmp_path, threads_per_run=2, verbose=0)
    assert res.n_failed == 0
    assert [w.filename for w in rec if issubclass(w.category, FutureWarning)] == [__file__]  # the user's line
