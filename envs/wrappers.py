"""A task seen through a known change of coordinates: the ground truth of a mapping.

:class:`StateActionTransform` permutes, rescales and sign-flips the observation
dimensions of an env (plus an optional offset) and relabels its actions. The wrapped env
is the same task in other coordinates, so the mapping from the original task to it is
known exactly (:attr:`StateActionTransform.matrix`, :attr:`StateActionTransform.action_map`):
a learned inter-task mapping can be scored against it (``gym_transfer.pairs``, pair
``psu-to-psu-transformed``).

Everything the generative regime reads (``dynamics``, ``sampling_bounds``,
``action_values``, ``reset(options={"state": ...})``) is given in the transformed
coordinates, so uniform sampling, ``mode="simulate"`` and dynamics scores work through
the wrapper. The helpers of :mod:`gym_transfer.env_protocol` find them on the wrapper
(``env.get_wrapper_attr``); code that reads ``env.unwrapped`` directly would see the
inner env's coordinates.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gym_transfer import env_protocol
from gym_transfer._validation import check_finite_array, check_random_state, param_error
from gym_transfer.envs._common import check_batch, check_real_array

__all__ = ["StateActionTransform"]


def _check_permutation(p: Any, n: int, param: str, owner: str) -> np.ndarray:
    arr = np.asarray(p)
    if arr.shape != (n,) or (arr.size and not np.issubdtype(arr.dtype, np.integer)) \
            or not np.array_equal(np.sort(arr), np.arange(n)):
        raise param_error(param, owner, f"a permutation of 0..{n - 1}", arr.tolist())
    return arr.astype(np.int64)


def _check_state(state: Any, d: int, owner: str) -> np.ndarray:
    """``options["state"]`` refused unless a real array of shape (d,), before any arithmetic: float64
    conversion would parse strings, take booleans as 0/1 and drop imaginary parts, and a shape (1,)
    would broadcast over all d dimensions. Finiteness and the box are the inner env's to check."""
    name = "options['state']"
    raw = check_real_array(state, name, owner)
    if raw.shape != (d,):
        raise param_error(name, owner, f"of shape ({d},)", f"shape {raw.shape}")
    return raw


