"""Sparse pseudo-input Gaussian process (SPGP / FITC) in torch — the regressor of χ.

Snelson & Ghahramani (2006), "Sparse Gaussian Processes using Pseudo-inputs"; the
paper's Eq. 4. The marginal likelihood

    p(y | X, X̄) = N(y | 0, Q_NN + diag(K_NN − Q_NN) + σ²I),   Q_NN = K_NM K_MM⁻¹ K_MN,

is maximised over the M pseudo-inputs X̄, the ARD lengthscales, the signal variance
and the noise variance σ². It is computed in the stable form (Cholesky + Woodbury,
O(NM²) time, no N×N matrix):

    L = chol(K_MM + jitter·I),  V = L⁻¹K_MN,  Λ = diag(K_NN − VᵀV) + σ²I,
    A = I + VΛ⁻¹Vᵀ,  L_A = chol(A),  b = L_A⁻¹VΛ⁻¹y,
    NLML = ½N log 2π + Σ log diag L_A + ½ Σ log Λ_i + ½ yᵀΛ⁻¹y − ½‖b‖².

Multi-output: ``multi_output="shared"`` (default) gives all output columns one set of
pseudo-inputs and hyperparameters (outputs are standardised first, so one signal and
noise variance fits all) — the cost of one GP; ``"independent"`` fits one GP per output,
batched, at about ``n_outputs`` times the cost.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import torch
from sklearn.base import BaseEstimator
from tqdm.auto import tqdm

from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_finite_array,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer._warnings import warn
from gym_transfer.exceptions import ConvergenceWarning, NotFittedError

__all__ = ["SparseGP", "fitc_nlml", "rbf_kernel"]

_DTYPE = torch.float64
_JITTER0 = 1e-6  # relative to the signal variance; grown x10 only when Cholesky fails
_JITTER_MAX = 1e-1


def rbf_kernel(A: torch.Tensor, B: torch.Tensor, lengthscales: torch.Tensor, signal_variance: torch.Tensor) -> torch.Tensor:
    """ARD squared-exponential kernel, batched over parameter groups.

    Parameters
    ----------
    A : Tensor of shape (P, n, D) or (n, D)
    B : Tensor of shape (P, m, D) or (m, D)
    lengthscales : Tensor of shape (P, D)
    signal_variance : Tensor of shape (P,)

    Returns
    -------
    Tensor of shape (P, n, m)
        ``sf² exp(-½ Σ_d (a_d − b_d)² / ℓ_d²)``.
    """
    a = A / lengthscales[:, None, :]
    b = B / lengthscales[:, None, :]
    sq = (a * a).sum(-1)[:, :, None] + (b * b).sum(-1)[:, None, :] - 2.0 * a @ b.mT
    return signal_variance[:, None, None] * torch.exp(-0.5 * sq.clamp_min(0.0))


def _cholesky_jitter(K: torch.Tensor, scale: torch.Tensor, jitter: float) -> tuple[torch.Tensor, float]:
    """Cholesky of ``K + jitter·scale·I``; the jitter grows x10 only if a factorisation fails."""
    eye = torch.eye(K.shape[-1], dtype=K.dtype, device=K.device)
    while True:
        L, info = torch.linalg.cholesky_ex(K + (jitter * scale)[:, None, None] * eye)
        if not bool(torch.any(info > 0)):
            return L, jitter
        if jitter * 10 > _JITTER_MAX:
            raise np.linalg.LinAlgError(
                f"SparseGP: K_MM is not positive definite even with jitter {jitter:g}; "
                "the pseudo-inputs have collapsed (try fewer n_pseudo_inputs)."
            )
        jitter *= 10.0


def _fitc_parts(
    X: torch.Tensor,
    Y: torch.Tensor,
    Xbar: torch.Tensor,
    ls: torch.Tensor,
    sf2: torch.Tensor,
    sn2: torch.Tensor,
    jitter: float,
) -> tuple[torch.Tensor, dict[str, Any]]:
    """NLML (summed over groups and columns) and the factors prediction needs.

    X (N, D), Y (P, N, R), Xbar (P, M, D), ls (P, D), sf2 (P,), sn2 (P,).
    """
    N, R = X.shape[0], Y.shape[2]
    Kmm = rbf_kernel(Xbar, Xbar, ls, sf2)
    L, jitter = _cholesky_jitter(Kmm, sf2.detach(), jitter)
    Kmn = rbf_kernel(Xbar, X, ls, sf2)  # (P, M, N)
    V = torch.linalg.solve_triangular(L, Kmn, upper=False)
    # diag(K_NN − Q_NN) is ≥ 0 in exact arithmetic; rounding can make it slightly negative.
    lam = (sf2[:, None] - (V * V).sum(1)).clamp_min(0.0) + sn2[:, None]  # (P, N)
    Vs = V / lam.sqrt()[:, None, :]
    eye = torch.eye(Xbar.shape[1], dtype=X.dtype, device=X.device)
    LA = torch.linalg.cholesky(eye + Vs @ Vs.mT)
    b = torch.linalg.solve_triangular(LA, V @ (Y / lam[:, :, None]), upper=False)  # (P, M, R)
    nlml = (
        R * (0.5 * N * math.log(2 * math.pi) + torch.log(torch.diagonal(LA, dim1=-2, dim2=-1)).sum(-1)
             + 0.5 * torch.log(lam).sum(-1))
        + 0.5 * (Y * Y / lam[:, :, None]).sum((1, 2))
        - 0.5 * (b * b).sum((1, 2))
    ).sum()
    return nlml, {"L": L, "LA": LA, "b": b, "jitter": jitter}


def fitc_nlml(
    X: np.ndarray | torch.Tensor,
    y: np.ndarray | torch.Tensor,
    pseudo_inputs: np.ndarray | torch.Tensor,
    lengthscales: np.ndarray | torch.Tensor,
    signal_variance: float,
    noise_variance: float,
    jitter: float = 0.0,
) -> float:
    """FITC negative log marginal likelihood of one output, in the stable form.

    Parameters
    ----------
    X : array of shape (N, D)
    y : array of shape (N,)
    pseudo_inputs : array of shape (M, D)
    lengthscales : array of shape (D,)
    signal_variance, noise_variance : float
    jitter : float
        Added to K_MM's diagonal as ``jitter * signal_variance`` (grown only on failure).

    Returns
    -------
    float
        ``-log N(y | 0, Q_NN + diag(K_NN − Q_NN) + σ²I)``.
    """
    t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64), dtype=_DTYPE)  # noqa: E731
    Xt = t(X)
    val, _ = _fitc_parts(
        Xt, t(y).reshape(1, -1, 1), t(pseudo_inputs)[None], t(lengthscales)[None],
        t([signal_variance]), t([noise_variance]), jitter,
    )
    return float(val)


class SparseGP(BaseEstimator):
    """Sparse pseudo-input Gaussian process regression (FITC), multi-output, in torch.

    A scikit-learn estimator (keyword-only parameters, ``get_params``/``set_params``,
    :func:`sklearn.base.clone`).

    Parameters
    ----------
    n_pseudo_inputs : int, default=100
        Number M of pseudo-inputs (capped at the number of training points).
    max_iter : int, default=100
        L-BFGS iterations for the hyperparameters and pseudo-inputs (0: keep the
        initialisation). Each iteration costs O(N M²) per parameter group.
    multi_output : {"shared", "independent"}, default="shared"
        One set of pseudo-inputs and hyperparameters for all (standardised) outputs, or
        one GP per output batched together.
    tol : float, default=1e-6
        L-BFGS stops when the per-point NLML changes by less than this.
    random_state : None, int or numpy Generator
        Seeds the choice of initial pseudo-inputs (Snelson's: a random subset of X).
    device : str or torch.device, default="cpu"
        Where the tensors live (``"cuda"`` on a GPU). Computation is float64.
    verbose : int, default=0
        Show a tqdm bar of L-BFGS evaluations when > 0.

    Attributes
    ----------
    pseudo_inputs_ : ndarray of shape (P, M, D)
        Learned pseudo-inputs; P = 1 for "shared", n_outputs for "independent".
    lengthscales_ : ndarray of shape (P, D)
    signal_variance_, noise_variance_ : ndarray of shape (P,)
        In standardised output units.
    X_train_, Y_train_ : ndarray
        The training set, shapes (N, D) and (N, n_outputs).
    n_iter_ : int
    converged_ : bool
    nlml_ : float
        Final NLML (standardised outputs, summed over outputs).
    jitter_ : float
        Relative jitter that the last Cholesky of K_MM needed.

    Examples
    --------
    >>> import numpy as np
    >>> from gym_transfer.mapping import SparseGP
    >>> X = np.linspace(0, 1, 50)[:, None]
    >>> gp = SparseGP(n_pseudo_inputs=10, max_iter=20, random_state=0).fit(X, np.sin(6 * X))
    >>> gp.predict(X[:2]).shape
    (2, 1)
    """

    def __init__(
        self,
        *,
        n_pseudo_inputs: int = 100,
        max_iter: int = 100,
        multi_output: Literal["shared", "independent"] = "shared",
        tol: float = 1e-6,
        random_state: int | np.random.Generator | None = None,
        device: str | torch.device = "cpu",
        verbose: int = 0,
    ) -> None:
        self.n_pseudo_inputs = n_pseudo_inputs
        self.max_iter = max_iter
        self.multi_output = multi_output
        self.tol = tol
        self.random_state = random_state
        self.device = device
        self.verbose = verbose

    # ------------------------------------------------------------------ fitting
    @deterministic_threads()
    def fit(self, X: np.ndarray, Y: np.ndarray) -> SparseGP:
        """Learn pseudo-inputs and hyperparameters by minimising the FITC NLML.

        Parameters
        ----------
        X : array-like of shape (N, D)
        Y : array-like of shape (N,) or (N, n_outputs)

        Returns
        -------
        self
        """
        return self._fit(X, Y)

    def _fit(self, X: np.ndarray, Y: np.ndarray) -> SparseGP:
        owner = "SparseGP"
        M = check_positive_int(self.n_pseudo_inputs, "n_pseudo_inputs", owner)
        max_iter = check_positive_int(self.max_iter, "max_iter", owner, minimum=0)
        if self.multi_output not in ("shared", "independent"):
            raise param_error("multi_output", owner, "one of 'shared', 'independent'", self.multi_output)
        X = check_finite_array(X, "X", owner, ndim=2)
        Y = check_finite_array(Y, "Y", owner)
        if Y.ndim not in (1, 2) or Y.shape[0] != X.shape[0]:
            raise param_error("Y", owner, f"of shape ({X.shape[0]},) or ({X.shape[0]}, k)", f"shape {Y.shape}")
        self._y_1d = Y.ndim == 1
        Y = Y.reshape(-1, 1) if Y.ndim == 1 else Y
        if X.shape[0] < 2:
            raise param_error("X", owner, "at least 2 samples", f"{X.shape[0]} samples")
        rng = check_random_state(self.random_state, "random_state", owner)
        self.device_ = torch.device(self.device)
        N, D = X.shape
        M = min(M, N)
        self.X_train_, self.Y_train_ = X.copy(), Y.copy()
        self.y_mean_ = Y.mean(0)
        self.y_scale_ = np.where(Y.std(0) > 1e-12, Y.std(0), 1.0)
        Ys = (Y - self.y_mean_) / self.y_scale_
        P = 1 if self.multi_output == "shared" else Y.shape[1]

        # Snelson's initialisation: a random subset of the inputs; ℓ = half the range.
        idx = np.stack([rng.choice(N, size=M, replace=False) for _ in range(P)])
        span = X.max(0) - X.min(0)
        ls0 = np.log(np.where(span > 1e-12, span / 2.0, 1.0))
        dev = self.device_
        self._X = torch.as_tensor(X, dtype=_DTYPE, device=dev)
        if P == 1:
            self._Y = torch.as_tensor(Ys, dtype=_DTYPE, device=dev)[None]  # (1, N, k)
        else:
            self._Y = torch.as_tensor(Ys.T.copy(), dtype=_DTYPE, device=dev)[:, :, None]  # (k, N, 1)
        params = {
            "pseudo_inputs": torch.as_tensor(X[idx], dtype=_DTYPE, device=dev),
            "log_lengthscales": torch.as_tensor(np.tile(ls0, (P, 1)), dtype=_DTYPE, device=dev),
            "log_signal_variance": torch.zeros(P, dtype=_DTYPE, device=dev),
            "log_noise_variance": torch.full((P,), math.log(0.25), dtype=_DTYPE, device=dev),
        }
        for p in params.values():
            p.requires_grad_(True)
        self._jitter = _JITTER0
        scale = 1.0 / (N * Ys.shape[1])  # per-point objective: L-BFGS tolerances become relative
        bar = tqdm(total=max_iter, desc="SPGP (L-BFGS)", disable=self.verbose <= 0, leave=False)
        n_evals = 0

        def closure() -> torch.Tensor:
            nonlocal n_evals
            opt.zero_grad()
            loss, parts = self._nlml(params)
            self._jitter = parts["jitter"]
            loss = loss * scale
            loss.backward()
            n_evals += 1
            if n_evals > 1:  # move the bar with L-BFGS's own iteration count (opt exists by now)
                done = min(int(opt.state[params["pseudo_inputs"]].get("n_iter", 0)), max_iter)
                bar.set_postfix_str(f"NLML/point {float(loss.detach()):.4g}", refresh=False)
                bar.update(done - bar.n)
            return loss

        self.n_iter_ = 0
        self.converged_ = True
        if max_iter > 0:
            opt = torch.optim.LBFGS(
                list(params.values()), lr=1.0, max_iter=max_iter, max_eval=int(max_iter * 1.5) + 1,
                tolerance_grad=1e-7, tolerance_change=float(self.tol), history_size=20,
                line_search_fn="strong_wolfe",
            )
            opt.step(closure)
            state = opt.state[params["pseudo_inputs"]]
            self.n_iter_ = int(state.get("n_iter", 0))
            bar.update(min(self.n_iter_, max_iter) - bar.n)
            self.converged_ = self.n_iter_ < max_iter and n_evals < int(max_iter * 1.5) + 1
        bar.close()
        if not self.converged_:
            warn(
                f"SparseGP stopped after max_iter={max_iter} L-BFGS iterations before the FITC "
                f"likelihood converged (tol={self.tol:g}); increase max_iter for a tighter fit.",
                ConvergenceWarning,
            )
        self._params = {k: v.detach() for k, v in params.items()}
        self._finalise()
        return self

    def _nlml(self, params: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, Any]]:
        return _fitc_parts(
            self._X,
            self._Y,
            params["pseudo_inputs"],
            torch.exp(params["log_lengthscales"]),
            torch.exp(params["log_signal_variance"]),
            # A noise floor keeps Λ invertible when the data are noise-free.
            torch.exp(params["log_noise_variance"]) + 1e-8,
            self._jitter,
        )

    def _finalise(self) -> None:
        """Cache the factors prediction needs, and the public fitted attributes."""
        with torch.no_grad():
            nlml, parts = self._nlml(self._params)
        self._jitter = parts["jitter"]
        self._cache = parts
        p = self._params
        self.nlml_ = float(nlml)
        self.jitter_ = float(self._jitter)
        self.pseudo_inputs_ = p["pseudo_inputs"].cpu().numpy()
        self.lengthscales_ = torch.exp(p["log_lengthscales"]).cpu().numpy()
        self.signal_variance_ = torch.exp(p["log_signal_variance"]).cpu().numpy()
        self.noise_variance_ = (torch.exp(p["log_noise_variance"]) + 1e-8).cpu().numpy()

    # --------------------------------------------------------------- prediction
    @deterministic_threads()
    def predict(self, X: np.ndarray, return_std: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Predictive mean (and std of a new noisy observation) at ``X``.

        Parameters
        ----------
        X : array-like of shape (n, D)
        return_std : bool, default=False

        Returns
        -------
        mean : ndarray of shape (n, n_outputs) (or (n,) if fit on a 1-D ``Y``)
        std : ndarray of the same shape, only if ``return_std``
            Includes the noise variance (the predictive distribution of y, as Snelson's
            ``spgp_pred``).
        """
        return self._predict(X, return_std)

    def _predict(self, X: np.ndarray, return_std: bool) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        if not hasattr(self, "_cache"):
            raise NotFittedError("This SparseGP instance is not fitted yet. Call 'fit' first.")
        X = check_finite_array(X, "X", "SparseGP.predict", ndim=2)
        D = self.X_train_.shape[1]
        if X.shape[1] != D:
            raise param_error("X", "SparseGP.predict", f"of width {D} as in fit", f"width {X.shape[1]}")
        p, c = self._params, self._cache
        ls = torch.exp(p["log_lengthscales"])
        sf2 = torch.exp(p["log_signal_variance"])
        sn2 = torch.exp(p["log_noise_variance"]) + 1e-8
        with torch.no_grad():
            Xs = torch.as_tensor(X, dtype=_DTYPE, device=self.device_)
            Ksm = rbf_kernel(p["pseudo_inputs"], Xs, ls, sf2)  # (P, M, n)
            Vs = torch.linalg.solve_triangular(c["L"], Ksm, upper=False)
            W = torch.linalg.solve_triangular(c["LA"], Vs, upper=False)
            mean = W.mT @ c["b"]  # (P, n, R)
            var = (sf2[:, None] - (Vs * Vs).sum(1)).clamp_min(0.0) + (W * W).sum(1) + sn2[:, None]
        mean_np = mean.cpu().numpy()
        var_np = var.cpu().numpy()  # (P, n)
        if mean_np.shape[0] == 1:  # shared: (1, n, k)
            mu = mean_np[0]
            sd = np.sqrt(var_np[0])[:, None] * np.ones_like(mu)
        else:  # independent: (k, n, 1)
            mu = mean_np[:, :, 0].T
            sd = np.sqrt(var_np).T
        mu = mu * self.y_scale_ + self.y_mean_
        sd = sd * self.y_scale_
        if self._y_1d:
            mu, sd = mu[:, 0], sd[:, 0]
        return (mu, sd) if return_std else mu

    # ----------------------------------------------------------- serialisation
    def _get_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        meta = {
            "n_pseudo_inputs": int(self.n_pseudo_inputs), "max_iter": int(self.max_iter),
            "multi_output": self.multi_output, "tol": float(self.tol), "jitter": self._jitter,
            "n_iter": self.n_iter_, "converged": bool(self.converged_), "y_1d": bool(self._y_1d),
        }
        arrays = {k: v.cpu().numpy() for k, v in self._params.items()}
        arrays.update(X_train=self.X_train_, Y_train=self.Y_train_, y_mean=self.y_mean_, y_scale=self.y_scale_)
        return meta, arrays

    @classmethod
    def _from_state(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray], device: str | torch.device = "cpu") -> SparseGP:
        gp = cls(n_pseudo_inputs=int(meta["n_pseudo_inputs"]), max_iter=int(meta["max_iter"]),
                 multi_output=meta["multi_output"], tol=float(meta["tol"]), device=device)
        gp.device_ = torch.device(device)
        gp.X_train_, gp.Y_train_ = arrays["X_train"], arrays["Y_train"]
        gp.y_mean_, gp.y_scale_ = arrays["y_mean"], arrays["y_scale"]
        gp._y_1d = bool(meta["y_1d"])
        gp.n_iter_, gp.converged_ = int(meta["n_iter"]), bool(meta["converged"])
        Ys = (gp.Y_train_ - gp.y_mean_) / gp.y_scale_
        gp._X = torch.as_tensor(gp.X_train_, dtype=_DTYPE, device=gp.device_)
        if arrays["pseudo_inputs"].shape[0] == 1:
            gp._Y = torch.as_tensor(Ys, dtype=_DTYPE, device=gp.device_)[None]
        else:
            gp._Y = torch.as_tensor(Ys.T.copy(), dtype=_DTYPE, device=gp.device_)[:, :, None]
        gp._params = {
            k: torch.as_tensor(arrays[k], dtype=_DTYPE, device=gp.device_)
            for k in ("pseudo_inputs", "log_lengthscales", "log_signal_variance", "log_noise_variance")
        }
        gp._jitter = float(meta["jitter"])
        gp._finalise()
        return gp
