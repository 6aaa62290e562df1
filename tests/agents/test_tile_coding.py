"""Tile coder: one active tile per tiling, no collisions, batch == single path."""

from __future__ import annotations

import numpy as np
import pytest

from gym_transfer.agents.tile_coding import TileCoder


def test_indices_in_range_one_per_tiling_and_distinct_per_tiling():
    tc = TileCoder([-1.2, -0.07], [0.6, 0.07], n_tilings=8, tiles_per_dim=8)
    assert tc.n_features == 8 * 9 * 9
    x = np.random.default_rng(0).uniform([-1.2, -0.07], [0.6, 0.07], size=(2000, 2))
    idx = tc.indices(x)
    assert idx.shape == (2000, 8) and idx.min() >= 0 and idx.max() < tc.n_features
    # tiling t owns indices [t * 81, (t + 1) * 81): never shared between tilings
    np.testing.assert_array_equal(idx // 81, np.broadcast_to(np.arange(8), idx.shape))
    for i in range(50):
        np.testing.assert_array_equal(tc.index_one(x[i]), idx[i])


def test_hand_computed_1d_and_asymmetric_offsets():
    tc = TileCoder([0.0], [1.0], n_tilings=2, tiles_per_dim=2)
    # tiling 0 unshifted: tiles at [0, .5), [.5, 1]; tiling 1 shifted by half a tile.
    assert tc.indices(np.array([[0.1], [0.3], [0.6], [1.0]])).tolist() == [[0, 3], [0, 4], [1, 4], [2, 5]]
    tc2 = TileCoder([0, 0], [1, 1], n_tilings=4, tiles_per_dim=4)
    np.testing.assert_allclose(tc2.offsets_[1], [0.25, 0.75])  # displacement (1, 3) / 4


def test_random_offsets_are_seeded_and_errors():
    a = TileCoder([0.0], [1.0], 4, 4, offsets="random", random_state=0).offsets_
    np.testing.assert_array_equal(a, TileCoder([0.0], [1.0], 4, 4, offsets="random", random_state=0).offsets_)
    with pytest.raises(ValueError, match="'offsets' parameter of TileCoder must be one of"):
        TileCoder([0.0], [1.0], offsets="uniform")
    with pytest.raises(ValueError, match="'low/high' parameter of TileCoder"):
        TileCoder([1.0], [0.0])
