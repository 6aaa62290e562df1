"""gym-transfer: reinforcement-learning transfer between tasks whose state and action
spaces differ, through a learned inter-task mapping χ.

Implements Bou Ammar, Taylor, Tuyls and Weiss, "Reinforcement Learning Transfer using a
Sparse Coded Inter-Task Mapping": sparse coding of (s, a, s') triplets, an L1 sparse
projection, nearest-neighbour pairing and a sparse pseudo-input Gaussian process give χ;
TrLSPI uses χ to hand LSPI good samples in the target task.

``import gym_transfer`` registers the environments (idempotently)::

    >>> import gymnasium as gym
    >>> import gym_transfer
    >>> env = gym.make("PoleSwingUp-v0")

Heavy pieces (torch, cvxpy, SB3) are imported on first use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from gym_transfer.envs import register_envs
from gym_transfer.transitions import Transitions, collect_transitions

__version__ = "0.1.0"

register_envs()

# name -> module that defines it; resolved lazily by __getattr__ (PEP 562).
_LAZY = {
    "InterTaskMapping": "gym_transfer.mapping",
    "SparseGP": "gym_transfer.mapping",
    "LSPI": "gym_transfer.agents",
    "TrLSPI": "gym_transfer.agents",
    "SarsaLambda": "gym_transfer.agents",
    "evaluate": "gym_transfer.agents",
    "prefill_replay_buffer": "gym_transfer.sb3",
    "TransferPrefillCallback": "gym_transfer.sb3",
    "TransferReplayBuffer": "gym_transfer.sb3",
    "EvalResult": "gym_transfer.agents",
}

# The public API. SparseGP (χ's regressor; public in gym_transfer.mapping), register_envs
# (called above; public in gym_transfer.envs) and __version__ stay attributes, not part of it.
__all__ = ["Transitions", "collect_transitions", *(name for name in _LAZY if name != "SparseGP")]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gym_transfer' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


if TYPE_CHECKING:  # pragma: no cover
    from gym_transfer.agents import LSPI, EvalResult, SarsaLambda, TrLSPI, evaluate  # noqa: F401
    from gym_transfer.mapping import InterTaskMapping, SparseGP  # noqa: F401
    from gym_transfer.sb3 import (  # noqa: F401
        TransferPrefillCallback,
        TransferReplayBuffer,
        prefill_replay_buffer,
    )
