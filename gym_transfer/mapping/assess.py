"""How good is an inter-task mapping χ? Scores against ground truth, and scores without it.

:func:`assess` maps held-out source triplets with χ and reports, in one
:class:`MappingReport`:

(i) **against a reference mapping χ*** (a registered pair's, or the user's): the R² of χ's
    mapped states against χ*'s, per target state dimension, taking the best transform of
    the target's symmetry group (PoleSwingUp's mirror is as right as the identity); the
    share of mapped actions equal to χ*'s; and the pairing accuracy — how often χ's
    mapped triplet is nearer to its own true image than to any other sample's;

(ii) **without ground truth** (any user's pair):

    - the *dynamics score*: how far the mapped successor ``s'`` is from the target
      dynamics applied to the mapped ``(s, a)`` — through the target env's batch
      ``dynamics`` or, without one, a model fit on the target pool — divided by the
      same residual under random pairing (each mapped ``(s, a)`` with the mapped step
      ``s' − s`` of another sample), residuals in units of the pool's one-step changes:
      0 = consistent with the target's dynamics, 1 = no better than random pairing.
      It is blind to a mapping that sends every source sample to *some* real target
      transition (those are consistent by construction): read it with the distance
      below and, where a reference exists, the R²;
      Beyond the issue, as an option beside it (unchanged): the same ratio per target
      dimension, and their mean, the *dimension-wise* score, which weights every
      dimension once where the ratio of the means weights each by its own
      random-pairing residual (``dynamics_score_dimwise``; measured in
      ``results/mapping/score_ranking_v2.md``);
    - the energy distance of the mapped states to the target pool's states
      (standardised by the pool), with its sampling floor (two halves of the pool) and
      relative to a point mass at the pool mean (1 = as far as that collapse);
    - the action balance of the mapped actions;
    - beyond the issue's list, the *source information* kept by the mapped states: the
      cross-validated R² of a k-nearest-neighbour regression of the source state from
      the mapped state (1 = the source state can be read back, 0 = the mapped states
      say nothing of it). It covers the dynamics score's blind spot: a mapping that
      collapses onto a few real target transitions is consistent, but keeps nothing;

(iii) optionally **transfer efficiency**: TrLSPI's control steps with χ ÷ with χ*, on
      the same source samples (two LSPI runs).

The scores read a mapping only through :class:`~gym_transfer.mapping.base.Mapping`'s
``predict``, so the paper's χ, a hand-coded one and every learner are scored alike.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from gym_transfer import env_protocol
from gym_transfer._validation import check_positive_int, check_random_state, param_error
from gym_transfer.transitions import Transitions

if TYPE_CHECKING:  # pragma: no cover
    from gym_transfer.pairs import Symmetry, TaskPair

__all__ = ["assess", "MappingReport", "energy_distance", "PoolDynamicsModel", "dimensionwise_scores", "dimwise_mean"]

_OWNER = "assess"


# --------------------------------------------------------------- small pieces
def _r2(true: np.ndarray, pred: np.ndarray) -> float:
    """Coefficient of determination of ``pred`` for ``true`` (1-D); NaN for a constant truth."""
    ss_tot = float(np.sum((true - true.mean()) ** 2))
    if ss_tot <= 1e-300:
        return float("nan")
    return 1.0 - float(np.sum((true - pred) ** 2)) / ss_tot


def _decode(values: np.ndarray, action_values: np.ndarray) -> np.ndarray:
    return np.abs(values[:, None] - action_values[None, :]).argmin(axis=1).astype(np.int64)  # type: ignore[no-any-return]


def _mean_pairwise(A: np.ndarray, B: np.ndarray, exclude_diagonal: bool = False) -> float:
    """Mean Euclidean distance between the rows of A (n, d) and B (m, d), chunked."""
    total, count = 0.0, 0
    for s in range(0, A.shape[0], 1024):
        a = A[s:s + 1024]
        D = np.sqrt(np.maximum((a * a).sum(1)[:, None] - 2 * a @ B.T + (B * B).sum(1)[None, :], 0.0))
        if exclude_diagonal:
            idx = np.arange(a.shape[0])
            D[idx, s + idx] = 0.0
            count -= a.shape[0]
        total += float(D.sum())
        count += D.size
    return total / max(count, 1)


def energy_distance(X: np.ndarray, Y: np.ndarray) -> float:
    """Energy distance ``2 E|X−Y| − E|X−X'| − E|Y−Y'|`` of two samples (Székely & Rizzo).

    Zero for equal distributions (in expectation; the within-sample means exclude the
    diagonal, the unbiased form), positive otherwise.

    Parameters
    ----------
    X : ndarray of shape (n, d)
    Y : ndarray of shape (m, d)

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> same = energy_distance(rng.normal(size=(400, 2)), rng.normal(size=(400, 2)))
    >>> shifted = energy_distance(rng.normal(size=(400, 2)), rng.normal(size=(400, 2)) + 1.0)
    >>> abs(same) < 0.02 < 0.5 < shifted
    True
    """
    xx = _mean_pairwise(X, X, exclude_diagonal=True) if X.shape[0] > 1 else 0.0
    yy = _mean_pairwise(Y, Y, exclude_diagonal=True) if Y.shape[0] > 1 else 0.0
    return 2.0 * _mean_pairwise(X, Y) - xx - yy


class PoolDynamicsModel:
    """A forward model ``(s, a) → s'`` fit on target transitions: per-action ridge
    regression on cubic polynomial features of the standardised state, predicting the
    standardised change ``s' − s`` (the stand-in for the target's dynamics when the env
    has no batch ``dynamics``).

    Parameters
    ----------
    degree : int, default=3
    alpha : float, default=1e-3
        Ridge penalty (on standardised features).
    """

    def __init__(self, degree: int = 3, alpha: float = 1e-3) -> None:
        self.degree = degree
        self.alpha = alpha

    def fit(self, transitions: Transitions) -> PoolDynamicsModel:
        """Fit on ``transitions`` (terminal ones included: their ``next_obs`` is real)."""
        from sklearn.linear_model import Ridge
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import PolynomialFeatures, StandardScaler

        S, S2 = transitions.obs, transitions.next_obs
        self.mean_ = S.mean(axis=0)
        self.scale_ = np.where(S.std(axis=0) > 1e-12, S.std(axis=0), 1.0)
        self.n_actions_ = transitions.n_actions
        Z, dZ = (S - self.mean_) / self.scale_, (S2 - S) / self.scale_
        self.models_: list[Any] = []
        for a in range(self.n_actions_):
            rows = transitions.actions == a
            if rows.sum() < 2:
                self.models_.append(None)
                continue
            m = make_pipeline(PolynomialFeatures(self.degree), StandardScaler(), Ridge(alpha=self.alpha))
            self.models_.append(m.fit(Z[rows], dZ[rows]))
        return self

    def __call__(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted next states (n, d); rewards and terminations are not modelled (NaN / False)."""
        Z = (np.asarray(states, dtype=np.float64) - self.mean_) / self.scale_
        dZ = np.zeros_like(Z)
        for a, m in enumerate(self.models_):
            rows = actions == a
            if rows.any() and m is not None:
                dZ[rows] = m.predict(Z[rows])
        nxt = states + dZ * self.scale_
        return nxt, np.full(len(states), np.nan), np.zeros(len(states), dtype=bool)


