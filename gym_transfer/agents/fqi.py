"""Fitted Q Iteration with extremely randomised trees (Ernst, Geurts & Wehenkel 2005), and
TrFQI: FQI on samples transferred by an inter-task mapping χ.

FQI turns batch RL into a sequence of supervised regressions on a fixed batch of
samples: ``Q_0 = 0``; ``Q_k`` is regressed on the inputs ``(s, a)`` with the targets
``r + γ max_a' Q_{k−1}(s', a')`` (``r`` alone where the transition terminated). Bou Ammar
et al.'s AAMAS 2012 follow-up ("Reinforcement learning transfer via sparse coding")
introduced TrFQI, which is to FQI what TrLSPI is to LSPI.

Data flow: ``Transitions`` → inputs ``[s, action_value(a)]`` once → per iteration: Q of
every next state and action → targets → a new :class:`sklearn.ensemble.ExtraTreesRegressor`.
"""

from __future__ import annotations

import time
import warnings
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer.agents._common import (
    ConvergenceWarning,
    EnvSpec,
    check_fitted,
    check_transitions,
    env_spec,
    obs_batch,
)
from gym_transfer.env_protocol import sampling_bounds
from gym_transfer.transitions import Transitions, collect_transitions

__all__ = ["FQI", "TrFQI", "fqi_targets"]


def fqi_targets(
    rewards: np.ndarray, terminated: np.ndarray, q_next: np.ndarray, gamma: float
) -> np.ndarray:
    """The FQI regression targets ``r + γ (1 − terminated) max_a' Q(s', a')``.

    Parameters
    ----------
    rewards : ndarray of shape (n,)
    terminated : ndarray of shape (n,), bool
        Absorbing successors contribute nothing; truncated ones (a cut, not an end) do.
    q_next : ndarray of shape (n, n_actions)
        Q of the previous iteration at the successor states.
    gamma : float

    Returns
    -------
    ndarray of shape (n,)

    Examples
    --------
    >>> import numpy as np
    >>> fqi_targets(np.array([1.0, 0.0]), np.array([False, True]), np.array([[0.0, 2.0], [5.0, 5.0]]), 0.5)
    array([2., 0.])
    """
    return np.asarray(rewards, dtype=np.float64) + gamma * np.where(
        np.asarray(terminated, dtype=bool), 0.0, np.max(q_next, axis=1)
    )


