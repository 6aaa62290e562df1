"""The learned inter-task mapping χ : S_s × A_s × S_s → S_t × A_t × S_t (paper §4).

Data flow of :meth:`InterTaskMapping.fit`, top to bottom:

1. standardise source and target triplets per dimension (scalers kept);
2. Alg. 1 — sparse-code the source triplets with d_t atoms (d_t = target triplet width);
3. Alg. 2 — sparse-code those activations with d_n atoms (the paper's 100);
4. Alg. 3 — L1-project the target triplets onto the d_n atoms (Eq. 8);
5. Alg. 4 — pair each target activation with its nearest source activation;
6. fit a sparse pseudo-input GP (FITC) from the paired source triplets to the target
   triplets: that regressor is χ.

Options beyond the paper (the defaults are the paper's method, see
``docs/variants.md``): ``include_rewards`` (reward-aware similarity, the paper's §7) and
``metric`` ("euclidean", "cosine", "mahalanobis"). :meth:`InterTaskMapping.transfer`
predicts with χ and hands over to :mod:`gym_transfer.mapping.transfer`, the home of
Alg. 5's transfer steps and of their options (:class:`~gym_transfer.mapping.transfer.TransferOptions`).
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Literal

import gymnasium as gym
import numpy as np
import torch
from sklearn.base import BaseEstimator
from tqdm.auto import tqdm

from gym_transfer._io import check_array, loading, read_npz, write_npz
from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_finite_array,
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer._warnings import warn
from gym_transfer.exceptions import ConvergenceWarning, NotFittedError
from gym_transfer.mapping._scaling import Standardizer
from gym_transfer.mapping.projection import sparse_project
from gym_transfer.mapping.similarity import pair_by_similarity
from gym_transfer.mapping.sparse_coding import learn_dictionary, solver_penalties
from gym_transfer.mapping.spgp import SparseGP
from gym_transfer.mapping.transfer import (
    TransferOptions,
    check_mode,
    transfer_predictions,
    uncertainty,
)
from gym_transfer.transitions import (
    _ARRAYS as _TRANSITION_KEYS,  # one list of the Transitions fields
)
from gym_transfer.transitions import (
    Transitions,
    check_action_values,
    env_action_values,
    warn_other_env,
)

__all__ = ["InterTaskMapping"]

_FORMAT = "gym_transfer.InterTaskMapping"
_VERSION = 1


def _check_transitions(t: Any, param: str, owner: str, min_len: int = 2) -> Transitions:
    if not isinstance(t, Transitions):
        raise param_error(param, owner, "a gym_transfer.Transitions", type(t).__name__, TypeError)
    if len(t) < min_len:
        raise param_error(param, owner, f"a Transitions with at least {min_len} samples", f"{len(t)} samples")
    return t


class InterTaskMapping(BaseEstimator):
    """χ learned from random samples of two tasks (Bou Ammar et al., §4, Algs. 1–4).

    A scikit-learn estimator: keyword-only parameters, ``get_params``/``set_params``
    (so :func:`sklearn.base.clone` gives an unfitted copy) and a repr of the parameters
    that differ from their defaults.

    Parameters
    ----------
    n_atoms : int, default=100
        d_n, the number of bases of the high-information representation (Alg. 2; the
        paper's 100).
    beta : float, default=0.2
        The paper's sparsity weight β of Eqs. 6–8.
    sigma : float, default=sqrt(0.5)
        The paper's σ of Eqs. 6–7. With σ² = ½ Eqs. 6, 7 and 8 are the same problem
        ``‖x − Da‖² + β‖a‖₁`` and all three solver penalties are α = β/2 = 0.1 (the
        value of the first prototype, docs/design.md) on standardised triplets.
    c : float, default=1.0
        The paper's atom bound ‖b_j‖² ≤ c (also used for o of Eq. 7).
    sc_max_iter : int, default=10
        Outer iterations (codes ↔ atoms) of each dictionary learning (Algs. 1–2).
    projection_solver : {"cd", "cvxpy"}, default="cd"
        Solver of Eq. 8: coordinate descent, or the paper's interior-point method
        (cvxpy + Clarabel, one batched problem, about 9x slower).
    metric : str or callable, default="euclidean"
        Similarity of Alg. 4 between activations: ``"euclidean"`` (the paper's),
        ``"cosine"`` (by angle), ``"mahalanobis"`` (covariance of the pooled source and
        target activations plus a relative ridge), any other scikit-learn
        NearestNeighbors metric name, or a callable. See
        :mod:`gym_transfer.mapping.similarity`.
    include_rewards : bool, default=False
        Reward-aware similarity (the paper's §7 proposal against negative transfer):
        each task's reward, standardised with that task's own mean and std, is appended
        to its standardised triplets *before* Algs. 1–3, so the coded vectors, the atoms
        (Alg. 1 then learns ``n_outputs_ + 1`` atoms of width ``n_features_in_ + 1``, Alg. 2
        atoms of width ``n_outputs_ + 1``) and the Alg. 4 similarity all see it. The SPGP
        still maps source triplets to target triplets (rewards are not predicted), so
        :meth:`predict` and :meth:`transfer` are unchanged.
    n_pseudo_inputs : int, default=100
        M of the SPGP.
    gp_max_iter : int, default=100
        L-BFGS iterations of the SPGP.
    gp_multi_output : {"shared", "independent"}, default="shared"
        One SPGP with shared pseudo-inputs and hyperparameters for all (standardised)
        target dimensions, or one per dimension (about d_t times slower).
    device : str, default="cpu"
        torch device of the SPGP.
    random_state : None, int or numpy Generator
        Seeds the atom initialisations and the SPGP's initial pseudo-inputs.
    verbose : int, default=1
        Progress bars (tqdm) for the slow stages; 0 for silence.

    Attributes
    ----------
    source_, target_ : Transitions
        The samples the mapping was fit on (``target_`` is the default pool of
        :meth:`transfer`).
    n_features_in_ : int
        Source triplet width 2 d_s + 1.
    n_outputs_ : int
        Target triplet width 2 d_t + 1.
    source_action_values_, target_action_values_ : ndarray of shape (n_actions,)
        The action values of the source and target tasks (the
        :class:`~gym_transfer.mapping.base.Mapping` protocol).
    source_mean_, source_scale_, target_mean_, target_scale_ : ndarray
        The per-dimension standardisation.
    unify_atoms_ : ndarray of shape (n_outputs_, n_features_in_)
        Alg. 1's bases b (paper units).
    unify_codes_ : ndarray of shape (len(source_), n_outputs_)
        Alg. 1's activations A.
    atoms_ : ndarray of shape (n_atoms, n_outputs_)
        Alg. 2's bases Z.
    source_codes_ : ndarray of shape (len(source_), n_atoms)
        C.
    target_codes_ : ndarray of shape (len(target_), n_atoms)
        Φ (Alg. 3).
    pairs_ : ndarray of shape (len(target_), 2), int
        Alg. 4's pairs ``(source index, target index)``: the SPGP's training set is
        ``source_.triplets()[pairs_[:, 0]] → target_.triplets()[pairs_[:, 1]]``.
    gp_ : SparseGP
        χ itself, on standardised triplets.
    alpha_code_, alpha_project_ : float
        The solver penalties derived from (β, σ, c).
    fit_times_ : dict of str to float
        Seconds per stage of the last fit.
    converged_ : dict of str to bool
        Whether each iterative stage converged.

    Examples
    --------
    >>> import gymnasium as gym, gym_transfer
    >>> from gym_transfer import collect_transitions
    >>> from gym_transfer.mapping import InterTaskMapping
    >>> src = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 300, seed=0)
    >>> tgt = collect_transitions(gym.make("PoleSwingUp-v0"), 200, seed=0)
    >>> chi = InterTaskMapping(n_atoms=20, n_pseudo_inputs=20, gp_max_iter=10,
    ...                        random_state=0, verbose=0)
    >>> chi = chi.fit(src, tgt)                                  # doctest: +SKIP
    >>> chi.predict(src.triplets()[:3]).shape                     # doctest: +SKIP
    (3, 9)
    """

    #: The format string of this class's saved files (a subclass saves under its own).
    _FILE_FORMAT: ClassVar[str] = _FORMAT
    #: Older format strings :meth:`load` still reads.
    _LEGACY_FILE_FORMATS: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        *,
        n_atoms: int = 100,
        beta: float = 0.2,
        sigma: float = math.sqrt(0.5),
        c: float = 1.0,
        sc_max_iter: int = 10,
        projection_solver: Literal["cd", "cvxpy"] = "cd",
        metric: str | Callable[[np.ndarray, np.ndarray], float] = "euclidean",
        include_rewards: bool = False,
        n_pseudo_inputs: int = 100,
        gp_max_iter: int = 100,
        gp_multi_output: Literal["shared", "independent"] = "shared",
        device: str = "cpu",
        random_state: int | np.random.Generator | None = None,
        verbose: int = 1,
    ) -> None:
        self.n_atoms = n_atoms
        self.beta = beta
        self.sigma = sigma
        self.c = c
        self.sc_max_iter = sc_max_iter
        self.projection_solver = projection_solver
        self.metric = metric
        self.include_rewards = include_rewards
        self.n_pseudo_inputs = n_pseudo_inputs
        self.gp_max_iter = gp_max_iter
        self.gp_multi_output = gp_multi_output
        self.device = device
        self.random_state = random_state
        self.verbose = verbose

    # ---------------------------------------------------------------- fitting
    def _validate_params(self) -> None:
        owner = "InterTaskMapping"
        check_positive_int(self.n_atoms, "n_atoms", owner)
        check_in_range(self.beta, "beta", owner, 0.0, math.inf, low_closed=False, high_closed=False)
        check_in_range(self.sigma, "sigma", owner, 0.0, math.inf, low_closed=False, high_closed=False)
        check_in_range(self.c, "c", owner, 0.0, math.inf, low_closed=False, high_closed=False)
        check_positive_int(self.sc_max_iter, "sc_max_iter", owner)
        if self.projection_solver not in ("cd", "cvxpy"):
            raise param_error("projection_solver", owner, "one of 'cd', 'cvxpy'", self.projection_solver)
        if not (isinstance(self.metric, str) or callable(self.metric)):
            raise param_error("metric", owner, "a metric name or a callable", type(self.metric).__name__, TypeError)
        if not isinstance(self.include_rewards, bool | np.bool_):
            raise param_error("include_rewards", owner, "a bool", self.include_rewards, TypeError)
        check_positive_int(self.n_pseudo_inputs, "n_pseudo_inputs", owner)
        check_positive_int(self.gp_max_iter, "gp_max_iter", owner, minimum=0)
        if self.gp_multi_output not in ("shared", "independent"):
            raise param_error("gp_multi_output", owner, "one of 'shared', 'independent'", self.gp_multi_output)
        try:
            dev = torch.device(self.device)
        except (RuntimeError, TypeError) as exc:
            raise param_error("device", owner, "a torch device such as 'cpu' or 'cuda'", self.device) from exc
        if dev.type == "cuda" and not torch.cuda.is_available():
            raise param_error("device", owner, "'cpu' on this machine (torch sees no CUDA device)", self.device)

    @deterministic_threads()
    def fit(self, source: Transitions, target: Transitions) -> InterTaskMapping:
        """Learn χ from random samples of the source and target tasks (Algs. 1–4).

        Parameters
        ----------
        source : Transitions
            Source-task samples (the paper: 5,000 random Mountain Car transitions).
        target : Transitions
            Target-task samples (the paper: 2,000 random Pole Swing-Up transitions).

        Returns
        -------
        self
        """
        return self._fit(source, target)

    def _fit(self, source: Transitions, target: Transitions) -> InterTaskMapping:
        owner = "InterTaskMapping.fit"
        self._validate_params()
        source = _check_transitions(source, "source", owner)
        target = _check_transitions(target, "target", owner)
        rng = check_random_state(self.random_state, "random_state", "InterTaskMapping")
        progress = self.verbose > 0
        times: dict[str, float] = {}
        conv: dict[str, bool] = {}
        self.alpha_code_, self.alpha_project_ = solver_penalties(self.beta, self.sigma, self.c)
        sqrt_c = math.sqrt(self.c)

        t0 = time.perf_counter()
        Xs_raw, Xt_raw = source.triplets(), target.triplets()
        s_scaler, t_scaler = Standardizer.fit(Xs_raw), Standardizer.fit(Xt_raw)
        Xs, Xt = s_scaler.transform(Xs_raw), t_scaler.transform(Xt_raw)
        d_t = Xt.shape[1]
        # The coded vectors: the triplets, plus each task's standardised reward when
        # include_rewards (the paper's §7). The SPGP below always works on the triplets.
        Vs, Vt = Xs, Xt
        if self.include_rewards:
            Vs = np.hstack([Xs, Standardizer.fit(source.rewards[:, None]).transform(source.rewards[:, None])])
            Vt = np.hstack([Xt, Standardizer.fit(target.rewards[:, None]).transform(target.rewards[:, None])])
        times["standardise"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        alg1 = learn_dictionary(Vs, Vt.shape[1], self.alpha_code_, c=self.c, max_iter=self.sc_max_iter,
                                rng=rng, progress=progress, desc="Alg. 1 (unify dimensions)")
        times["alg1_unify"] = time.perf_counter() - t0
        conv["alg1_unify"] = alg1.converged

        t0 = time.perf_counter()
        alg2 = learn_dictionary(alg1.codes, self.n_atoms, self.alpha_code_, c=self.c,
                                max_iter=self.sc_max_iter, rng=rng, progress=progress,
                                desc="Alg. 2 (high-information bases)")
        times["alg2_high_info"] = time.perf_counter() - t0
        conv["alg2_high_info"] = alg2.converged

        t0 = time.perf_counter()
        # Eq. 8 on the unit-norm atoms Z/√c; codes back to the paper's units (φ = φ'/√c).
        Phi, n_bad = sparse_project(Vt, alg2.atoms / sqrt_c, self.alpha_project_, solver=self.projection_solver)
        Phi = Phi / sqrt_c
        times["alg3_projection"] = time.perf_counter() - t0
        conv["alg3_projection"] = n_bad == 0

        t0 = time.perf_counter()
        pairs = pair_by_similarity(alg2.codes, Phi, self.metric)
        times["alg4_pairing"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        gp = self._fit_gp(Xs[pairs[:, 0]], Xt[pairs[:, 1]], rng)
        times["alg4_spgp"] = time.perf_counter() - t0
        conv["alg4_spgp"] = gp.converged_
        times["total"] = sum(times.values())
        if progress:  # the bars close as each stage ends: keep its time on screen
            names = {"standardise": "standardise", "alg1_unify": "Alg. 1", "alg2_high_info": "Alg. 2",
                     "alg3_projection": "Alg. 3", "alg4_pairing": "Alg. 4 pairing", "alg4_spgp": "SPGP",
                     "total": "total"}
            tqdm.write("InterTaskMapping.fit: " + ", ".join(f"{names.get(k, k)} {v:.1f} s" for k, v in times.items()),
                       file=sys.stderr)

        self.source_, self.target_ = source, target
        self.n_features_in_, self.n_outputs_ = Xs.shape[1], d_t
        self.source_action_values_, self.target_action_values_ = source.action_values, target.action_values
        self.source_mean_, self.source_scale_ = s_scaler.mean, s_scaler.scale
        self.target_mean_, self.target_scale_ = t_scaler.mean, t_scaler.scale
        self.unify_atoms_, self.unify_codes_ = alg1.atoms, alg1.codes
        self.atoms_, self.source_codes_ = alg2.atoms, alg2.codes
        self.target_codes_, self.pairs_, self.gp_ = Phi, pairs, gp
        self.fit_times_, self.converged_ = times, conv
        self._warn_not_converged(conv, n_bad, len(target))
        return self

    def _fit_gp(self, X: np.ndarray, Y: np.ndarray, rng: np.random.Generator) -> SparseGP:
        """The SPGP of Alg. 4 from paired standardised triplets (one draw of ``rng``).

        Shared with the learners that replace Algs. 1–4's pairing
        (:class:`~gym_transfer.mapping.gromov_wasserstein.GromovWassersteinMapping`).

        Parameters
        ----------
        X : ndarray of shape (n_pairs, n_features_in_)
            Paired source triplets (standardised).
        Y : ndarray of shape (n_pairs, n_outputs_)
            Their target triplets (standardised).
        rng : numpy Generator
            Seeds the SPGP's initial pseudo-inputs.

        Returns
        -------
        SparseGP
            Fitted; its ConvergenceWarning is left to the caller's one summary warning.
        """
        gp = SparseGP(n_pseudo_inputs=self.n_pseudo_inputs, max_iter=self.gp_max_iter,
                      multi_output=self.gp_multi_output, random_state=int(rng.integers(2**31 - 1)),
                      device=self.device, verbose=self.verbose)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            gp.fit(X, Y)
        for w in caught:
            if not issubclass(w.category, ConvergenceWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return gp

    def _warn_not_converged(self, conv: dict[str, bool], n_bad: int, n_target: int) -> None:
        capped = [name for key, name in (("alg1_unify", "Alg. 1"), ("alg2_high_info", "Alg. 2")) if not conv.get(key, True)]
        parts = []
        if capped:
            parts.append(f"{' and '.join(capped)} at sc_max_iter={self.sc_max_iter} outer iterations")
        if not conv.get("alg4_spgp", True):
            parts.append(f"the SPGP at gp_max_iter={self.gp_max_iter} L-BFGS iterations")
        if not parts and conv.get("alg3_projection", True):
            return
        if not conv.get("alg3_projection", True):
            parts.append(f"Alg. 3 left {n_bad} of {n_target} target samples short of its duality-gap "
                         "tolerance (projection_solver='cvxpy' solves them exactly)")
        text = "InterTaskMapping.fit stopped before convergence: " + "; ".join(parts)
        # Measured (docs/mapping.md): at the defaults, running to convergence moved χ's
        # predictions by about half the spread between two seeds; the warning is real.
        knobs = [k for k, bad in (("sc_max_iter", capped), ("gp_max_iter", not conv.get("alg4_spgp", True))) if bad]
        advice = f"increase {' and '.join(knobs)} for a converged χ (slower)" if knobs else "see projection_solver"
        warn(text + f". χ depends on these caps: {advice}; converged_ says which stage stopped. At the "
             "defaults, converging changed χ's predictions by about half as much as another seed does "
             "(docs/mapping.md).", ConvergenceWarning)

    # ------------------------------------------------------------- prediction
    def _check_fitted(self, method: str) -> None:
        if not hasattr(self, "gp_"):
            raise NotFittedError(
                f"This InterTaskMapping instance is not fitted yet. Call 'fit' before '{method}'."
            )

    def _check_triplets(self, X: Any, param: str, owner: str, width: int) -> np.ndarray:
        if isinstance(X, Transitions):
            raise param_error(param, owner, "an array of triplets (use .triplets())", "a Transitions", TypeError)
        X = check_finite_array(X, param, owner, ndim=2)
        if X.shape[1] != width:
            raise param_error(param, owner, f"of shape (n, {width}) as the mapping was fit", f"shape {X.shape}")
        if X.shape[0] == 0:
            raise param_error(param, owner, "non-empty", "0 rows")
        return X

    @deterministic_threads()
    def predict(self, source_triplets: np.ndarray, return_std: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """χ: target triplets for source triplets, in the target task's original units.

        Parameters
        ----------
        source_triplets : array-like of shape (n, n_features_in_)
            ``[s, action value, s']`` rows of the source task.
        return_std : bool, default=False
            Also return the SPGP's predictive standard deviation.

        Returns
        -------
        target_triplets : ndarray of shape (n, n_outputs_)
        std : ndarray of shape (n, n_outputs_), only if ``return_std``

        Notes
        -----
        The last input and its prediction are remembered (one entry, keyed by the
        input's bytes and the fitted SPGP), so a transfer, its diagnostics and a sweep
        row on the same source samples share one SPGP pass. The arrays returned are
        copies.
        """
        return self._predict(source_triplets, return_std)

    def _predict(self, source_triplets: np.ndarray, return_std: bool) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        self._check_fitted("predict")
        X = self._check_triplets(source_triplets, "source_triplets", "InterTaskMapping.predict", self.n_features_in_)
        key = (X.shape, hashlib.blake2b(np.ascontiguousarray(X).tobytes(), digest_size=16).digest())
        memo = self.__dict__.get("_last_prediction")
        if memo is not None and memo[0] == key and memo[1] is self.gp_:
            mu, sd = memo[2], memo[3]
        else:
            Xs = (X - self.source_mean_) / self.source_scale_
            mu, sd = self.gp_.predict(Xs, return_std=True)
            mu = mu * self.target_scale_ + self.target_mean_
            sd = sd * self.target_scale_
            self._last_prediction = (key, self.gp_, mu, sd)  # one assignment: safe across threads
        return (mu.copy(), sd.copy()) if return_std else mu.copy()

    def decode_actions(self, target_triplets: np.ndarray) -> np.ndarray:
        """The valid target action nearest to each triplet's action value.

        Parameters
        ----------
        target_triplets : array-like of shape (n, n_outputs_)

        Returns
        -------
        ndarray of shape (n,), int
            Indices into the target task's ``action_values``.
        """
        self._check_fitted("decode_actions")
        Y = self._check_triplets(target_triplets, "target_triplets", "InterTaskMapping.decode_actions", self.n_outputs_)
        d = self.target_.obs_dim
        av = self.target_.action_values
        return np.abs(Y[:, d, None] - av[None, :]).argmin(axis=1).astype(np.int64)

    # --------------------------------------------------------------- transfer
    @deterministic_threads()
    def transfer(
        self,
        source_transitions: Transitions,
        target_pool: Transitions | None = None,
        mode: Literal["nearest", "simulate"] = "nearest",
        env: gym.Env | None = None,
        random_state: int | np.random.Generator | None = None,
        *,
        options: TransferOptions | None = None,
        actions: Literal["decoded", "all"] = "decoded",
        balance_actions: bool = False,
        replace: bool = True,
        k_nearest: int = 1,
        std_quantile: float | None = None,
        max_std: float | None = None,
        posterior: Literal["mean", "sample"] = "mean",
        posterior_scale: float = 1.0,
    ) -> Transitions:
        """Map source transitions into the target task (Alg. 5, lines 6–9).

        χ predicts a target triplet for each source triplet; the steps that follow are
        :func:`gym_transfer.mapping.transfer.transfer_predictions` (the home of Alg. 5's
        transfer, shared by every mapping), in the standardised target units of the
        fit. The defaults are the paper's method; the options are the variants of
        the variants (``docs/variants.md``), applied in this order: uncertainty filter →
        posterior draw → action re-balancing → pool look-up or simulation.

        Parameters
        ----------
        source_transitions : Transitions
            Source samples, e.g. from the near-optimal source policy π*_s.
        target_pool : Transitions, optional
            Real target transitions to choose from in ``"nearest"`` mode (default: the
            target samples the mapping was fit on).
        mode : {"nearest", "simulate"}
            ``"nearest"`` — Alg. 5 line 9: for each χ-predicted triplet the closest real
            pool transition, in the standardised triplet space of the fit.
            ``"simulate"`` — the paper's black-box generative model (§5): the target env
            is set to the predicted state (clipped into its
            :func:`~gym_transfer.env_protocol.sampling_bounds` when it has them, else into
            its observation space), the predicted action decoded to the nearest valid
            action is applied, and the real reward, next state and termination are
            recorded. Uses the env's batch ``dynamics`` when it has them, else
            ``reset(options={"state": s})`` and ``step`` per sample.
        env : gymnasium.Env, optional
            The target env; required for ``"simulate"``.
        random_state : None, int or numpy Generator
            Seeds the ``posterior="sample"`` draw, the env's reset in the per-sample
            ``"simulate"`` path and the draw among the ``k_nearest``.
        options : TransferOptions, optional
            All the options below in one validated object (then leave the keywords at
            their defaults).
        actions, balance_actions, replace, k_nearest, std_quantile, max_std, posterior, posterior_scale
            The fields of :class:`~gym_transfer.mapping.transfer.TransferOptions` (see
            there), as keywords. ``std_quantile`` / ``max_std`` rank by
            :meth:`uncertainty`; ``posterior="sample"`` draws ``mean + posterior_scale ·
            std · N(0, 1)`` per output dimension in the standardised target units of the
            fit (the std includes the SPGP's noise variance) before the action decoding,
            the look-up or the simulation (whose state is then clipped as always); the
            filter still ranks by the std, not by the draw.

        Returns
        -------
        Transitions
            One target transition per kept source sample (``n_actions`` of them with
            ``actions="all"``). ``"simulate"`` marks non-terminal ones ``truncated``
            (their successors are not followed), as
            ``collect_transitions(states="uniform")`` does.
        """
        return self._transfer(
            source_transitions, target_pool, mode, env, random_state, options=options, actions=actions,
            balance_actions=balance_actions, replace=replace, k_nearest=k_nearest, std_quantile=std_quantile,
            max_std=max_std, posterior=posterior, posterior_scale=posterior_scale,
        )

    def _transfer(
        self,
        source_transitions: Transitions,
        target_pool: Transitions | None,
        mode: Literal["nearest", "simulate"],
        env: gym.Env | None,
        random_state: int | np.random.Generator | None,
        *,
        options: TransferOptions | None,
        actions: Literal["decoded", "all"],
        balance_actions: bool,
        replace: bool,
        k_nearest: int,
        std_quantile: float | None,
        max_std: float | None,
        posterior: Literal["mean", "sample"],
        posterior_scale: float,
    ) -> Transitions:
        owner = "InterTaskMapping.transfer"
        self._check_fitted("transfer")
        src = _check_transitions(source_transitions, "source_transitions", owner, min_len=1)
        if src.triplet_dim != self.n_features_in_:
            raise param_error("source_transitions", owner, f"of triplet width {self.n_features_in_} as in fit",
                              f"width {src.triplet_dim}")
        check_action_values(src, self.source_action_values_, "source_transitions", owner, "the fit's source")
        if isinstance(target_pool, Transitions):
            check_action_values(target_pool, self.target_action_values_, "target_pool", owner, "the fit's target")
            warn_other_env(target_pool, self.target_.env_id, "target_pool", owner, "the fit's target samples")
        warn_other_env(src, self.source_.env_id, "source_transitions", owner, "the fit's source samples")
        if env is not None and not np.array_equal(env_action_values(env), self.target_action_values_):
            raise param_error("env", owner, f"a target env with the fit's action values "
                              f"{self.target_action_values_.tolist()}", f"{env_action_values(env).tolist()}")
        keywords = TransferOptions.from_kwargs(
            owner, mode, actions=actions, balance_actions=balance_actions, replace=replace, k_nearest=k_nearest,
            std_quantile=std_quantile, max_std=max_std, posterior=posterior, posterior_scale=posterior_scale,
        )
        if options is None:
            options = keywords
        elif not isinstance(options, TransferOptions):
            raise param_error("options", owner, "None or a TransferOptions", type(options).__name__, TypeError)
        elif keywords != TransferOptions():
            raise param_error("options", owner, "None when transfer options are also given as keywords", options)
        else:
            check_mode(options, mode, owner)
        if mode == "simulate" and env is None:
            raise param_error("env", owner, "a target gymnasium.Env when mode='simulate'", None)
        rng = check_random_state(random_state, "random_state", owner)
        Y, sd = self.predict(src.triplets(), return_std=True)
        return transfer_predictions(
            Y, sd, mode=mode, options=options, target_action_values=self.target_.action_values, rng=rng,
            target_pool=self.target_ if target_pool is None else target_pool, env=env,
            standardisation=(self.target_mean_, self.target_scale_), owner=owner,
        )

    def uncertainty(self, std: np.ndarray) -> np.ndarray:
        """Per-sample χ uncertainty: the predictive std averaged over the standardised
        target dimensions (1 = as wide as the target pool the mapping was fit on).

        Parameters
        ----------
        std : ndarray of shape (n, n_outputs_)
            From ``predict(..., return_std=True)`` (target units).

        Returns
        -------
        ndarray of shape (n,)
        """
        self._check_fitted("uncertainty")
        return uncertainty(std, self.target_scale_)

    def diagnostics(self, transferred: Transitions, target_pool: Transitions | None = None,
                    source: Transitions | None = None) -> dict[str, Any]:
        """:func:`gym_transfer.mapping.diagnostics` of this mapping."""
        from gym_transfer.mapping.diagnostics import diagnostics

        return diagnostics(self, transferred, target_pool=target_pool, source=source)
    # ------------------------------------------------------------ save / load

    def _saved_params(self) -> dict[str, Any]:
        """The constructor parameters :meth:`save` writes (JSON): all but ``random_state``
        (a fit's randomness is in its arrays), with a callable ``metric`` as None."""
        params = self.get_params()
        params.pop("random_state")
        params["metric"] = self.metric if isinstance(self.metric, str) else None
        return params  # type: ignore[no-any-return]

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save the fitted mapping as one ``.npz`` (arrays) + JSON metadata, no pickle.

        Returns the path written (``.npz`` appended when missing). A callable ``metric``
        cannot be saved (it is code): the loaded mapping has ``metric=None`` then.
        """
        self._check_fitted("save")
        params = self._saved_params()
        gp_meta, gp_arrays = self.gp_._get_state()
        meta = {"params": params, "gp": gp_meta, "fit_times": self.fit_times_, "converged": self.converged_,
                "alpha_code": self.alpha_code_, "alpha_project": self.alpha_project_,
                "env_ids": {"source": self.source_.env_id, "target": self.target_.env_id}}
        arrays: dict[str, np.ndarray] = {f"gp.{k}": v for k, v in gp_arrays.items()}
        for prefix, t in (("source", self.source_), ("target", self.target_)):
            arrays.update({f"{prefix}.{k}": getattr(t, k) for k in _TRANSITION_KEYS})
        for k in ("source_mean_", "source_scale_", "target_mean_", "target_scale_", "unify_atoms_",
                  "unify_codes_", "atoms_", "source_codes_", "target_codes_", "pairs_"):
            arrays[k] = getattr(self, k)
        return write_npz(path, self._FILE_FORMAT, _VERSION, meta, arrays, compressed=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str], device: str | None = None) -> InterTaskMapping:
        """Load a mapping written by :meth:`save`.

        Parameters
        ----------
        path : str or path-like
        device : str, optional
            torch device for the SPGP (default: the saved one).

        Raises
        ------
        ValueError
            If the file is corrupt, truncated, foreign or of a newer format version.
        """
        required = ("pairs_", "atoms_", "gp.pseudo_inputs", "source.obs", "target.obs")
        meta, arrays = read_npz(path, (cls._FILE_FORMAT, *cls._LEGACY_FILE_FORMATS), _VERSION, required)
        with loading(path, cls._FILE_FORMAT):  # as strict as fit: every field checked
            params = dict(meta["params"])
            if device is not None:
                params["device"] = device
            saved_device = str(params.get("device", "cpu"))
            if saved_device.startswith("cuda") and not torch.cuda.is_available():
                raise ValueError(
                    f"its SPGP device is {saved_device!r}, which this machine does not have; "
                    "load it with device='cpu'"
                )
            chi = cls(**params)
            # a callable metric is code, saved as None (the fit is in the arrays): check the rest as fit does
            probe = chi if chi.metric is not None else cls(**{**params, "metric": "euclidean"})
            probe._validate_params()
            pools: dict[str, dict[str, Any]] = {
                p: {k: arrays[f"{p}.{k}"] for k in _TRANSITION_KEYS} for p in ("source", "target")
            }
            env_ids = dict(meta.get("env_ids", {}))  # files written before env ids: none
            chi.source_ = Transitions(**pools["source"], env_id=env_ids.get("source"))
            chi.target_ = Transitions(**pools["target"], env_id=env_ids.get("target"))
            n_s, n_t = len(chi.source_), len(chi.target_)
            d_in = check_array(arrays, "source_mean_", (None,)).shape[0]
            d_out = check_array(arrays, "target_mean_", (None,)).shape[0]
            # a subclass that sparse-codes nothing (GromovWassersteinMapping) saves 0 atoms
            # (include_rewards codes one more column than the scalers hold)
            n_unify, w_unify = check_array(arrays, "unify_atoms_", (None, None)).shape
            n_atoms, w_atoms = check_array(arrays, "atoms_", (None, None)).shape
            if n_atoms and n_unify and w_atoms != n_unify:
                raise ValueError(f"array 'atoms_' is {w_atoms} wide for {n_unify} unifying atoms")
            shapes: dict[str, tuple[int | None, ...]] = {
                "source_scale_": (d_in,), "target_scale_": (d_out,), "unify_atoms_": (n_unify, w_unify),
                "unify_codes_": (n_s, n_unify), "atoms_": (n_atoms, w_atoms), "source_codes_": (n_s, n_atoms),
                "target_codes_": (n_t, n_atoms),
            }
            for k, shape in shapes.items():
                setattr(chi, k, check_array(arrays, k, shape, positive=k.endswith("_scale_")))
            chi.source_mean_, chi.target_mean_ = arrays["source_mean_"], arrays["target_mean_"]
            pairs = check_array(arrays, "pairs_", (None, 2), kind="i", low=0)
            if pairs.size and (pairs[:, 0].max() >= n_s or pairs[:, 1].max() >= n_t):
                raise ValueError(f"array 'pairs_' indexes past the {n_s} source / {n_t} target samples")
            chi.pairs_ = pairs
            gp_arrays = {k[3:]: v for k, v in arrays.items() if k.startswith("gp.")}
            n_gp = check_array(gp_arrays, "pseudo_inputs", (None, None, d_in)).shape[0]
            for k, shape in {"log_lengthscales": (n_gp, d_in), "log_signal_variance": (n_gp,),
                             "log_noise_variance": (n_gp,), "X_train": (None, d_in), "Y_train": (None, d_out),
                             "y_mean": (d_out,), "y_scale": (d_out,)}.items():
                check_array(gp_arrays, k, shape, positive=k == "y_scale")
            if gp_arrays["X_train"].shape[0] != gp_arrays["Y_train"].shape[0]:
                raise ValueError("arrays 'gp.X_train' and 'gp.Y_train' have different lengths")
            chi.gp_ = SparseGP._from_state(meta["gp"], gp_arrays, device=params["device"])
            chi.n_features_in_ = chi.source_.triplet_dim
            chi.n_outputs_ = chi.target_.triplet_dim
            if d_out != chi.n_outputs_ or d_in < chi.n_features_in_:
                raise ValueError(f"its scalers have widths {d_in}/{d_out} for triplets of {chi.n_features_in_}/{chi.n_outputs_}")
            chi.source_action_values_, chi.target_action_values_ = chi.source_.action_values, chi.target_.action_values
            chi.alpha_code_, chi.alpha_project_ = float(meta["alpha_code"]), float(meta["alpha_project"])
            if math.isinf(chi.alpha_code_) or math.isinf(chi.alpha_project_):  # NaN: not sparse-coded
                raise ValueError("its solver penalties are infinite")
            chi.fit_times_, chi.converged_ = dict(meta["fit_times"]), dict(meta["converged"])
        return chi
