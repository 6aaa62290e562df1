"""LSPI's constructor, basis checks, sampling, progress, logs and the fit itself against an
independently written LSPI (from mutmut's survivors of agents/lspi, session 5)."""

from __future__ import annotations

import logging
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the envs)
import gym_transfer.agents.lspi as lspi_module
from gym_transfer import Transitions, collect_transitions
from gym_transfer.agents import (
    LSPI,
    ConvergenceWarning,
    OneHotBasis,
    PolynomialBasis,
)
from gym_transfer.agents.basis import default_basis
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

from ._chain import ChainWalk


def _chain(n=4, rewards=(1, 2)):
    return gym.wrappers.TimeLimit(ChainWalk(n, rewards), max_episode_steps=50)


def _exact(exc, msg):
    return pytest.raises(exc, match="^" + re.escape(msg) + "$")


# ------------------------------------------------------------------ constructor
def test_constructor_defaults_and_the_unfitted_state():
    env = gym.make("PoleSwingUp-v0")
    agent = LSPI(env)
    assert (agent.gamma, agent.tol, agent.max_iter, agent.n_samples, agent.sampling, agent.ridge, agent.verbose) == (
        0.95, 1e-6, 50, 20_000, "auto", 1e-6, 0)
    assert agent.random_state is None and agent.env is env
    assert agent.weights_ is None and agent.samples_ is None
    assert agent.n_iter_ == 0 and agent.converged_ is False and agent.delta_history_ == []
    # the default basis is default_basis(env); a given one is kept as is
    assert agent.basis.get_state()[0] == default_basis(env).get_state()[0]
    basis = PolynomialBasis(4, degree=1)
    gen = np.random.default_rng(5)
    given = LSPI(env, basis, random_state=gen, verbose=2)
    assert given.basis is basis and given.random_state is gen and given.verbose == 2
    assert given.obs_dim == 4 and given.n_actions == 2


CONSTRUCTOR_ERRORS = [
    (dict(gamma=1.0), ParameterValueError, "The 'gamma' parameter of LSPI must be in [0.0, 1.0). Got 1.0 instead."),
    (dict(gamma="a"), ParameterTypeError, "The 'gamma' parameter of LSPI must be a real number. Got 'a' instead."),
    (dict(tol=-1.0), ParameterValueError, "The 'tol' parameter of LSPI must be in [0.0, inf]. Got -1.0 instead."),
    (dict(max_iter=0), ParameterValueError, "The 'max_iter' parameter of LSPI must be an int >= 1. Got 0 instead."),
    (dict(n_samples=0), ParameterValueError, "The 'n_samples' parameter of LSPI must be an int >= 1. Got 0 instead."),
    (dict(ridge=-1.0), ParameterValueError, "The 'ridge' parameter of LSPI must be in [0.0, inf]. Got -1.0 instead."),
    (dict(random_state="x"), ParameterTypeError,
     "The 'random_state' parameter of LSPI must be None, a non-negative int or a numpy Generator. Got 'x' instead."),
    (dict(sampling="grid"), ParameterValueError,
     "The 'sampling' parameter of LSPI must be one of 'auto', 'uniform', 'episodes'. Got 'grid' instead."),
]


@pytest.mark.parametrize(("kwargs", "exc", "msg"), CONSTRUCTOR_ERRORS, ids=[next(iter(c[0])) for c in CONSTRUCTOR_ERRORS])
def test_each_constructor_parameter_is_refused_exactly(kwargs, exc, msg):
    with _exact(exc, msg):
        LSPI(_chain(), OneHotBasis(4), **kwargs)


def test_boundaries_accepted():
    agent = LSPI(_chain(), OneHotBasis(4), gamma=0.0, tol=0.0, ridge=0.0, max_iter=1, n_samples=1)
    assert (agent.gamma, agent.tol, agent.ridge, agent.max_iter, agent.n_samples) == (0.0, 0.0, 0.0, 1, 1)


class _Duck:
    """A basis without obs_dim (only phi and n_features), one-hot on 4 chain states."""

    n_features = 4

    def __init__(self, width=4):
        self.width = width

    def phi(self, x):
        x = np.asarray(x, dtype=float)
        return np.eye(4)[np.clip(x[:, 0].astype(int), 0, 3)][:, : self.width] if self.width <= 4 else np.zeros(
            (len(x), self.width))


