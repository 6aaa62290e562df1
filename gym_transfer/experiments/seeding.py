"""Seeds for every random choice of a sweep, derived with ``numpy.random.SeedSequence``.

A run's seeds depend only on ``(base_seed, seed, n, method)``, never on the order runs
execute in or on the worker that runs them, so a resumed or parallel sweep gives the same
rows as a sequential one. Method names enter through CRC-32 (stable across processes,
unlike Python's salted ``hash``).
"""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["derive_seed", "artefact_seeds", "run_seed", "eval_seed"]

# First spawn-key element: which stage of the sweep a seed is for.
_ARTEFACT, _RUN, _EVAL = 0, 1, 2
ARTEFACT_STAGES = ("sarsa", "chi_source", "chi_target", "chi_fit", "source_pool", "target_pool")


def derive_seed(base_seed: int, *key: int) -> int:
    """A 32-bit seed from ``SeedSequence(base_seed, spawn_key=key)``.

    Examples
    --------
    >>> derive_seed(0, 1, 2) == derive_seed(0, 1, 2) != derive_seed(0, 2, 1)
    True
    """
    ss = np.random.SeedSequence(entropy=int(base_seed), spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _name_key(name: str) -> int:
    return zlib.crc32(name.encode("utf-8"))


def artefact_seeds(base_seed: int, seed: int) -> dict[str, int]:
    """Seeds of a seed index's shared artefacts (π*_s, χ's samples and fit, the source pool)."""
    return {
        stage: derive_seed(base_seed, _ARTEFACT, seed, i) for i, stage in enumerate(ARTEFACT_STAGES)
    }


def run_seed(base_seed: int, seed: int, n: int, method: str) -> int:
    """Seed of one run's own randomness (its samples, LSPI, TrLSPI's draws)."""
    return derive_seed(base_seed, _RUN, seed, n, _name_key(method))


def eval_seed(base_seed: int, seed: int, n: int) -> int:
    """Seed of the evaluation episodes; shared by all methods at ``(seed, n)`` so that the
    paired comparison across methods sees the same start states."""
    return derive_seed(base_seed, _EVAL, seed, n)
