"""Shared test set-up: headless rendering, single-threaded torch (2-core CI)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
# Multi-threaded BLAS is far slower than one thread on small shared cores (measured 60x
# on LSPI fits with 3,000 samples), and the tests run with other processes around.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import torch  # noqa: E402

torch.set_num_threads(1)
