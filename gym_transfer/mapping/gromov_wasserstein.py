"""χ with a Gromov–Wasserstein pairing: entropic GW (POT) replaces Algs. 1–4's pairing.

Data flow of :meth:`GromovWassersteinMapping.fit`, top to bottom:

1. standardise source and target triplets per dimension (as the paper's χ);
2. draw ``n_subsample`` source and ``n_subsample`` target samples (seeded) and compute
   the entropic GW coupling between their within-task squared-distance matrices
   (:func:`ot.gromov.entropic_gromov_wasserstein`; each matrix divided by its mean so
   ``epsilon`` is relative) — a matching that preserves within-task geometry and needs
   no common coordinates, so it works for tasks of different dimension
   (Mémoli 2011; Fickinger et al., ICLR 2022, use it for cross-domain imitation);
3. extend the pairing to *every* target sample: the coupling's barycentric projection
   gives, for each subsampled target triplet, its image in the source space; an affine
   least-squares map fit on those ``n_subsample`` pairs sends all target triplets into
   the source space, and each is paired with its nearest source triplet there;
4. fit the paper's sparse pseudo-input GP (FITC) on the pairs — the same SPGP and the
   same :meth:`~gym_transfer.mapping.InterTaskMapping.predict` /
   :meth:`~gym_transfer.mapping.InterTaskMapping.transfer` / save as the paper's χ.

GW costs O(n²) memory and O(n³) time per iteration on n samples, hence the subsample
(500 by default: about 2 s on one core) and the affine extension to the paper's sizes.

Known limit, measured (docs/design.md, docs/correspondence.md): uniform samples of a box are
symmetric under every permutation and sign flip of its axes, and GW preserves distances,
so on such pairs it recovers *some* symmetry of the box, not necessarily the true
correspondence. The dynamics break the tie
(:class:`~gym_transfer.mapping.dynamics_consistent.DynamicsConsistentMapping`).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any, Literal

import numpy as np
from sklearn.exceptions import ConvergenceWarning

from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer.mapping._scaling import Standardizer
from gym_transfer.mapping.inter_task import InterTaskMapping, _check_transitions
from gym_transfer.mapping.similarity import nearest_indices
from gym_transfer.transitions import Transitions

__all__ = ["GromovWassersteinMapping", "gw_coupling", "gw_pairs", "gw_affine_map", "affine_fit"]


def gw_coupling(
    Xs: np.ndarray,
    Xt: np.ndarray,
    *,
    epsilon: float = 0.05,
    max_iter: int = 50,
    sinkhorn_iter: int = 100,
) -> tuple[np.ndarray, bool]:
    """Entropic Gromov–Wasserstein coupling between two point clouds (uniform weights).

    Parameters
    ----------
    Xs : ndarray of shape (n, d_s)
    Xt : ndarray of shape (m, d_t)
        The two clouds; the dimensions may differ.
    epsilon : float, default=0.05
        Entropic regularisation, relative: each squared-distance matrix is divided by
        its mean first.
    max_iter : int, default=50
        Outer (projected-gradient) iterations of POT's solver.
    sinkhorn_iter : int, default=100
        Sinkhorn iterations inside each outer one.

    Returns
    -------
    coupling : ndarray of shape (n, m)
        Non-negative, rows summing to about 1/n and columns to about 1/m.
    converged : bool
        Whether POT's inner Sinkhorn runs converged (no warning raised).
    """
    import ot  # POT, a core dependency; imported here so `import gym_transfer` stays light

    C1, C2 = ot.dist(Xs, Xs), ot.dist(Xt, Xt)
    C1 /= max(float(C1.mean()), 1e-12)
    C2 /= max(float(C2.mean()), 1e-12)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        T = ot.gromov.entropic_gromov_wasserstein(
            C1, C2, epsilon=epsilon, max_iter=max_iter, tol=1e-7, numItermax=sinkhorn_iter
        )
    converged = not any("converge" in str(w.message) for w in caught)
    return np.asarray(T, dtype=np.float64), converged


def affine_fit(X: np.ndarray, Y: np.ndarray, ridge: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares affine map ``Y ≈ X @ W.T + b`` (a small relative ridge for rank safety).

    Parameters
    ----------
    X : ndarray of shape (n, p)
    Y : ndarray of shape (n, q)
    ridge : float, default=1e-6
        Times ``n`` on the diagonal of the normal equations (not on the offset).

    Returns
    -------
    W : ndarray of shape (q, p)
    b : ndarray of shape (q,)
    """
    n, p = X.shape
    Xa = np.hstack([X, np.ones((n, 1))])
    reg = ridge * n * np.eye(p + 1)
    reg[p, p] = 0.0
    coef = np.linalg.solve(Xa.T @ Xa + reg, Xa.T @ Y)  # (p + 1, q)
    return coef[:p].T.copy(), coef[p].copy()


