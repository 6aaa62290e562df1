"""Per-dimension standardisation of triplets (part of the fitted mapping).

The two tasks' state variables differ by orders of magnitude (Mountain Car velocity
±0.07, the pole's angular velocity ±2), so every stage of χ works on standardised
triplets; the scaler learned at ``fit`` is stored with the mapping.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Standardizer"]


class Standardizer:
    """Zero mean, unit variance per column; constant columns keep scale 1.

    Parameters
    ----------
    mean : ndarray of shape (d,)
    scale : ndarray of shape (d,)
        Strictly positive.
    """

    def __init__(self, mean: np.ndarray, scale: np.ndarray) -> None:
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.asarray(scale, dtype=np.float64)

    @classmethod
    def fit(cls, X: np.ndarray) -> Standardizer:
        """Learn the column means and standard deviations of ``X`` of shape (n, d)."""
        mean = X.mean(axis=0)
        scale = X.std(axis=0)
        # A constant column (e.g. an action never varied) would divide by zero.
        scale = np.where(scale > 1e-12 * np.maximum(1.0, np.abs(mean)), scale, 1.0)
        return cls(mean, scale)

    def transform(self, X: np.ndarray) -> np.ndarray:
        """(X - mean) / scale, shape preserved."""
        return (X - self.mean) / self.scale

    def inverse_transform(self, Z: np.ndarray) -> np.ndarray:
        """Back to original units: Z * scale + mean."""
        return Z * self.scale + self.mean