def dimensionwise_scores(residual: np.ndarray, residual_random: np.ndarray) -> np.ndarray:
    """Per-dimension dynamics scores ``residual[j] / residual_random[j]``.

    Parameters
    ----------
    residual, residual_random : ndarray of shape (d,)
        Mean squared residual per target state dimension of the mapped triplets, and of the
        same under random pairing.

    Returns
    -------
    ndarray of shape (d,)
        NaN where ``residual_random[j] <= 1e-300`` (a dimension random pairing cannot
        disturb, so it has no scale of its own).

    Examples
    --------
    >>> dimensionwise_scores(np.array([0.1, 2.0, 0.0]), np.array([1.0, 2.0, 0.0])).tolist()
    [0.1, 1.0, nan]
    """
    residual = np.asarray(residual, dtype=np.float64)
    residual_random = np.asarray(residual_random, dtype=np.float64)
    if residual.ndim != 1 or residual.shape != residual_random.shape:
        raise param_error("residual", "dimensionwise_scores", f"a 1-D array of the shape of residual_random "
                          f"{residual_random.shape}", residual.shape)
    ok = residual_random > 1e-300
    return np.where(ok, residual / np.where(ok, residual_random, 1.0), np.nan)  # type: ignore[no-any-return]


def dimwise_mean(per_dim: np.ndarray) -> float:
    """The dimension-wise dynamics score: the mean of the per-dimension scores that are
    defined (NaN if none is). Each dimension counts once, whatever its random-pairing
    residual — unlike ``dynamics_score``, the ratio of the means.

    Examples
    --------
    >>> dimwise_mean(np.array([0.1, 0.5, np.nan]))
    0.3
    """
    v = np.asarray(per_dim, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


# ---------------------------------------------------------------- the report
@dataclass
class MappingReport:
    """What :func:`assess` measured. Scores that do not apply are None.

    Attributes
    ----------
    mapping_name, pair_id : str or None
    n_samples : int
        Source samples mapped.
    state_names : list of str
        Target state dimensions, for tables and plots.
    r2 : list of float or None
        R² per target state dimension (over ``s`` and ``s'`` together) under the
        symmetry that fits best (highest mean R²); None without a reference.
    best_symmetry : str or None
    r2_by_symmetry : dict of str to list of float
        The same per transform of the group (``"identity"`` always first).
    action_accuracy : float or None
        Share of mapped actions equal to the reference's (under the best symmetry).
    pairing_accuracy : float or None
        Share of samples whose mapped triplet is nearer (in the pool's standardised
        triplet space) to its own reference image than to any other sample's.
    dynamics_model : str
        ``"env dynamics"`` or ``"pool model"`` (:class:`PoolDynamicsModel`).
    dynamics_residual, dynamics_residual_random : float
        Mean squared residual of the mapped ``s'`` against the dynamics at the mapped
        ``(s, a)``, per dimension in units of the std of the pool's one-step changes
        ``s' − s``; and the same with each mapped step paired with another sample's.
    dynamics_score : float
        Their ratio: 0 = consistent, 1 = no better than random pairing.
    state_distance, state_distance_floor, state_distance_ratio : float
        Energy distance of the mapped states to the pool's; that of two halves of the
        pool (the sampling floor); ``state_distance`` over that of a point mass at the
        pool's mean state.
    action_fractions, pool_action_fractions : list of float
        Share of each target action among the mapped actions, and in the pool.
    action_balance : float
        ``n_actions · min share``: 1 = balanced, 0 = an action never mapped to.
    source_information : float
        Mean over the source state dimensions of the 5-fold cross-validated R² of a
        10-nearest-neighbour regression of the source state from the mapped state
        (each mapped dimension standardised by its own std).
    transfer_steps, reference_steps, transfer_efficiency : float or None
        TrLSPI's mean control steps with χ and with χ*, and their ratio.
    transfer_mode : str or None
    dynamics_residual_per_dim, dynamics_residual_random_per_dim : list of float
        Beyond the issue: ``dynamics_residual`` and ``dynamics_residual_random`` per target
        state dimension, shape (d,), from the same residuals and random pairings (their
        means are those two).
    dynamics_score_per_dim : list of float
        Their ratio per dimension, shape (d,): 0 = dimension j consistent with the target's
        dynamics, 1 = no better on dimension j than random pairing (NaN where the random
        residual is 0, a dimension that never moves).
    dynamics_score_dimwise : float
        The mean of ``dynamics_score_per_dim`` over the dimensions where it is defined
        (:func:`dimwise_mean`): an option beside ``dynamics_score``, which is the ratio of
        the means and so weights each dimension by its own random-pairing residual.
        Measured against the ground truth in ``results/mapping/score_ranking_v2.md``.
    """

    mapping_name: str
    pair_id: str | None
    n_samples: int
    state_names: list[str]
    dynamics_model: str
    dynamics_residual: float
    dynamics_residual_random: float
    dynamics_score: float
    state_distance: float
    state_distance_floor: float
    state_distance_ratio: float
    action_fractions: list[float]
    pool_action_fractions: list[float]
    action_balance: float
    source_information: float
    r2: list[float] | None = None
    best_symmetry: str | None = None
    r2_by_symmetry: dict[str, list[float]] = field(default_factory=dict)
    action_accuracy: float | None = None
    pairing_accuracy: float | None = None
    transfer_steps: float | None = None
    reference_steps: float | None = None
    transfer_efficiency: float | None = None
    transfer_mode: str | None = None
    dynamics_residual_per_dim: list[float] = field(default_factory=list)
    dynamics_residual_random_per_dim: list[float] = field(default_factory=list)
    dynamics_score_per_dim: list[float] = field(default_factory=list)
    dynamics_score_dimwise: float = float("nan")
    # what the figure shows (not in to_dict)
    _mapped_states: np.ndarray | None = field(default=None, repr=False)
    _true_states: np.ndarray | None = field(default=None, repr=False)
    _pool_states: np.ndarray | None = field(default=None, repr=False)

    @property
    def has_reference(self) -> bool:
        """Whether scores against a reference were computed."""
        return self.r2 is not None

    def to_dict(self) -> dict[str, Any]:
        """The scores as a JSON-serialisable dict (NaN as None)."""
        def clean(v: Any) -> Any:
            if isinstance(v, float) and not math.isfinite(v):
                return None
            if isinstance(v, list):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return v

        keys = [k for k in self.__dataclass_fields__ if not k.startswith("_")]
        out = {k: clean(getattr(self, k)) for k in keys}
        json.dumps(out)  # fails loudly here rather than in a caller's file
        return out

    def table(self) -> str:
        """A markdown summary: the scores, then R² per dimension when a reference exists."""
        def fmt(v: float | None, digits: int = 3) -> str:
            return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"

        title = f"Mapping {self.mapping_name!r}" + (f" on pair {self.pair_id!r}" if self.pair_id else "")
        rows = [f"**{title}** ({self.n_samples} source samples)", "", "| score | value |", "| --- | --- |"]
        if self.has_reference:
            assert self.r2 is not None
            rows += [
                f"| mean R² of the states (best symmetry: {self.best_symmetry}) | {fmt(float(np.nanmean(self.r2)))} |",
                f"| minimum R² over the state dimensions | {fmt(float(np.nanmin(self.r2)))} |",
                f"| action accuracy | {fmt(self.action_accuracy)} |",
                f"| pairing accuracy | {fmt(self.pairing_accuracy)} |",
            ]
        rows += [
            f"| dynamics score ({self.dynamics_model}; 0 consistent, 1 random pairing) | {fmt(self.dynamics_score)} |",
            f"| energy distance of mapped states to the pool (floor {fmt(self.state_distance_floor)}) "
            f"| {fmt(self.state_distance)} |",
            f"| … relative to a point mass at the pool mean | {fmt(self.state_distance_ratio)} |",
            f"| action balance (1 = balanced) | {fmt(self.action_balance)} |",
            f"| source information kept by the mapped states (R², 1 = all) | {fmt(self.source_information)} |",
            "| mapped action shares | " + ", ".join(f"{x:.2f}" for x in self.action_fractions) + " |",
        ]
        if self.transfer_efficiency is not None:
            rows += [
                f"| TrLSPI control steps ({self.transfer_mode}): this mapping / reference "
                f"| {fmt(self.transfer_steps, 4)} / {fmt(self.reference_steps, 4)} |",
                f"| transfer efficiency | {fmt(self.transfer_efficiency)} |",
            ]
        if self.has_reference:
            names = list(self.r2_by_symmetry)
            rows += ["", "| target state dimension | " + " | ".join(f"R² ({n})" for n in names) + " |",
                     "| --- |" + " --- |" * len(names)]
            for j, dim in enumerate(self.state_names):
                rows.append(f"| {dim} | " + " | ".join(fmt(self.r2_by_symmetry[n][j]) for n in names) + " |")
        return "\n".join(rows)

    def plot(self, path: str | Path) -> Path:
        """Mapped against true, per target state dimension (without a reference: the
        mapped states' distribution against the pool's). Writes a PNG; returns its path."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        d = len(self.state_names)
        fig, axes = plt.subplots(1, d, figsize=(3.2 * d, 3.3), squeeze=False)
        for j, ax in enumerate(axes[0]):
            name = self.state_names[j]
            if self.has_reference and self._mapped_states is not None and self._true_states is not None:
                t, m = self._true_states[:, j], self._mapped_states[:, j]
                ax.scatter(t, m, s=4, alpha=0.35, color="tab:blue", rasterized=True)
                lo, hi = float(min(t.min(), m.min())), float(max(t.max(), m.max()))
                ax.plot([lo, hi], [lo, hi], color="black", lw=0.8, label="mapped = true")
                r2 = self.r2[j] if self.r2 is not None else float("nan")
                ax.set_title(f"{name}\nR² = {r2:.3f}", fontsize=9)
                ax.set_xlabel(f"true ({self.best_symmetry})", fontsize=8)
                ax.set_ylabel("mapped by χ" if j == 0 else "", fontsize=8)
                if j == 0:
                    ax.legend(fontsize=7, loc="upper left")
            else:
                assert self._mapped_states is not None and self._pool_states is not None
                pool, m = self._pool_states[:, j], self._mapped_states[:, j]
                lo, hi = float(min(pool.min(), m.min())), float(max(pool.max(), m.max()))
                bins = np.linspace(lo, hi, 40) if hi > lo else 10
                ax.hist(pool, bins=bins, density=True, alpha=0.5, color="tab:gray", label="target pool")
                ax.hist(m, bins=bins, density=True, alpha=0.5, color="tab:blue", label="mapped by χ")
                ax.set_title(name, fontsize=9)
                ax.set_xlabel("value", fontsize=8)
                ax.set_ylabel("density" if j == 0 else "", fontsize=8)
                if j == 0:
                    ax.legend(fontsize=7)
            ax.tick_params(labelsize=7)
        head = f"{self.mapping_name}" + (f" — {self.pair_id}" if self.pair_id else "")
        fig.suptitle(f"{head}: dynamics score {self.dynamics_score:.3g}", fontsize=10)
        fig.tight_layout()
        out = Path(path)
        fig.savefig(out, dpi=110)
        plt.close(fig)
        return out


# ---------------------------------------------------------------- validation
def _check_mapping(mapping: Any) -> tuple[int, int]:
    if not callable(getattr(mapping, "predict", None)):
        raise param_error("mapping", _OWNER, "an inter-task mapping with predict()", type(mapping).__name__, TypeError)
    n_in, n_out = getattr(mapping, "n_features_in_", None), getattr(mapping, "n_outputs_", None)
    if n_in is None or n_out is None:
        from gym_transfer.agents import NotFittedError

        raise NotFittedError(
            f"The mapping given to assess ({type(mapping).__name__}) is not fitted yet. Call 'fit' before 'assess'."
        )
    return int(n_in), int(n_out)


def _check_reference(reference: Any, n_in: int, n_out: int) -> None:
    if not callable(getattr(reference, "predict", None)):
        raise param_error("reference", _OWNER, "None or a mapping with predict()", type(reference).__name__, TypeError)
    r_in, r_out = getattr(reference, "n_features_in_", None), getattr(reference, "n_outputs_", None)
    if (r_in, r_out) != (n_in, n_out):
        raise param_error("reference", _OWNER,
                          f"a mapping of the same widths as the mapping (source triplets {n_in} → target triplets "
                          f"{n_out})", f"a reference of widths {r_in} → {r_out}")


def _check_group(symmetries: Sequence[Any] | None, d_t: int, n_t: int) -> list[Symmetry]:
    from gym_transfer.pairs import Symmetry

    group = [Symmetry.identity(d_t, n_t)]
    if symmetries is None:
        return group
    if isinstance(symmetries, Symmetry | str) or not isinstance(symmetries, Sequence):
        raise param_error("symmetries", _OWNER, "None or a sequence of Symmetry", type(symmetries).__name__, TypeError)
    for sym in symmetries:
        if not isinstance(sym, Symmetry):
            raise param_error("symmetries", _OWNER, "a sequence of Symmetry", type(sym).__name__, TypeError)
        sym.check_fits(d_t, n_t, "symmetries", _OWNER)
        is_identity = np.array_equal(sym.matrix, np.eye(d_t)) and not sym.offset.any() \
            and np.array_equal(sym.action_permutation, np.arange(n_t))
        if not is_identity:
            group.append(sym)
    return group


# ---------------------------------------------------------------------- assess
def assess(
    mapping: Any,
    source: Transitions,
    target: Transitions,
    *,
    pair: str | TaskPair | None = None,
    reference: Any = None,
    symmetries: Sequence[Symmetry] | None = None,
    env: gym.Env | None = None,
    transfer_efficiency: bool = False,
    transfer_mode: str | None = None,
    n_eval_episodes: int = 10,
    trlspi_kwargs: dict[str, Any] | None = None,
    max_samples: int = 2000,
    state_names: Sequence[str] | None = None,
    random_state: int | np.random.Generator | None = None,
) -> MappingReport:
    """Score a fitted mapping χ on held-out source samples (see the module docstring).

    Parameters
    ----------
    mapping : Mapping
        A fitted mapping (``predict``, ``n_features_in_``, ``n_outputs_``).
    source : Transitions
        Held-out source samples to map (subsampled to ``max_samples``, seeded).
    target : Transitions
        Real target samples: the pool for the distribution distance, the
        standardisation of every distance, and the forward model when ``env`` has no
        batch dynamics.
    pair : str or TaskPair, optional
        A registered pair: gives ``reference`` (its reference mapping), ``symmetries``
        (its group) and ``env`` (its target env) where those are not given.
    reference : Mapping, optional
        The true mapping χ*, of the same widths as ``mapping``.
    symmetries : sequence of Symmetry, optional
        Transforms of the target under which an answer is equally right; the identity
        is always included.
    env : gymnasium.Env, optional
        The target env: its batch ``dynamics`` give the dynamics score, and it runs
        TrLSPI for ``transfer_efficiency``.
    transfer_efficiency : bool, default=False
        Also run TrLSPI with ``mapping`` and with ``reference`` on all of ``source``
        and report the ratio of their mean control steps (needs ``reference`` and
        ``env``; two LSPI fits and ``2 · n_eval_episodes`` evaluation episodes).
    transfer_mode : {"nearest", "simulate"}, optional
        TrLSPI's mode; default ``"simulate"`` when the env has batch dynamics and
        sampling bounds (generative access), else ``"nearest"`` (with ``target`` as the
        pool).
    n_eval_episodes : int, default=10
    trlspi_kwargs : dict, optional
        Further TrLSPI arguments (e.g. ``basis``, ``lspi_kwargs``).
    max_samples : int, default=2000
        Cap on the source samples mapped, and on the pool samples of the energy
        distance (its cost is quadratic).
    state_names : sequence of str, optional
        Names of the target state dimensions (default the pair's, else ``s0, s1, …``).
    random_state : None, int or numpy Generator
        Seeds the subsampling, the random pairings and TrLSPI.

    Returns
    -------
    MappingReport

    Raises
    ------
    NotFittedError
        For a mapping that is not fitted.
    ValueError / TypeError
        For a reference of other widths, a symmetry group that does not fit the target
        spaces, samples of the wrong widths, or ``transfer_efficiency`` without a
        reference or env.
    """
    n_in, n_out = _check_mapping(mapping)
    for name, t, width in (("source", source, n_in), ("target", target, n_out)):
        if not isinstance(t, Transitions):
            raise param_error(name, _OWNER, "a gym_transfer.Transitions", type(t).__name__, TypeError)
        if t.triplet_dim != width:
            raise param_error(name, _OWNER, f"of triplet width {width} as the mapping", f"width {t.triplet_dim}")
        if len(t) < 2:
            raise param_error(name, _OWNER, "at least 2 transitions", len(t))
    max_samples = check_positive_int(max_samples, "max_samples", _OWNER, minimum=2)
    n_eval_episodes = check_positive_int(n_eval_episodes, "n_eval_episodes", _OWNER)
    d_t = target.obs_dim
    av = target.action_values
    mapped_av = getattr(mapping, "target_action_values_", None)
    if mapped_av is not None and not np.array_equal(np.asarray(mapped_av, float), av):
        raise param_error("target", _OWNER, f"samples of the mapping's target task (action values "
                          f"{np.asarray(mapped_av).tolist()})", f"action values {av.tolist()}")

    pair_obj: TaskPair | None = None
    if pair is not None:
        from gym_transfer.pairs import TaskPair, get_pair

        pair_obj = get_pair(pair) if isinstance(pair, str) else pair
        if not isinstance(pair_obj, TaskPair):
            raise param_error("pair", _OWNER, "None, a pair id or a TaskPair", type(pair).__name__, TypeError)
        if env is None:
            env = pair_obj.make_target()
        if reference is None and pair_obj.has_reference:
            reference = pair_obj.reference_mapping(pair_obj.make_source(), env)
        if symmetries is None:
            symmetries = pair_obj.symmetry_group(env)
    if reference is not None:
        _check_reference(reference, n_in, n_out)
    group = _check_group(symmetries, d_t, av.size)
    if env is not None:
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or space.shape != (d_t,):
            raise param_error("env", _OWNER, f"the target env (a Box observation space of shape ({d_t},))", space,
                              TypeError)
    if transfer_efficiency and (reference is None or env is None):
        raise param_error("transfer_efficiency", _OWNER, "False without a reference mapping and a target env",
                          transfer_efficiency)
    if transfer_mode is not None and transfer_mode not in ("nearest", "simulate"):
        raise param_error("transfer_mode", _OWNER, "None or one of 'nearest', 'simulate'", transfer_mode)
    if state_names is None:
        names = list(getattr(pair_obj, "target_state_names", ()) or [f"s{j}" for j in range(d_t)])
    else:
        names = [str(s) for s in state_names]
    if len(names) != d_t:
        raise param_error("state_names", _OWNER, f"{d_t} names", names)
    rng = check_random_state(random_state, "random_state", _OWNER)

    # ------------------------------------------------ map the held-out samples
    src = source
    if len(src) > max_samples:
        src = src[np.sort(rng.choice(len(src), size=max_samples, replace=False))]
    X = src.triplets()
    Y = np.asarray(mapping.predict(X), dtype=np.float64)
    if Y.shape != (len(src), n_out) or not np.all(np.isfinite(Y)):
        raise ValueError(f"assess: the mapping's predict returned {Y.shape} (finite: {bool(np.all(np.isfinite(Y)))}); "
                         f"expected finite target triplets of shape ({len(src)}, {n_out}).")
    P = target.triplets()
    loc = P.mean(axis=0)
    sc = np.where(P.std(axis=0) > 1e-12, P.std(axis=0), 1.0)
    a_map = _decode(Y[:, d_t], av)

    # ------------------------------------------------ (i) against the reference
    r2 = best = acc_a = acc_pair = None
    r2_by: dict[str, list[float]] = {}
    true_states = None
    if reference is not None:
        Yr = np.asarray(reference.predict(X), dtype=np.float64)
        scores = {}
        for sym in group:
            Yt = sym.apply_triplets(Yr, av)
            per_dim = [_r2(np.concatenate([Yt[:, j], Yt[:, d_t + 1 + j]]),
                           np.concatenate([Y[:, j], Y[:, d_t + 1 + j]])) for j in range(d_t)]
            r2_by[sym.name] = per_dim
            scores[sym.name] = (float(np.nanmean(per_dim)) if np.isfinite(per_dim).any() else -np.inf, Yt)
        best = max(scores, key=lambda k: scores[k][0])  # the first (identity) wins ties
        r2 = r2_by[best]
        Yt = scores[best][1]
        acc_a = float(np.mean(a_map == _decode(Yt[:, d_t], av)))
        # top-1 retrieval: χ's triplet nearest to its own true image among all true images
        m = min(len(Y), 1000)
        Q, C = (Y[:m] - loc) / sc, (Yt[:m] - loc) / sc
        D = (Q * Q).sum(1)[:, None] - 2 * Q @ C.T + (C * C).sum(1)[None, :]
        own = np.diag(D)
        acc_pair = float(np.mean(np.all(D >= own[:, None] - 1e-12, axis=1)))
        true_states = Yt[:, :d_t]

    # ------------------------------------------------ (ii) without ground truth
    dyn = env_protocol.batch_dynamics(env) if env is not None else None
    model = "env dynamics"
    if dyn is None:
        dyn = PoolDynamicsModel().fit(target)
        model = "pool model"
    s, s2 = Y[:, :d_t], Y[:, d_t + 1:]
    # Residuals in units of the pool's one-step changes, per dimension: the step s' − s is
    # small against the state's range (PoleSwingUp's τ = 0.02 s), so state units would
    # call any map that moves s and s' alike "consistent".
    step = target.next_obs - target.obs
    step_sc = np.where(step.std(axis=0) > 1e-12, step.std(axis=0), 1.0)
    f_s = np.asarray(dyn(s, a_map)[0], dtype=np.float64)
    sq = ((f_s - s2) / step_sc) ** 2
    resid = float(np.mean(sq))
    # Random pairing: each mapped (s, a) with the mapped step of another sample.
    mapped_step = s2 - s
    rand, rand_dims = [], []
    for _ in range(5):
        sq_rand = ((f_s - s - mapped_step[rng.permutation(len(s))]) / step_sc) ** 2
        rand.append(float(np.mean(sq_rand)))
        rand_dims.append(sq_rand.mean(axis=0))
    resid_rand = float(np.mean(rand))
    dyn_score = resid / resid_rand if resid_rand > 1e-300 else float("nan")
    # Beyond the issue (an option beside dyn_score, which is unchanged): the same ratio per
    # target dimension, from the same residuals and permutations (no further draws).
    resid_dims, rand_dims_mean = sq.mean(axis=0), np.mean(rand_dims, axis=0)
    dim_scores = dimensionwise_scores(resid_dims, rand_dims_mean)

    pool_states = target.obs
    if len(pool_states) > max_samples:
        pool_states = pool_states[rng.choice(len(pool_states), size=max_samples, replace=False)]
    mu, sd = target.obs.mean(axis=0), np.where(target.obs.std(axis=0) > 1e-12, target.obs.std(axis=0), 1.0)
    Zm, Zp = (s - mu) / sd, (pool_states - mu) / sd
    dist = energy_distance(Zm, Zp)
    half = rng.permutation(len(Zp))
    floor = energy_distance(Zp[half[: len(Zp) // 2]], Zp[half[len(Zp) // 2:]])
    collapse = energy_distance(np.zeros((1, d_t)), Zp)
    info = _source_information(s, src.obs, rng)
    counts = np.bincount(a_map, minlength=av.size) / len(a_map)
    pool_counts = np.bincount(target.actions, minlength=av.size) / len(target)

    report = MappingReport(
        mapping_name=str(getattr(mapping, "name", None) or type(mapping).__name__),
        pair_id=pair_obj.id if pair_obj is not None else None,
        n_samples=len(src), state_names=names, dynamics_model=model, dynamics_residual=resid,
        dynamics_residual_random=resid_rand, dynamics_score=dyn_score, state_distance=dist,
        state_distance_floor=floor, state_distance_ratio=dist / collapse if collapse > 0 else float("nan"),
        action_fractions=counts.tolist(), pool_action_fractions=pool_counts.tolist(),
        action_balance=float(av.size * counts.min()), source_information=info, r2=r2, best_symmetry=best, r2_by_symmetry=r2_by,
        action_accuracy=acc_a, pairing_accuracy=acc_pair,
        dynamics_residual_per_dim=resid_dims.tolist(), dynamics_residual_random_per_dim=rand_dims_mean.tolist(),
        dynamics_score_per_dim=dim_scores.tolist(), dynamics_score_dimwise=dimwise_mean(dim_scores),
        _mapped_states=s, _true_states=true_states, _pool_states=pool_states,
    )

    # ------------------------------------------------ (iii) transfer efficiency
    if transfer_efficiency:
        assert env is not None and reference is not None
        generative = env_protocol.batch_dynamics(env) is not None and env_protocol.sampling_bounds(env) is not None
        mode = transfer_mode or ("simulate" if generative else "nearest")
        seed = int(rng.integers(2**31 - 1))
        report.transfer_steps = _trlspi_steps(mapping, source, target, env, mode, seed, n_eval_episodes, trlspi_kwargs)
        report.reference_steps = _trlspi_steps(reference, source, target, env, mode, seed, n_eval_episodes,
                                               trlspi_kwargs)
        report.transfer_mode = mode
        report.transfer_efficiency = (report.transfer_steps / report.reference_steps
                                      if report.reference_steps > 0 else float("nan"))
    return report


def _source_information(mapped: np.ndarray, source_states: np.ndarray, rng: np.random.Generator) -> float:
    """Mean cross-validated R² of the source state from the mapped state (10-NN, 5 folds)."""
    from sklearn.model_selection import KFold, cross_val_predict
    from sklearn.neighbors import KNeighborsRegressor

    n = len(mapped)
    if n < 10:
        return float("nan")
    sd = mapped.std(axis=0)
    # standardised by the mapped states' own spread: the score must not depend on their units
    mapped = (mapped - mapped.mean(axis=0)) / np.where(sd > 1e-12, sd, 1.0)
    folds = KFold(n_splits=5, shuffle=True, random_state=int(rng.integers(2**31 - 1)))
    pred = cross_val_predict(KNeighborsRegressor(n_neighbors=min(10, n // 5 * 4)), mapped, source_states, cv=folds)
    scores = [_r2(source_states[:, j], pred[:, j]) for j in range(source_states.shape[1])]
    return float(np.nanmean(scores)) if np.isfinite(scores).any() else float("nan")


def _trlspi_steps(mapping: Any, source: Transitions, target: Transitions, env: gym.Env, mode: str, seed: int,
                  n_episodes: int, trlspi_kwargs: dict[str, Any] | None) -> float:
    """TrLSPI on all of ``source`` through ``mapping``; mean greedy control steps."""
    from gym_transfer.agents import TrLSPI, evaluate
    from gym_transfer.mapping.hand_coded import HandCodedMapping

    if getattr(mapping, "target_", None) is None and isinstance(mapping, HandCodedMapping):
        mapping = copy.copy(mapping).fit(target=target)  # TrLSPI's "nearest" pool; the caller's object is left alone
    agent = TrLSPI(env, mapping, source_samples=source, n_transfer=len(source), mode=mode,  # type: ignore[arg-type]
                   random_state=seed,
                   **(trlspi_kwargs or {})).learn()
    return float(evaluate(agent, env, n_episodes=n_episodes, seed=seed).mean_length)
