"""Lagoudakis & Parr's chain walk (LSPI paper §9.1) as a tiny Gymnasium env, and its
exact solution by value iteration, for the agents' tests."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ChainWalk(gym.Env[np.ndarray, int]):
    """States 0..n-1 on a chain; action 0 = left, 1 = right. The move succeeds with
    probability ``p_success`` and goes the opposite way otherwise (walls keep the agent
    in place). Reward 1 on arriving in a state of ``reward_states``, 0 elsewhere; the
    chain never terminates (a TimeLimit ends episodes)."""

    def __init__(self, n_states: int = 4, reward_states: tuple[int, ...] = (1, 2), p_success: float = 0.9):
        self.n_states = n_states
        self.reward_states = reward_states
        self.p_success = p_success
        self.observation_space = gym.spaces.Box(0.0, n_states - 1.0, shape=(1,), dtype=np.float64)
        self.action_space = gym.spaces.Discrete(2)
        self._s = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options and "state" in options:
            self._s = int(np.asarray(options["state"]).item())
        else:
            self._s = int(self.np_random.integers(self.n_states))
        return np.array([float(self._s)]), {}

    def step(self, action: int):
        move = 1 if action == 1 else -1
        if self.np_random.random() >= self.p_success:
            move = -move
        self._s = int(np.clip(self._s + move, 0, self.n_states - 1))
        r = 1.0 if self._s in self.reward_states else 0.0
        return np.array([float(self._s)]), r, False, False, {}


def chain_model(env: ChainWalk) -> tuple[np.ndarray, np.ndarray]:
    """Transition tensor P[s, a, s'] and expected reward R[s, a]."""
    n = env.n_states
    P = np.zeros((n, 2, n))
    for s in range(n):
        for a, move in ((0, -1), (1, 1)):
            P[s, a, int(np.clip(s + move, 0, n - 1))] += env.p_success
            P[s, a, int(np.clip(s - move, 0, n - 1))] += 1 - env.p_success
    rew = np.array([1.0 if s in env.reward_states else 0.0 for s in range(n)])
    return P, P @ rew


def value_iteration(P: np.ndarray, R: np.ndarray, gamma: float, tol: float = 1e-13) -> np.ndarray:
    """Q* of a finite MDP, iterated to ``tol`` (bounded loop)."""
    Q = np.zeros(R.shape)
    for _ in range(100_000):
        Q_new = R + gamma * P @ Q.max(axis=1)
        if np.max(np.abs(Q_new - Q)) < tol:
            return Q_new
        Q = Q_new
    raise AssertionError("value iteration did not converge")
