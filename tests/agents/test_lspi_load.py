"""LSPI.save / LSPI.load: each refusal's whole message, and what a round trip keeps
(issue 15, session 5: from mutmut's survivors of agents/lspi).

test_strict_loaders.py checks that a tampered file is refused naming its path; a check that
raised another error, or the right one with another reason, passed it. Here each check of
``load`` meets the one tampering it exists for, and the reason it gives is matched whole.
"""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from test_strict_loaders import _tamper

from gym_transfer import collect_transitions
from gym_transfer.agents import LSPI, NotFittedError, OneHotBasis

from ._chain import ChainWalk


def _chain(n=4, rewards=(1, 2), steps=50):
    return gym.wrappers.TimeLimit(ChainWalk(n, rewards), max_episode_steps=steps)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    env = _chain()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # max_iter=3: not converged
        agent = LSPI(env, OneHotBasis(4), gamma=0.9, tol=1e-4, max_iter=3, n_samples=300, sampling="episodes",
                     ridge=1e-5).fit(collect_transitions(env, 200, seed=0))
    return agent, agent.save(tmp_path_factory.mktemp("lspi") / "lspi.npz")


def _meta_set(key, value):
    def f(m):
        m[key] = value
        return m
    return f


@pytest.mark.parametrize(("change", "reason"), [
    (dict(meta=_meta_set("obs_dim", 0)), "The 'obs_dim' parameter of LSPI.load must be an int >= 1. Got 0 instead."),
    (dict(arrays={"action_values": lambda a: a.reshape(1, -1)}),
     "array 'action_values' has shape (1, 2), expected (n,)"),
    (dict(arrays={"action_values": lambda a: a[:0]}), "it has no actions or no features"),
    (dict(meta=_meta_set("gamma", 1.0)), "The 'gamma' parameter of LSPI.load must be in [0.0, 1.0). Got 1.0 instead."),
    (dict(meta=_meta_set("tol", -1.0)), "The 'tol' parameter of LSPI.load must be in [0.0, inf]. Got -1.0 instead."),
    (dict(meta=_meta_set("max_iter", 0)), "The 'max_iter' parameter of LSPI.load must be an int >= 1. Got 0 instead."),
    (dict(meta=_meta_set("n_samples", 0)),
     "The 'n_samples' parameter of LSPI.load must be an int >= 1. Got 0 instead."),
    (dict(meta=_meta_set("sampling", "grid")),
     "The 'sampling' parameter of LSPI.load must be one of 'auto', 'uniform', 'episodes'. Got 'grid' instead."),
    (dict(meta=_meta_set("ridge", -1.0)),
     "The 'ridge' parameter of LSPI.load must be in [0.0, inf]. Got -1.0 instead."),
    (dict(meta=_meta_set("n_iter", -1)), "The 'n_iter' parameter of LSPI.load must be an int >= 0. Got -1 instead."),
    (dict(arrays={"weights": lambda w: w[:-1]}), "array 'weights' has shape (7,), expected (8,)"),
], ids=["obs_dim", "2-D action values", "no actions", "gamma 1", "tol", "max_iter", "n_samples", "sampling", "ridge",
        "n_iter", "short weights"])
def test_each_check_of_load_gives_its_reason(saved, tmp_path, change, reason):
    _, path = saved
    bad = _tamper(path, tmp_path / "bad.npz", **change)
    with pytest.raises(ValueError, match="^" + re.escape(f"{str(bad)!r} is not a valid gym_transfer.LSPI file: "
                                                         f"{reason}") + "$"):
        LSPI.load(bad)


def test_a_round_trip_keeps_the_settings_and_the_fit_report(saved):
    agent, path = saved
    back = LSPI.load(path, env=_chain())
    for name in ("gamma", "tol", "max_iter", "n_samples", "sampling", "ridge", "n_iter_", "converged_",
                 "delta_history_"):
        assert getattr(back, name) == getattr(agent, name), name
    assert (back.gamma, back.tol, back.max_iter, back.sampling, back.ridge) == (0.9, 1e-4, 3, "episodes", 1e-5)
    assert len(back.delta_history_) == 3 and back.converged_ is False
    assert back.random_state is None and back.samples_ is None and back.verbose == 0  # nothing of the fit's run
    np.testing.assert_array_equal(back.weights_, agent.weights_)