def _subsampled_coupling(
    Xs: np.ndarray, Xt: np.ndarray, rng: np.random.Generator, n_subsample: int, epsilon: float, max_iter: int,
    sinkhorn_iter: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Seeded subsamples of both clouds and their GW coupling (indices sorted)."""
    i_s = np.sort(rng.choice(Xs.shape[0], size=min(n_subsample, Xs.shape[0]), replace=False))
    i_t = np.sort(rng.choice(Xt.shape[0], size=min(n_subsample, Xt.shape[0]), replace=False))
    T, converged = gw_coupling(Xs[i_s], Xt[i_t], epsilon=epsilon, max_iter=max_iter, sinkhorn_iter=sinkhorn_iter)
    return i_s, i_t, T, converged


def gw_affine_map(
    Xs: np.ndarray,
    Xt: np.ndarray,
    rng: np.random.Generator,
    *,
    n_subsample: int = 500,
    epsilon: float = 0.05,
    max_iter: int = 50,
    sinkhorn_iter: int = 100,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """An affine source → target map read off a subsampled GW coupling.

    Each subsampled source point goes to its barycentric image (the coupling-weighted
    mean target point); the map is the least-squares affine fit of those pairs. The
    initialisation of :class:`~gym_transfer.mapping.dynamics_consistent.DynamicsConsistentMapping`.

    Parameters
    ----------
    Xs : ndarray of shape (n_s, d_s)
    Xt : ndarray of shape (n_t, d_t)
    rng : numpy Generator
    n_subsample, epsilon, max_iter, sinkhorn_iter
        See :func:`gw_pairs`.

    Returns
    -------
    W : ndarray of shape (d_t, d_s)
    b : ndarray of shape (d_t,)
    converged : bool
    """
    i_s, i_t, T, converged = _subsampled_coupling(Xs, Xt, rng, n_subsample, epsilon, max_iter, sinkhorn_iter)
    row = T.sum(axis=1)
    bary = (T / np.maximum(row, 1e-300)[:, None]) @ Xt[i_t]
    W, b = affine_fit(Xs[i_s], bary)
    return W, b, converged


def gw_pairs(
    Xs: np.ndarray,
    Xt: np.ndarray,
    rng: np.random.Generator,
    *,
    n_subsample: int = 500,
    epsilon: float = 0.05,
    max_iter: int = 50,
    sinkhorn_iter: int = 100,
    metric: str = "euclidean",
) -> tuple[np.ndarray, dict[str, Any]]:
    """One source partner per target sample, from a subsampled GW coupling.

    Parameters
    ----------
    Xs : ndarray of shape (n_s, p)
        Standardised source vectors.
    Xt : ndarray of shape (n_t, q)
        Standardised target vectors.
    rng : numpy Generator
        Draws the subsamples.
    n_subsample : int, default=500
        Samples per task in the GW problem (all of a task when it has fewer).
    epsilon, max_iter, sinkhorn_iter
        See :func:`gw_coupling`.
    metric : str, default="euclidean"
        Similarity of the final nearest-source look-up in the source space.

    Returns
    -------
    pairs : ndarray of shape (n_t, 2), int
        Rows ``(source_index, target_index)``, as :attr:`InterTaskMapping.pairs_`.
    info : dict
        ``source_index``, ``target_index`` (the subsamples), ``target_to_source`` (the
        affine map ``(W, b)`` of step 3) and ``converged``.
    """
    i_s, i_t, T, converged = _subsampled_coupling(Xs, Xt, rng, n_subsample, epsilon, max_iter, sinkhorn_iter)
    col = T.sum(axis=0)
    # Barycentric projection: the coupling-weighted mean source point of each target point.
    bary = (T / np.maximum(col, 1e-300)[None, :]).T @ Xs[i_s]
    W, b = affine_fit(Xt[i_t], bary)
    src = nearest_indices(Xt @ W.T + b, Xs, metric)
    pairs = np.stack([src, np.arange(Xt.shape[0], dtype=np.int64)], axis=1)
    return pairs, {"source_index": i_s, "target_index": i_t, "target_to_source": (W, b), "converged": converged}


class GromovWassersteinMapping(InterTaskMapping):
    """χ whose training pairs come from an entropic Gromov–Wasserstein coupling.

    Algs. 1–4's sparse-coding pairing is replaced by :func:`gw_pairs`; the regressor is
    the paper's SPGP (shared code, :meth:`InterTaskMapping._fit_gp`), so ``predict``,
    ``transfer`` (every option of the paper's χ), ``diagnostics`` and ``save`` are the
    paper's.

    Parameters
    ----------
    n_subsample : int, default=500
        Samples per task in the GW problem.
    epsilon : float, default=0.05
        Relative entropic regularisation of GW.
    gw_max_iter : int, default=50
        Outer GW iterations.
    sinkhorn_iter : int, default=100
        Sinkhorn iterations per outer GW iteration.
    features : {"triplets", "states"}, default="triplets"
        What GW compares: the standardised triplets ``[s, a, s']`` (as Alg. 4) or the
        standardised states alone (the pairs are then still of triplets).
    metric : str, default="euclidean"
        Similarity of the nearest-source look-up after the affine extension.
    n_pseudo_inputs, gp_max_iter, gp_multi_output, device
        The SPGP's, as in :class:`InterTaskMapping`.
    random_state : None, int or numpy Generator
        Seeds the GW subsamples and the SPGP's initial pseudo-inputs.
    verbose : int, default=1

    Attributes
    ----------
    pairs_ : ndarray of shape (len(target_), 2), int
        ``(source index, target index)``: the SPGP's training pairs.
    gw_source_index_, gw_target_index_ : ndarray of shape (n_subsample,), int
        The subsamples GW saw.
    gp_ : SparseGP
    fit_times_ : dict of str to float
        ``standardise``, ``gw_pairing``, ``alg4_spgp``, ``total``.
    converged_ : dict of str to bool
        ``gw_pairing`` (POT's inner Sinkhorn) and ``alg4_spgp``.

    Also every fitted attribute of :class:`InterTaskMapping` that ``predict`` and
    ``transfer`` use; the sparse-coding ones (``unify_atoms_``, ``atoms_``, codes) are
    empty arrays, as nothing is sparse-coded.

    Examples
    --------
    >>> from gym_transfer.mapping import fit_mapping
    >>> chi = fit_mapping(src, tgt, method="gromov-wasserstein", random_state=0)  # doctest: +SKIP
    """

    # its own file format; files saved before it had one carry InterTaskMapping's
    _FILE_FORMAT = "gym_transfer.GromovWassersteinMapping"
    _LEGACY_FILE_FORMATS = ("gym_transfer.InterTaskMapping",)

    _PARAMS = ("n_subsample", "epsilon", "gw_max_iter", "sinkhorn_iter", "features", "n_pseudo_inputs",
               "gp_max_iter", "gp_multi_output", "device", "verbose")  # type: ignore[assignment]

    def __init__(
        self,
        n_subsample: int = 500,
        epsilon: float = 0.05,
        gw_max_iter: int = 50,
        sinkhorn_iter: int = 100,
        features: Literal["triplets", "states"] = "triplets",
        metric: str = "euclidean",
        n_pseudo_inputs: int = 100,
        gp_max_iter: int = 100,
        gp_multi_output: Literal["shared", "independent"] = "shared",
        device: str = "cpu",
        random_state: int | np.random.Generator | None = None,
        verbose: int = 1,
    ) -> None:
        super().__init__(metric=metric, n_pseudo_inputs=n_pseudo_inputs, gp_max_iter=gp_max_iter,
                         gp_multi_output=gp_multi_output, device=device, random_state=random_state, verbose=verbose)
        self.n_subsample = n_subsample
        self.epsilon = epsilon
        self.gw_max_iter = gw_max_iter
        self.sinkhorn_iter = sinkhorn_iter
        self.features = features

    def _validate_params(self) -> None:
        owner = "GromovWassersteinMapping"
        check_positive_int(self.n_subsample, "n_subsample", owner, minimum=2)
        check_in_range(self.epsilon, "epsilon", owner, 0.0, math.inf, low_closed=False, high_closed=False)
        check_positive_int(self.gw_max_iter, "gw_max_iter", owner)
        check_positive_int(self.sinkhorn_iter, "sinkhorn_iter", owner)
        if self.features not in ("triplets", "states"):
            raise param_error("features", owner, "one of 'triplets', 'states'", self.features)
        if not isinstance(self.metric, str):
            raise param_error("metric", owner, "a metric name", type(self.metric).__name__, TypeError)
        check_positive_int(self.n_pseudo_inputs, "n_pseudo_inputs", owner)
        check_positive_int(self.gp_max_iter, "gp_max_iter", owner, minimum=0)
        if self.gp_multi_output not in ("shared", "independent"):
            raise param_error("gp_multi_output", owner, "one of 'shared', 'independent'", self.gp_multi_output)

    @deterministic_threads()  # POT's GW products: same pairing whatever the caller's threads
    def fit(self, source: Transitions, target: Transitions) -> GromovWassersteinMapping:
        """Pair the samples by entropic GW, then fit the paper's SPGP on the pairs.

        Parameters
        ----------
        source : Transitions
            Source-task samples.
        target : Transitions
            Target-task samples (one SPGP training pair each).

        Returns
        -------
        self
        """
        owner = "GromovWassersteinMapping.fit"
        self._validate_params()
        source = _check_transitions(source, "source", owner)
        target = _check_transitions(target, "target", owner)
        rng = check_random_state(self.random_state, "random_state", "GromovWassersteinMapping")
        times: dict[str, float] = {}

        t0 = time.perf_counter()
        Xs_raw, Xt_raw = source.triplets(), target.triplets()
        s_scaler, t_scaler = Standardizer.fit(Xs_raw), Standardizer.fit(Xt_raw)
        Xs, Xt = s_scaler.transform(Xs_raw), t_scaler.transform(Xt_raw)
        times["standardise"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        if self.features == "states":
            Vs, Vt = Xs[:, : source.obs_dim], Xt[:, : target.obs_dim]
        else:
            Vs, Vt = Xs, Xt
        pairs, info = gw_pairs(Vs, Vt, rng, n_subsample=int(self.n_subsample), epsilon=float(self.epsilon),
                               max_iter=int(self.gw_max_iter), sinkhorn_iter=int(self.sinkhorn_iter),
                               metric=str(self.metric))
        times["gw_pairing"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        gp = self._fit_gp(Xs[pairs[:, 0]], Xt[pairs[:, 1]], rng)
        times["alg4_spgp"] = time.perf_counter() - t0
        times["total"] = sum(times.values())

        self.source_, self.target_ = source, target
        self.n_features_in_, self.n_outputs_ = Xs.shape[1], Xt.shape[1]
        self.source_action_values_ = source.action_values.copy()
        self.target_action_values_ = target.action_values.copy()
        self.source_mean_, self.source_scale_ = s_scaler.mean, s_scaler.scale
        self.target_mean_, self.target_scale_ = t_scaler.mean, t_scaler.scale
        # Nothing is sparse-coded: empty arrays keep the saved format of the paper's χ.
        self.unify_atoms_ = np.zeros((0, self.n_features_in_))
        self.unify_codes_ = np.zeros((len(source), 0))
        self.atoms_ = np.zeros((0, self.n_outputs_))
        self.source_codes_ = np.zeros((len(source), 0))
        self.target_codes_ = np.zeros((len(target), 0))
        self.alpha_code_ = self.alpha_project_ = float("nan")
        self.gw_source_index_, self.gw_target_index_ = info["source_index"], info["target_index"]
        self.pairs_, self.gp_ = pairs, gp
        self.fit_times_ = times
        self.converged_ = {"gw_pairing": bool(info["converged"]), "alg4_spgp": bool(gp.converged_)}
        bad = []
        if not info["converged"]:
            bad.append("GW's inner Sinkhorn did not converge: increase sinkhorn_iter or epsilon")
        if not gp.converged_:
            bad.append(f"the SPGP stopped at gp_max_iter={self.gp_max_iter} L-BFGS iterations before convergence")
        if bad:
            warnings.warn(f"{owner}: " + "; ".join(bad) + ".", ConvergenceWarning, stacklevel=2)
        return self
