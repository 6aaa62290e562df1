"""State basis functions ψ(s) for linear Q-functions, and the per-action block layout.

A basis maps a batch of observations ``(n, d)`` to state features ``(n, k)``. LSPI's
state-action features (Lagoudakis & Parr 2003, §5) are per-action blocks: the feature
vector of ``(s, a)`` is ``ψ(s)`` placed in block ``a`` of a ``k * n_actions`` vector,
zeros elsewhere. That layout lives in exactly one place, :func:`action_blocks`
(and its inverse view :func:`block_weights`); everything else works with ``ψ(s)``.

Bases
-----
- :class:`RBFBasis` — Gaussian radial basis functions on a grid over the observation
  bounds (or at given centres), plus a constant, as in Lagoudakis & Parr. A 3-per-axis
  grid is the default (:func:`default_basis`), chosen by measurement on PoleSwingUp.
- :class:`PolynomialBasis` — all monomials up to ``degree`` (with cross terms); degree 2
  captures the near-linear balancing control of the pole.
- :class:`OneHotBasis` — tabular features for discrete test MDPs (state index as the
  only observation component).

Any object with ``phi(obs) -> (n, k)``, ``n_features`` and ``obs_dim`` works as a basis
for fitting and prediction; only the three classes here can be saved.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from gym_transfer._validation import check_finite_array, check_positive_int, param_error
from gym_transfer.env_protocol import sampling_bounds

__all__ = [
    "Basis",
    "PolynomialBasis",
    "RBFBasis",
    "OneHotBasis",
    "action_blocks",
    "block_weights",
    "default_basis",
    "basis_from_state",
    "env_bounds",
]


class Basis(ABC):
    """Abstract state basis: ``phi(obs (n, d)) -> (n, n_features)``."""

    #: Width d of the observations the basis accepts.
    obs_dim: int

    @property
    @abstractmethod
    def n_features(self) -> int:
        """Number k of state features."""

    @abstractmethod
    def _phi(self, obs: np.ndarray) -> np.ndarray:
        """Features of a validated ``(n, obs_dim)`` float64 batch."""

    @abstractmethod
    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON-able config and arrays that :func:`basis_from_state` rebuilds it from."""

    def phi(self, obs: np.ndarray | Sequence[float]) -> np.ndarray:
        """State features.

        Parameters
        ----------
        obs : array-like of shape (n, obs_dim) or (obs_dim,)

        Returns
        -------
        ndarray of shape (n, n_features) (or (n_features,) for a single observation)
        """
        x = np.asarray(obs, dtype=np.float64)
        single = x.ndim == 1
        x2 = x.reshape(1, -1) if single else x
        if x2.ndim != 2 or x2.shape[1] != self.obs_dim:
            raise param_error(
                "obs", type(self).__name__, f"of shape (n, {self.obs_dim}) or ({self.obs_dim},)", f"shape {x.shape}"
            )
        out = self._phi(x2)
        return out[0] if single else out

    def __repr__(self) -> str:
        cfg, _ = self.get_state()
        args = ", ".join(f"{k}={v!r}" for k, v in cfg.items() if k != "type")
        return f"{type(self).__name__}({args})"