def test_files_of_one_action_or_one_feature_load(saved, tmp_path):
    agent, path = saved
    k = agent.basis.n_features
    one_action = _tamper(path, tmp_path / "one_action.npz", arrays={"action_values": lambda a: a[:1],
                                                                      "weights": lambda w: w[:k]})
    back = LSPI.load(one_action)
    assert back.n_actions == 1 and back.predict(np.array([2.0]))[0] == 0
    env = _chain(n=1, rewards=(), steps=5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tiny = LSPI(env, OneHotBasis(1), max_iter=2).fit(collect_transitions(env, 10, seed=0))
    back = LSPI.load(tiny.save(tmp_path / "one_feature.npz"))
    assert back.basis.n_features == 1
    np.testing.assert_array_equal(back.weights_, tiny.weights_)


def test_save_refuses_an_unfitted_agent_and_a_foreign_basis_exactly(tmp_path):
    env = _chain()
    with pytest.raises(NotFittedError, match="^" + re.escape(
            "This LSPI instance is not fitted yet. Call 'fit' or 'learn' first.") + "$"):
        LSPI(env, OneHotBasis(4)).save(tmp_path / "x.npz")

    class TableBasis:  # a basis of the user's own: usable, not saveable
        n_features = 4
        obs_dim = 1

        def phi(self, obs):
            return OneHotBasis(4).phi(obs)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        agent = LSPI(env, TableBasis(), max_iter=2).fit(collect_transitions(env, 50, seed=0))
    with pytest.raises(TypeError, match="^" + re.escape(
            "Only the package's bases can be saved; got TableBasis.") + "$"):
        agent.save(tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


def test_the_file_names_the_class_that_wrote_it(saved):
    from gym_transfer.cli import _saved_class

    _, path = saved
    assert _saved_class(str(path)) == "LSPI"


def test_older_or_edge_files_load(saved, tmp_path):
    _, path = saved
    # a file without delta_history (written before it was saved) loads with an empty one
    old = _tamper(path, tmp_path / "old.npz", meta=lambda m: {k: v for k, v in m.items() if k != "delta_history"})
    assert LSPI.load(old).delta_history_ == []
    # n_iter 0 (initial weights saved as they were) and each sampling scheme are valid
    zero = _tamper(path, tmp_path / "zero.npz", meta=_meta_set("n_iter", 0))
    assert LSPI.load(zero).n_iter_ == 0
    assert LSPI.load(_tamper(path, tmp_path / "conv.npz", meta=_meta_set("converged", True))).converged_ is True
    for scheme in ("auto", "uniform", "episodes"):
        assert LSPI.load(_tamper(path, tmp_path / f"{scheme}.npz", meta=_meta_set("sampling", scheme))).sampling == scheme


def test_load_checks_the_env_exactly_and_keeps_it_for_learn(saved, capsys):
    _, path = saved
    with pytest.raises(TypeError, match="^" + re.escape(
            "LSPI needs a Discrete action space (it picks among a finite set of actions). "
            "Got Box(-2.0, 2.0, (1,), float32) instead; discretise a Box action space first.") + "$"):
        LSPI.load(path, env=gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="^" + re.escape(
            "The 'env' parameter of LSPI.load must be like the saved one (obs_dim=1, action_values=[0.0, 1.0]). "
            "Got 'obs_dim=4, action_values=[0.0, 1.0]' instead.") + "$"):
        LSPI.load(path, env=gym.make("CartPole-v1"))
    env = _chain()
    back = LSPI.load(path, env=env)
    assert back.env is env
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        back.learn()  # its env samples n_samples=300 transitions
    assert len(back.samples_) == 300
    assert capsys.readouterr().err == ""  # a loaded agent is quiet (verbose 0)
    with pytest.raises(RuntimeError, match="^" + re.escape(
            "This LSPI was loaded without an env; pass env= to LSPI.load to learn.") + "$"):
        LSPI.load(path).learn()