class FQI:
    """Fitted Q Iteration with an ensemble of extremely randomised trees.

    Ernst, Geurts & Wehenkel, "Tree-Based Batch Mode Reinforcement Learning", JMLR 6
    (2005). Their defaults for extra-trees are M = 50 trees, K = the number of inputs
    (``max_features=1.0``) and n_min = 2 (``min_samples_split=2``); one regressor takes
    ``(s, a)`` with the action as its action value.

    Parameters
    ----------
    env : gymnasium.Env
        1-D Box observations, Discrete actions. Used for :meth:`learn` (sampling) and to
        check the samples given to :meth:`fit`.
    gamma : float in [0, 1), default=0.95
        Discount (the LSPI learners' value, so that the two families are comparable).
    n_estimators : int, default=50
        Trees per regression (Ernst et al.'s M).
    min_samples_split : int, default=2
        Ernst et al.'s n_min.
    min_samples_leaf : int, default=1
    max_iter : int, default=50
        Cap on Q iterations (Ernst et al. run a fixed number N; the error bound of
        their Eq. 13 shrinks as γ^N).
    tol : float, default=1e-4
        Stop early when ``max |Q_k − Q_{k−1}|`` on the samples is ``<= tol · max(1,
        max |Q_{k−1}|)``. With ``tol=0`` exactly ``max_iter`` iterations run. Reaching
        ``max_iter`` with ``tol > 0`` gives one :class:`ConvergenceWarning`.
    n_samples : int, default=20000
        Transitions :meth:`learn` collects with a uniformly random policy.
    n_jobs : int, default=1
        Threads of each tree fit. The trees, hence every result, do not depend on it:
        each tree's seed is drawn before the fit, and predictions sum the trees in a
        fixed order.
    random_state : None, int or numpy.random.Generator
        Seeds every regression and :meth:`learn`'s sampling.
    verbose : int, default=0
        1 shows a progress bar over iterations.

    Attributes
    ----------
    model_ : ExtraTreesRegressor
        The last regression: ``Q(s, a) = model_([s, action_value(a)])``.
    n_iter_ : int
    converged_ : bool
    delta_history_ : list of float
        ``max |Q_k − Q_{k−1}|`` on the samples, per iteration.
    fit_time_ : float
        Wall seconds of the last :meth:`fit`.

    Examples
    --------
    >>> import gymnasium as gym, gym_transfer
    >>> env = gym.make("gym_transfer/InvertedPendulum-v0")
    >>> agent = FQI(env, n_samples=500, n_estimators=10, max_iter=5, tol=0.0, random_state=0).learn()
    >>> int(agent.predict(np.zeros(2))[0]) in (0, 1, 2)
    True
    """

    def __init__(
        self,
        env: gym.Env,
        gamma: float = 0.95,
        n_estimators: int = 50,
        min_samples_split: int = 2,
        min_samples_leaf: int = 1,
        max_iter: int = 50,
        tol: float = 1e-4,
        n_samples: int = 20_000,
        n_jobs: int = 1,
        random_state: int | np.random.Generator | None = None,
        verbose: int = 0,
    ) -> None:
        owner = type(self).__name__
        self.env = env
        self._spec: EnvSpec = env_spec(env, owner)
        self.gamma = check_in_range(gamma, "gamma", owner, 0.0, 1.0, high_closed=False)
        self.n_estimators = check_positive_int(n_estimators, "n_estimators", owner)
        self.min_samples_split = check_positive_int(min_samples_split, "min_samples_split", owner, minimum=2)
        self.min_samples_leaf = check_positive_int(min_samples_leaf, "min_samples_leaf", owner)
        self.max_iter = check_positive_int(max_iter, "max_iter", owner)
        self.tol = check_in_range(tol, "tol", owner, 0.0, np.inf)
        self.n_samples = check_positive_int(n_samples, "n_samples", owner)
        if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0:
            raise param_error("n_jobs", owner, "a non-zero int", n_jobs, TypeError)
        self.n_jobs = n_jobs
        self.random_state = random_state
        self._rng = check_random_state(random_state, "random_state", owner)
        self.verbose = int(verbose)
        self.model_: Any = None
        self.n_iter_ = 0
        self.converged_ = False
        self.delta_history_: list[float] = []
        self.fit_time_ = float("nan")

    @property
    def n_actions(self) -> int:
        return self._spec.n_actions

    @property
    def obs_dim(self) -> int:
        return self._spec.obs_dim

    # ------------------------------------------------------------ learning
    def learn(self) -> FQI:
        """Collect ``n_samples`` random-policy transitions (uniform states where the env
        has ``sampling_bounds``, else episodes) and fit."""
        states: Literal["uniform", "episodes"] = (
            "uniform" if sampling_bounds(self.env) is not None else "episodes"
        )
        seed = int(self._rng.integers(2**31 - 1))
        return self.fit(collect_transitions(self.env, self.n_samples, seed=seed, states=states))

    def _regressor(self) -> Any:
        from sklearn.ensemble import ExtraTreesRegressor

        return ExtraTreesRegressor(
            n_estimators=self.n_estimators, min_samples_split=self.min_samples_split,
            min_samples_leaf=self.min_samples_leaf, max_features=1.0, n_jobs=self.n_jobs,
            random_state=int(self._rng.integers(2**31 - 1)),
        )

    def _inputs(self, obs: np.ndarray, action_index: int | np.ndarray) -> np.ndarray:
        av = self._spec.action_values[np.broadcast_to(action_index, (obs.shape[0],))]
        return np.ascontiguousarray(np.column_stack([obs, av]), dtype=np.float32)

    @staticmethod
    def _predict_model(model: Any, x: np.ndarray) -> np.ndarray:
        # Sum the trees in their fixed order (sklearn's forest predict accumulates under a
        # lock in thread order, which can change the last bits with n_jobs > 1). Each tree's
        # low-level ``tree_.predict`` is what ``DecisionTreeRegressor.predict`` returns
        # (``[:, 0]``), without its per-call validation: that overhead (fitted and tag
        # checks, ~0.1 ms a tree) was most of the cost of one-observation predictions,
        # i.e. of evaluating an FQI policy step by step. ``x`` is float32 C-contiguous.
        total = np.zeros(x.shape[0])
        for tree in model.estimators_:
            total += tree.tree_.predict(x)[:, 0]
        return total / len(model.estimators_)

    def _q_all(self, model: Any, obs: np.ndarray) -> np.ndarray:
        n, n_a = obs.shape[0], self.n_actions
        x = self._inputs(np.repeat(obs, n_a, axis=0), np.tile(np.arange(n_a), n))
        return self._predict_model(model, x).reshape(n, n_a)

    def fit(self, transitions: Transitions) -> FQI:
        """Run FQI on a fixed batch of samples.

        Parameters
        ----------
        transitions : Transitions
            Samples from this agent's env. ``terminated`` successors are absorbing;
            ``truncated`` ones are bootstrapped.

        Returns
        -------
        self
        """
        owner = type(self).__name__
        t = check_transitions(transitions, self._spec, owner)
        t0 = time.perf_counter()
        x = self._inputs(t.obs, t.actions)
        q_prev = np.zeros(len(t))
        targets = np.asarray(t.rewards, dtype=np.float64)  # Q_1 regresses on r
        self.delta_history_ = []
        self.converged_ = False
        model = None
        bar = tqdm(total=self.max_iter, desc="FQI", disable=self.verbose <= 0, leave=False)
        for k in range(self.max_iter):  # bounded: at most max_iter regressions
            model = self._regressor().fit(x, targets)
            q_now = self._predict_model(model, x)
            delta = float(np.max(np.abs(q_now - q_prev)))
            self.delta_history_.append(delta)
            bar.update(1)
            self.n_iter_ = k + 1
            if self.tol > 0 and k > 0 and delta <= self.tol * max(1.0, float(np.max(np.abs(q_prev)))):
                self.converged_ = True
                break
            q_prev = q_now
            if k + 1 < self.max_iter:
                targets = fqi_targets(t.rewards, t.terminated, self._q_all(model, t.next_obs), self.gamma)
        bar.close()
        self.model_ = model
        self.fit_time_ = time.perf_counter() - t0
        if self.tol > 0 and not self.converged_:
            warnings.warn(
                f"FQI did not converge in max_iter={self.max_iter} iterations (last max |ΔQ| = "
                f"{self.delta_history_[-1]:.3g}). Increase max_iter, or pass tol=0 for a fixed number.",
                ConvergenceWarning,
                stacklevel=2,
            )
        return self

    # ------------------------------------------------------------ acting
    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·) for one observation ``(d,)`` -> ``(n_actions,)`` or a batch
        ``(n, d)`` -> ``(n, n_actions)``."""
        check_fitted(self, "model_", type(self).__name__)
        x, single = obs_batch(obs, self.obs_dim, f"{type(self).__name__}.q_values")
        q = self._q_all(self.model_, x)
        return q[0] if single else q

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Greedy action(s), SB3-style: shape () for one observation, (n,) for a batch
        (ties break to the lowest action)."""
        q = self.q_values(obs)
        return np.asarray(np.argmax(q, axis=-1), dtype=np.int64), None