class StateActionTransform(gym.Wrapper[np.ndarray, np.int64, np.ndarray, np.int64], gym.utils.RecordConstructorArgs):
    """The wrapped task in permuted, rescaled, sign-flipped coordinates with relabelled actions.

    Observation ``i`` of the wrapper is ``scale[i] * s[permutation[i]] + offset[i]`` for
    the inner env's state ``s``, i.e. ``o = M s + offset`` with the monomial matrix
    ``M = diag(scale) P`` (:attr:`matrix`). Wrapper action ``j`` is inner action
    ``action_permutation[j]``; the action values stay in index order (wrapper action
    ``j`` carries the inner env's ``action_values[j]`` as its label, whatever it does),
    so a relabelling is visible to a mapping learner as a change of what an action
    value does, not only of an index. Rewards and terminations are unchanged.

    Parameters
    ----------
    env : gymnasium.Env
        An env with a 1-D ``Box`` observation space and a ``Discrete`` action space.
    permutation : array-like of shape (d,), int, optional
        Which inner dimension each observation dimension shows (default identity).
    scale : array-like of shape (d,), optional
        Non-zero factors; a negative one flips the sign (default ones).
    offset : array-like of shape (d,), optional
        Added after scaling (default zeros).
    action_permutation : array-like of shape (n_actions,), int, optional
        Inner action of each wrapper action (default identity).

    Attributes
    ----------
    matrix : ndarray of shape (d, d)
        ``M``: wrapper observation ``= M @ inner state + offset``.
    action_map : ndarray of shape (n_actions,), int
        The wrapper action for each inner action (the inverse of ``action_permutation``).

    Examples
    --------
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import gym_transfer
    >>> from gym_transfer.envs import StateActionTransform
    >>> env = StateActionTransform(gym.make("PoleSwingUp-v0"), permutation=[2, 0, 3, 1],
    ...                            scale=[-2.0, 1.0, 0.5, 1.0], action_permutation=[1, 0])
    >>> env.reset(seed=0, options={"state": [-0.2, 0.1, 0.0, 0.0]})[0]
    array([-0.2,  0.1,  0. ,  0. ])
    >>> env.unwrapped.state  # the inner state (x, x_dot, theta, theta_dot)
    array([0.1, 0. , 0.1, 0. ])
    >>> obs, *_ = env.step(0)  # wrapper action 0 is the inner push right: x_dot = obs[3] > 0
    >>> obs.round(4), env.matrix[0].tolist()
    (array([-0.2   ,  0.1   , -0.1298,  0.1936]), [0.0, 0.0, -2.0, 0.0])
    """

    def __init__(
        self,
        env: gym.Env,
        permutation: Any = None,
        scale: Any = None,
        offset: Any = None,
        action_permutation: Any = None,
    ) -> None:
        owner = "StateActionTransform"
        space, aspace = env.observation_space, env.action_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise param_error("env", owner, "an env with a 1-D Box observation space", space, TypeError)
        if not isinstance(aspace, spaces.Discrete):
            raise param_error("env", owner, "an env with a Discrete action space", aspace, TypeError)
        d, n = int(space.shape[0]), int(aspace.n)
        self._action_start = int(aspace.start)  # wrapper actions are indices 0..n-1; inner ones start here
        self._perm = _check_permutation(np.arange(d) if permutation is None else permutation, d, "permutation", owner)
        sc = np.ones(d) if scale is None else check_finite_array(scale, "scale", owner, ndim=1)
        if sc.shape != (d,) or np.any(sc == 0):
            raise param_error("scale", owner, f"{d} non-zero finite factors", sc.tolist())
        off = np.zeros(d) if offset is None else check_finite_array(offset, "offset", owner, ndim=1)
        if off.shape != (d,):
            raise param_error("offset", owner, f"of shape ({d},)", f"shape {off.shape}")
        self._scale, self._offset = sc.astype(np.float64), off.astype(np.float64)
        self._aperm = _check_permutation(
            np.arange(n) if action_permutation is None else action_permutation, n, "action_permutation", owner
        )
        # Plain lists, so that env.spec (and gym.make(env.spec)) can rebuild the wrapper.
        gym.utils.RecordConstructorArgs.__init__(
            self, permutation=self._perm.tolist(), scale=self._scale.tolist(), offset=self._offset.tolist(),
            action_permutation=self._aperm.tolist(),
        )
        gym.Wrapper.__init__(self, env)
        self._inv_perm = np.argsort(self._perm)
        M = np.zeros((d, d))
        M[np.arange(d), self._perm] = self._scale
        self.matrix = M
        self.offset = self._offset.copy()
        self.permutation, self.scale = self._perm.copy(), self._scale.copy()
        self.action_permutation = self._aperm.copy()
        self.action_map = np.argsort(self._aperm).astype(np.int64)
        lo, hi = self._box(np.asarray(space.low, np.float64), np.asarray(space.high, np.float64))
        self.observation_space = spaces.Box(lo, hi, dtype=np.float64)
        self.action_space = spaces.Discrete(n)
        #: Action values in index order, as the inner env's (labels; see the class docstring).
        self.action_values = env_protocol.action_values(env)

    @classmethod
    def random(
        cls,
        env: gym.Env,
        seed: int | np.random.Generator | None = None,
        *,
        scale_range: tuple[float, float] = (0.5, 2.0),
        flip_signs: bool = True,
        relabel_actions: bool = True,
    ) -> StateActionTransform:
        """A seeded random transform: permutation, |scale| ~ U(scale_range), random signs,
        a random action relabelling. Neither permutation is the identity (when d > 1 or
        n_actions > 1): an identity draw is rolled by one place.

        Parameters
        ----------
        env : gymnasium.Env
        seed : None, int or numpy Generator
        scale_range : (float, float), default=(0.5, 2.0)
            Bounds of the absolute scale factors, ``0 < low <= high``.
        flip_signs : bool, default=True
            Each scale negative with probability 1/2.
        relabel_actions : bool, default=True

        Returns
        -------
        StateActionTransform
        """
        owner = "StateActionTransform.random"
        rng = check_random_state(seed, "seed", owner)
        lo, hi = (float(v) for v in scale_range)
        if not 0 < lo <= hi < np.inf:
            raise param_error("scale_range", owner, "(low, high) with 0 < low <= high", scale_range)
        d = int(env.observation_space.shape[0])  # type: ignore[index]
        n = int(env.action_space.n)  # type: ignore[attr-defined]

        def _perm(k: int) -> np.ndarray:
            p = rng.permutation(k)
            return np.roll(p, 1) if k > 1 and np.array_equal(p, np.arange(k)) else p

        perm = _perm(d)
        scale = rng.uniform(lo, hi, size=d)
        if flip_signs:
            scale = scale * rng.choice([-1.0, 1.0], size=d)
        aperm = _perm(n) if relabel_actions else np.arange(n)
        return cls(env, permutation=perm, scale=scale, action_permutation=aperm)

    # ------------------------------------------------------- coordinates
    def _box(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(invalid="ignore"):
            a, b = self._scale * low[self._perm], self._scale * high[self._perm]
        return np.minimum(a, b) + self._offset, np.maximum(a, b) + self._offset

    def from_inner(self, states: np.ndarray) -> np.ndarray:
        """Inner states (..., d) → wrapper observations (..., d)."""
        s = np.asarray(states, dtype=np.float64)
        return s[..., self._perm] * self._scale + self._offset  # type: ignore[no-any-return]

    def to_inner(self, observations: np.ndarray) -> np.ndarray:
        """Wrapper observations (..., d) → inner states (..., d)."""
        o = np.asarray(observations, dtype=np.float64)
        return ((o - self._offset) / self._scale)[..., self._inv_perm]  # type: ignore[no-any-return]

    # -------------------------------------------------- generative access
    @property
    def sampling_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The inner env's uniform-sampling box in wrapper coordinates (AttributeError without one)."""
        bounds = env_protocol.sampling_bounds(self.env)
        if bounds is None:
            raise AttributeError(f"{type(self.env.unwrapped).__name__} has no sampling_bounds")
        return self._box(*bounds)

    @property
    def dynamics(self) -> Any:
        """The inner env's batch dynamics in wrapper coordinates (AttributeError without one).

        ``dynamics(states (n, d), actions (n,) int) -> (next_states (n, d), rewards (n,),
        terminated (n,) bool)``.
        """
        inner = env_protocol.batch_dynamics(self.env)
        if inner is None:
            raise AttributeError(f"{type(self.env.unwrapped).__name__} has no dynamics")

        def dynamics(states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            s, a = check_batch(states, actions, self.matrix.shape[0], self._aperm.size,
                               "StateActionTransform.dynamics")
            nxt, rew, term = inner(self.to_inner(s), self._aperm[a])
            return self.from_inner(nxt), np.asarray(rew, dtype=np.float64), np.asarray(term, dtype=bool)

        return dynamics

    # ----------------------------------------------------------- the API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options and "state" in options:
            state = _check_state(options["state"], self.matrix.shape[0], "StateActionTransform.reset")
            options = {**options, "state": self.to_inner(state)}
        obs, info = self.env.reset(seed=seed, options=options)
        return self.from_inner(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise param_error("action", "StateActionTransform.step", f"an integer in [0, {self._aperm.size})", action)
        inner_action = np.int64(self._action_start + self._aperm[int(action)])
        obs, reward, terminated, truncated, info = self.env.step(inner_action)
        return self.from_inner(obs), reward, terminated, truncated, info
