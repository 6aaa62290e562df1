"""FQI / TrFQI: equal to value iteration on a chain MDP, seeded, n_jobs-independent."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401
from gym_transfer.agents import FQI, ConvergenceWarning, TrFQI
from gym_transfer.agents.fqi import fqi_targets
from gym_transfer.transitions import Transitions

N_STATES, GAMMA, SLIP = 6, 0.9, 0.2


class ChainEnv(gym.Env[np.ndarray, np.int64]):
    """States 0..5 on a line; action 0 left, 1 right; with prob SLIP the move reverses.
    Reward 1 on reaching state 5, which is absorbing (terminated)."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(0.0, N_STATES - 1.0, shape=(1,), dtype=np.float64)
        self.action_space = gym.spaces.Discrete(2)
        self.s = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.s = int(self.np_random.integers(N_STATES - 1))
        return np.array([float(self.s)]), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        move = 1 if action == 1 else -1
        if self.np_random.random() < SLIP:
            move = -move
        self.s = int(np.clip(self.s + move, 0, N_STATES - 1))
        done = self.s == N_STATES - 1
        return np.array([float(self.s)]), float(done), done, False, {}


def _chain_samples(n: int, seed: int) -> Transitions:
    rng = np.random.default_rng(seed)
    s = rng.integers(N_STATES - 1, size=n)
    a = rng.integers(2, size=n)
    move = np.where(a == 1, 1, -1) * np.where(rng.random(n) < SLIP, -1, 1)
    s2 = np.clip(s + move, 0, N_STATES - 1)
    term = s2 == N_STATES - 1
    return Transitions(
        obs=s[:, None].astype(float), actions=a, rewards=term.astype(float), next_obs=s2[:, None].astype(float),
        terminated=term, truncated=~term, action_values=np.array([0.0, 1.0]),
    )


def _empirical_value_iteration(t: Transitions, n_iter: int) -> np.ndarray:
    """Q_N of value iteration on the empirical MDP of the samples (what FQI with
    pure-leaf trees computes: each leaf averages the targets of one (s, a))."""
    s, a, s2 = t.obs[:, 0].astype(int), t.actions, t.next_obs[:, 0].astype(int)
    q = np.zeros((N_STATES, 2))
    for _ in range(n_iter):
        v = np.where(np.arange(N_STATES) == N_STATES - 1, 0.0, q.max(axis=1))
        target = t.rewards + GAMMA * np.where(t.terminated, 0.0, v[s2])
        new = np.zeros_like(q)
        for i in range(N_STATES - 1):
            for j in range(2):
                m = (s == i) & (a == j)
                new[i, j] = target[m].mean()
        q = new
    return q[: N_STATES - 1]


def test_fqi_targets_by_hand() -> None:
    out = fqi_targets(np.array([1.0, 2.0, 0.5]), np.array([False, True, False]),
                      np.array([[3.0, 1.0], [9.0, 9.0], [-1.0, -2.0]]), 0.5)
    np.testing.assert_allclose(out, [2.5, 2.0, 0.0])


@pytest.mark.parametrize("n_iter", [1, 3, 40])
def test_fqi_equals_value_iteration_on_a_chain(n_iter: int) -> None:
    t = _chain_samples(3000, seed=1)
    agent = FQI(ChainEnv(), gamma=GAMMA, n_estimators=5, max_iter=n_iter, tol=0.0, random_state=0).fit(t)
    q = agent.q_values(np.arange(N_STATES - 1, dtype=float)[:, None])
    np.testing.assert_allclose(q, _empirical_value_iteration(t, n_iter), atol=1e-9)
    assert agent.n_iter_ == n_iter
    # the converged policy moves right everywhere
    if n_iter == 40:
        np.testing.assert_array_equal(agent.predict(np.arange(5.0)[:, None])[0], np.ones(5, dtype=int))


def test_tol_stops_early_and_warns_at_the_cap() -> None:
    t = _chain_samples(2000, seed=2)
    agent = FQI(ChainEnv(), gamma=GAMMA, n_estimators=3, max_iter=200, tol=1e-8, random_state=0).fit(t)
    assert agent.converged_ and 5 < agent.n_iter_ < 200
    with pytest.warns(ConvergenceWarning, match="did not converge in max_iter=2") as rec:
        FQI(ChainEnv(), gamma=GAMMA, n_estimators=3, max_iter=2, tol=1e-8, random_state=0).fit(t)
    assert [w.filename for w in rec if issubclass(w.category, ConvergenceWarning)] == [__file__]  # the user's line