class TrFQI:
    """FQI on samples transferred from a source task by an inter-task mapping χ.

    The TrFQI of Bou Ammar et al. (AAMAS 2012): as :class:`~gym_transfer.agents.TrLSPI`,
    but the target learner is :class:`FQI`. ``n_transfer`` source samples (a subsample
    without replacement of ``source_samples``) go through ``mapping.transfer`` and FQI
    learns from the result.

    Parameters
    ----------
    env : gymnasium.Env
        The target task.
    mapping : Mapping
        Any object of the :class:`gym_transfer.mapping.Mapping` protocol, fitted for
        this source → target pair.
    source_samples : Transitions
        Source-task transitions, e.g. greedy π*_s samples.
    n_transfer : int, default=5000
    mode : {"nearest", "simulate"}, default="nearest"
        Passed to ``mapping.transfer``.
    target_pool : Transitions, optional
        The real target samples ``"nearest"`` picks from; default the mapping's own.
    random_state : None, int or Generator
        Seeds the subsample, the transfer and FQI.
    **fqi_kwargs
        Passed to :class:`FQI`.

    Attributes
    ----------
    transferred_ : Transitions
    source_used_ : Transitions
    fqi_ : FQI
    n_iter_ : int
    converged_ : bool
    transfer_time_, fqi_time_ : float
    """

    def __init__(
        self,
        env: gym.Env,
        mapping: Any,
        source_samples: Transitions,
        n_transfer: int = 5000,
        mode: Literal["nearest", "simulate"] = "nearest",
        target_pool: Transitions | None = None,
        random_state: int | np.random.Generator | None = None,
        **fqi_kwargs: Any,
    ) -> None:
        owner = type(self).__name__
        self.env = env
        if not hasattr(mapping, "transfer"):
            raise param_error("mapping", owner, "a mapping with transfer()", type(mapping).__name__, TypeError)
        self.mapping = mapping
        if not isinstance(source_samples, Transitions):
            raise param_error("source_samples", owner, "a Transitions", type(source_samples).__name__, TypeError)
        self.source_samples = source_samples
        if target_pool is not None and not isinstance(target_pool, Transitions):
            raise param_error("target_pool", owner, "None or a Transitions", type(target_pool).__name__, TypeError)
        self.target_pool = target_pool
        self.n_transfer = check_positive_int(n_transfer, "n_transfer", owner)
        if mode not in ("nearest", "simulate"):
            raise param_error("mode", owner, "one of 'nearest', 'simulate'", mode)
        self.mode = mode
        self._rng = check_random_state(random_state, "random_state", owner)
        self.random_state = random_state
        FQI(env, **fqi_kwargs)  # validates the FQI options now, not after a transfer
        self.fqi_kwargs = dict(fqi_kwargs)
        self.fqi_: FQI | None = None
        self.transferred_: Transitions | None = None
        self.source_used_: Transitions | None = None
        self.n_iter_ = 0
        self.converged_ = False
        self.transfer_time_ = float("nan")
        self.fqi_time_ = float("nan")

    def learn(self) -> TrFQI:
        """Transfer ``n_transfer`` source samples through χ and run FQI on them."""
        rng = self._rng
        source = self.source_samples
        if len(source) > self.n_transfer:
            source = source[np.sort(rng.choice(len(source), size=self.n_transfer, replace=False))]
        t0 = time.perf_counter()
        transferred = self.mapping.transfer(
            source, target_pool=self.target_pool, mode=self.mode, env=self.env,
            random_state=int(rng.integers(2**31 - 1)),
        )
        self.transfer_time_ = time.perf_counter() - t0
        fqi = FQI(self.env, random_state=int(rng.integers(2**31 - 1)), **self.fqi_kwargs)
        fqi.fit(transferred)
        self.fqi_time_ = fqi.fit_time_
        self.fqi_, self.transferred_, self.source_used_ = fqi, transferred, source
        self.n_iter_, self.converged_ = fqi.n_iter_, fqi.converged_
        return self

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·) of the learned policy; see :meth:`FQI.q_values`."""
        check_fitted(self, "fqi_", type(self).__name__)
        assert self.fqi_ is not None
        return self.fqi_.q_values(obs)

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Greedy action(s); see :meth:`FQI.predict`."""
        check_fitted(self, "fqi_", type(self).__name__)
        assert self.fqi_ is not None
        return self.fqi_.predict(obs, deterministic=deterministic)
