"""Pieces shared by the environments: batch checks, reset-state checks, lazy pygame.

The physics of each env is written once, in terms of a tiny "ops" namespace, so the
same equations run on Python floats (``math``; the fast single-step path of ``step``)
and on NumPy arrays (the vectorised ``dynamics``). See :data:`SCALAR_OPS` and
:data:`ARRAY_OPS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np

from gym_transfer._validation import param_error

__all__ = [
    "SCALAR_OPS",
    "ARRAY_OPS",
    "check_batch",
    "check_real_array",
    "check_reset_state",
    "check_action",
    "import_pygame",
    "render_frame",
    "close_render",
]


def _scalar_clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def _scalar_where(cond: bool, a: float, b: float) -> float:
    return a if cond else b


#: Operations on Python floats (single step). ``|``/``&`` work on bools as on arrays.
SCALAR_OPS = SimpleNamespace(cos=math.cos, sin=math.sin, clip=_scalar_clip, where=_scalar_where)
#: The same operations on NumPy arrays (batches).
ARRAY_OPS = SimpleNamespace(cos=np.cos, sin=np.sin, clip=np.clip, where=np.where)


def check_batch(
    states: Any, actions: Any, d: int, n_actions: int, owner: str
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a batch ``states (n, d)``, ``actions (n,)`` of action indices."""
    try:
        s = np.asarray(states, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise param_error("states", owner, "an array of real numbers", type(states).__name__, TypeError) from exc
    if s.ndim != 2 or s.shape[1] != d:
        raise param_error("states", owner, f"of shape (n, {d})", f"shape {s.shape}")
    if not np.all(np.isfinite(s)):
        raise param_error("states", owner, "finite (no NaN or inf)", f"{int(s.size - np.isfinite(s).sum())} non-finite values")
    a = np.asarray(actions)
    if a.shape != (s.shape[0],):
        raise param_error("actions", owner, f"of shape ({s.shape[0]},) like states", f"shape {a.shape}")
    if a.size and not np.issubdtype(a.dtype, np.integer):
        raise param_error("actions", owner, "integer action indices", f"dtype {a.dtype}", TypeError)
    if a.size and (a.min() < 0 or a.max() >= n_actions):
        raise param_error("actions", owner, f"action indices in [0, {n_actions})", f"values in [{a.min()}, {a.max()}]")
    return s, a.astype(np.int64, copy=False)


def check_action(action: Any, n_actions: int, owner: str) -> int:
    """Return ``action`` as an int in ``[0, n_actions)`` or raise ``ValueError``.

    Python/NumPy integers and 0-d / shape-(1,) integer arrays are accepted, as
    ``Discrete.contains`` does; floats and booleans are not.
    """
    if type(action) is int or isinstance(action, np.integer):  # the fast, common case
        a = int(action)
    elif (
        isinstance(action, np.ndarray)
        and action.size == 1
        and action.ndim <= 1
        and np.issubdtype(action.dtype, np.integer)
    ):
        a = int(action.reshape(()))
    else:
        raise param_error("action", owner, f"an integer in [0, {n_actions})", action)
    if not 0 <= a < n_actions:
        raise param_error("action", owner, f"an integer in [0, {n_actions})", action)
    return a


def check_real_array(value: Any, name: str, owner: str) -> np.ndarray:
    """``np.asarray(value)``, refused unless its dtype is integer or real: float64 conversion would parse
    strings, take booleans as 0/1 and drop imaginary parts without a word."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise param_error(name, owner, "an array of real numbers", type(value).__name__, TypeError) from exc
    if raw.dtype.kind not in "iuf":
        raise param_error(name, owner, "an array of real numbers", f"dtype {raw.dtype}", TypeError)
    return raw


def check_reset_state(
    state: Any, low: np.ndarray, high: np.ndarray, owner: str
) -> np.ndarray:
    """Validate ``options["state"]``: shape (d,), finite, inside ``[low, high]``."""
    name = "options['state']"
    s = np.array(check_real_array(state, name, owner), dtype=np.float64)
    if s.shape != low.shape:
        raise param_error(name, owner, f"of shape {low.shape}", f"shape {s.shape}")
    if not np.all(np.isfinite(s)):
        raise param_error(name, owner, "finite (no NaN or inf)", s.tolist())
    if np.any(s < low) or np.any(s > high):
        raise param_error(
            name, owner, f"inside the observation space [{low.tolist()}, {high.tolist()}]", s.tolist()
        )
    return s


def import_pygame() -> Any:
    """Import pygame(-ce) lazily; the error names the extra that installs it."""
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(
            'Rendering needs pygame-ce, which is not installed: pip install "gym-transfer[render]"'
        ) from exc
    return pygame


def render_frame(env: Any, draw: Callable[[Any, Any, Any], None], env_id: str) -> np.ndarray | None:
    """The pygame frame shared by the envs: set-up, a white canvas, ``draw``, presentation.

    ``env`` needs ``render_mode``, ``screen``, ``clock``, ``screen_width``,
    ``screen_height`` and ``metadata["render_fps"]``. ``draw(surf, pygame, gfxdraw)``
    paints the scene on ``surf`` with y pointing up (the canvas is flipped afterwards).
    Returns the RGB array of shape (screen_height, screen_width, 3) for ``"rgb_array"``,
    None for ``"human"`` and for no render mode (with Gymnasium's usual warning).
    """
    if env.render_mode is None:
        import gymnasium as gym

        gym.logger.warn(
            "You are calling render method without specifying any render mode, "
            f'e.g. gym.make("{env_id}", render_mode="rgb_array").'
        )
        return None
    pygame = import_pygame()
    from pygame import gfxdraw

    if env.screen is None:
        pygame.display.init()
        if env.render_mode == "human":
            env.screen = pygame.display.set_mode((env.screen_width, env.screen_height))
        else:
            env.screen = pygame.Surface((env.screen_width, env.screen_height))
    if env.clock is None:
        env.clock = pygame.time.Clock()
    surf = pygame.Surface((env.screen_width, env.screen_height))
    surf.fill((255, 255, 255))
    draw(surf, pygame, gfxdraw)
    surf = pygame.transform.flip(surf, False, True)
    env.screen.blit(surf, (0, 0))
    if env.render_mode == "human":
        pygame.event.pump()
        env.clock.tick(env.metadata["render_fps"])
        pygame.display.flip()
        return None
    return np.transpose(np.array(pygame.surfarray.pixels3d(env.screen)), axes=(1, 0, 2))


def close_render(env: Any) -> None:
    """Close the pygame window of ``env`` if one was opened."""
    if env.screen is not None:
        pygame = import_pygame()
        pygame.display.quit()
        pygame.quit()
        env.screen = None
        env.clock = None
