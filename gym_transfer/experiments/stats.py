"""Bootstrap statistics of a sweep: intervals per point and paired tests over seeds.

Seeds are the unit of resampling: within a seed, all methods share π*_s, χ and the
evaluation start states, so the paired difference (method A − method B at the same seed)
removes that shared variation. Percentile bootstrap (Efron & Tibshirani 1993, ch. 13).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gym_transfer._validation import check_in_range, check_positive_int, check_random_state

__all__ = ["BootstrapCI", "PairedTest", "bootstrap_ci", "paired_bootstrap"]

_OWNER_CI = "bootstrap_ci"
_OWNER_PAIRED = "paired_bootstrap"


@dataclass(frozen=True)
class BootstrapCI:
    """Mean of a sample and its percentile-bootstrap interval."""

    mean: float
    low: float
    high: float
    n: int


@dataclass(frozen=True)
class PairedTest:
    """A paired bootstrap over seeds of the mean difference A − B.

    Attributes
    ----------
    mean : float
        Mean of the differences (over seeds, and over sample counts if several).
    low, high : float
        The percentile interval at ``level``.
    p_value : float
        Two-sided bootstrap p-value of "mean difference = 0" (twice the smaller tail mass
        of the bootstrap distribution beyond 0, at most 1).
    n_pairs : int
        Seeds that entered.
    """

    mean: float
    low: float
    high: float
    p_value: float
    n_pairs: int
    level: float = 0.95

    @property
    def sign(self) -> int:
        """+1 if the interval lies above 0, -1 if below, 0 if it contains 0."""
        if self.low > 0:
            return 1
        if self.high < 0:
            return -1
        return 0


def bootstrap_ci(
    values: np.ndarray | list[float], *, level: float = 0.95, n_boot: int = 10_000,
    random_state: int | np.random.Generator | None = 0,
) -> BootstrapCI:
    """Percentile-bootstrap interval of the mean of ``values`` (NaNs dropped).

    Parameters
    ----------
    values : array-like of shape (n,)
    level : float in (0, 1)
    n_boot : int
    random_state : int, Generator or None

    Returns
    -------
    BootstrapCI
        NaN mean and bounds for an empty sample; a zero-width interval for one value.

    Examples
    --------
    >>> ci = bootstrap_ci([1.0, 2.0, 3.0, 4.0])
    >>> ci.mean, ci.low <= 2.5 <= ci.high
    (2.5, True)
    """
    check_in_range(level, "level", _OWNER_CI, 0.0, 1.0, low_closed=False, high_closed=False)
    check_positive_int(n_boot, "n_boot", _OWNER_CI)
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[~np.isnan(x)]
    if x.size == 0:
        return BootstrapCI(float("nan"), float("nan"), float("nan"), 0)
    rng = check_random_state(random_state, "random_state", _OWNER_CI)
    idx = rng.integers(0, x.size, size=(n_boot, x.size))
    boot = x[idx].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
    return BootstrapCI(float(x.mean()), float(lo), float(hi), int(x.size))


def paired_bootstrap(
    differences: np.ndarray, *, level: float = 0.95, n_boot: int = 10_000,
    random_state: int | np.random.Generator | None = 0,
) -> PairedTest:
    """Paired bootstrap over seeds of the mean of ``differences``.

    Parameters
    ----------
    differences : array-like of shape (n_seeds,) or (n_seeds, n_points)
        A − B per seed (and per sample count). Rows (seeds) are resampled together, so the
        correlation across sample counts within a seed is kept; the statistic is the mean
        over all non-NaN entries. Seeds with no finite entry are dropped.
    level, n_boot, random_state
        As :func:`bootstrap_ci`.

    Returns
    -------
    PairedTest

    Examples
    --------
    >>> t = paired_bootstrap([3.0, 5.0, 4.0, 6.0, 5.0])
    >>> t.sign, t.mean
    (1, 4.6)
    """
    check_in_range(level, "level", _OWNER_PAIRED, 0.0, 1.0, low_closed=False, high_closed=False)
    check_positive_int(n_boot, "n_boot", _OWNER_PAIRED)
    d = np.asarray(differences, dtype=np.float64)
    if d.ndim == 1:
        d = d[:, None]
    if d.ndim != 2:
        raise ValueError(f"differences must be 1-D or 2-D. Got shape {d.shape} instead.")
    d = d[~np.all(np.isnan(d), axis=1)]
    n = d.shape[0]
    if n == 0:
        nan = float("nan")
        return PairedTest(nan, nan, nan, nan, 0, level)
    rng = check_random_state(random_state, "random_state", _OWNER_PAIRED)
    finite = ~np.isnan(d)
    sums = np.where(finite, d, 0.0).sum(axis=1)
    counts = finite.sum(axis=1)
    idx = rng.integers(0, n, size=(n_boot, n))
    boot = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)  # mean over all resampled entries
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
    p = min(1.0, 2.0 * min(np.mean(boot <= 0.0), np.mean(boot >= 0.0)))
    return PairedTest(float(sums.sum() / counts.sum()), float(lo), float(hi), float(p), n, level)
