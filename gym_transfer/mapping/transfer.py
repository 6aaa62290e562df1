"""Alg. 5's transfer steps (lines 6–9) for any inter-task mapping χ.

A mapping predicts target triplets ``[s, a, s']`` (and their predictive std) for source
triplets; this module turns those predictions into target :class:`~gym_transfer.Transitions`.
It knows nothing of how χ was learned: :meth:`InterTaskMapping.transfer
<gym_transfer.mapping.InterTaskMapping.transfer>` and any other
:class:`~gym_transfer.mapping.base.Mapping` call :func:`transfer_predictions` with their
own predictions.

Data flow of :func:`transfer_predictions`, top to bottom (each step is a pure function
below, off unless its option asks for it; the defaults are the paper's method):

1. uncertainty filter — drop the most uncertain predictions (:func:`confident_mask`);
2. posterior draw — replace each prediction by a draw from its predictive Gaussian
   (:func:`sample_posterior`);
3. action balancing — rank-based re-decoding of the predicted actions
   (:func:`balanced_actions`);
4. ``"nearest"`` — the closest real transition of a target pool, Alg. 5 line 9
   (:func:`nearest_in_pool`), or ``"simulate"`` — the target env as a generative
   model at the mapped state and action (:func:`simulate`).

:class:`TransferOptions` holds the mode-independent options of steps 1–4 (the variants
beyond the paper, ``docs/variants.md``), validated once.

>>> opts = TransferOptions(replace=False)
>>> opts.replace, opts.k_nearest
(False, 1)
>>> TransferOptions(k_nearest=3, replace=False)
Traceback (most recent call last):
...
gym_transfer.exceptions.ParameterValueError: The 'k_nearest' parameter of TransferOptions must be 1 when replace=False. Got 3 instead.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from gym_transfer._validation import check_in_range, check_positive_int, param_error
from gym_transfer.env_protocol import action_values, batch_dynamics, sampling_bounds
from gym_transfer.mapping.similarity import assign_nearest
from gym_transfer.transitions import Transitions

__all__ = [
    "TransferOptions",
    "check_mode",
    "transfer_predictions",
    "uncertainty",
    "confident_mask",
    "sample_posterior",
    "nearest_action",
    "balanced_actions",
    "nearest_in_pool",
    "simulate",
]

Mode = Literal["nearest", "simulate"]
Standardisation = tuple[np.ndarray, np.ndarray]


def _check_options(
    owner: str,
    mode: str | None,
    *,
    actions: Any,
    balance_actions: Any,
    replace: Any,
    k_nearest: Any,
    std_quantile: Any,
    max_std: Any,
    posterior: Any,
    posterior_scale: Any,
) -> dict[str, Any]:
    """Validate the options (with ``mode`` when known) and return them normalised.

    One order of checks for every caller, so the first error named is the same
    whether the options come as keywords or as a :class:`TransferOptions`.
    """
    if mode is not None and mode not in ("nearest", "simulate"):
        raise param_error("mode", owner, "one of 'nearest', 'simulate'", mode)
    if actions not in ("decoded", "all"):
        raise param_error("actions", owner, "one of 'decoded', 'all'", actions)
    if mode is not None and actions == "all" and mode != "simulate":
        raise param_error("actions", owner, "'decoded' when mode='nearest' (a pool sample has one action)", actions)
    if actions == "all" and balance_actions:
        raise param_error("balance_actions", owner, "False when actions='all' (already balanced)", balance_actions)
    for name, flag in (("balance_actions", balance_actions), ("replace", replace)):
        if not isinstance(flag, bool | np.bool_):
            raise param_error(name, owner, "a bool", flag, TypeError)
    k_nearest = check_positive_int(k_nearest, "k_nearest", owner)
    if k_nearest > 1 and not replace:
        raise param_error("k_nearest", owner, "1 when replace=False", k_nearest)
    if mode is not None:
        _check_mode_pool(owner, mode, bool(replace), k_nearest)
    if std_quantile is not None and max_std is not None:
        raise param_error("max_std", owner, "None when std_quantile is given", max_std)
    if std_quantile is not None:
        std_quantile = check_in_range(std_quantile, "std_quantile", owner, 0.0, 1.0, low_closed=False)
    if max_std is not None:
        max_std = check_in_range(max_std, "max_std", owner, 0.0, math.inf, low_closed=False, high_closed=False)
    if posterior not in ("mean", "sample"):
        raise param_error("posterior", owner, "one of 'mean', 'sample'", posterior)
    scale = check_in_range(posterior_scale, "posterior_scale", owner, 0.0, math.inf, high_closed=False)
    if posterior == "mean" and scale != 1.0:
        raise param_error("posterior_scale", owner, "left at 1.0 when posterior='mean'", posterior_scale)
    return {
        "actions": actions, "balance_actions": bool(balance_actions), "replace": bool(replace),
        "k_nearest": k_nearest, "std_quantile": std_quantile, "max_std": max_std,
        "posterior": posterior, "posterior_scale": scale,
    }


def _check_mode_pool(owner: str, mode: str, replace: bool, k_nearest: int) -> None:
    if mode == "simulate" and (not replace or k_nearest > 1):
        raise param_error("replace" if not replace else "k_nearest", owner,
                          "left at its default when mode='simulate' (no pool look-up)",
                          replace if not replace else k_nearest)


@dataclass(frozen=True)
class TransferOptions:
    """The options of Alg. 5's transfer beyond the paper; the defaults are the paper's.

    Validated at construction (``ValueError``/``TypeError`` naming the parameter). The
    rules that involve the mode are checked by :func:`check_mode` where the mode is known.

    Parameters
    ----------
    actions : {"decoded", "all"}, default="decoded"
        ``"all"`` (``mode="simulate"`` only): χ is used for the state alone and every
        target action is applied at each mapped state — exact action balance, and
        ``n_actions`` transitions per source sample, ordered state by state.
    balance_actions : bool, default=False
        Re-balance the decoded actions by rank (:func:`balanced_actions`): χ's ordering
        of actions is kept, its imbalance is not. Not with ``actions="all"``.
    replace : bool, default=True
        ``"nearest"`` only. ``False``: each pool sample at most once per pass (greedy
        unique assignment, :func:`~gym_transfer.mapping.similarity.assign_nearest`).
    k_nearest : int >= 1, default=1
        ``"nearest"`` with ``replace=True`` only: a pool sample drawn uniformly among the
        ``k_nearest`` nearest to each prediction.
    std_quantile : float in (0, 1], optional
        Keep only the samples whose χ uncertainty (:func:`uncertainty`) is at or below
        this quantile (about ``std_quantile · n``). Dropping, not weighting.
    max_std : float > 0, optional
        The same filter with an absolute threshold on the uncertainty (1 = as wide as
        the target pool). Not together with ``std_quantile``.
    posterior : {"mean", "sample"}, default="mean"
        ``"mean"`` (the paper's): χ's predictive mean. ``"sample"``: each kept triplet is
        drawn from χ's predictive Gaussian (:func:`sample_posterior`).
    posterior_scale : float >= 0, default=1.0
        ``posterior="sample"`` only: multiplies the predictive std (0 gives the mean,
        without consuming random numbers).

    Examples
    --------
    >>> TransferOptions() == TransferOptions(actions="decoded", replace=True)
    True
    >>> TransferOptions(posterior="sample", posterior_scale=0.5).posterior_scale
    0.5
    """

    actions: Literal["decoded", "all"] = "decoded"
    balance_actions: bool = False
    replace: bool = True
    k_nearest: int = 1
    std_quantile: float | None = None
    max_std: float | None = None
    posterior: Literal["mean", "sample"] = "mean"
    posterior_scale: float = 1.0

    def __post_init__(self) -> None:
        for name, value in _check_options("TransferOptions", None, **self._values()).items():
            object.__setattr__(self, name, value)

    def _values(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_kwargs(cls, owner: str, mode: str | None = None, **kwargs: Any) -> TransferOptions:
        """Build the options from keyword arguments, errors naming ``owner``.

        Parameters
        ----------
        owner : str
            The caller named in error messages (e.g. ``"InterTaskMapping.transfer"``).
        mode : {"nearest", "simulate"}, optional
            Also check the rules that involve the mode (as :func:`check_mode`).
        **kwargs
            The fields of :class:`TransferOptions`; missing ones take their defaults.
        """
        unknown = sorted(set(kwargs) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise TypeError(f"{owner} got unexpected transfer option(s): {', '.join(unknown)}.")
        values = {**cls()._values(), **kwargs}
        return cls(**_check_options(owner, mode, **values))

    def as_dict(self) -> dict[str, Any]:
        """The options as a plain dict (JSON-serialisable)."""
        return self._values()


def check_mode(options: TransferOptions, mode: str, owner: str) -> None:
    """Check the rules between the mode and the options.

    ``mode`` must be ``"nearest"`` or ``"simulate"``; ``actions="all"`` needs
    ``"simulate"``; ``replace=False`` and ``k_nearest > 1`` need ``"nearest"``.
    """
    _check_options(owner, mode, **options.as_dict())


# ----------------------------------------------------------------- the pure steps
def uncertainty(std: np.ndarray, target_scale: np.ndarray | None = None) -> np.ndarray:
    """Per-sample χ uncertainty: the predictive std averaged over the standardised
    target dimensions (1 = as wide as the target data the scale came from).

    Parameters
    ----------
    std : ndarray of shape (n, n_outputs)
        Predictive std in target units.
    target_scale : ndarray of shape (n_outputs,), optional
        Per-dimension scale of the target triplets (default: 1).

    Returns
    -------
    ndarray of shape (n,)

    Examples
    --------
    >>> uncertainty(np.array([[1.0, 2.0], [0.0, 4.0]]), np.array([1.0, 2.0]))
    array([1., 1.])
    """
    std = np.asarray(std, dtype=np.float64)
    scaled = std if target_scale is None else std / target_scale
    return np.asarray(scaled).mean(axis=1)  # type: ignore[no-any-return]


def confident_mask(u: np.ndarray, options: TransferOptions, owner: str) -> np.ndarray:
    """Which samples the uncertainty filter keeps (``options.std_quantile`` / ``max_std``).

    Parameters
    ----------
    u : ndarray of shape (n,)
        :func:`uncertainty` of each sample.
    options : TransferOptions
    owner : str
        Named in the error when nothing is kept.

    Returns
    -------
    ndarray of shape (n,), bool
        All True when neither filter is set.

    Raises
    ------
    ValueError
        If ``max_std`` keeps no sample.
    """
    if options.std_quantile is None and options.max_std is None:
        return np.ones(len(u), dtype=bool)
    if options.std_quantile is not None:
        thr = float(np.quantile(u, options.std_quantile))
    else:
        thr = float(options.max_std)  # type: ignore[arg-type]
    keep = u <= thr
    if not keep.any():
        raise ValueError(
            f"{owner}: no sample has a χ uncertainty <= max_std={options.max_std} "
            f"(smallest {u.min():.3g}); raise max_std."
        )
    return np.asarray(keep)


def sample_posterior(
    mean: np.ndarray,
    std: np.ndarray,
    scale: float,
    rng: np.random.Generator,
    standardisation: Standardisation | None = None,
) -> np.ndarray:
    """Draws from χ's predictive Gaussian, independently per output dimension.

    ``mean + scale · std · N(0, 1)``, computed in the standardised target units and
    mapped back (so that a mapping that standardises gets its own arithmetic).

    Parameters
    ----------
    mean, std : ndarray of shape (n, n_outputs)
        Predictive mean and std in target units.
    scale : float
        Multiplies the std.
    rng : numpy Generator
        Consumes ``mean.size`` standard normals.
    standardisation : (loc, scale) of ndarray of shape (n_outputs,), optional
        The target triplets' standardisation (default: none).

    Returns
    -------
    ndarray of shape (n, n_outputs)
        In target units.

    Examples
    --------
    >>> out = sample_posterior(np.zeros((2, 3)), np.zeros((2, 3)), 1.0, np.random.default_rng(0))
    >>> out.shape, float(abs(out).max())
    ((2, 3), 0.0)
    """
    loc, sc = _standardisation(standardisation, mean.shape[1])
    z = rng.standard_normal(mean.shape)
    mu_s = (mean - loc) / sc
    sd_s = std / sc
    return np.asarray((mu_s + scale * sd_s * z) * sc + loc)


def nearest_action(values: np.ndarray, target_action_values: np.ndarray) -> np.ndarray:
    """The valid target action nearest to each predicted action value.

    Parameters
    ----------
    values : ndarray of shape (n,)
    target_action_values : ndarray of shape (n_actions,)

    Returns
    -------
    ndarray of shape (n,), int64
        Indices into ``target_action_values``.

    Examples
    --------
    >>> nearest_action(np.array([-0.7, 0.2, 3.0]), np.array([-1.0, 1.0]))
    array([0, 1, 1])
    """
    av = np.asarray(target_action_values)
    return np.abs(values[:, None] - av[None, :]).argmin(axis=1).astype(np.int64)  # type: ignore[no-any-return]


def balanced_actions(values: np.ndarray, target_action_values: np.ndarray) -> np.ndarray:
    """Rank-based decoding: equal groups by predicted action value (stable order).

    The samples are sorted by predicted action value and split into ``n_actions``
    groups whose sizes differ by at most one; the group with the lowest values gets the
    lowest action value, and so on.

    Parameters
    ----------
    values : ndarray of shape (n,)
        Predicted action values.
    target_action_values : ndarray of shape (n_actions,)

    Returns
    -------
    ndarray of shape (n,), int64
        Indices into ``target_action_values``.

    Examples
    --------
    >>> balanced_actions(np.array([0.9, 0.8, 0.7, -0.1]), np.array([-1.0, 1.0]))
    array([1, 1, 0, 0])
    """
    av = np.asarray(target_action_values)
    n, k = values.shape[0], av.shape[0]
    order = np.argsort(values, kind="stable")
    groups = np.empty(n, dtype=np.int64)
    groups[order] = (np.arange(n) * k) // n  # group sizes differ by at most one
    return np.argsort(av, kind="stable")[groups].astype(np.int64)  # type: ignore[no-any-return]


def nearest_in_pool(
    predicted: np.ndarray,
    pool: Transitions,
    options: TransferOptions,
    rng: np.random.Generator,
    standardisation: Standardisation | None = None,
) -> Transitions:
    """Alg. 5 line 9: the real pool transition closest to each predicted triplet.

    Distances are Euclidean in the standardised triplet space (``standardisation``),
    with ``options.replace`` / ``options.k_nearest`` as in
    :func:`~gym_transfer.mapping.similarity.assign_nearest`.

    Parameters
    ----------
    predicted : ndarray of shape (n, 2 d_t + 1)
    pool : Transitions
        Real target transitions of the same triplet width.
    options : TransferOptions
    rng : numpy Generator
        Used for ``k_nearest > 1``.
    standardisation : (loc, scale) of ndarray of shape (2 d_t + 1,), optional

    Returns
    -------
    Transitions
        ``n`` pool transitions.
    """
    loc, sc = _standardisation(standardisation, predicted.shape[1])
    P = (pool.triplets() - loc) / sc
    idx = assign_nearest((predicted - loc) / sc, P, replace=bool(options.replace),
                         k_nearest=int(options.k_nearest), rng=rng)
    return pool[idx]


def simulate(
    states: np.ndarray,
    actions: np.ndarray,
    env: gym.Env,
    rng: np.random.Generator,
    owner: str,
) -> Transitions:
    """Query the target env as a generative model: one step from each (state, action).

    Uses the env's batch ``dynamics`` (:func:`~gym_transfer.env_protocol.batch_dynamics`)
    when it has them, else ``reset(options={"state": s})`` and ``step`` per sample.

    Parameters
    ----------
    states : ndarray of shape (n, d_t)
        Already inside the env's bounds.
    actions : ndarray of shape (n,), int
    env : gymnasium.Env
        The target env.
    rng : numpy Generator
        Seeds the env's reset in the per-sample path.
    owner : str
        Named in the error of an env that cannot be set to a state.

    Returns
    -------
    Transitions
        Non-terminal transitions are marked ``truncated`` (their successors are not
        followed), as ``collect_transitions(states="uniform")`` does.
    """
    dyn = batch_dynamics(env)
    if dyn is not None:
        nxt, rew, term = dyn(states, actions)
        nxt, rew, term = np.asarray(nxt, float), np.asarray(rew, float), np.asarray(term, bool)
    else:
        env.reset(seed=int(rng.integers(2**31 - 1)))
        nxt, rew, term = np.empty_like(states), np.empty(len(states)), np.zeros(len(states), bool)
        for i, s in enumerate(states):
            obs, _ = env.reset(options={"state": s})
            if not np.allclose(obs, s, atol=1e-6):
                raise param_error("env", owner, "an env whose reset(options={'state': s}) sets the state "
                                  "exactly, for mode='simulate' (else use mode='nearest')",
                                  type(env.unwrapped).__name__, TypeError)
            nxt[i], rew[i], term[i], _, _ = env.step(int(actions[i]))
    return Transitions(obs=states, actions=actions, rewards=rew, next_obs=nxt, terminated=term,
                       truncated=~term, action_values=action_values(env))


def _simulate_predictions(
    predicted: np.ndarray,
    env: gym.Env,
    rng: np.random.Generator,
    target_action_values: np.ndarray,
    all_actions: bool,
    owner: str,
) -> Transitions:
    d = (predicted.shape[1] - 1) // 2
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or space.shape != (d,):
        raise param_error("env", owner, f"an env with a Box observation space of shape ({d},)", space, TypeError)
    bounds = sampling_bounds(env)
    lo, hi = bounds if bounds is not None else (np.asarray(b, dtype=np.float64) for b in (space.low, space.high))
    states = np.clip(predicted[:, :d], lo, hi)
    if all_actions:  # every action at every mapped state, state by state
        k = action_values(env).shape[0]
        states = np.repeat(states, k, axis=0)
        actions = np.tile(np.arange(k, dtype=np.int64), predicted.shape[0])
    else:
        actions = nearest_action(predicted[:, d], target_action_values)
    return simulate(states, actions, env, rng, owner)


def transfer_predictions(
    predicted: np.ndarray,
    std: np.ndarray | None,
    *,
    mode: Mode,
    options: TransferOptions,
    target_action_values: np.ndarray,
    rng: np.random.Generator,
    target_pool: Transitions | None = None,
    env: gym.Env | None = None,
    standardisation: Standardisation | None = None,
    owner: str = "transfer_predictions",
) -> Transitions:
    """Alg. 5 lines 7–9 from χ's predictions: filter, draw, balance, then look up or simulate.

    Parameters
    ----------
    predicted : ndarray of shape (n, 2 d_t + 1)
        χ's target triplets ``[s, action value, s']`` in target units.
    std : ndarray of shape (n, 2 d_t + 1) or None
        Their predictive std (None for a deterministic mapping: then the uncertainty
        filter and ``posterior="sample"`` are refused).
    mode : {"nearest", "simulate"}
    options : TransferOptions
    target_action_values : ndarray of shape (n_actions,)
        The target task's action values (decoding and balancing).
    rng : numpy Generator
        The posterior draw, the draw among ``k_nearest`` and the env's reset, in that order.
    target_pool : Transitions, optional
        Required for ``"nearest"``.
    env : gymnasium.Env, optional
        Required for ``"simulate"``.
    standardisation : (loc, scale) of ndarray of shape (2 d_t + 1,), optional
        Standardisation of the target triplets (the fitted mapping's): the units of the
        uncertainty, of the posterior draw and of the look-up distance. Default: none.
    owner : str
        The caller named in error messages.

    Returns
    -------
    Transitions
        One target transition per kept prediction (``n_actions`` of them with
        ``actions="all"``, ordered state by state).
    """
    check_mode(options, mode, owner)
    Y, sd = predicted, std
    needs_std = options.std_quantile is not None or options.max_std is not None or options.posterior == "sample"
    if needs_std and sd is None:
        raise param_error("std", owner, "the predictive std for the uncertainty filter / posterior='sample'", None)
    if options.std_quantile is not None or options.max_std is not None:
        assert sd is not None
        keep = confident_mask(uncertainty(sd, _standardisation(standardisation, Y.shape[1])[1]), options, owner)
        Y, sd = Y[keep], sd[keep]
    if options.posterior == "sample" and options.posterior_scale > 0:
        assert sd is not None
        Y = sample_posterior(Y, sd, options.posterior_scale, rng, standardisation)
    d = (Y.shape[1] - 1) // 2
    av = np.asarray(target_action_values, dtype=np.float64)
    if options.balance_actions:
        Y = Y.copy()
        Y[:, d] = av[balanced_actions(Y[:, d], av)]
    if mode == "nearest":
        if not isinstance(target_pool, Transitions):
            raise param_error("target_pool", owner, "a gym_transfer.Transitions", type(target_pool).__name__, TypeError)
        if len(target_pool) < 1:
            raise param_error("target_pool", owner, "a Transitions with at least 1 samples", f"{len(target_pool)} samples")
        if target_pool.triplet_dim != Y.shape[1]:
            raise param_error("target_pool", owner, f"of triplet width {Y.shape[1]}", f"width {target_pool.triplet_dim}")
        return nearest_in_pool(Y, target_pool, options, rng, standardisation)
    if env is None:
        raise param_error("env", owner, "a target gymnasium.Env when mode='simulate'", None)
    return _simulate_predictions(Y, env, rng, av, options.actions == "all", owner)


def _standardisation(standardisation: Standardisation | None, width: int) -> Standardisation:
    if standardisation is None:
        return np.zeros(width), np.ones(width)
    loc, sc = standardisation
    return np.asarray(loc, dtype=np.float64), np.asarray(sc, dtype=np.float64)
