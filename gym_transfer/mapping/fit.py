"""One entry point for every inter-task mapping learner: :func:`fit_mapping`.

>>> from gym_transfer.mapping import MAPPING_METHODS
>>> MAPPING_METHODS
('paper', 'gromov-wasserstein', 'dynamics')

``"paper"`` (the default) is Bou Ammar et al.'s χ, :class:`InterTaskMapping`, unchanged;
the others go beyond the paper and are measured in ``docs/correspondence.md``
(``benchmarks/bench_correspondence.py``).
"""

from __future__ import annotations

import functools
import inspect
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from gym_transfer._validation import param_error
from gym_transfer.mapping.base import Mapping
from gym_transfer.transitions import Transitions

__all__ = ["MAPPING_METHODS", "code_revision", "fit_mapping", "mapping_class"]

#: The learners of :func:`fit_mapping`, the paper's first.
MAPPING_METHODS: tuple[str, ...] = ("paper", "gromov-wasserstein", "dynamics")


def mapping_class(method: str) -> type:
    """The estimator class behind a method name.

    ======================  ====================================================================
    ``"paper"``             :class:`~gym_transfer.mapping.InterTaskMapping` (Algs. 1–4 + SPGP)
    ``"gromov-wasserstein"`` :class:`~gym_transfer.mapping.gromov_wasserstein.GromovWassersteinMapping`
                            (entropic GW pairing + the paper's SPGP)
    ``"dynamics"``          :class:`~gym_transfer.mapping.dynamics_consistent.DynamicsConsistentMapping`
                            (affine state map + action map by dynamics consistency)
    ======================  ====================================================================

    Raises
    ------
    ValueError
        For a name not in :data:`MAPPING_METHODS`.
    """
    if method == "paper":
        from gym_transfer.mapping.inter_task import InterTaskMapping

        return InterTaskMapping
    if method == "gromov-wasserstein":
        from gym_transfer.mapping.gromov_wasserstein import GromovWassersteinMapping

        return GromovWassersteinMapping
    if method == "dynamics":
        from gym_transfer.mapping.dynamics_consistent import DynamicsConsistentMapping

        return DynamicsConsistentMapping
    raise param_error("method", "fit_mapping", f"one of {MAPPING_METHODS}", method)


def fit_mapping(
    source: Transitions,
    target: Transitions,
    method: str = "paper",
    random_state: int | np.random.Generator | None = None,
    **options: Any,
) -> Mapping:
    """Learn an inter-task mapping χ from samples of a source and a target task.

    Parameters
    ----------
    source : Transitions
        Source-task samples (the paper: 5,000 random Mountain Car transitions).
    target : Transitions
        Target-task samples (the paper: 2,000 random Pole Swing-Up transitions).
    method : str, default="paper"
        One of :data:`MAPPING_METHODS` (see :func:`mapping_class`).
    random_state : None, int or numpy Generator
        Seeds the learner: the same seed gives the same mapping.
    **options
        Constructor parameters of the method's class (e.g. ``n_atoms`` for
        ``"paper"``, ``n_subsample`` for ``"gromov-wasserstein"``, ``n_restarts`` for
        ``"dynamics"``); ``verbose`` defaults to 0 here.

    Returns
    -------
    Mapping
        Fitted. ``"dynamics"`` also satisfies
        :class:`~gym_transfer.mapping.base.InvertibleMapping`.

    Raises
    ------
    ValueError
        For an unknown ``method``.
    TypeError
        For an option the method does not take (its valid parameters are named).

    Examples
    --------
    >>> import gymnasium as gym, gym_transfer
    >>> from gym_transfer import collect_transitions
    >>> from gym_transfer.mapping import fit_mapping
    >>> env = gym.make("PoleSwingUp-v0")
    >>> src = collect_transitions(env, 400, seed=0, states="uniform")
    >>> tgt = collect_transitions(env, 400, seed=1, states="uniform")
    >>> chi = fit_mapping(src, tgt, method="dynamics", random_state=0, n_steps=20)
    >>> chi.state_matrix_.shape, chi.action_map_.shape
    ((4, 4), (2,))
    """
    cls = mapping_class(method)
    valid = [p for p in inspect.signature(cls).parameters if p != "random_state"]
    bad = sorted(set(options) - set(valid))
    if bad:
        raise param_error(f"**options ({', '.join(bad)})", "fit_mapping", f"parameters of {cls.__name__} for "
                          f"method={method!r}: {valid}", bad, TypeError)
    options.setdefault("verbose", 0)
    est = cls(random_state=random_state, **options)
    return est.fit(source, target)  # type: ignore[no-any-return]


@functools.lru_cache(maxsize=1)
def code_revision() -> str:
    """A checksum of the source of :mod:`gym_transfer.mapping`, for caches of fitted mappings.

    A saved χ is reused only while the code that fitted it is unchanged, as
    ``joblib.Memory`` invalidates a cache when its function's code changes. Coarse on
    purpose: any change to the mapping package, even a docstring, refits.

    Returns
    -------
    str
        CRC-32 of the package's ``*.py`` files (names and bytes, sorted by name), 8 hex digits.
    """
    root = Path(__file__).resolve().parent
    crc = 0
    for f in sorted(root.glob("*.py")):
        crc = zlib.crc32(f.name.encode("utf-8") + f.read_bytes(), crc)
    return f"{crc:08x}"
