"""SARSA(λ) with tile coding and replacing traces (Sutton & Barto 2018, §12.7, Fig. 12.10).

The paper (§6) learns its near-optimal Mountain Car policy π*_s with SARSA(λ); this is
that learner. Linear ``Q(s, a) = Σ_tilings w[a, tile]``, ε-greedy behaviour from a
seeded Generator, optimistic initial values for exploration.

Reward shaping for ``gym_transfer/MountainCar-v0``: its reward is the paper's (+1 at the
goal, −1 at the left wall, 0 elsewhere). Learning directly from it needs γ < 1 so that
reaching the goal sooner is worth more; ``step_cost=1`` instead learns from ``r − 1``
with γ = 1 (Sutton's classic formulation), without changing what the optimal policy is
(both prefer the shortest path to the goal). Measured in ``docs/agents.md``; the
defaults are the better of the two there.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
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
from gym_transfer.agents._common import EnvSpec, check_fitted, env_spec, obs_batch
from gym_transfer.agents.basis import env_bounds
from gym_transfer.agents.tile_coding import TileCoder

__all__ = ["SarsaLambda"]

_FORMAT = "gym_transfer.SarsaLambda"
_VERSION = 1


def _tile_bounds(env: gym.Env) -> tuple[np.ndarray, np.ndarray]:
    space = env.observation_space
    assert isinstance(space, gym.spaces.Box)
    if np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high)):
        return np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
    bounds = env_bounds(env)
    if bounds is None:
        raise param_error("tile_bounds", "SarsaLambda", "given for an env with an unbounded observation space", None)
    return bounds


class SarsaLambda:
    """On-line SARSA(λ) with a tile-coded linear Q-function and replacing traces.

    Parameters
    ----------
    env : gymnasium.Env
        1-D Box observations, Discrete actions.
    n_tilings : int, default=8
    tiles_per_dim : int or sequence of int, default=8
        Sutton & Barto's Mountain Car setting (8 tilings of 8×8, §10.1).
    alpha : float, default=0.5
        Step size for the *whole* tile-coded estimate; each weight moves by
        ``alpha / n_tilings``.
    lambda_ : float in [0, 1], default=0.9
    gamma : float in [0, 1], default=1.0
    epsilon : float in [0, 1], default=0.0
        Exploration rate of the ε-greedy behaviour (optimistic values explore already).
    step_cost : float, default=1.0
        Subtracted from every reward for learning only (see the module docstring).
    q_init : float, default=0.0
        Initial value of every Q(s, a); above the achievable values it is optimistic.
    tile_bounds : (low, high), optional
        Box the tile coder covers. Default the observation space's bounds when finite,
        else ``env.unwrapped.sampling_bounds``.
    offsets : {"asymmetric", "random"}, default="asymmetric"
    random_state : None, int or Generator
        Seeds the first env reset, exploration, tie-breaking and random offsets.
    verbose : int, default=0

    Attributes
    ----------
    weights_ : ndarray of shape (n_actions, n_features)
    episode_lengths_ : list of int
        Length of every training episode.
    n_episodes_, n_timesteps_ : int
        Totals over all :meth:`learn` calls.

    Examples
    --------
    >>> import gymnasium as gym, gym_transfer
    >>> agent = SarsaLambda(gym.make("gym_transfer/MountainCar-v0"), random_state=0)
    >>> agent.learn(total_episodes=300)  # doctest: +SKIP
    """

    def __init__(
        self,
        env: gym.Env,
        n_tilings: int = 8,
        tiles_per_dim: int | Sequence[int] = 8,
        alpha: float = 0.5,
        lambda_: float = 0.9,
        gamma: float = 1.0,
        epsilon: float = 0.0,
        step_cost: float = 1.0,
        q_init: float = 0.0,
        tile_bounds: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray] | None = None,
        offsets: Literal["asymmetric", "random"] = "asymmetric",
        random_state: int | np.random.Generator | None = None,
        verbose: int = 0,
    ) -> None:
        owner = type(self).__name__
        self.env = env
        self._spec: EnvSpec = env_spec(env, owner)
        self.alpha = check_in_range(alpha, "alpha", owner, 0.0, np.inf, low_closed=False)
        self.lambda_ = check_in_range(lambda_, "lambda_", owner, 0.0, 1.0)
        self.gamma = check_in_range(gamma, "gamma", owner, 0.0, 1.0)
        self.epsilon = check_in_range(epsilon, "epsilon", owner, 0.0, 1.0)
        self.step_cost = check_in_range(step_cost, "step_cost", owner, -np.inf, np.inf)
        self.q_init = check_in_range(q_init, "q_init", owner, -np.inf, np.inf)
        self.random_state = random_state
        self._rng = check_random_state(random_state, "random_state", owner)
        self.verbose = int(verbose)
        lo, hi = _tile_bounds(env) if tile_bounds is None else tile_bounds
        self.tiles = TileCoder(lo, hi, n_tilings, tiles_per_dim, offsets=offsets, random_state=self._rng)
        if self.tiles.obs_dim != self._spec.obs_dim:
            raise param_error("tile_bounds", owner, f"of width {self._spec.obs_dim}", f"width {self.tiles.obs_dim}")
        self.weights_: np.ndarray | None = None
        self.episode_lengths_: list[int] = []
        self.n_episodes_ = 0
        self.n_timesteps_ = 0
        self._seeded = False

    @property
    def n_actions(self) -> int:
        return self._spec.n_actions

    def _init_weights(self) -> np.ndarray:
        return np.full((self.n_actions, self.tiles.n_features), self.q_init / self.tiles.n_tilings)

    @deterministic_threads()
    def learn(self, total_episodes: int | None = None, total_timesteps: int | None = None) -> SarsaLambda:
        """Train on-line for ``total_episodes`` episodes and/or ``total_timesteps`` steps
        (whichever comes first when both are given); calls accumulate.

        Returns
        -------
        self
        """
        return self._learn(total_episodes, total_timesteps)

    def _learn(self, total_episodes: int | None, total_timesteps: int | None) -> SarsaLambda:
        owner = f"{type(self).__name__}.learn"
        if total_episodes is None and total_timesteps is None:
            raise param_error("total_episodes", owner, "given (or total_timesteps)", None)
        max_ep = np.inf if total_episodes is None else check_positive_int(total_episodes, "total_episodes", owner)
        max_t = np.inf if total_timesteps is None else check_positive_int(total_timesteps, "total_timesteps", owner)
        if self.weights_ is None:
            self.weights_ = self._init_weights()
        w = self.weights_
        traces = np.zeros_like(w)
        rng, env, tiles = self._rng, self.env, self.tiles
        n_a = self.n_actions
        step = self.alpha / tiles.n_tilings
        decay = self.gamma * self.lambda_
        gamma, eps, cost = self.gamma, self.epsilon, self.step_cost

        def choose(q: np.ndarray) -> int:
            if eps > 0.0 and rng.random() < eps:
                return int(rng.integers(n_a))
            best = np.flatnonzero(q == q.max())  # random tie-breaking: optimistic ties are common
            return int(best[0] if best.size == 1 else best[rng.integers(best.size)])

        episodes = steps = 0
        bar = tqdm(total=None if total_episodes is None else int(max_ep), desc="SARSA(λ)", disable=self.verbose <= 0)
        while episodes < max_ep and steps < max_t:  # bounded: each pass consumes >= 1 step
            if not self._seeded:
                obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
                self._seeded = True
            else:
                obs, _ = env.reset()
            traces.fill(0.0)
            idx = tiles.index_one(np.asarray(obs, dtype=np.float64))
            q = w[:, idx].sum(axis=1)
            a = choose(q)
            length = 0
            while steps < max_t:  # bounded by max_t and by the env's time limit
                obs, r, term, trunc, _ = env.step(a)
                steps += 1
                length += 1
                delta = float(r) - cost - q[a]
                # Replacing traces: this state's tiles get trace 1 for the action taken,
                # 0 for the others (Sutton & Barto 2018, §12.7).
                traces[:, idx] = 0.0
                traces[a, idx] = 1.0
                if term:
                    w += (step * delta) * traces
                    break
                idx = tiles.index_one(np.asarray(obs, dtype=np.float64))
                q_next = w[:, idx].sum(axis=1)
                a_next = choose(q_next)
                delta += gamma * q_next[a_next]
                w += (step * delta) * traces
                if trunc:
                    break
                traces *= decay
                # Q of the new state after the update, as in the on-line algorithm.
                q = w[:, idx].sum(axis=1)
                a = a_next
            episodes += 1
            self.episode_lengths_.append(length)
            bar.update(1)
        bar.close()
        self.n_episodes_ += episodes
        self.n_timesteps_ += steps
        return self

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·): ``(d,)`` -> ``(n_actions,)``, ``(n, d)`` -> ``(n, n_actions)``."""
        check_fitted(self, "weights_", type(self).__name__)
        assert self.weights_ is not None
        x, single = obs_batch(obs, self._spec.obs_dim, f"{type(self).__name__}.q_values")
        idx = self.tiles.indices(x)  # (n, tilings)
        q = self.weights_[:, idx].sum(axis=2).T
        return q[0] if single else q

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Greedy action(s) (ties to the lowest action); with ``deterministic=False``
        ε-greedy from the agent's Generator. Shapes as :meth:`LSPI.predict`."""
        q = self.q_values(obs)
        a = np.asarray(np.argmax(q, axis=-1), dtype=np.int64)
        if not deterministic and self.epsilon > 0:
            flat = a.reshape(-1)
            explore = self._rng.random(flat.size) < self.epsilon
            flat[explore] = self._rng.integers(self.n_actions, size=int(explore.sum()))
            a = flat.reshape(a.shape)
        return a, None

    # ------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save weights, tile coder and hyperparameters (.npz, no pickle)."""
        check_fitted(self, "weights_", type(self).__name__)
        meta = {
            "class": type(self).__name__,
            "n_tilings": self.tiles.n_tilings,
            "tiles_per_dim": self.tiles.tiles_per_dim.tolist(),
            "offsets": self.tiles.offsets,
            "alpha": self.alpha,
            "lambda_": self.lambda_,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "step_cost": self.step_cost,
            "q_init": self.q_init,
            "n_episodes": self.n_episodes_,
            "n_timesteps": self.n_timesteps_,
        }
        arrays = {
            "weights": self.weights_,
            "tile_low": self.tiles.low,
            "tile_high": self.tiles.high,
            "tile_offsets": self.tiles.offsets_,
            "episode_lengths": np.asarray(self.episode_lengths_, dtype=np.int64),
        }
        return write_npz(path, _FORMAT, _VERSION, meta, arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | os.PathLike[str], env: gym.Env) -> SarsaLambda:
        """Load a saved agent for ``env`` (which must match its observation width and
        number of actions). Raises ValueError on a corrupt or foreign file."""
        meta, arrays = read_npz(path, _FORMAT, _VERSION, required=("weights", "tile_low"))  # read before the env check
        spec = env_spec(env, cls.__name__)
        saved_w = np.asarray(arrays["weights"])
        saved_d = np.asarray(arrays["tile_low"]).size
        if saved_w.ndim != 2 or saved_w.shape[0] != spec.n_actions or saved_d != spec.obs_dim:
            raise param_error(
                "env", f"{cls.__name__}.load",
                f"like the saved one (obs_dim={saved_d}, n_actions={saved_w.shape[0] if saved_w.ndim == 2 else '?'})",
                f"obs_dim={spec.obs_dim}, n_actions={spec.n_actions}",
            )
        owner = f"{cls.__name__}.load"
        with loading(path, _FORMAT):  # the constructor checks the hyperparameters; arrays here
            low = check_array(arrays, "tile_low", (spec.obs_dim,))
            high = check_array(arrays, "tile_high", (spec.obs_dim,))
            agent = cls(
                env,
                n_tilings=int(meta["n_tilings"]),
                tiles_per_dim=[int(t) for t in meta["tiles_per_dim"]],
                alpha=float(meta["alpha"]),
                lambda_=float(meta["lambda_"]),
                gamma=float(meta["gamma"]),
                epsilon=float(meta["epsilon"]),
                step_cost=float(meta["step_cost"]),
                q_init=float(meta["q_init"]),
                tile_bounds=(low, high),
            )
            offsets = check_array(arrays, "tile_offsets", agent.tiles.offsets_.shape)
            w = check_array(arrays, "weights", agent._init_weights().shape)
            lengths = check_array(arrays, "episode_lengths", (None,), kind="i", low=0)
            if meta["offsets"] not in ("asymmetric", "random"):
                raise ValueError(f"its tile offsets are {meta['offsets']!r}")
            n_episodes = check_positive_int(meta["n_episodes"], "n_episodes", owner, minimum=0)
            n_timesteps = check_positive_int(meta["n_timesteps"], "n_timesteps", owner, minimum=0)
        agent.tiles.offsets_ = offsets
        agent.tiles.offsets = meta["offsets"]
        agent.weights_ = w.copy()
        agent.episode_lengths_ = [int(x) for x in lengths]
        agent.n_episodes_ = n_episodes
        agent.n_timesteps_ = n_timesteps
        return agent