def _bounds_pair(low: Any, high: Any, owner: str, d: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    lo = check_finite_array(low, "low", owner, ndim=1)
    hi = check_finite_array(high, "high", owner, ndim=1)
    if lo.shape != hi.shape or (d is not None and lo.shape != (d,)) or np.any(hi <= lo):
        want = f"arrays of shape ({d},)" if d is not None else "arrays of one shape"
        raise param_error("low/high", owner, f"{want} with low < high", (lo.tolist(), hi.tolist()))
    return lo, hi


class PolynomialBasis(Basis):
    """All monomials of the (optionally rescaled) observation up to a total degree.

    Parameters
    ----------
    obs_dim : int
        Width d of the observations.
    degree : int, default=2
        Highest total degree.
    interaction : bool, default=True
        Include cross terms (``x_i x_j``); ``False`` keeps only pure powers ``x_i^p``.
    include_constant : bool, default=True
        Include the constant monomial 1.
    low, high : array-like of shape (d,), optional
        When given, each component is first mapped affinely from ``[low, high]`` to
        ``[-1, 1]``. For a full polynomial this spans the same function space (the
        LSTDQ fixed point is unchanged) but keeps the LSTDQ matrix well conditioned.

    Examples
    --------
    >>> PolynomialBasis(obs_dim=2, degree=2).phi([[2.0, 3.0]]).tolist()
    [[1.0, 2.0, 3.0, 4.0, 6.0, 9.0]]
    """

    def __init__(
        self,
        obs_dim: int,
        degree: int = 2,
        *,
        interaction: bool = True,
        include_constant: bool = True,
        low: Sequence[float] | np.ndarray | None = None,
        high: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        owner = "PolynomialBasis"
        self.obs_dim = check_positive_int(obs_dim, "obs_dim", owner)
        self.degree = check_positive_int(degree, "degree", owner)
        self.interaction = bool(interaction)
        self.include_constant = bool(include_constant)
        if (low is None) != (high is None):
            raise param_error("low/high", owner, "both given or both None", (low, high))
        if low is not None:
            lo, hi = _bounds_pair(low, high, owner, self.obs_dim)
            self.low: np.ndarray | None = lo
            self.high: np.ndarray | None = hi
            self._center = (hi + lo) / 2.0
            self._half = (hi - lo) / 2.0
        else:
            self.low = self.high = None
            self._center = np.zeros(self.obs_dim)
            self._half = np.ones(self.obs_dim)
        self.exponents = self._make_exponents()
        self._totals = self.exponents.sum(axis=1)
        self._linear_vars = np.argmax(self.exponents[self._totals == 1], axis=1)
        self._recurrence = self._make_recurrence()

    def _make_exponents(self) -> np.ndarray:
        d, p = self.obs_dim, self.degree
        rows: list[tuple[int, ...]] = []
        for total in range(0 if self.include_constant else 1, p + 1):
            if total == 0:
                rows.append((0,) * d)
            elif self.interaction:
                # combinations_with_replacement gives each monomial of this degree once,
                # in lexicographic order of the variables (x0², x0x1, ..., x1², ...).
                for combo in itertools.combinations_with_replacement(range(d), total):
                    e = [0] * d
                    for i in combo:
                        e[i] += 1
                    rows.append(tuple(e))
            else:
                for i in range(d):
                    e = [0] * d
                    e[i] = total
                    rows.append(tuple(e))
        return np.array(rows, dtype=np.int64).reshape(-1, d)

    @property
    def n_features(self) -> int:
        return int(self.exponents.shape[0])

    def _make_recurrence(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """For each degree p >= 2: (columns, parent columns, variables) such that
        monomial = parent monomial of degree p - 1 times one variable. Evaluating the
        features is then ``degree`` vectorised products, no powers (fast for the small
        batches of evaluation)."""
        index = {tuple(e): j for j, e in enumerate(self.exponents.tolist())}
        steps = []
        totals = self.exponents.sum(axis=1)
        for p in range(2, self.degree + 1):
            cols, parents, variables = [], [], []
            for j in np.flatnonzero(totals == p):
                e = self.exponents[j].copy()
                i = int(np.flatnonzero(e)[-1])
                e[i] -= 1
                parent = index.get(tuple(e.tolist()))
                if parent is None:  # interaction=False: x_i^p = x_i^(p-1) * x_i always exists
                    raise AssertionError("monomial parent missing")
                cols.append(j)
                parents.append(parent)
                variables.append(i)
            steps.append((np.array(cols), np.array(parents), np.array(variables)))
        return steps

    def _phi(self, obs: np.ndarray) -> np.ndarray:
        z = (obs - self._center) / self._half
        out = np.empty((obs.shape[0], self.n_features))
        totals = self._totals
        if self.include_constant:
            out[:, 0] = 1.0
        out[:, totals == 1] = z[:, self._linear_vars]
        for cols, parents, variables in self._recurrence:
            out[:, cols] = out[:, parents] * z[:, variables]
        return out

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        cfg: dict[str, Any] = {
            "type": "PolynomialBasis",
            "obs_dim": self.obs_dim,
            "degree": self.degree,
            "interaction": self.interaction,
            "include_constant": self.include_constant,
        }
        arrays = {} if self.low is None else {"low": self.low, "high": self.high}
        return cfg, arrays  # type: ignore[return-value]


class RBFBasis(Basis):
    """Gaussian radial basis functions ``exp(-½ Σ_i ((s_i − c_i) / σ_i)²)`` plus a constant.

    Either give ``centers`` (and ``widths``), or ``low``/``high`` for a regular grid of
    ``n_centers`` points per dimension with widths equal to the grid spacing times
    ``width_scale`` (Lagoudakis & Parr's layout).

    Parameters
    ----------
    centers : array-like of shape (m, d), optional
        RBF centres.
    widths : float or array-like of shape (d,) or (m, d), optional
        Standard deviations σ per dimension (shared or per centre). Required with
        ``centers``.
    low, high : array-like of shape (d,), optional
        Bounds of the grid (used when ``centers`` is None).
    n_centers : int or sequence of int, default=3
        Grid points per dimension (a single point sits at the middle).
    width_scale : float, default=1.0
        σ_i = width_scale × grid spacing_i (half the range for a one-point axis).
    include_constant : bool, default=True
        Prepend the constant feature 1.

    Examples
    --------
    >>> b = RBFBasis(low=[-1.0], high=[1.0], n_centers=3)
    >>> b.n_features, b.phi([[0.0]]).round(3).tolist()
    (4, [[1.0, 0.607, 1.0, 0.607]])
    """

    def __init__(
        self,
        centers: np.ndarray | Sequence[Sequence[float]] | None = None,
        widths: float | np.ndarray | Sequence[float] | None = None,
        *,
        low: np.ndarray | Sequence[float] | None = None,
        high: np.ndarray | Sequence[float] | None = None,
        n_centers: int | Sequence[int] = 3,
        width_scale: float = 1.0,
        include_constant: bool = True,
    ) -> None:
        owner = "RBFBasis"
        self.include_constant = bool(include_constant)
        if centers is not None:
            c = check_finite_array(centers, "centers", owner, ndim=2)
            if c.shape[0] == 0:
                raise param_error("centers", owner, "a non-empty (m, d) array", f"shape {c.shape}")
            if widths is None:
                raise param_error("widths", owner, "given together with 'centers'", None)
            w = check_finite_array(widths, "widths", owner)
            if w.ndim < 2 and w.shape in ((), (1,), (c.shape[1],)):
                w = np.broadcast_to(w, c.shape).copy()
            if w.shape != c.shape or np.any(w <= 0):
                raise param_error(
                    "widths", owner, f"positive, a scalar or of shape ({c.shape[1]},) or {c.shape}", f"shape {w.shape}"
                )
        else:
            if low is None or high is None:
                raise param_error("centers", owner, "given, or 'low' and 'high' for a grid", None)
            lo, hi = _bounds_pair(low, high, owner)
            d = lo.size
            counts = np.asarray(n_centers)
            if counts.shape not in ((), (d,)) or not np.issubdtype(counts.dtype, np.integer) or np.any(counts < 1):
                raise param_error("n_centers", owner, f"an int >= 1 or {d} of them", n_centers)
            counts = np.broadcast_to(counts, (d,))
            if isinstance(width_scale, bool) or not isinstance(width_scale, int | float) or width_scale <= 0:
                raise param_error("width_scale", owner, "a positive real number", width_scale)
            axes, sig = [], []
            for i in range(d):
                k = int(counts[i])
                if k == 1:
                    axes.append(np.array([(lo[i] + hi[i]) / 2.0]))
                    sig.append((hi[i] - lo[i]) / 2.0)
                else:
                    axes.append(np.linspace(lo[i], hi[i], k))
                    sig.append((hi[i] - lo[i]) / (k - 1))
            c = np.array(list(itertools.product(*axes)), dtype=np.float64).reshape(-1, d)
            w = np.broadcast_to(np.asarray(sig) * float(width_scale), c.shape).copy()
        self.centers = c
        self.widths = w
        self.obs_dim = int(c.shape[1])
        # exp(-½ Σ (x−c)²/σ²) expanded so the batch needs matmuls, not an (n, m, d) array.
        inv_var = 1.0 / w**2
        self._inv_var = inv_var
        self._c_scaled = c * inv_var
        self._c_sq = np.sum(c**2 * inv_var, axis=1)

    @property
    def n_features(self) -> int:
        return int(self.centers.shape[0]) + int(self.include_constant)

    def _phi(self, obs: np.ndarray) -> np.ndarray:
        sq = (obs**2) @ self._inv_var.T - 2.0 * obs @ self._c_scaled.T + self._c_sq
        rbf = np.exp(-0.5 * np.maximum(sq, 0.0))
        if self.include_constant:
            return np.hstack([np.ones((obs.shape[0], 1)), rbf])
        return rbf

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return (
            {"type": "RBFBasis", "include_constant": self.include_constant, "n_centers": int(self.centers.shape[0])},
            {"centers": self.centers, "widths": self.widths},
        )


class OneHotBasis(Basis):
    """Tabular features: the observation is a state index in ``[0, n_states)``.

    Parameters
    ----------
    n_states : int
        Number of discrete states.
    include_constant : bool, default=False
        Append a constant 1 (makes the features linearly dependent; only for tests of
        the rank-safe solve).

    Examples
    --------
    >>> OneHotBasis(3).phi([[2.0], [0.0]]).tolist()
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    """

    obs_dim = 1

    def __init__(self, n_states: int, *, include_constant: bool = False) -> None:
        self.n_states = check_positive_int(n_states, "n_states", "OneHotBasis")
        self.include_constant = bool(include_constant)

    @property
    def n_features(self) -> int:
        return self.n_states + int(self.include_constant)

    def _phi(self, obs: np.ndarray) -> np.ndarray:
        idx = obs[:, 0]
        if np.any(idx != np.round(idx)) or np.any(idx < 0) or np.any(idx >= self.n_states):
            raise param_error("obs", "OneHotBasis", f"integer state indices in [0, {self.n_states})", idx[:5].tolist())
        out = np.zeros((obs.shape[0], self.n_features))
        out[np.arange(obs.shape[0]), idx.astype(np.int64)] = 1.0
        if self.include_constant:
            out[:, -1] = 1.0
        return out

    def get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        return {"type": "OneHotBasis", "n_states": self.n_states, "include_constant": self.include_constant}, {}


def basis_from_state(config: dict[str, Any], arrays: dict[str, np.ndarray]) -> Basis:
    """Rebuild a basis from :meth:`Basis.get_state` output (used by the agents' load).

    The counts go to the constructors as saved, which check them as they check user
    input (a saved ``degree`` of 2.5 is refused, not truncated to 2).
    """
    kind = config.get("type")
    if kind == "PolynomialBasis":
        return PolynomialBasis(
            config["obs_dim"],
            config["degree"],
            interaction=bool(config["interaction"]),
            include_constant=bool(config["include_constant"]),
            low=arrays.get("low"),
            high=arrays.get("high"),
        )
    if kind == "RBFBasis":
        return RBFBasis(arrays["centers"], arrays["widths"], include_constant=bool(config["include_constant"]))
    if kind == "OneHotBasis":
        return OneHotBasis(config["n_states"], include_constant=bool(config["include_constant"]))
    raise ValueError(f"Unknown basis type {kind!r} in saved file.")


# ------------------------------------------------------------------ action blocks
def action_blocks(state_features: np.ndarray, actions: np.ndarray, n_actions: int) -> np.ndarray:
    """State-action features: ψ(s) placed in block ``a`` of a ``k * n_actions`` vector.

    Parameters
    ----------
    state_features : ndarray of shape (n, k)
    actions : ndarray of shape (n,), int in [0, n_actions)
    n_actions : int

    Returns
    -------
    ndarray of shape (n, k * n_actions)
        Row i is zero except columns ``[a_i k, (a_i + 1) k)``, which hold ψ(s_i).

    Examples
    --------
    >>> action_blocks(np.array([[1.0, 2.0]]), np.array([1]), 2).tolist()
    [[0.0, 0.0, 1.0, 2.0]]
    """
    n, k = state_features.shape
    out = np.zeros((n, n_actions, k))
    out[np.arange(n), actions] = state_features
    return out.reshape(n, n_actions * k)


def block_weights(weights: np.ndarray, n_actions: int) -> np.ndarray:
    """View a ``(k * n_actions,)`` weight vector as the ``(k, n_actions)`` matrix W with
    ``Q(s, ·) = ψ(s) @ W`` (the layout of :func:`action_blocks`)."""
    return weights.reshape(n_actions, -1).T


# ------------------------------------------------------------------ defaults
def env_bounds(env: gym.Env) -> tuple[np.ndarray, np.ndarray] | None:
    """The env's :func:`~gym_transfer.env_protocol.sampling_bounds` if it has them, else
    the observation space's bounds when finite, else None."""
    bounds = sampling_bounds(env)
    if bounds is not None:
        return bounds[0].ravel(), bounds[1].ravel()
    space = env.observation_space
    if isinstance(space, gym.spaces.Box) and np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high)):
        return np.asarray(space.low, dtype=np.float64).ravel(), np.asarray(space.high, dtype=np.float64).ravel()
    return None


def default_basis(env: gym.Env) -> Basis:
    """The default LSPI basis for ``env``: a Gaussian RBF grid of 3 centres per dimension
    over the env's sampling bounds (σ = grid spacing) plus a constant — Lagoudakis &
    Parr's layout. For PoleSwingUp that is 3⁴ + 1 = 82 features per action.

    Chosen by measurement on PoleSwingUp-v0 (uniform-state random samples, γ = 0.95,
    4 seeds, median control steps of 10 greedy episodes; ``benchmarks/bench_basis.py``,
    ``docs/agents.md``): the RBF 3⁴ grid balanced a median of 1,586 / 1,742 steps at
    2,000 / 20,000 samples, against 338 / 786 for a degree-2 polynomial, 168 / 990 for
    degree 3 and 31 (2,000, a first scratch measurement) for an
    RBF 4⁴ grid (too many features for the samples). Without finite bounds it falls back
    to a degree-2 polynomial.
    """
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"default_basis needs a 1-D Box observation space. Got {space} instead.")
    d = int(space.shape[0])
    bounds = env_bounds(env)
    if bounds is None or bounds[0].shape != (d,) or np.any(bounds[1] <= bounds[0]):
        return PolynomialBasis(d, 2)
    return RBFBasis(low=bounds[0], high=bounds[1], n_centers=3)
