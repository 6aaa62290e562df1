"""Least-Squares Policy Iteration (Lagoudakis & Parr 2003) with a linear Q-function.

LSPI alternates LSTDQ policy evaluation on a fixed batch of samples with greedy policy
improvement, ``π(s) = argmax_a ψ(s) · w_a``, until the weights stop changing. The paper
(§3.3, §6) uses it as the target-task learner, TrLSPI feeding it transferred samples.

Data flow: ``Transitions`` → state features ψ(s), ψ(s′) once → per iteration: greedy
next actions → (A, b) by :class:`~gym_transfer.agents.lstdq.BlockLSTDQ` →
:func:`~gym_transfer.agents.lstdq.solve_rank_safe` → new weights.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from gym_transfer._io import check_array, loading, read_npz, write_npz
from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer._warnings import warn
from gym_transfer.agents._common import (
    ConvergenceWarning,
    EnvSpec,
    check_fitted,
    check_transitions,
    env_spec,
    obs_batch,
)
from gym_transfer.agents.basis import Basis, basis_from_state, block_weights, default_basis
from gym_transfer.agents.lstdq import BlockLSTDQ, solve_rank_safe
from gym_transfer.env_protocol import sampling_bounds
from gym_transfer.transitions import Transitions, collect_transitions

__all__ = ["LSPI"]

#: Per-iteration progress (iteration, ‖Δw‖, the stopping threshold) at DEBUG, the outcome
#: at INFO: ``logging.basicConfig(level=logging.INFO)`` or
#: ``logging.getLogger("gym_transfer.agents.lspi").setLevel(logging.DEBUG)`` to see it.
logger = logging.getLogger(__name__)

_FORMAT = "gym_transfer.LSPI"
_VERSION = 1
Sampling = Literal["auto", "uniform", "episodes"]


def check_basis(basis: Any, obs_dim: int, owner: str) -> Basis:
    """Check that ``basis`` has ``phi``/``n_features`` and accepts ``obs_dim``-wide observations."""
    if not (hasattr(basis, "phi") and hasattr(basis, "n_features")):
        raise param_error("basis", owner, "a basis with phi() and n_features", type(basis).__name__, TypeError)
    width = getattr(basis, "obs_dim", None)
    if width is not None and int(width) != obs_dim:
        raise param_error(
            "basis", owner, f"a basis for the env's {obs_dim}-dimensional observations", f"{basis!r} (obs_dim={width})"
        )
    probe = np.asarray(basis.phi(np.zeros((1, obs_dim))))
    if probe.shape != (1, int(basis.n_features)):
        raise param_error(
            "basis", owner, f"a basis whose phi maps (n, {obs_dim}) to (n, n_features)", f"phi shape {probe.shape}"
        )
    return basis  # type: ignore[no-any-return]


class LSPI:
    """Least-Squares Policy Iteration with per-action blocks of a state basis.

    Lagoudakis & Parr, "Least-Squares Policy Iteration", JMLR 4 (2003). The Q-function
    is ``Q(s, a) = ψ(s) · w_a``; each iteration evaluates the greedy policy of the
    previous weights with LSTDQ on the same samples.

    Parameters
    ----------
    env : gymnasium.Env
        1-D Box observations, Discrete actions. Used for :meth:`learn` (sampling) and to
        check the samples given to :meth:`fit`.
    basis : Basis, optional
        State basis ψ. Default :func:`~gym_transfer.agents.basis.default_basis`: a
        Gaussian RBF grid, 3 centres per dimension over the env's sampling bounds, plus
        a constant (best of the bases measured on PoleSwingUp; ``docs/agents.md``).
    gamma : float in [0, 1), default=0.95
        Discount. 0.95 is the value measured best for PoleSwingUp (``docs/agents.md``).
    tol : float, default=1e-6
        Stop when ``‖w − w_old‖ ≤ tol · max(1, ‖w_old‖)``. When the greedy policy on
        the samples stops changing the weights repeat exactly, so this always triggers
        at a policy fixed point.
    max_iter : int, default=50
        Cap on policy iterations; a :class:`ConvergenceWarning` is issued once per fit
        when it is reached (LSPI can cycle between policies).
    n_samples : int, default=20000
        Transitions :meth:`learn` collects with a uniformly random policy.
    sampling : {"auto", "uniform", "episodes"}, default="auto"
        How :meth:`learn` collects: ``"uniform"`` — one step from each of ``n_samples``
        states drawn uniformly in ``env.unwrapped.sampling_bounds`` (the "random sampling
        scheme" of LSPI experiments); ``"episodes"`` — random-policy episodes from the
        start distribution. ``"auto"`` is ``"uniform"`` when the env has sampling bounds,
        else ``"episodes"``.
    ridge : float, default=1e-6
        Adds ``n · ridge · I`` to the LSTDQ matrix (scale-free Tikhonov term).
    random_state : None, int or numpy.random.Generator
        Seeds :meth:`learn`'s sampling.
    verbose : int, default=0
        1 shows a progress bar over iterations.

    Attributes
    ----------
    weights_ : ndarray of shape (n_features * n_actions,)
        Block ``a`` holds the weights of action ``a``.
    n_iter_ : int
        LSTDQ iterations run by the last fit.
    converged_ : bool
    delta_history_ : list of float
        ``‖w − w_old‖`` per iteration.
    samples_ : Transitions
        The samples of the last fit.

    Examples
    --------
    >>> import gymnasium as gym, gym_transfer
    >>> env = gym.make("PoleSwingUp-v0")
    >>> agent = LSPI(env, n_samples=2000, random_state=0).learn()  # doctest: +SKIP
    >>> action, _ = agent.predict(env.reset(seed=0)[0])  # doctest: +SKIP
    """

    def __init__(
        self,
        env: gym.Env,
        basis: Basis | None = None,
        gamma: float = 0.95,
        tol: float = 1e-6,
        max_iter: int = 50,
        n_samples: int = 20_000,
        sampling: Sampling = "auto",
        ridge: float = 1e-6,
        random_state: int | np.random.Generator | None = None,
        verbose: int = 0,
    ) -> None:
        owner = type(self).__name__
        self.env = env
        self._spec: EnvSpec = env_spec(env, owner)
        self.gamma = check_in_range(gamma, "gamma", owner, 0.0, 1.0, high_closed=False)
        self.tol = check_in_range(tol, "tol", owner, 0.0, np.inf)
        self.max_iter = check_positive_int(max_iter, "max_iter", owner)
        self.n_samples = check_positive_int(n_samples, "n_samples", owner)
        if sampling not in ("auto", "uniform", "episodes"):
            raise param_error("sampling", owner, "one of 'auto', 'uniform', 'episodes'", sampling)
        self.sampling = sampling
        self.ridge = check_in_range(ridge, "ridge", owner, 0.0, np.inf)
        self.random_state = random_state
        self._rng = check_random_state(random_state, "random_state", owner)
        self.verbose = int(verbose)
        self.basis: Basis = check_basis(default_basis(env) if basis is None else basis, self._spec.obs_dim, owner)
        self.weights_: np.ndarray | None = None
        self.n_iter_ = 0
        self.converged_ = False
        self.delta_history_: list[float] = []
        self.samples_: Transitions | None = None

    # ------------------------------------------------------------ properties
    @property
    def n_actions(self) -> int:
        return self._spec.n_actions

    @property
    def obs_dim(self) -> int:
        return self._spec.obs_dim

    @property
    def action_values(self) -> np.ndarray:
        return self._spec.action_values.copy()

    # ------------------------------------------------------------ learning
    def _scheme(self) -> Literal["uniform", "episodes"]:
        if self.sampling != "auto":
            return self.sampling
        return "uniform" if sampling_bounds(self.env) is not None else "episodes"

    def learn(self) -> LSPI:
        """Collect ``n_samples`` random-policy transitions (see ``sampling``) and fit."""
        if self.env is None:
            raise RuntimeError("This LSPI was loaded without an env; pass env= to LSPI.load to learn.")
        seed = int(self._rng.integers(2**31 - 1))
        samples = collect_transitions(self.env, self.n_samples, seed=seed, states=self._scheme(), progress=self.verbose > 0)
        return self.fit(samples)

    @deterministic_threads()
    def fit(self, transitions: Transitions, initial_weights: np.ndarray | None = None) -> LSPI:
        """Run LSPI to convergence (or ``max_iter``) on a fixed batch of samples.

        Parameters
        ----------
        transitions : Transitions
            Samples from this agent's env (same observation width and action values).
            ``terminated`` next states are absorbing; ``truncated`` ones are not.
        initial_weights : ndarray of shape (n_features * n_actions,), optional
            Start policy (greedy in these weights). Default zeros: ties break to
            action 0, i.e. the first policy evaluated is "always action 0".

        Returns
        -------
        self
        """
        return self._fit(transitions, initial_weights)

    def _fit(self, transitions: Transitions, initial_weights: np.ndarray | None) -> LSPI:
        owner = type(self).__name__
        t = check_transitions(transitions, self._spec, owner)
        k, n_a = int(self.basis.n_features), self.n_actions
        if initial_weights is None:
            w = np.zeros(k * n_a)
        else:
            w = np.array(initial_weights, dtype=np.float64).ravel()
            if w.shape != (k * n_a,) or not np.all(np.isfinite(w)):
                raise param_error("initial_weights", owner, f"finite, of shape ({k * n_a},)", f"shape {w.shape}")
        psi = np.asarray(self.basis.phi(t.obs), dtype=np.float64)
        psi_next = np.asarray(self.basis.phi(t.next_obs), dtype=np.float64)
        # Everything but π(s′) is fixed across iterations: set it up once.
        system = BlockLSTDQ(psi, t.actions, t.rewards, psi_next, n_a, absorbing=t.terminated, ridge=self.ridge)
        self.delta_history_ = []
        self.converged_ = False
        bar = tqdm(total=self.max_iter, desc="LSPI", disable=self.verbose <= 0, leave=False)
        n_iter = 0
        for _ in range(self.max_iter):  # bounded: at most max_iter evaluations
            n_iter += 1
            next_actions = np.argmax(psi_next @ block_weights(w, n_a), axis=1)
            w_new = solve_rank_safe(*system.matrices(next_actions, self.gamma))
            delta = float(np.linalg.norm(w_new - w))
            scale = max(1.0, float(np.linalg.norm(w)))
            w = w_new
            self.delta_history_.append(delta)
            bar.update(1)
            logger.debug("LSPI iteration %d: ‖Δw‖ = %.4g (stops at %.4g)", n_iter, delta, self.tol * scale)
            sb3_logger = getattr(self, "_sb3_logger", None)
            if sb3_logger is not None:  # SB3's Logger: stdout, CSV, TensorBoard, ... as configured
                sb3_logger.record("lspi/delta_w", delta)
                sb3_logger.record("lspi/iteration", n_iter)
                sb3_logger.dump(step=n_iter)
            if delta <= self.tol * scale:
                self.converged_ = True
                break
        bar.close()
        logger.info("LSPI %s after %d iterations (last ‖Δw‖ = %.4g) on %d samples",
                    "converged" if self.converged_ else "stopped at max_iter", n_iter,
                    self.delta_history_[-1] if self.delta_history_ else float("nan"), len(t))
        self.weights_ = w
        self.n_iter_ = n_iter
        self.samples_ = t
        if not self.converged_:
            warn(
                f"LSPI did not converge in max_iter={self.max_iter} iterations "
                f"(last ‖Δw‖ = {self.delta_history_[-1]:.3g}); the policy may be cycling. "
                "Increase max_iter or tol, or use more samples.",
                ConvergenceWarning,
            )
        return self

    # ------------------------------------------------------------ acting
    def set_logger(self, sb3_logger: Any) -> LSPI:
        """Also record ``lspi/delta_w`` and ``lspi/iteration`` each iteration in an SB3
        ``Logger`` (``stable_baselines3.common.logger.configure(folder, ["tensorboard"])``
        writes them for TensorBoard; the ``tensorboard`` extra installs it), as SB3's
        ``model.set_logger``. None removes it. Python ``logging`` gets them regardless.

        Returns
        -------
        self
        """
        self._sb3_logger = sb3_logger
        return self

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·) for one observation ``(d,)`` -> ``(n_actions,)`` or a batch
        ``(n, d)`` -> ``(n, n_actions)``."""
        check_fitted(self, "weights_", type(self).__name__)
        x, single = obs_batch(obs, self.obs_dim, f"{type(self).__name__}.q_values")
        assert self.weights_ is not None
        q = np.asarray(self.basis.phi(x)) @ block_weights(self.weights_, self.n_actions)
        return q[0] if single else q

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Greedy action(s), SB3-style.

        Parameters
        ----------
        obs : ndarray of shape (d,) or (n, d)
        state, episode_start
            Ignored (SB3 signature compatibility).
        deterministic : bool
            Ignored: the LSPI policy is greedy (ties break to the lowest action).

        Returns
        -------
        action : ndarray of shape () or (n,), int64
        state : None
        """
        q = self.q_values(obs)
        return np.asarray(np.argmax(q, axis=-1), dtype=np.int64), None

    # ------------------------------------------------------------ persistence
    def _meta(self) -> dict[str, Any]:
        cfg, _ = self.basis.get_state() if isinstance(self.basis, Basis) else (None, {})
        return {
            "class": type(self).__name__,
            "gamma": self.gamma,
            "tol": self.tol,
            "max_iter": self.max_iter,
            "n_samples": self.n_samples,
            "sampling": self.sampling,
            "ridge": self.ridge,
            "obs_dim": self.obs_dim,
            "n_iter": self.n_iter_,
            "converged": self.converged_,
            "delta_history": self.delta_history_,
            "basis": cfg,
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save weights, basis and hyperparameters to ``path`` (.npz, no pickle)."""
        return self._save(path, {})

    def _save(self, path: str | os.PathLike[str], extra_meta: dict[str, Any]) -> Path:
        """:meth:`save` with further metadata (TrLSPI records that it trained the policy)."""
        check_fitted(self, "weights_", type(self).__name__)
        if not isinstance(self.basis, Basis):
            raise TypeError(f"Only the package's bases can be saved; got {type(self.basis).__name__}.")
        _, basis_arrays = self.basis.get_state()
        arrays = {"weights": self.weights_, "action_values": self._spec.action_values}
        arrays.update({f"basis__{k}": v for k, v in basis_arrays.items()})
        return write_npz(path, _FORMAT, _VERSION, {**self._meta(), **extra_meta}, arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | os.PathLike[str], env: gym.Env | None = None) -> LSPI:
        """Load a saved LSPI. Without ``env`` it can predict but not learn.

        Raises
        ------
        ValueError
            On a corrupt or foreign file, or an ``env`` that does not match it.
        """
        meta, arrays = read_npz(path, _FORMAT, _VERSION)
        owner = f"{cls.__name__}.load"
        with loading(path, _FORMAT):  # as strict as the constructor: every field checked
            basis = basis_from_state(meta["basis"], {k[7:]: v for k, v in arrays.items() if k.startswith("basis__")})
            av = check_array(arrays, "action_values", (None,))
            spec = EnvSpec(check_positive_int(meta["obs_dim"], "obs_dim", owner), av)
            if spec.n_actions < 1 or basis.n_features < 1:
                raise ValueError("it has no actions or no features")
            w = check_array(arrays, "weights", (basis.n_features * spec.n_actions,))
            gamma = check_in_range(meta["gamma"], "gamma", owner, 0.0, 1.0, high_closed=False)
            tol = check_in_range(meta["tol"], "tol", owner, 0.0, np.inf)
            max_iter = check_positive_int(meta["max_iter"], "max_iter", owner)
            n_samples = check_positive_int(meta["n_samples"], "n_samples", owner)
            if meta["sampling"] not in ("auto", "uniform", "episodes"):
                raise param_error("sampling", owner, "one of 'auto', 'uniform', 'episodes'", meta["sampling"])
            ridge = check_in_range(meta["ridge"], "ridge", owner, 0.0, np.inf)
            n_iter = check_positive_int(meta["n_iter"], "n_iter", owner, minimum=0)
            delta_history = [float(x) for x in meta.get("delta_history", [])]
        if env is not None:
            espec = env_spec(env, cls.__name__)
            if espec.obs_dim != spec.obs_dim or not np.array_equal(espec.action_values, spec.action_values):
                raise param_error(
                    "env", f"{cls.__name__}.load", f"like the saved one (obs_dim={spec.obs_dim}, "
                    f"action_values={spec.action_values.tolist()})",
                    f"obs_dim={espec.obs_dim}, action_values={espec.action_values.tolist()}",
                )
        agent = cls.__new__(cls)
        agent.env = env  # type: ignore[assignment]
        agent._spec = spec
        agent.gamma, agent.tol, agent.max_iter, agent.n_samples = gamma, tol, max_iter, n_samples
        agent.sampling = meta["sampling"]
        agent.ridge = ridge
        agent.random_state = None
        agent._rng = check_random_state(None)
        agent.verbose = 0
        agent.basis = basis
        agent.weights_ = w
        agent.n_iter_ = n_iter
        agent.converged_ = bool(meta["converged"])
        agent.delta_history_ = delta_history
        agent.samples_ = None
        return agent
