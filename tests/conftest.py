"""Shared test set-up: headless rendering, single-threaded torch (2-core CI)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
# Multi-threaded BLAS is far slower than one thread on small shared cores (measured 60x
# on LSPI fits with 3,000 samples), and the tests run with other processes around.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_tmp(tmp_path_factory: pytest.TempPathFactory) -> None:
    """SB3's logger otherwise makes tempdir/SB3-<date> per learn() and never removes it."""
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3_logs"))

if "MUTANT_UNDER_TEST" in os.environ:  # under mutmut (tests/mutation/run_mutmut.py; "" for its clean run)
    # mutmut calls every mutated function through its trampoline, a frame outside the
    # package, where gym_transfer._warnings.warn would stop: skip it too, so the tests
    # that check a warning names the caller's line see the same line as without mutmut.
    import mutmut.mutation.trampoline as _trampoline

    import gym_transfer._warnings as _gw

    _gw._SKIP = (*_gw._SKIP, os.path.abspath(_trampoline.__file__))
