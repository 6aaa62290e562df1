"""A hashing-free tile coder (Sutton & Barto 2018, §9.5.4) over a bounded box.

``n_tilings`` grids of ``tiles_per_dim`` tiles per dimension cover ``[low, high]``;
tiling ``t`` is shifted by a fraction of a tile. The default *asymmetric* offsets follow
Miller & Glanz's displacement vector (1, 3, 5, …): tiling ``t`` is shifted by
``t · (2i + 1) / n_tilings`` tiles along dimension ``i`` (mod 1), which avoids the
diagonal artefacts of uniform offsets. ``offsets="random"`` draws them from a seeded
Generator instead. Each tiling has ``tiles_per_dim + 1`` positions per dimension (the
shift pushes points into one extra tile), so every point of the box activates exactly
one tile per tiling and indices never collide: no hashing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from gym_transfer._validation import (
    check_finite_array,
    check_positive_int,
    check_random_state,
    param_error,
)

__all__ = ["TileCoder"]


class TileCoder:
    """Map observations to the active tile of each tiling.

    Parameters
    ----------
    low, high : array-like of shape (d,)
        The box tiled; observations outside are clipped onto it.
    n_tilings : int, default=8
    tiles_per_dim : int or sequence of int, default=8
    offsets : {"asymmetric", "random"}, default="asymmetric"
    random_state : None, int or Generator
        Used only by ``offsets="random"``.

    Attributes
    ----------
    n_features : int
        ``n_tilings * prod(tiles_per_dim + 1)``, the length of a weight vector.
    offsets_ : ndarray of shape (n_tilings, d)
        Shift of each tiling, in tiles, in [0, 1).

    Examples
    --------
    >>> tc = TileCoder([0.0], [1.0], n_tilings=2, tiles_per_dim=2)
    >>> tc.n_features, tc.indices(np.array([[0.0], [0.99]])).tolist()
    (6, [[0, 3], [1, 5]])
    """

    def __init__(
        self,
        low: Sequence[float] | np.ndarray,
        high: Sequence[float] | np.ndarray,
        n_tilings: int = 8,
        tiles_per_dim: int | Sequence[int] = 8,
        offsets: Literal["asymmetric", "random"] = "asymmetric",
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        owner = "TileCoder"
        lo = check_finite_array(low, "low", owner, ndim=1)
        hi = check_finite_array(high, "high", owner, ndim=1)
        if lo.shape != hi.shape or lo.size == 0 or np.any(hi <= lo):
            raise param_error("low/high", owner, "finite 1-D arrays of one shape with low < high", (lo, hi))
        d = lo.size
        self.low, self.high, self.obs_dim = lo, hi, d
        self.n_tilings = check_positive_int(n_tilings, "n_tilings", owner)
        tiles = np.broadcast_to(np.asarray(tiles_per_dim), (d,))
        if not np.issubdtype(tiles.dtype, np.integer) or np.any(tiles < 1):
            raise param_error("tiles_per_dim", owner, f"an int >= 1 or {d} of them", tiles_per_dim)
        self.tiles_per_dim = tiles.astype(np.int64).copy()
        if offsets == "asymmetric":
            disp = 2 * np.arange(d) + 1  # Miller & Glanz displacement (1, 3, 5, ...)
            self.offsets_ = (np.arange(self.n_tilings)[:, None] * disp[None, :] / self.n_tilings) % 1.0
        elif offsets == "random":
            self.offsets_ = check_random_state(random_state, "random_state", owner).random((self.n_tilings, d))
        else:
            raise param_error("offsets", owner, "one of 'asymmetric', 'random'", offsets)
        self.offsets = offsets
        sizes = self.tiles_per_dim + 1
        self._sizes_m1 = self.tiles_per_dim.astype(np.float64)
        self._per_tiling = int(np.prod(sizes))
        # Row-major strides of a tiling's (T+1)^d grid, and each tiling's base index.
        self._strides = np.r_[np.cumprod(sizes[::-1])[:-1][::-1], 1].astype(np.int64)
        self._base = np.arange(self.n_tilings, dtype=np.int64) * self._per_tiling
        self._scale = self.tiles_per_dim / (hi - lo)

    @property
    def n_features(self) -> int:
        return self.n_tilings * self._per_tiling

    def indices(self, obs: np.ndarray) -> np.ndarray:
        """Active tile indices.

        Parameters
        ----------
        obs : ndarray of shape (n, d)

        Returns
        -------
        ndarray of shape (n, n_tilings), int64, in ``[0, n_features)``
        """
        u = (np.clip(obs, self.low, self.high) - self.low) * self._scale  # in tiles, [0, T]
        coords = np.floor(u[:, None, :] + self.offsets_[None]).astype(np.int64)  # (n, tilings, d)
        np.clip(coords, 0, self.tiles_per_dim, out=coords)
        return coords @ self._strides + self._base

    def index_one(self, obs: np.ndarray) -> np.ndarray:
        """:meth:`indices` for one observation ``(d,)`` -> ``(n_tilings,)`` (the hot path
        of on-line learning: no batch axis, few temporaries)."""
        u = (np.minimum(np.maximum(obs, self.low), self.high) - self.low) * self._scale
        coords = (u + self.offsets_).astype(np.int64)  # u + offset >= 0, so truncation = floor
        np.minimum(coords, self.tiles_per_dim, out=coords)
        return coords @ self._strides + self._base
