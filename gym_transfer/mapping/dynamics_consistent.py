"""χ learned by dynamics consistency: an affine state map and a discrete action map.

A correspondence between two tasks must send source transitions to valid target
transitions, ``G(f_s(s, a)) ≈ f_t(G(s), H(a))`` (Zhang et al., ICLR 2021, "Learning
cross-domain correspondence for control with dynamics cycle-consistency"). Geometry
alone cannot identify it on uniform samples — a standardised box is symmetric under
every permutation and sign flip of its axes — but the dynamics can: only true
symmetries of the dynamics survive (PoleSwingUp's mirror), and those are right answers.

Data flow of :meth:`DynamicsConsistentMapping.fit`, top to bottom (all in standardised
state units of each task; nothing here reads the target's true dynamics):

1. **Forward model of the target** — f̂_t: a ridge regression of the standardised state
   change ``s' − s`` on cubic polynomial features of ``s``, one per target action,
   closed form, fit on the target samples only (:func:`fit_forward_model`). Beyond the
   default, ``forward_model="fourier"`` regresses on seeded random Fourier features
   (Rahimi & Recht 2007) instead, and ``forward_loss="huber"`` fits it by iteratively
   reweighted least squares with Huber's weights, so that rare non-smooth transitions
   (3-D Mountain Car's wall hits and speed clips: 4 % of uniform samples, most of the
   variance of the velocity change) do not bend the fit everywhere else; with
   ``trim_outliers`` such transitions are left out altogether, in both tasks: those
   that each task's own robust model of its steps misses by more than that many robust
   standard deviations (:func:`step_inliers`).
2. **Candidates** — an affine map read off an entropic Gromov–Wasserstein coupling of the
   two state clouds (:func:`~gym_transfer.mapping.gromov_wasserstein.gw_affine_map`)
   composed with every signed permutation of the source axes (GW fixes the map up to the
   symmetries of the source cloud), and every axis-aligned signed assignment of the
   standardised axes (384 + 384 in 4-D; a seeded sample of ``max_candidates`` when there
   are more). **Screening**: each is refined by ``screen_steps`` Levenberg–Marquardt
   iterations with its best hard action map on ``screen_batch`` samples and scored by
   the loss below without Sinkhorn and cycle terms; the best ``n_restarts`` distinct
   ones are kept, all but the first perturbed with seeded noise. (Standardising each task
   by its own samples' spread leaves a right candidate at the wrong scales — CartPole's
   episodes span 0.05–0.7 of PoleSwingUp's uniform box per axis — so only refined
   candidates can be compared.)
3. **Training** of ``G(s) = A s + c``, an inverse ``F(t) = B t + e`` and soft action
   maps ``P = softmax(logits)`` per source action: ``n_steps`` of Adam (all restarts as
   one batch), then ``polish_iter`` Levenberg–Marquardt iterations per restart with the
   action map made hard (first-order steps stall on this ill-conditioned least-squares
   problem), on the loss

   ``w_dynamics · Σ_b P[a, b] ‖(G s' − G s) − f̂_t(G s, b)‖² / (the same under random
   pairing)`` — dynamics consistency, the primary term: an expectation under the soft
   action map (linear in ``P``, so it prefers a hard map), divided by its value when each
   mapped step is paired with another sample's prediction (as :func:`assess`'s dynamics
   score), which makes it blind to a shrinking map: a map collapsed onto a fixed point of
   the target dynamics (3-D Mountain Car's valley floor, at rest) would score 0 otherwise;
   ``+ w_support · mean ‖excursion of G s beyond the target samples' bounding box enlarged
   by support_margin‖²`` — support, not distribution: zero wherever the mapped states lie
   in the region where f̂_t was fit, however they are distributed there;
   ``+ w_centre · ‖mean G s − centre of that box‖²`` — a weak centring, which only decides
   directions the dynamics leave free (PoleSwingUp's dynamics do not see the cart's
   position, only its changes); the box centre, not the target mean, because a uniform
   box's centre is known to ~range/n and its mean only to ~std/√n;
   ``+ w_sinkhorn · S_ε(G(source states), target states)`` — a debiased Sinkhorn
   divergence on seeded minibatches (log-domain, in torch), and ``+ w_moments · (‖mean
   gap‖² + ‖cov gap‖²_F / d_t)``: distribution matches, off by default (they are right
   only when both tasks are sampled alike: on CartPole's episodes against PoleSwingUp's
   uniform box they pull the map away from the true one, measured in
   ``results/mapping``); ``+ w_cycle · (‖F(G s) − s‖² + ‖G(F t) − t‖²)`` — cycle consistency.
4. **Selection by the training loss** (never ground truth): each restart is scored with
   its hard action map on the full training batch, Sinkhorn (when weighted) on a fixed
   seeded minibatch; the lowest wins. The result is a
   :class:`~gym_transfer.mapping.hand_coded.HandCodedMapping` in the tasks' original
   units, so ``predict``, ``transfer``, ``inverse_states`` (the exact inverse of the
   affine map) and ``save``/``load`` are shared with it.

Same seed, same mapping: every random choice (subsamples, GW, perturbations, Sinkhorn
minibatches) comes from the seeded numpy Generator or a torch Generator seeded from it,
in float64 and on one torch thread during ``fit``.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import numpy as np
import torch

from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer.mapping._scaling import Standardizer
from gym_transfer.mapping.gromov_wasserstein import gw_affine_map
from gym_transfer.mapping.hand_coded import HandCodedMapping
from gym_transfer.transitions import Transitions

__all__ = [
    "DynamicsConsistentMapping",
    "ForwardModel",
    "fit_forward_model",
    "fourier_features",
    "step_inliers",
    "poly_features",
    "signed_permutations",
    "signed_assignments",
    "sinkhorn_cost",
    "sinkhorn_loss",
]

_DTYPE = torch.float64
#: Floor of the random-pairing scale of the dynamics term (the target's one-step changes have
#: unit variance per dimension in its units, so random pairing of a working map is O(1)).
_SCALE_FLOOR = 1e-6


# ----------------------------------------------------------------- pure maths
def _monomials(d: int, degree: int) -> list[tuple[int, ...]]:
    """Index tuples of every monomial of degree 1..degree in d variables (constant apart)."""
    return [c for k in range(1, degree + 1) for c in itertools.combinations_with_replacement(range(d), k)]


def poly_features(Z: torch.Tensor, degree: int = 3) -> torch.Tensor:
    """Polynomial features ``[1, z_i, z_i z_j, …]`` up to ``degree``.

    Parameters
    ----------
    Z : tensor of shape (..., n, d)
    degree : int, default=3

    Returns
    -------
    tensor of shape (..., n, 1 + number of monomials)
        ``C(d + degree, degree)`` columns (35 for d = 4, degree 3).
    """
    d = Z.shape[-1]
    parts, prev = [torch.ones_like(Z[..., :1]), Z], Z
    prev_idx: list[tuple[int, ...]] = [(i,) for i in range(d)]
    for _ in range(2, degree + 1):
        # all products of the previous degree's monomials with one more variable, then the
        # sorted (with-replacement) ones picked by a precomputed index: a few tensor ops,
        # not one per column (the training loop's hot spot)
        full = (prev[..., :, None] * Z[..., None, :]).flatten(-2)
        pos = {m: k for k, m in enumerate(tuple(sorted(p + (j,))) for p in prev_idx for j in range(d))}
        keep = sorted(pos.values())
        nxt_idx = [tuple(sorted(prev_idx[k // d] + (k % d,))) for k in keep]
        prev = full[..., torch.as_tensor(keep)]
        prev_idx = nxt_idx
        parts.append(prev)
    return torch.cat(parts, dim=-1)


def fourier_features(Z: torch.Tensor, omega: torch.Tensor, phase: torch.Tensor) -> torch.Tensor:
    """Random Fourier features ``[1, z, cos(z Ω + β)]`` (Rahimi & Recht 2007), with the linear terms.

    Parameters
    ----------
    Z : tensor of shape (..., n, d)
    omega : tensor of shape (d, n_fourier)
        Frequencies (``N(0, 1/ℓ²)`` draws for a Gaussian kernel of length-scale ℓ).
    phase : tensor of shape (n_fourier,)
        Phases (uniform on [0, 2π)).

    Returns
    -------
    tensor of shape (..., n, 1 + d + n_fourier)
        Unscaled cosines (each of variance ½), so a ridge per feature acts on them as on
        the polynomial features.
    """
    return torch.cat([torch.ones_like(Z[..., :1]), Z, torch.cos(Z @ omega + phase)], dim=-1)


class ForwardModel:
    """f̂_t: standardised state change per target action, from cubic (or Fourier) features.

    ``Δ̂_b(z) = features(z) @ weights[b]`` predicts ``(z' − z) / delta_scale``; the
    features are :func:`poly_features` of ``degree``, or :func:`fourier_features` when
    ``omega`` is given.

    Parameters
    ----------
    weights : ndarray of shape (n_actions, n_features, d)
    delta_scale : ndarray of shape (d,)
        Std of the standardised state change over the target samples (the residual unit).
    degree : int
    omega : ndarray of shape (d, n_fourier), optional
    phase : ndarray of shape (n_fourier,), optional
        Given with ``omega``.
    """

    def __init__(self, weights: np.ndarray, delta_scale: np.ndarray, degree: int,
                 omega: np.ndarray | None = None, phase: np.ndarray | None = None) -> None:
        self.weights = weights
        self.delta_scale = delta_scale
        self.degree = degree
        self.omega = None if omega is None else torch.as_tensor(omega, dtype=_DTYPE)
        self.phase = None if phase is None else torch.as_tensor(phase, dtype=_DTYPE)

    def features(self, Z: torch.Tensor) -> torch.Tensor:
        """The regression features of states, tensor (..., n, d) → (..., n, n_features) (differentiable)."""
        if self.omega is None:
            return poly_features(Z, self.degree)
        assert self.phase is not None
        return fourier_features(Z, self.omega, self.phase)

    def predict(self, Z: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Predicted next standardised states, ndarray (n, d) and (n,) int → (n, d)."""
        Phi = self.features(torch.as_tensor(Z, dtype=_DTYPE)).numpy()
        W = self.weights[np.asarray(actions, dtype=np.int64)]  # (n, k, d)
        return Z + np.einsum("nk,nkd->nd", Phi, W) * self.delta_scale  # type: ignore[no-any-return]


def fit_forward_model(
    Z: np.ndarray, actions: np.ndarray, Z_next: np.ndarray, n_actions: int, *, degree: int = 3, ridge: float = 1e-3,
    omega: np.ndarray | None = None, phase: np.ndarray | None = None, loss: str = "squared",
    huber_c: float = 1.345, max_iter: int = 20, tol: float = 1e-6,
) -> ForwardModel:
    """Closed-form ridge regression of the state change on polynomial (or Fourier) features, per action.

    Parameters
    ----------
    Z, Z_next : ndarray of shape (n, d)
        Standardised states and successors of the target samples.
    actions : ndarray of shape (n,), int
    n_actions : int
    degree : int, default=3
    ridge : float, default=1e-3
        Times the number of samples of an action, on the diagonal (not on the constant).
    omega, phase : ndarray of shape (d, n_fourier) and (n_fourier,), optional
        Random Fourier features (:func:`fourier_features`) in place of the polynomial ones.
    loss : {"squared", "huber"}, default="squared"
        ``"huber"``: iteratively reweighted ridge regressions (per action and state
        dimension) with Huber's weights ``min(1, huber_c / |r / σ̂|)``, σ̂ the residuals'
        MAD × 1.4826, from the squared-loss fit; at most ``max_iter`` reweightings, until no
        weight changes by more than ``tol``.
    huber_c, max_iter, tol : float, int, float
        Of the ``"huber"`` fit (1.345: 95 % efficiency under Gaussian noise).

    Returns
    -------
    ForwardModel

    Raises
    ------
    ValueError
        If an action has no sample (its dynamics cannot be modelled), or ``loss`` is unknown.
    """
    if loss not in ("squared", "huber"):  # else an unknown loss would fit least squares silently
        raise param_error("loss", "fit_forward_model", "one of 'squared', 'huber'", loss)
    delta = Z_next - Z
    scale = delta.std(axis=0)
    scale = np.where(scale > 1e-9, scale, 1.0)
    fm = ForwardModel(np.zeros((0,)), scale, degree, omega, phase)
    Phi = fm.features(torch.as_tensor(Z, dtype=_DTYPE)).numpy()
    k = Phi.shape[1]
    W = np.zeros((n_actions, k, Z.shape[1]))
    reg = np.eye(k)
    reg[0, 0] = 0.0
    for b in range(n_actions):
        m = actions == b
        if not m.any():
            raise ValueError(
                f"fit_forward_model: the target samples contain no transition with action {b}; every target action "
                "needs samples to model its dynamics."
            )
        P, Y = Phi[m], delta[m] / scale
        W[b] = np.linalg.solve(P.T @ P + ridge * m.sum() * reg, P.T @ Y)
        if loss == "huber":
            W[b] = _huber_ridge(P, Y, W[b], ridge * m.sum() * reg, huber_c, max_iter, tol)
    fm.weights = W
    return fm


def step_inliers(Z: np.ndarray, actions: np.ndarray, Z_next: np.ndarray, n_actions: int, threshold: float, *,
                 degree: int = 3, ridge: float = 1e-3) -> np.ndarray:
    """The transitions a robust model of the task's own steps explains, as a boolean mask.

    A Huber cubic (:func:`fit_forward_model` with ``loss="huber"``) is fit to the task's
    samples; a transition is an outlier when, in some state dimension, its residual
    exceeds ``threshold`` robust standard deviations (MAD × 1.4826, per action and
    dimension): a wall hit or a clipped speed, where the step is not a smooth function of
    the state.

    Parameters
    ----------
    Z, Z_next : ndarray of shape (n, d)
        Standardised states and successors.
    actions : ndarray of shape (n,), int
    n_actions : int
    threshold : float
    degree, ridge
        Of the robust model.

    Returns
    -------
    ndarray of shape (n,), bool
    """
    fm = fit_forward_model(Z, actions, Z_next, n_actions, degree=degree, ridge=ridge, loss="huber")
    r = (Z_next - fm.predict(Z, actions)) / fm.delta_scale
    keep = np.ones(len(Z), dtype=bool)
    for b in range(n_actions):
        m = actions == b
        rb = r[m]
        sigma = 1.4826 * np.median(np.abs(rb - np.median(rb, axis=0)), axis=0)
        keep[m] = (np.abs(rb - np.median(rb, axis=0)) <= threshold * np.maximum(sigma, 1e-12)).all(axis=1)
    return keep


def _huber_ridge(P: np.ndarray, Y: np.ndarray, W: np.ndarray, R: np.ndarray, c: float, max_iter: int,
                 tol: float) -> np.ndarray:
    """IRLS for Huber's loss, every output column at once: P (n, k), Y and its start W (n, d), (k, d)."""
    w_old = np.ones_like(Y)
    for _ in range(max_iter):
        r = Y - P @ W
        sigma = 1.4826 * np.median(np.abs(r - np.median(r, axis=0)), axis=0)  # (d,)
        u = np.abs(r) / np.maximum(sigma, 1e-12)
        w = np.minimum(1.0, c / np.maximum(u, 1e-12))
        # (d, k, k) weighted normal equations, one per output column
        A = np.einsum("nk,nd,nl->dkl", P, w, P) + R[None]
        W = np.linalg.solve(A, np.einsum("nk,nd->dk", P, w * Y)[..., None])[..., 0].T
        if np.abs(w - w_old).max() <= tol:
            break
        w_old = w
    return W


def signed_permutations(d: int) -> np.ndarray:
    """Every signed permutation matrix of size d (the symmetry group of a centred box).

    Returns
    -------
    ndarray of shape (2**d * d!, d, d)
        The identity first.
    """
    return signed_assignments(d, d)


def signed_assignments(d_t: int, d_s: int) -> np.ndarray:
    """Every axis-aligned map of standardised states: a signed partial permutation.

    Each of the ``min(d_s, d_t)`` axes of the smaller space is sent to a distinct axis
    of the larger one, with a sign; all other entries are zero.

    Parameters
    ----------
    d_t, d_s : int
        Rows and columns.

    Returns
    -------
    ndarray of shape (n, d_t, d_s)
        ``n = 2**k · d_max! / (d_max − k)!`` with ``k = min(d_s, d_t)``; the identity-like
        one (axis i to axis i, signs +) first.
    """
    k, big = min(d_s, d_t), max(d_s, d_t)
    out = []
    for axes in itertools.permutations(range(big), k):
        for signs in itertools.product((1.0, -1.0), repeat=k):
            M = np.zeros((d_t, d_s))
            if d_t >= d_s:
                M[list(axes), np.arange(k)] = signs
            else:
                M[np.arange(k), list(axes)] = signs
            out.append(M)
    return np.stack(out)


def _n_assignments(d_t: int, d_s: int) -> int:
    k, big = min(d_s, d_t), max(d_s, d_t)
    return 2**k * math.factorial(big) // math.factorial(big - k)


def sinkhorn_cost(X: torch.Tensor, Y: torch.Tensor, epsilon: float, n_iter: int) -> torch.Tensor:
    """Entropic OT cost between uniform clouds (log-domain Sinkhorn, batched).

    Parameters
    ----------
    X : tensor of shape (R, n, d)
    Y : tensor of shape (R, m, d) or (m, d)
    epsilon : float
        Entropic regularisation (squared-distance units).
    n_iter : int
        Sinkhorn iterations.

    Returns
    -------
    tensor of shape (R,)
        ``⟨T, C⟩`` of the entropic plan T (differentiable).
    """
    C = torch.cdist(X, Y.expand(X.shape[0], *Y.shape[-2:]) if Y.dim() == 2 else Y) ** 2
    n, m = C.shape[-2], C.shape[-1]
    log_a, log_b = -math.log(n), -math.log(m)
    f = torch.zeros(C.shape[:-1], dtype=C.dtype)
    g = torch.zeros((C.shape[0], m), dtype=C.dtype)
    for _ in range(n_iter):
        f = -epsilon * torch.logsumexp((g[:, None, :] - C) / epsilon + log_b, dim=2)
        g = -epsilon * torch.logsumexp((f[:, :, None] - C) / epsilon + log_a, dim=1)
    logT = (f[:, :, None] + g[:, None, :] - C) / epsilon + log_a + log_b
    return (logT.exp() * C).sum(dim=(1, 2))


def sinkhorn_loss(X: torch.Tensor, Y: torch.Tensor, epsilon: float, n_iter: int) -> torch.Tensor:
    """:func:`sinkhorn_cost` with the plan held fixed in the backward pass.

    The plan is computed without autograd and the loss is ``⟨T, C(X, Y)⟩``: its gradient
    in ``X`` is the transport term of the entropic OT gradient (the envelope theorem on
    the dual; Feydy et al., AISTATS 2019, use the same to skip backpropagating through
    the iterations), at a fraction of the cost.

    Parameters
    ----------
    X : tensor of shape (R, n, d)
    Y : tensor of shape (R, m, d) or (m, d)
    epsilon, n_iter
        See :func:`sinkhorn_cost`.

    Returns
    -------
    tensor of shape (R,)
    """
    Yb = Y.expand(X.shape[0], *Y.shape[-2:]) if Y.dim() == 2 else Y
    with torch.no_grad():
        C0 = torch.cdist(X, Yb) ** 2
        n, m = C0.shape[-2], C0.shape[-1]
        log_a, log_b = -math.log(n), -math.log(m)
        f = torch.zeros(C0.shape[:-1], dtype=C0.dtype)
        g = torch.zeros((C0.shape[0], m), dtype=C0.dtype)
        for _ in range(n_iter):
            f = -epsilon * torch.logsumexp((g[:, None, :] - C0) / epsilon + log_b, dim=2)
            g = -epsilon * torch.logsumexp((f[:, :, None] - C0) / epsilon + log_a, dim=1)
        T = ((f[:, :, None] + g[:, None, :] - C0) / epsilon + log_a + log_b).exp()
    C = ((X[:, :, None, :] - Yb[:, None, :, :]) ** 2).sum(-1)
    return (T * C).sum(dim=(1, 2))


# --------------------------------------------------------------- the estimator
class DynamicsConsistentMapping(HandCodedMapping):
    """An affine state map and an action map learned by dynamics consistency.

    Parameters
    ----------
    n_restarts : int, default=4
        Restarts trained together (the best distinct screened candidates).
    max_candidates : int, default=4096
        Signed permutations / assignments screened per family (all when there are fewer;
        a seeded sample else).
    n_steps : int, default=200
        Adam steps (soft action maps).
    learning_rate : float, default=0.02
    w_dynamics, w_support, w_centre, w_sinkhorn, w_moments, w_cycle : float
        Loss weights (defaults 1, 1, 0.01, 0, 0, 0.1; see the module docstring).
    support_margin : float, default=0.5
        The target samples' bounding box is enlarged by this fraction of its half-width
        on each side before mapped states count as outside the support.
    sinkhorn_epsilon : float, default=0.1
        Relative entropic regularisation of the Sinkhorn term (times d_t).
    sinkhorn_batch : int, default=96
        Samples per task in each Sinkhorn minibatch.
    sinkhorn_iter : int, default=20
    degree : int, default=3
        Polynomial degree of the forward model f̂_t.
    ridge : float, default=1e-3
        Ridge of f̂_t.
    forward_model : {"polynomial", "fourier"}, default="polynomial"
        Features of f̂_t: polynomials of ``degree`` (the default), or, beyond it,
        ``n_fourier`` seeded random Fourier features of a Gaussian kernel of length-scale
        ``fourier_lengthscale`` plus the linear terms (:func:`fourier_features`).
    n_fourier : int, default=200
        Random Fourier features (``forward_model="fourier"`` only).
    fourier_lengthscale : float, default=1.0
        Their kernel's length-scale, in standardised target state units.
    forward_loss : {"squared", "huber"}, default="squared"
        Loss of f̂_t's regression: least squares (the default) or, beyond it, Huber's
        (iteratively reweighted; see :func:`fit_forward_model`).
    trim_outliers : float, default=0.0
        0 (the default): every transition is used. Else, beyond it, transitions that their
        own task's robust step model misses by more than this many robust standard
        deviations (:func:`step_inliers`) are left out of f̂_t's fit (target) and of the
        training batch (source).
    n_train : int, default=1000
        Source transitions used for training (a seeded subsample when there are more).
    screen_steps : int, default=5
        Levenberg–Marquardt iterations refining each candidate before it is scored.
    screen_batch : int, default=128
        Source samples of the screening.
    gw_subsample : int, default=300
        Samples per task in the initialising GW coupling.
    perturbation : float, default=0.05
        Std of the seeded noise added to the restarts after the first.
    polish_iter : int, default=30
        Levenberg–Marquardt iterations per restart after Adam (0: none).
    random_state : None, int or numpy Generator
    verbose : int, default=0
        Unused beyond 0/1 (the fit is short); kept for the common signature.

    Attributes
    ----------
    state_matrix_ : ndarray of shape (d_t, d_s)
    state_offset_ : ndarray of shape (d_t,)
        Target state ``= state_matrix_ @ s + state_offset_`` (original units).
    action_map_ : ndarray of shape (n_source_actions,), int
    loss_ : float
        Training loss of the chosen restart (hard action map).
    restart_losses_ : ndarray of shape (n_restarts,)
        The same for every restart.
    loss_terms_ : dict of str to float
        The chosen restart's terms, unweighted (``dynamics`` — the residual ÷ its
        random-pairing value, through f̂_t —, ``support``, ``centre``, ``sinkhorn``,
        ``moments``, ``cycle``).
    screen_losses_ : ndarray of shape (n_candidates,)
        Screening loss of every candidate.
    forward_model_ : ForwardModel
        f̂_t (standardised units of the target).
    n_trimmed_ : (int, int)
        Source and target transitions left out by ``trim_outliers`` ((0, 0) without).
    n_train_ : int
        Source transitions in the training batch (``n_train`` or fewer: the source's own
        outliers left out with ``trim_outliers``).
    fit_times_ : dict of str to float
    source_, target_ : Transitions

    Also every attribute of :class:`~gym_transfer.mapping.hand_coded.HandCodedMapping`.

    Examples
    --------
    >>> from gym_transfer.mapping import fit_mapping
    >>> chi = fit_mapping(src, tgt, method="dynamics", random_state=0)  # doctest: +SKIP
    >>> chi.state_matrix_.shape                                        # doctest: +SKIP
    (4, 4)
    """

    def __init__(
        self,
        n_restarts: int = 4,
        max_candidates: int = 4096,
        n_steps: int = 200,
        learning_rate: float = 0.02,
        w_dynamics: float = 1.0,
        w_support: float = 1.0,
        w_centre: float = 0.01,
        w_sinkhorn: float = 0.0,
        w_moments: float = 0.0,
        w_cycle: float = 0.1,
        support_margin: float = 0.5,
        sinkhorn_epsilon: float = 0.1,
        sinkhorn_batch: int = 96,
        sinkhorn_iter: int = 20,
        degree: int = 3,
        ridge: float = 1e-3,
        forward_model: str = "polynomial",
        n_fourier: int = 200,
        fourier_lengthscale: float = 1.0,
        forward_loss: str = "squared",
        trim_outliers: float = 0.0,
        n_train: int = 1000,
        screen_steps: int = 5,
        screen_batch: int = 128,
        gw_subsample: int = 300,
        perturbation: float = 0.05,
        polish_iter: int = 30,
        random_state: int | np.random.Generator | None = None,
        verbose: int = 0,
    ) -> None:
        self.n_restarts = n_restarts
        self.max_candidates = max_candidates
        self.n_steps = n_steps
        self.learning_rate = learning_rate
        self.w_dynamics = w_dynamics
        self.w_support = w_support
        self.w_centre = w_centre
        self.support_margin = support_margin
        self.w_sinkhorn = w_sinkhorn
        self.w_moments = w_moments
        self.w_cycle = w_cycle
        self.sinkhorn_epsilon = sinkhorn_epsilon
        self.sinkhorn_batch = sinkhorn_batch
        self.sinkhorn_iter = sinkhorn_iter
        self.degree = degree
        self.ridge = ridge
        self.forward_model = forward_model
        self.n_fourier = n_fourier
        self.fourier_lengthscale = fourier_lengthscale
        self.forward_loss = forward_loss
        self.trim_outliers = trim_outliers
        self.n_train = n_train
        self.screen_steps = screen_steps
        self.screen_batch = screen_batch
        self.gw_subsample = gw_subsample
        self.perturbation = perturbation
        self.polish_iter = polish_iter
        self.random_state = random_state
        self.verbose = verbose
        self.name = "dynamics"

    # ------------------------------------------------------------ validation
    def _validate_params(self) -> None:
        owner = "DynamicsConsistentMapping"
        check_positive_int(self.screen_steps, "screen_steps", owner, minimum=0)
        check_positive_int(self.screen_batch, "screen_batch", owner, minimum=2)
        for p in ("n_restarts", "max_candidates", "sinkhorn_batch", "sinkhorn_iter", "degree", "n_fourier"):
            check_positive_int(getattr(self, p), p, owner)
        if self.forward_model not in ("polynomial", "fourier"):
            raise param_error("forward_model", owner, "one of 'polynomial', 'fourier'", self.forward_model)
        if self.forward_loss not in ("squared", "huber"):
            raise param_error("forward_loss", owner, "one of 'squared', 'huber'", self.forward_loss)
        check_positive_int(self.n_train, "n_train", owner, minimum=2)
        check_positive_int(self.gw_subsample, "gw_subsample", owner, minimum=2)
        check_positive_int(self.n_steps, "n_steps", owner, minimum=0)
        check_positive_int(self.polish_iter, "polish_iter", owner, minimum=0)
        for p in ("learning_rate", "sinkhorn_epsilon", "ridge", "fourier_lengthscale"):
            check_in_range(getattr(self, p), p, owner, 0.0, math.inf, low_closed=False, high_closed=False)
        for p in ("w_dynamics", "w_support", "w_centre", "w_sinkhorn", "w_moments", "w_cycle", "perturbation",
                  "support_margin", "trim_outliers"):
            check_in_range(getattr(self, p), p, owner, 0.0, math.inf, high_closed=False)

    def _check_fitted(self, method: str) -> None:
        if not hasattr(self, "action_map_"):
            raise RuntimeError(
                f"This DynamicsConsistentMapping instance is not fitted yet. Call 'fit' before '{method}'."
            )

    # ------------------------------------------------------------------- fit
    def fit(self, source: Transitions | None = None, target: Transitions | None = None) -> DynamicsConsistentMapping:
        """Learn the state and action maps from samples of the two tasks.

        Parameters
        ----------
        source : Transitions
            Source-task samples (states, actions, successors).
        target : Transitions
            Target-task samples: the forward model f̂_t and the distribution to match
            are fit on them (kept as ``target_``, the default pool of ``transfer``).

        Returns
        -------
        self
        """
        owner = "DynamicsConsistentMapping.fit"
        self._validate_params()
        for param, t in (("source", source), ("target", target)):
            if not isinstance(t, Transitions):
                raise param_error(param, owner, "a gym_transfer.Transitions", type(t).__name__, TypeError)
            if len(t) < 2:
                raise param_error(param, owner, "a Transitions with at least 2 samples", f"{len(t)} samples")
        assert source is not None and target is not None
        rng = check_random_state(self.random_state, "random_state", "DynamicsConsistentMapping")
        with deterministic_threads():
            self._fit(source, target, rng)
        return self

    def _fit(self, source: Transitions, target: Transitions, rng: np.random.Generator) -> None:
        times: dict[str, float] = {}
        t0 = time.perf_counter()
        d_s, d_t = source.obs_dim, target.obs_dim
        n_as, n_at = source.n_actions, target.n_actions
        s_sc = Standardizer.fit(np.vstack([source.obs, source.next_obs]))
        t_sc = Standardizer.fit(np.vstack([target.obs, target.next_obs]))
        Zt, Zt_next = t_sc.transform(target.obs), t_sc.transform(target.next_obs)
        omega = phase = None
        if self.forward_model == "fourier":  # seeded frequencies of a Gaussian kernel (the default draws nothing)
            omega = rng.standard_normal((d_t, int(self.n_fourier))) / float(self.fourier_lengthscale)
            phase = rng.uniform(0.0, 2 * math.pi, size=int(self.n_fourier))
        trim = float(self.trim_outliers)
        n_trimmed = (0, 0)
        keep_t = step_inliers(Zt, target.actions, Zt_next, n_at, trim) if trim > 0 else np.ones(len(Zt), bool)
        fm = fit_forward_model(Zt[keep_t], target.actions[keep_t], Zt_next[keep_t], n_at, degree=int(self.degree),
                               ridge=float(self.ridge), omega=omega, phase=phase, loss=str(self.forward_loss))
        times["forward_model"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        idx = np.sort(rng.choice(len(source), size=min(int(self.n_train), len(source)), replace=False))
        if trim > 0:  # the source's own outliers out of the batch (the same draws as untrimmed)
            keep_s = step_inliers(s_sc.transform(source.obs), source.actions, s_sc.transform(source.next_obs),
                                  n_as, trim)
            idx = idx[keep_s[idx]]
            n_trimmed = (int((~keep_s).sum()), int((~keep_t).sum()))
        Zs, Zs_next = s_sc.transform(source.obs[idx]), s_sc.transform(source.next_obs[idx])
        a_s = source.actions[idx]
        W0, b0, _ = gw_affine_map(s_sc.transform(source.obs), Zt, rng, n_subsample=int(self.gw_subsample))
        # Candidates: the GW map composed with every signed permutation of the source axes
        # (GW fixes the map up to the source cloud's symmetries), and every axis-aligned
        # map of the standardised states (exact for permuted, rescaled, sign-flipped
        # state variables, where GW's map is only close). A seeded sample when too many.
        A_cand = np.concatenate([W0[None] @ self._candidate_set(d_s, d_s, rng),
                                 self._candidate_set(d_t, d_s, rng)])  # (K, d_t, d_s): G(z) = A z + b0
        times["gw_init"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        tg = torch.Generator().manual_seed(int(rng.integers(2**63 - 1)))
        margin = float(self.support_margin)
        data = _Batch(Zs, a_s, Zs_next, Zt, fm, n_as, n_at, margin)
        sub = np.sort(rng.choice(len(Zs), size=min(int(self.screen_batch), len(Zs)), replace=False))
        small = _Batch(Zs[sub], a_s[sub], Zs_next[sub], Zt, fm, n_as, n_at, margin)
        # Every candidate refined briefly by Levenberg–Marquardt (hard action maps) and
        # scored: a candidate of the right structure but the wrong scales (standardising
        # each task by its own samples' spread puts CartPole's episodes at 0.05-0.7 of
        # PoleSwingUp's uniform box) scores no better than a wrong one before refinement.
        parts = [small.screen(A_cand[i:i + 128], b0, self) for i in range(0, len(A_cand), 128)]
        scores = np.concatenate([p[0] for p in parts])
        hard = np.concatenate([p[1] for p in parts])
        A_ref, c_ref = np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts])
        # the best n_restarts distinct refined candidates (many converge to one solution)
        chosen: list[int] = []
        for i in np.argsort(scores, kind="stable"):
            if not np.isfinite(scores[i]):
                break
            if all(np.abs(A_ref[i] - A_ref[j]).max() > 1e-2 or not np.array_equal(hard[i], hard[j]) for j in chosen):
                chosen.append(int(i))
            if len(chosen) == int(self.n_restarts):
                break
        order = np.asarray(chosen if chosen else [0], dtype=np.int64)
        times["screen"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        R = order.size
        noise = rng.standard_normal((R, d_t, d_s)) * (np.arange(R) > 0)[:, None, None]
        A0 = A_ref[order] + float(self.perturbation) * noise
        A = torch.tensor(A0, dtype=_DTYPE, requires_grad=True)
        c = torch.tensor(c_ref[order], dtype=_DTYPE, requires_grad=True)
        B = torch.tensor(np.linalg.pinv(A0), dtype=_DTYPE, requires_grad=True)
        e = torch.zeros((R, d_s), dtype=_DTYPE, requires_grad=True)
        logits0 = np.zeros((R, n_as, n_at))
        logits0[np.arange(R)[:, None], np.arange(n_as)[None, :], hard[order]] = 2.0
        logits = torch.tensor(logits0, dtype=_DTYPE, requires_grad=True)
        opt = torch.optim.Adam([A, c, B, e, logits], lr=float(self.learning_rate))
        for _ in range(int(self.n_steps)):
            opt.zero_grad()
            total, _ = data.loss(A, c, B, e, torch.softmax(logits, dim=-1), self, tg)
            total.sum().backward()
            opt.step()
        times["train"] = time.perf_counter() - t0

        # Polish: each restart with its action map made hard, by Levenberg–Marquardt on the
        # loss's least-squares terms (all but Sinkhorn). Adam's steps of ~learning_rate stall
        # on this ill-conditioned problem: measured on CartPole → PoleSwingUp, 1,000 L-BFGS
        # iterations still left a dynamics loss 60× the reference's.
        t0 = time.perf_counter()
        A, c, B, e = (t.detach() for t in (A, c, B, e))
        with torch.no_grad():
            H = logits.argmax(dim=-1)
        if int(self.polish_iter) > 0:
            k = d_t * d_s
            th = torch.cat([A.reshape(R, -1), c, B.reshape(R, -1), e], dim=1)
            th = data.levenberg_marquardt(th, H, self, (d_t, d_s), int(self.polish_iter))
            A, c = th[:, :k].reshape(R, d_t, d_s), th[:, k:k + d_t]
            B, e = th[:, k + d_t:2 * k + d_t].reshape(R, d_s, d_t), th[:, 2 * k + d_t:]
        with torch.no_grad():
            # the dynamics term decomposes over source actions: re-pick each one's best target action
            H = data.hard_loss(A, c, self)[1]
        times["polish"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        select_seed = int(rng.integers(2**63 - 1))
        with torch.no_grad():
            P_hard = torch.nn.functional.one_hot(H, n_at).to(_DTYPE)
            final, terms = data.loss(A, c, B, e, P_hard, self, torch.Generator().manual_seed(select_seed))
        best = int(torch.argmin(final).item())
        times["select"] = time.perf_counter() - t0
        times["total"] = sum(times.values())

        A_b, c_b = A[best].numpy(), c[best].numpy()
        # Back to original units: t = σ_t ⊙ (A (s − μ_s)/σ_s + c) + μ_t.
        G = (t_sc.scale[:, None] * A_b) / s_sc.scale[None, :]
        off = t_sc.scale * (c_b - A_b @ (s_sc.mean / s_sc.scale)) + t_sc.mean
        self._set_maps(G, H[best].numpy().astype(np.int64), source.action_values, target.action_values,
                       state_offset=off, source_dim=d_s, target_dim=d_t)
        HandCodedMapping.fit(self, source, target)
        self.loss_ = float(final[best])
        self.restart_losses_ = final.numpy().copy()
        self.loss_terms_ = {k: float(v[best]) for k, v in terms.items()}
        self.screen_losses_ = scores
        self.forward_model_ = fm
        self.n_trimmed_ = n_trimmed
        self.n_train_ = int(idx.size)
        self.source_scaler_, self.target_scaler_ = s_sc, t_sc
        self.fit_times_ = times

    def _candidate_set(self, d_t: int, d_s: int, rng: np.random.Generator) -> np.ndarray:
        """All signed assignments of shape (d_t, d_s), or a seeded sample of max_candidates."""
        k = int(self.max_candidates)
        if _n_assignments(d_t, d_s) <= k:
            return signed_assignments(d_t, d_s)
        m = min(d_s, d_t)
        out = [np.eye(d_t, d_s)]
        for _ in range(k - 1):
            M = np.zeros((d_t, d_s))
            axes = rng.permutation(max(d_s, d_t))[:m]
            signs = rng.choice([-1.0, 1.0], size=m)
            if d_t >= d_s:
                M[axes, np.arange(m)] = signs
            else:
                M[np.arange(m), axes] = signs
            out.append(M)
        return np.stack(out)

    # ----------------------------------------- fitted checks on shared methods
    def predict(self, source_triplets: np.ndarray, return_std: bool = False) -> Any:
        """See :meth:`HandCodedMapping.predict`."""
        self._check_fitted("predict")
        return super().predict(source_triplets, return_std=return_std)

    def map_states(self, source_states: np.ndarray) -> np.ndarray:
        """See :meth:`HandCodedMapping.map_states`."""
        self._check_fitted("map_states")
        return super().map_states(source_states)

    def map_actions(self, source_actions: np.ndarray) -> np.ndarray:
        """See :meth:`HandCodedMapping.map_actions`."""
        self._check_fitted("map_actions")
        return super().map_actions(source_actions)

    def inverse_states(self, target_states: np.ndarray) -> np.ndarray:
        """See :meth:`HandCodedMapping.inverse_states`."""
        self._check_fitted("inverse_states")
        return super().inverse_states(target_states)

    def transfer(self, source_transitions: Transitions, *args: Any, **kwargs: Any) -> Transitions:
        """See :meth:`HandCodedMapping.transfer`."""
        self._check_fitted("transfer")
        return super().transfer(source_transitions, *args, **kwargs)

    def save(self, path: Any) -> Any:
        """See :meth:`HandCodedMapping.save` (loads back as a HandCodedMapping)."""
        self._check_fitted("save")
        return super().save(path)

    def __repr__(self) -> str:
        if not hasattr(self, "action_map_"):
            return "DynamicsConsistentMapping(unfitted)"
        return super().__repr__()


class _Batch:
    """The training data as tensors and the loss of a batch of restarts."""

    def __init__(self, Zs: np.ndarray, a_s: np.ndarray, Zs_next: np.ndarray, Zt: np.ndarray, fm: ForwardModel,
                 n_as: int, n_at: int, support_margin: float = 0.5) -> None:
        self.z = torch.as_tensor(Zs, dtype=_DTYPE)
        self.dz = torch.as_tensor(Zs_next - Zs, dtype=_DTYPE)
        self.a = torch.as_tensor(np.array(a_s, dtype=np.int64))
        self.zt = torch.as_tensor(Zt, dtype=_DTYPE)
        self.W = torch.as_tensor(fm.weights, dtype=_DTYPE)  # (n_at, k, d_t)
        self.dscale = torch.as_tensor(fm.delta_scale, dtype=_DTYPE)
        self.degree = fm.degree
        self.features = fm.features
        self.n_as, self.n_at = n_as, n_at
        self.mu_t = self.zt.mean(0)
        self.cov_t = torch.cov(self.zt.T).reshape(Zt.shape[1], Zt.shape[1])
        # The target samples' support: the centre and half-widths of their bounding box,
        # enlarged by the margin (where f̂_t is trusted). The centre of a uniform box is
        # known to ~range/n, its mean only to ~std/√n.
        lo, hi = Zt.min(axis=0), Zt.max(axis=0)
        self.centre_t = torch.as_tensor((lo + hi) / 2, dtype=_DTYPE)
        self.half_t = torch.as_tensor((hi - lo) / 2 * (1.0 + support_margin), dtype=_DTYPE)

    def mapped(self, A: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        """Mapped source states per restart: (R, n, d_t)."""
        return self.z @ A.transpose(1, 2) + c[:, None, :]

    def residuals(self, A: torch.Tensor, c: torch.Tensor, P: torch.Tensor | None = None
                  ) -> tuple[torch.Tensor, torch.Tensor]:
        """Dynamics residual per restart, sample and target action, and its random-pairing scale.

        Parameters
        ----------
        A, c : tensors of shape (R, d_t, d_s) and (R, d_t)
        P : tensor of shape (R, n_as, n_at), optional
            The (soft) action map of the scale; default each source action's target
            action of least summed residual.

        Returns
        -------
        res : tensor of shape (R, n, n_at)
            Mean squared residual over the state dimensions, in units of f̂_t's step scale.
        scale : tensor of shape (R,)
            The same residual averaged over every pairing of a mapped step with another
            sample's predicted step (under ``P``): random pairing, as in :func:`assess`'s
            dynamics score. Dividing by it makes the term blind to a shrinking of the map:
            a map that collapses onto a fixed point of the target's dynamics (the valley
            floor of 3-D Mountain Car, at rest) has a zero residual but a zero scale too.
        """
        zt = self.mapped(A, c)  # (R, n, d_t)
        mapped = (self.dz @ A.transpose(1, 2)) / self.dscale  # (R, n, d_t)
        Phi = self.features(zt)  # (R, n, k)
        pred = torch.einsum("rnk,bkd->rnbd", Phi, self.W)  # (R, n, n_at, d_t)
        res = ((mapped[:, :, None, :] - pred) ** 2).mean(-1)
        if P is None:
            onehot = torch.nn.functional.one_hot(self.a, self.n_as).to(_DTYPE)
            per = torch.einsum("rnb,na->rab", res, onehot)
            P = torch.nn.functional.one_hot(per.argmin(-1), self.n_at).to(_DTYPE)
        w = P[:, self.a, :]  # (R, n, n_at)
        # E_ij |m_j − p_i|² = E|m|² + E_i Σ_b w_ib |p_ib|² − 2 E[m]·E_i[Σ_b w_ib p_ib], per dimension
        e_pp = (w[..., None] * pred ** 2).sum(2).mean(1)  # (R, d_t)
        e_p = (w[..., None] * pred).sum(2).mean(1)
        scale = ((mapped ** 2).mean(1) + e_pp - 2 * mapped.mean(1) * e_p).mean(-1)
        return res, scale.clamp_min(_SCALE_FLOOR)

    def moments(self, A: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        zt = self.mapped(A, c)
        mu = zt.mean(1)
        zc = zt - mu[:, None, :]
        cov = zc.transpose(1, 2) @ zc / (zt.shape[1] - 1)
        d = zt.shape[-1]
        return ((mu - self.mu_t) ** 2).sum(-1) + ((cov - self.cov_t) ** 2).sum((1, 2)) / d

    def support(self, A: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Support and centring terms per restart, each (R,).

        ``support``: mean squared excursion of the mapped source states beyond the
        target's (enlarged) bounding box — zero inside, whatever the distribution there;
        ``centre``: squared distance of the mapped source mean to the box's centre.
        """
        zt = self.mapped(A, c)
        out = torch.relu((zt - self.centre_t).abs() - self.half_t)
        return (out ** 2).sum(-1).mean(-1), ((zt.mean(1) - self.centre_t) ** 2).sum(-1)

    def prior(self, A: torch.Tensor, c: torch.Tensor, m: DynamicsConsistentMapping) -> torch.Tensor:
        """The weighted support, centring and moment terms (R,) (no Sinkhorn, no cycle)."""
        sup, cen = self.support(A, c)
        total = m.w_support * sup + m.w_centre * cen
        if m.w_moments > 0:
            total = total + m.w_moments * self.moments(A, c)
        return total

    def hard_loss(self, A: torch.Tensor, c: torch.Tensor, m: DynamicsConsistentMapping
                  ) -> tuple[torch.Tensor, torch.Tensor]:
        """Dynamics + support, centring and moments loss of each candidate with its best hard action map.

        The dynamics term decomposes over source actions, so the best hard map takes,
        for each source action, the target action of least summed residual.

        Returns
        -------
        loss : tensor of shape (R,)
        H : tensor of shape (R, n_as), int
        """
        res, scale = self.residuals(A, c)  # (R, n, n_at), (R,) under the best hard map
        onehot = torch.nn.functional.one_hot(self.a, self.n_as).to(_DTYPE)  # (n, n_as)
        per = torch.einsum("rnb,na->rab", res, onehot) / self.z.shape[0]  # summed over the samples of a
        best = per.min(-1)
        return m.w_dynamics * best.values.sum(-1) / scale + self.prior(A, c, m), best.indices

    def screen(self, A0: np.ndarray, c0: np.ndarray, m: DynamicsConsistentMapping
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Refine every candidate briefly (Levenberg–Marquardt, hard action maps, no Sinkhorn) and score it.

        Parameters
        ----------
        A0 : ndarray of shape (K, d_t, d_s)
        c0 : ndarray of shape (d_t,)
            The shared initial offset.

        Returns
        -------
        scores : ndarray of shape (K,)
        H : ndarray of shape (K, n_as), int
        A, c : ndarray of shape (K, d_t, d_s) and (K, d_t)
            The refined candidates.
        """
        K, d_t, d_s = A0.shape
        A, c = torch.as_tensor(A0, dtype=_DTYPE), torch.as_tensor(np.tile(c0, (K, 1)), dtype=_DTYPE)
        with torch.no_grad():
            H = self.hard_loss(A, c, m)[1]
        theta = torch.cat([A.reshape(K, -1), c], dim=1)
        theta = self.levenberg_marquardt(theta, H, m, (d_t, d_s), int(m.screen_steps), cycle=False)
        A, c = theta[:, :d_t * d_s].reshape(K, d_t, d_s), theta[:, d_t * d_s:]
        with torch.no_grad():
            loss, H = self.hard_loss(A, c, m)
        return loss.numpy(), H.numpy().astype(np.int64), A.detach().numpy(), c.detach().numpy()

    def residual_vector(self, theta: torch.Tensor, H: torch.Tensor, m: DynamicsConsistentMapping,
                        shapes: tuple[int, int], cycle: bool = True, jacobian: bool = False
                        ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The loss of a batch of restarts with hard action maps, as residual vectors.

        ``(r ** 2).sum(-1)`` equals :meth:`loss`'s total for ``P = one_hot(H)`` without
        the Sinkhorn term (not a sum of squares), and without the cycle term when
        ``cycle`` is False.

        Parameters
        ----------
        theta : tensor of shape (K, p)
            ``A`` (d_t, d_s), ``c`` (d_t,) and, with ``cycle``, ``B`` (d_s, d_t), ``e``
            (d_s,), each flattened row-major, in that order: ``p = 2 d_t d_s + d_t + d_s``,
            or ``d_t d_s + d_t`` without.
        H : tensor of shape (K, n_as), int
        shapes : (d_t, d_s)
        cycle : bool, default=True
        jacobian : bool, default=False
            Also return ``∂r/∂θ``, assembled by the chain rule from the forward model's
            input Jacobian (d_t forward-mode passes, not p).

        Returns
        -------
        r : tensor of shape (K, M)
        J : tensor of shape (K, M, p) or None
        """
        T, S = shapes
        K, k = theta.shape[0], T * S
        A, c = theta[:, :k].reshape(K, T, S), theta[:, k:k + T]
        z, dz, n = self.z, self.dz, self.z.shape[0]
        zt = z @ A.transpose(1, 2) + c[:, None, :]  # (K, n, T)
        Wsel = self.W[H[:, self.a]]  # (K, n, n_feat, T)

        def pred_fn(x: torch.Tensor) -> torch.Tensor:
            return torch.einsum("Knf,Knfd->Knd", self.features(x), Wsel)

        pred = pred_fn(zt)
        ms = (dz @ A.transpose(1, 2)) / self.dscale
        # the random-pairing scale of the dynamics term (see residuals), held fixed in the
        # Jacobian (a Gauss–Newton approximation; Levenberg–Marquardt accepts a step only
        # if the exact loss falls)
        scale = ((ms ** 2).mean(1) + (pred ** 2).mean(1) - 2 * ms.mean(1) * pred.mean(1)).mean(-1).clamp_min(_SCALE_FLOOR)
        s_dyn = torch.sqrt(m.w_dynamics / (n * T) / scale)  # (K,)
        s_sup, s_cen = math.sqrt(m.w_support / n), math.sqrt(m.w_centre)
        dev = zt - self.centre_t
        r_parts = [s_dyn[:, None] * (ms - pred).reshape(K, -1),
                   s_sup * torch.relu(dev.abs() - self.half_t).reshape(K, -1),
                   s_cen * (zt.mean(1) - self.centre_t)]
        if m.w_moments > 0:
            zc = zt - zt.mean(1, keepdim=True)
            cov = zc.transpose(1, 2) @ zc / (n - 1)
            r_parts += [math.sqrt(m.w_moments) * (zt.mean(1) - self.mu_t),
                        math.sqrt(m.w_moments / T) * (cov - self.cov_t).reshape(K, -1)]
        if cycle:
            B, e = theta[:, k + T:2 * k + T].reshape(K, S, T), theta[:, 2 * k + T:]
            u = self.zt @ B.transpose(1, 2) + e[:, None, :]  # (K, m, S)
            nt = self.zt.shape[0]
            s_b, s_f = math.sqrt(m.w_cycle / n), math.sqrt(m.w_cycle / nt)
            r_parts += [s_b * (zt @ B.transpose(1, 2) + e[:, None, :] - z).reshape(K, -1),
                        s_f * (u @ A.transpose(1, 2) + c[:, None, :] - self.zt).reshape(K, -1)]
        r = torch.cat(r_parts, dim=1)
        if not jacobian:
            return r, None
        if m.w_moments > 0:  # the moments' Jacobian by forward-mode autograd (an option, not the default)
            J = torch.func.vmap(torch.func.jacfwd(
                lambda t, h: self.residual_vector(t[None], h[None], m, shapes, cycle)[0][0]))(theta, H)
            return r, J
        eyeT = torch.eye(T, dtype=_DTYPE)
        # M[K, n, o, i] = ∂ pred_o / ∂ zt_i
        M = torch.stack([torch.func.jvp(pred_fn, (zt,), (eyeT[i].expand_as(zt),))[1] for i in range(T)], dim=-1)
        zero_Be = [] if not cycle else [torch.zeros(K, n, T, S * T + S, dtype=_DTYPE)]
        # dynamics rows (n, o): ∂/∂A_ij = δ_oi dz_j / dscale_o − M_oi z_j; ∂/∂c_i = −M_oi
        JA = (eyeT / self.dscale[:, None])[None, None, :, :, None] * dz[None, :, None, None, :] \
            - M[..., None] * z[None, :, None, None, :]
        J_dyn = s_dyn.detach()[:, None, None] * torch.cat([JA.reshape(K, n, T, k), -M] + zero_Be,
                                                          dim=-1).reshape(K, n * T, -1)
        # support rows (n, o): active where outside the box, with the sign of the excursion
        act = torch.sign(dev) * (dev.abs() > self.half_t)  # (K, n, T)
        JA = act[..., None, None] * eyeT[None, None, :, :, None] * z[None, :, None, None, :]
        J_sup = s_sup * torch.cat([JA.reshape(K, n, T, k), act[..., None] * eyeT] + zero_Be,
                                  dim=-1).reshape(K, n * T, -1)
        # centre rows (o): ∂/∂A_ij = δ_oi mean(z)_j; ∂/∂c_i = δ_oi
        JA = (eyeT[:, :, None] * z.mean(0)[None, None, :]).reshape(T, k)
        J_cen = s_cen * torch.cat([JA, eyeT] + ([torch.zeros(T, S * T + S, dtype=_DTYPE)] if cycle else []),
                                  dim=-1).expand(K, T, -1)
        J_parts = [J_dyn, J_sup, J_cen]
        if cycle:
            eyeS = torch.eye(S, dtype=_DTYPE)
            # back rows (n, q): ∂/∂A_ij = B_qi z_j; ∂/∂c_i = B_qi; ∂/∂B_q'i' = δ_qq' zt_i'; ∂/∂e_q' = δ_qq'
            JA = (B[:, None, :, :, None] * z[None, :, None, None, :]).reshape(K, n, S, k)
            Jc = B[:, None].expand(K, n, S, T)
            JB = (eyeS[None, None, :, :, None] * zt[:, :, None, None, :]).reshape(K, n, S, S * T)
            Je = eyeS.expand(K, n, S, S)
            J_back = s_b * torch.cat([JA, Jc, JB, Je], dim=-1).reshape(K, n * S, -1)
            # fwd rows (m, o): ∂/∂A_ij = δ_oi u_j; ∂/∂c_i = δ_oi; ∂/∂B_qi' = A_oq Zt_i'; ∂/∂e_q = A_oq
            nt = self.zt.shape[0]
            JA = (eyeT[None, None, :, :, None] * u[:, :, None, None, :]).reshape(K, nt, T, k)
            Jc = eyeT.expand(K, nt, T, T)
            JB = (A[:, None, :, :, None] * self.zt[None, :, None, None, :]).reshape(K, nt, T, S * T)
            Je = A[:, None].expand(K, nt, T, S)
            J_parts += [J_back, s_f * torch.cat([JA, Jc, JB, Je], dim=-1).reshape(K, nt * T, -1)]
        return r, torch.cat(J_parts, dim=1)

    def levenberg_marquardt(self, theta: torch.Tensor, H: torch.Tensor, m: DynamicsConsistentMapping,
                            shapes: tuple[int, int], n_iter: int, cycle: bool = True) -> torch.Tensor:
        """Minimise :meth:`residual_vector` of a batch of restarts (Levenberg–Marquardt).

        The least-squares problem is badly conditioned (a variable the dynamics see only
        through a small step, such as the cart's position, moves the loss little), which
        stalls first-order steps; the damped Gauss–Newton step (Marquardt's diagonal
        scaling, one trial per iteration and restart: accepted and the damping divided by
        3 if it lowers the loss, else the damping times 4) solves it in tens of iterations.

        Parameters
        ----------
        theta : tensor of shape (K, p)
        H : tensor of shape (K, n_as), int
        n_iter : int

        Returns
        -------
        tensor of shape (K, p)
        """
        r, J = self.residual_vector(theta, H, m, shapes, cycle, jacobian=True)
        cost = (r * r).sum(-1)
        lam = torch.full_like(cost, 1e-3)
        eye = torch.eye(theta.shape[1], dtype=_DTYPE)
        for _ in range(n_iter):
            assert J is not None
            g = (J * r[:, :, None]).sum(1)
            JTJ = J.transpose(1, 2) @ J
            D = torch.diag_embed(torch.diagonal(JTJ, dim1=1, dim2=2).clamp_min(1e-12))
            step = torch.linalg.solve(JTJ + lam[:, None, None] * D + 1e-15 * eye, -g)
            r_new, J_new = self.residual_vector(theta + step, H, m, shapes, cycle, jacobian=True)
            cost_new = (r_new * r_new).sum(-1)
            ok = cost_new < cost
            assert J_new is not None
            theta = torch.where(ok[:, None], theta + step, theta)
            r = torch.where(ok[:, None], r_new, r)
            J = torch.where(ok[:, None, None], J_new, J)
            cost = torch.where(ok, cost_new, cost)
            lam = torch.where(ok, (lam / 3.0).clamp_min(1e-12), lam * 4.0)
            if bool((lam > 1e12).all()):
                break
        return theta

    def loss(self, A: torch.Tensor, c: torch.Tensor, B: torch.Tensor, e: torch.Tensor, P: torch.Tensor,
             m: DynamicsConsistentMapping, gen: torch.Generator) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Total training loss per restart (R,) and its terms."""
        R = A.shape[0]
        res, scale = self.residuals(A, c, P)
        w = P[:, self.a, :]  # (R, n, n_at): the soft action map at each sample's source action
        dyn = (w * res).sum(-1).mean(-1) / scale
        mom = self.moments(A, c) if m.w_moments > 0 else torch.zeros(R, dtype=_DTYPE)
        sup, cen = self.support(A, c)
        zt = self.mapped(A, c)
        back = zt @ B.transpose(1, 2) + e[:, None, :]
        fwd = (self.zt @ B.transpose(1, 2) + e[:, None, :]) @ A.transpose(1, 2) + c[:, None, :]
        cyc = ((back - self.z) ** 2).sum(-1).mean(-1) + ((fwd - self.zt) ** 2).sum(-1).mean(-1)
        if m.w_sinkhorn > 0:
            nb = min(int(m.sinkhorn_batch), self.z.shape[0], self.zt.shape[0])
            i = torch.randperm(self.z.shape[0], generator=gen)[:nb]
            j = torch.randperm(self.zt.shape[0], generator=gen)[:nb]
            eps = float(m.sinkhorn_epsilon) * self.zt.shape[1]
            X, Y = zt[:, i], self.zt[j]
            it = int(m.sinkhorn_iter)
            # debiased (Feydy et al. 2019): OT(X, Y) − ½ OT(X, X) − ½ OT(Y, Y); the last is
            # constant in the parameters and left out (the divergence is up to a constant)
            sink = sinkhorn_loss(X, Y, eps, it) - 0.5 * sinkhorn_loss(X, X.detach(), eps, it)
        else:
            sink = torch.zeros(R, dtype=_DTYPE)
        total = (m.w_dynamics * dyn + m.w_support * sup + m.w_centre * cen + m.w_sinkhorn * sink
                 + m.w_moments * mom + m.w_cycle * cyc)
        return total, {"dynamics": dyn.detach(), "support": sup.detach(), "centre": cen.detach(),
                       "sinkhorn": sink.detach(), "moments": mom.detach(), "cycle": cyc.detach()}