def test_a_basis_without_obs_dim_is_checked_by_its_phi_alone():
    """check_basis reads obs_dim only where the basis has one: a duck-typed basis is
    checked by the shape of phi, accepted when right, and fits as the one-hot basis."""
    env = _chain()
    with _exact(ParameterValueError, "The 'basis' parameter of LSPI must be a basis whose phi maps (n, 1) to "
                                     "(n, n_features). Got 'phi shape (1, 5)' instead."):
        LSPI(env, _Duck(width=5))
    t = collect_transitions(env, 300, seed=0)
    duck = LSPI(env, _Duck(), gamma=0.9).fit(t)
    onehot = LSPI(env, OneHotBasis(4), gamma=0.9).fit(t)
    np.testing.assert_allclose(duck.weights_, onehot.weights_, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ learn: what it samples
@pytest.mark.parametrize(("env_id", "sampling", "scheme", "verbose"), [
    ("PoleSwingUp-v0", "auto", "uniform", 0),  # the env has sampling bounds
    (None, "auto", "episodes", 1),  # the chain has none
    ("PoleSwingUp-v0", "episodes", "episodes", 1),
    ("PoleSwingUp-v0", "uniform", "uniform", 0),
])
def test_learn_collects_with_the_seed_scheme_and_progress(monkeypatch, env_id, sampling, scheme, verbose):
    """learn = collect_transitions(env, n_samples, seed=<one draw below 2**31 - 1 from the
    random_state's Generator>, states=<scheme>, progress=verbose > 0), then fit on exactly
    those samples (pins the seeding: results stay reproducible across versions)."""
    env = gym.make(env_id) if env_id else _chain()
    basis = None if env_id else OneHotBasis(4)
    calls = []

    def recording(*args, **kwargs):
        calls.append((args, kwargs))
        return collect_transitions(*args, **kwargs)

    monkeypatch.setattr(lspi_module, "collect_transitions", recording)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        agent = LSPI(env, basis, n_samples=60, sampling=sampling, random_state=7, max_iter=2, verbose=verbose).learn()
    seed = int(np.random.default_rng(7).integers(2**31 - 1))
    assert calls == [((env, 60), dict(seed=seed, states=scheme, progress=verbose > 0))]
    again = collect_transitions(env, 60, seed=seed, states=scheme)
    np.testing.assert_array_equal(agent.samples_.obs, again.obs)
    np.testing.assert_array_equal(agent.samples_.next_obs, again.next_obs)


# ------------------------------------------------------------------ the fit against a reference
def _reference_lspi(t, n_states, gamma, ridge, n_iter, w0=None):
    """LSPI written out: one-hot φ(s, a) of length n_states·2 (block a = action a), the
    greedy next action of the previous weights (ties to action 0), absorbing rows
    (terminated) without the successor term, A = Σ φ (φ − γ φ′)ᵀ + n·ridge·I, b = Σ φ r."""
    n, k, n_a = len(t), n_states, 2
    s = t.obs[:, 0].astype(int)
    s2 = t.next_obs[:, 0].astype(int)
    w = np.zeros(k * n_a) if w0 is None else w0.copy()
    ws = []
    for _ in range(n_iter):
        q_next = np.stack([w[a * k + s2] for a in range(n_a)], axis=1)
        pi = np.argmax(q_next, axis=1)
        A = n * ridge * np.eye(k * n_a)
        b = np.zeros(k * n_a)
        for i in range(n):
            f = np.zeros(k * n_a)
            f[t.actions[i] * k + s[i]] = 1.0
            f2 = np.zeros(k * n_a)
            if not t.terminated[i]:
                f2[pi[i] * k + s2[i]] = 1.0
            A += np.outer(f, f - gamma * f2)
            b += f * t.rewards[i]
        w = np.linalg.solve(A, b)
        ws.append(w)
    return ws


def _with_terminations(t, terminal_state):
    term = t.next_obs[:, 0] == terminal_state
    return Transitions(obs=t.obs, actions=t.actions, rewards=t.rewards * 0.5 + 0.25 * term, next_obs=t.next_obs,
                       terminated=term, truncated=np.zeros(len(t), bool), action_values=t.action_values)


def test_fit_equals_an_independently_written_lspi_with_terminations_and_ridge():
    env = _chain(6, (1, 4))
    t = _with_terminations(collect_transitions(env, 500, seed=3), terminal_state=5)
    assert 10 < t.terminated.sum() < 490
    gamma, ridge = 0.8, 0.05
    ref = _reference_lspi(t, 6, gamma, ridge, n_iter=6)
    for m in (1, 2, 3):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            capped = LSPI(env, OneHotBasis(6), gamma=gamma, ridge=ridge, max_iter=m).fit(t)
        np.testing.assert_allclose(capped.weights_, ref[m - 1], rtol=1e-10, atol=1e-12)
        assert capped.converged_ is False and capped.n_iter_ == m
    agent = LSPI(env, OneHotBasis(6), gamma=gamma, ridge=ridge).fit(t)
    assert agent.converged_ is True and agent.n_iter_ <= 6
    np.testing.assert_allclose(agent.weights_, ref[agent.n_iter_ - 1], rtol=1e-10, atol=1e-12)
    # the samples kept are the ones fitted
    for field in ("obs", "actions", "rewards", "next_obs", "terminated", "truncated"):
        np.testing.assert_array_equal(getattr(agent.samples_, field), getattr(t, field))
    # a second fit starts afresh: same result, history not appended to
    history = list(agent.delta_history_)
    agent.fit(t)
    assert agent.delta_history_ == history


def test_the_stopping_scale_is_at_least_one():
    """‖Δw‖ ≤ tol · max(1, ‖w_old‖): with small rewards ‖w‖ < 1, so the threshold is tol
    itself. tol = 0.7 ‖w_1‖ stops after the first iteration under a scale of 2 (or
    anything ≥ 1/0.7), not under the rule."""
    env = _chain(8, (2, 5))
    t0 = collect_transitions(env, 400, seed=0)
    t = Transitions(obs=t0.obs, actions=t0.actions, rewards=t0.rewards * 0.01, next_obs=t0.next_obs,
                    terminated=t0.terminated, truncated=t0.truncated, action_values=t0.action_values)
    ref = _reference_lspi(t, 8, 0.9, 1e-6, n_iter=8)
    iterates = [np.zeros(16), *ref]
    assert max(np.linalg.norm(w) for w in iterates) < 1
    deltas = [float(np.linalg.norm(b - a)) for a, b in zip(iterates[:-1], iterates[1:], strict=True)]
    tol = 0.7 * deltas[0]
    expected = next(i + 1 for i, d in enumerate(deltas) if d <= tol)
    assert expected >= 2
    agent = LSPI(env, OneHotBasis(8), gamma=0.9, tol=tol).fit(t)
    assert agent.n_iter_ == expected and agent.converged_


# ------------------------------------------------------------------ progress, logs, warning
class _Bar:
    made: list = []

    def __init__(self, **kwargs):
        self.kwargs, self.updates, self.closed = kwargs, [], False
        _Bar.made.append(self)

    def update(self, n):
        self.updates.append(n)

    def close(self):
        self.closed = True


@pytest.mark.parametrize("verbose", [0, 1, 2])
def test_fit_progress_bar(monkeypatch, verbose):
    monkeypatch.setattr(lspi_module, "tqdm", _Bar)
    _Bar.made = []
    env = _chain(8, (2, 5))
    t = collect_transitions(env, 400, seed=0)
    agent = LSPI(env, OneHotBasis(8), gamma=0.9, verbose=verbose, max_iter=9).fit(t)
    (bar,) = _Bar.made
    assert bar.kwargs == dict(total=9, desc="LSPI", disable=verbose <= 0, leave=False)
    assert bar.updates == [1] * agent.n_iter_ and agent.n_iter_ == 4 and bar.closed


def test_debug_and_info_log_lines_exactly(caplog):
    env = _chain(8, (2, 5))
    t = collect_transitions(env, 400, seed=0)
    tol = 0.1
    with caplog.at_level(logging.DEBUG, logger="gym_transfer.agents.lspi"):
        agent = LSPI(env, OneHotBasis(8), gamma=0.9, tol=tol).fit(t)
    iterates = [np.zeros(16), *_reference_lspi(t, 8, 0.9, 1e-6, n_iter=agent.n_iter_)]
    expected = [f"LSPI iteration {i}: ‖Δw‖ = {d:.4g} (stops at {tol * max(1.0, float(np.linalg.norm(w))):.4g})"
                for i, (d, w) in enumerate(zip(agent.delta_history_, iterates[:-1], strict=True), start=1)]
    expected.append(f"LSPI converged after {agent.n_iter_} iterations (last ‖Δw‖ = {agent.delta_history_[-1]:.4g}) "
                    "on 400 samples")
    assert [r.getMessage() for r in caplog.records] == expected
    assert [r.levelno for r in caplog.records] == [logging.DEBUG] * agent.n_iter_ + [logging.INFO]
    assert agent.n_iter_ == 3 and float(np.linalg.norm(iterates[1])) > 1  # the threshold is scaled
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="gym_transfer.agents.lspi"), warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        capped = LSPI(env, OneHotBasis(8), gamma=0.9, max_iter=3).fit(t)
    assert [r.getMessage() for r in caplog.records] == [
        f"LSPI stopped at max_iter after 3 iterations (last ‖Δw‖ = {capped.delta_history_[-1]:.4g}) on 400 samples"]
    # the warning quotes the last of three different deltas
    assert len(set(capped.delta_history_)) == 3
    assert [(type(w.message), str(w.message)) for w in rec] == [(ConvergenceWarning, (
        f"LSPI did not converge in max_iter=3 iterations (last ‖Δw‖ = {capped.delta_history_[-1]:.3g}); the policy "
        "may be cycling. Increase max_iter or tol, or use more samples."))]
    assert capped.converged_ is False