def test_seeded_and_independent_of_n_jobs() -> None:
    env = gym.make("gym_transfer/InvertedPendulum-v0")
    from gym_transfer.transitions import collect_transitions

    t = collect_transitions(env, 600, seed=0, states="uniform")
    probe = np.random.default_rng(5).uniform(*env.unwrapped.sampling_bounds, size=(50, 2))
    q = [FQI(env, n_estimators=8, max_iter=4, tol=0.0, n_jobs=j, random_state=7).fit(t).q_values(probe) for j in (1, 2, 1)]
    np.testing.assert_array_equal(q[0], q[1])
    np.testing.assert_array_equal(q[0], q[2])
    other = FQI(env, n_estimators=8, max_iter=4, tol=0.0, random_state=8).fit(t).q_values(probe)
    assert not np.array_equal(q[0], other)


def test_fqi_balances_the_inverted_pendulum() -> None:
    from gym_transfer.agents import evaluate
    from gym_transfer.transitions import collect_transitions

    env = gym.make("gym_transfer/InvertedPendulum-v0")
    t = collect_transitions(env, 1500, seed=0, states="uniform")
    agent = FQI(env, n_estimators=10, max_iter=30, tol=0.0, random_state=0).fit(t)
    res = evaluate(agent, gym.make("gym_transfer/InvertedPendulum-v0", max_episode_steps=500), n_episodes=5, seed=0)
    # a random policy falls within ~10 steps; the learned one must hold the cap
    assert np.min(res.lengths) == 500


class _IdentityMapping:
    """Transfers the source samples unchanged (a task to itself)."""

    def transfer(self, source: Transitions, target_pool: Any = None, mode: str = "nearest",
                 env: Any = None, random_state: Any = None) -> Transitions:
        return source


def test_trfqi_on_identity_equals_fqi_on_the_subsample() -> None:
    env = ChainEnv()
    src = _chain_samples(900, seed=3)
    tr = TrFQI(env, _IdentityMapping(), src, n_transfer=400, gamma=GAMMA, n_estimators=4,
               max_iter=10, tol=0.0, random_state=11).learn()
    assert len(tr.transferred_) == 400 and len(np.unique(tr.transferred_.obs[:, 0])) > 1
    rng = np.random.default_rng(11)
    idx = np.sort(rng.choice(900, size=400, replace=False))
    rng.integers(2**31 - 1)  # the transfer's seed
    ref = FQI(env, gamma=GAMMA, n_estimators=4, max_iter=10, tol=0.0, random_state=int(rng.integers(2**31 - 1)))
    ref.fit(src[idx])
    probe = np.arange(5.0)[:, None]
    np.testing.assert_array_equal(tr.q_values(probe), ref.q_values(probe))


def test_bad_input() -> None:
    env = ChainEnv()
    with pytest.raises(ValueError, match="'gamma' parameter of FQI must be in"):
        FQI(env, gamma=1.0)
    with pytest.raises(ValueError, match="'min_samples_split' parameter of FQI"):
        FQI(env, min_samples_split=1)
    with pytest.raises(TypeError, match="'n_jobs' parameter of FQI"):
        FQI(env, n_jobs=0)
    with pytest.raises(TypeError, match="Discrete action space"):
        FQI(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="not fitted"):
        FQI(env).predict(np.zeros(1))
    with pytest.raises(ValueError, match="'transitions' parameter of FQI"):
        FQI(env).fit(Transitions(
            obs=np.zeros((3, 2)), actions=np.zeros(3, dtype=int), rewards=np.zeros(3), next_obs=np.zeros((3, 2)),
            terminated=np.zeros(3, bool), truncated=np.zeros(3, bool), action_values=np.array([0.0, 1.0])))
    with pytest.raises(TypeError, match="'mapping' parameter of TrFQI"):
        TrFQI(env, object(), _chain_samples(10, 0))
    with pytest.raises(ValueError, match="'gamma' parameter of FQI"):
        TrFQI(env, _IdentityMapping(), _chain_samples(10, 0), gamma=2.0)
