"""LSPI: exact optimum on the chain walk, input validation, save/load, predict shapes."""

from __future__ import annotations

import re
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


# ------------------------------------ the iteration itself (from mutmut's survivors)
def _capped(env, t, m, w0=None, **kw):
    """LSPI stopped after m iterations: the policy-iteration weights w_m."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return LSPI(env, OneHotBasis(8), gamma=0.9, max_iter=m, **kw).fit(t, initial_weights=w0).weights_


@pytest.mark.parametrize("tol", [0.0, 1e-6, 0.1])
def test_iterations_deltas_and_stopping_rule_follow_the_iterates(tol):
    """delta_history_[i] = ‖w_{i+1} − w_i‖ of the iterates (read off fits capped at i + 1
    iterations), and the fit stops at the first i with ‖Δw‖ ≤ tol · max(1, ‖w_i‖). On
    this chain ‖w‖ reaches ~18, so tol=0.1 stops one iteration earlier than with the
    unscaled rule (measured: 3 iterations against 4). tol=0 stops only on an exact repeat
    (the last delta is 0.0: the greedy policy no longer changes)."""
    env = gym.wrappers.TimeLimit(ChainWalk(8, (2, 5)), max_episode_steps=50)
    t = collect_transitions(env, 400, seed=0)
    agent = LSPI(env, OneHotBasis(8), gamma=0.9, tol=tol).fit(t)
    iterates = [np.zeros(16)] + [_capped(env, t, m) for m in range(1, agent.n_iter_ + 1)]
    deltas = [float(np.linalg.norm(b - a)) for a, b in zip(iterates[:-1], iterates[1:], strict=True)]
    np.testing.assert_allclose(agent.delta_history_, deltas, rtol=1e-12, atol=1e-12)
    stops = [d <= tol * max(1.0, float(np.linalg.norm(w))) for d, w in zip(deltas, iterates[:-1], strict=True)]
    assert agent.converged_ and stops[-1] and not any(stops[:-1])
    assert agent.n_iter_ == (4 if tol < 0.01 else 3)
    np.testing.assert_array_equal(agent.weights_, iterates[-1])
    # initial_weights: one iteration from w_1 is the second iteration from zero
    np.testing.assert_allclose(_capped(env, t, 1, w0=iterates[1]), iterates[2], rtol=1e-12, atol=1e-12)


def test_iterations_are_logged_to_an_sb3_logger_and_the_warning_says_why():
    class Recorder:
        def __init__(self):
            self.calls = []

        def record(self, key, value):
            self.calls.append((key, value))

        def dump(self, step=0):
            self.calls.append(("dump", step))

    env = gym.wrappers.TimeLimit(ChainWalk(8, (2, 5)), max_episode_steps=50)
    t = collect_transitions(env, 400, seed=0)
    log = Recorder()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        agent = LSPI(env, OneHotBasis(8), gamma=0.9, max_iter=2).set_logger(log).fit(t)
    expected = []
    for i, d in enumerate(agent.delta_history_, start=1):
        expected += [("lspi/delta_w", d), ("lspi/iteration", i), ("dump", i)]
    assert log.calls == expected and len(expected) == 6
    assert [str(w.message) for w in rec] == [
        f"LSPI did not converge in max_iter=2 iterations (last ‖Δw‖ = {agent.delta_history_[-1]:.3g}); the policy "
        "may be cycling. Increase max_iter or tol, or use more samples."]
    assert rec[0].filename == __file__


def test_initial_weights_errors():
    env = _chain()
    t = collect_transitions(env, 50, seed=0)
    msg = "The 'initial_weights' parameter of LSPI must be finite, of shape (8,). Got 'shape (7,)' instead."
    with pytest.raises(ValueError, match=re.escape(msg)):
        LSPI(env, OneHotBasis(4)).fit(t, initial_weights=np.zeros(7))
    with pytest.raises(ValueError, match=re.escape(msg.replace("(7,)'", "(8,)'"))):
        LSPI(env, OneHotBasis(4)).fit(t, initial_weights=np.r_[np.zeros(7), np.inf])
    w0 = np.arange(8.0).reshape(4, 2)  # any shape with 8 entries is taken flat
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = LSPI(env, OneHotBasis(4), max_iter=1).fit(t, initial_weights=w0)
        b = LSPI(env, OneHotBasis(4), max_iter=1).fit(t, initial_weights=w0.ravel())
    np.testing.assert_array_equal(a.weights_, b.weights_)
    assert a.delta_history_ == [pytest.approx(float(np.linalg.norm(a.weights_ - w0.ravel())), rel=1e-12)]


# ------------------------------------ session 5, from mutmut's survivors of agents/lspi
def test_learn_samples_by_the_scheme_sampling_names(monkeypatch):
    """sampling="auto" is "uniform" for an env with sampling bounds and "episodes" without;
    the named schemes are used as given. Uniform samples are single steps (each one cut or
    terminated); episode samples chain, each next_obs the following obs."""
    mc = gym.make("gym_transfer/MountainCar-v0")
    chain = _chain()

    def learned(env, sampling, basis=None):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return LSPI(env, basis, n_samples=60, max_iter=1, sampling=sampling, random_state=0).learn().samples_

    def chained(t):
        cont = ~t.dones[:-1]
        return bool(cont.any()) and np.array_equal(t.next_obs[:-1][cont], t.obs[1:][cont])

    for env, sampling, basis, uniform in [(mc, "auto", None, True), (mc, "episodes", None, False),
                                          (chain, "auto", OneHotBasis(4), False),
                                          (mc, "uniform", None, True)]:
        t = learned(env, sampling, basis)
        assert len(t) == 60
        if uniform:
            np.testing.assert_array_equal(t.truncated, ~t.terminated)
            assert not chained(t)
        else:
            assert chained(t) and not t.truncated[:49].any()


@pytest.mark.parametrize("verbose", [0, 1, 2])
def test_learn_draws_a_wide_seed_and_shows_the_sampling_bar_when_verbose(monkeypatch, verbose):
    import gym_transfer.agents.lspi as module

    calls = []

    class Stop(Exception):
        pass

    def spy(env, n, **kwargs):
        calls.append(kwargs)
        raise Stop

    monkeypatch.setattr(module, "collect_transitions", spy)
    env = gym.make("gym_transfer/MountainCar-v0")
    for k in range(40 if verbose == 0 else 1):
        with pytest.raises(Stop):
            LSPI(env, n_samples=10, random_state=k, verbose=verbose).learn()
    assert [c["progress"] for c in calls] == [verbose > 0] * len(calls)
    assert calls[0]["states"] == "uniform"
    # each seed is drawn from the agent's generator over a wide range: 40 agents, 40 seeds
    assert len({c["seed"] for c in calls}) == len(calls)


def test_an_unfitted_agent_refuses_to_act_naming_itself():
    agent = LSPI(_chain(), OneHotBasis(4))
    msg = "^" + re.escape("This LSPI instance is not fitted yet. Call 'fit' or 'learn' first.") + "$"
    for act in (agent.q_values, agent.predict):
        with pytest.raises(NotFittedError, match=msg):
            act(np.array([0.0]))


def test_check_basis_refusals_are_exact():
    from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

    env = _chain()

    class PhiOnly:  # half a basis: phi without n_features
        def phi(self, obs):
            return np.ones((len(obs), 1))

    class WrongWidth(PhiOnly):
        n_features = 3  # phi gives one column

    for bad, name in ((3, "int"), (PhiOnly(), "PhiOnly")):
        with pytest.raises(ParameterTypeError, match="^" + re.escape(
                f"The 'basis' parameter of LSPI must be a basis with phi() and n_features. Got '{name}' instead.")
                + "$"):
            LSPI(env, bad)
    with pytest.raises(ParameterValueError, match="^" + re.escape(
            "The 'basis' parameter of LSPI must be a basis whose phi maps (n, 1) to (n, n_features). "
            "Got 'phi shape (1, 1)' instead.") + "$"):
        LSPI(env, WrongWidth())
    with pytest.raises(ParameterValueError, match="^" + re.escape(
            "The 'basis' parameter of LSPI must be a basis for the env's 1-dimensional observations. "
            "Got 'PolynomialBasis(obs_dim=3, degree=2, interaction=True, include_constant=True) (obs_dim=3)' "
            "instead.") + "$"):
        LSPI(env, PolynomialBasis(3))
