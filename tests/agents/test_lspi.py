"""LSPI: exact optimum on the chain walk, input validation, save/load, predict shapes."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer import collect_transitions
from gym_transfer.agents import (
    LSPI,
    ConvergenceWarning,
    NotFittedError,
    OneHotBasis,
    PolynomialBasis,
)

from ._chain import ChainWalk, chain_model, value_iteration


def _chain(n=4, rewards=(1, 2), steps=50):
    return gym.wrappers.TimeLimit(ChainWalk(n, rewards), max_episode_steps=steps)


@pytest.mark.parametrize(("n", "rewards"), [(4, (1, 2)), (20, (0, 19))])
def test_chain_walk_converges_to_the_value_iteration_optimum(n, rewards):
    env = _chain(n, rewards)
    gamma = 0.9
    P, R = chain_model(env.unwrapped)
    q_star = value_iteration(P, R, gamma)
    assert np.min(np.abs(q_star[:, 0] - q_star[:, 1])) > 0.1  # a unique optimum, clear margins
    agent = LSPI(env, basis=OneHotBasis(n), gamma=gamma, n_samples=300 * n, sampling="episodes", random_state=0)
    agent.learn()
    assert agent.converged_ and 1 < agent.n_iter_ < agent.max_iter
    states = np.arange(n, dtype=float)[:, None]
    greedy, _ = agent.predict(states)
    np.testing.assert_array_equal(greedy, q_star.argmax(axis=1))
    # Q estimated from finite samples is close to Q*, not equal.
    np.testing.assert_allclose(agent.q_values(states), q_star, rtol=0.15)


def test_chain_walk_exact_q_star_from_an_exact_sample_set():
    # Samples whose empirical model is P exactly: LSPI (tabular, no ridge) reaches Q* itself.
    env = _chain(4)
    P, R = chain_model(env.unwrapped)
    gamma = 0.9
    obs, act, nxt = [], [], []
    for s in range(4):
        for a in range(2):
            for s2, p in enumerate(P[s, a]):
                c = int(round(p * 10))
                obs += [s] * c
                act += [a] * c
                nxt += [s2] * c
    r = np.isin(nxt, (1, 2)).astype(float)
    from gym_transfer import Transitions

    t = Transitions(
        obs=np.array(obs, float)[:, None], actions=act, rewards=r, next_obs=np.array(nxt, float)[:, None],
        terminated=np.zeros(len(obs), bool), truncated=np.zeros(len(obs), bool), action_values=[0.0, 1.0],
    )
    agent = LSPI(env, basis=OneHotBasis(4), gamma=gamma, ridge=0.0).fit(t)
    np.testing.assert_allclose(agent.q_values(np.arange(4.0)[:, None]), value_iteration(P, R, gamma), atol=1e-9)
    np.testing.assert_array_equal(agent.predict(np.arange(4.0)[:, None])[0], [1, 1, 0, 0])  # RRLL


def test_predict_shapes_and_dtypes():
    env = _chain()
    agent = LSPI(env, basis=OneHotBasis(4), n_samples=400, sampling="episodes", random_state=0).learn()
    a, state = agent.predict(np.array([1.0]))
    assert a.shape == () and a.dtype == np.int64 and state is None
    assert agent.predict(np.zeros((5, 1)))[0].shape == (5,)
    assert agent.q_values(np.array([1.0])).shape == (2,)
    with pytest.raises(ValueError, match="'obs' parameter of LSPI.q_values must be of shape"):
        agent.predict(np.zeros((5, 2)))


def test_same_seed_same_policy_and_unfitted_error():
    env = _chain()
    w = [LSPI(env, OneHotBasis(4), n_samples=300, sampling="episodes", random_state=3).learn().weights_ for _ in range(2)]
    np.testing.assert_array_equal(w[0], w[1])
    with pytest.raises(NotFittedError, match="not fitted yet"):
        LSPI(env, OneHotBasis(4)).predict(np.array([0.0]))


def test_convergence_warning_once_when_capped():
    env = _chain()
    t = collect_transitions(env, 200, seed=0)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        agent = LSPI(env, OneHotBasis(4), max_iter=1).fit(t)
    assert [type(w.message) for w in rec] == [ConvergenceWarning]
    assert not agent.converged_ and agent.n_iter_ == 1


def test_validation_errors():
    env = _chain()
    with pytest.raises(ValueError, match=r"The 'gamma' parameter of LSPI must be in \[0.0, 1.0\)\. Got 1.5"):
        LSPI(env, OneHotBasis(4), gamma=1.5)
    with pytest.raises(ValueError, match="'gamma' parameter of LSPI must be in"):
        LSPI(env, OneHotBasis(4), gamma=-0.1)
    with pytest.raises(ValueError, match="'basis' parameter of LSPI must be a basis for the env's 1-dimensional"):
        LSPI(env, PolynomialBasis(3))
    with pytest.raises(TypeError, match="LSPI needs a Discrete action space"):
        LSPI(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="'sampling' parameter of LSPI must be one of"):
        LSPI(env, OneHotBasis(4), sampling="grid")
    other = collect_transitions(gym.make("CartPole-v1"), 10, seed=0)
    with pytest.raises(ValueError, match="'transitions' parameter of LSPI must be from the agent's env"):
        LSPI(env, OneHotBasis(4)).fit(other)


def test_save_load_round_trip(tmp_path):
    env = _chain()
    agent = LSPI(env, OneHotBasis(4), n_samples=400, sampling="episodes", random_state=0).learn()
    path = agent.save(tmp_path / "agent")
    assert path.suffix == ".npz"
    again = LSPI.load(path)
    x = np.arange(4.0)[:, None]
    np.testing.assert_array_equal(again.q_values(x), agent.q_values(x))
    assert again.n_iter_ == agent.n_iter_ and again.gamma == agent.gamma
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a valid gym_transfer.LSPI file"):
        LSPI.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="'env' parameter of LSPI.load must be like the saved one"):
        LSPI.load(path, env=gym.make("CartPole-v1"))
