"""SarsaLambda.save / load (issue 15, from the mutation survivors): a non-default agent
comes back whole (every hyperparameter, the tile coder, the counters) and keeps working;
each tampered field is refused with the file's path and the exact reason; a wrong env is
refused with what the file holds and what came."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer._io import FileFormatError
from gym_transfer.agents import SarsaLambda
from gym_transfer.cli import _saved_class
from gym_transfer.exceptions import ParameterValueError

from .test_sarsa_contract import BoxEnv

MC = "gym_transfer/MountainCar-v0"
HYPER = dict(n_tilings=4, tiles_per_dim=[5, 6], alpha=0.3, lambda_=0.6, gamma=0.97, epsilon=0.1, step_cost=0.5,
             q_init=0.25, tile_bounds=([-1.0, -0.06], [0.4, 0.06]), offsets="random")


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    agent = SarsaLambda(gym.make(MC), random_state=3, **HYPER).learn(total_episodes=3, total_timesteps=5000)
    return agent, agent.save(tmp_path_factory.mktemp("sarsa") / "agent")


def _same(a: SarsaLambda, b: SarsaLambda) -> None:
    for name in ("alpha", "lambda_", "gamma", "epsilon", "step_cost", "q_init", "n_episodes_", "n_timesteps_"):
        assert getattr(b, name) == getattr(a, name), name
    assert b.episode_lengths_ == a.episode_lengths_ and all(type(n) is int for n in b.episode_lengths_)
    assert (b.tiles.n_tilings, b.tiles.offsets) == (a.tiles.n_tilings, a.tiles.offsets)
    for name in ("tiles_per_dim", "offsets_", "low", "high"):
        np.testing.assert_array_equal(getattr(b.tiles, name), getattr(a.tiles, name), err_msg=name)
    np.testing.assert_array_equal(b.weights_, a.weights_)
    x = np.random.default_rng(0).uniform([-1.3, -0.08], [0.7, 0.08], size=(200, 2))  # beyond the tiled box too
    np.testing.assert_array_equal(b.q_values(x), a.q_values(x))


def test_non_default_agent_round_trips_whole(saved, tmp_path):
    agent, path = saved
    assert _saved_class(str(path)) == "SarsaLambda"  # what `gym-transfer evaluate` dispatches on
    assert agent.tiles.offsets == "random" and agent.n_episodes_ >= 2
    again = SarsaLambda.load(path, gym.make(MC))
    _same(agent, again)
    assert (again.verbose, again.random_state) == (0, None)  # not saved: the defaults
    # the loaded agent saves again to the same content, and learns on
    twice = SarsaLambda.load(again.save(tmp_path / "again"), gym.make(MC))
    _same(agent, twice)
    twice.learn(total_timesteps=20)
    assert twice.n_timesteps_ == agent.n_timesteps_ + 20


def test_agent_with_given_weights_and_no_episodes_round_trips(tmp_path):
    """``weights_`` is public: an agent given Q-weights (never trained) saves and loads,
    with no episodes and zero counters."""
    agent = SarsaLambda(gym.make(MC), random_state=0, n_tilings=2)
    agent.weights_ = np.random.default_rng(0).normal(size=(3, agent.tiles.n_features))
    again = SarsaLambda.load(agent.save(tmp_path / "given"), gym.make(MC))
    _same(agent, again)
    assert again.episode_lengths_ == [] and again.n_episodes_ == 0 and again.n_timesteps_ == 0


def _tamper(src, dst, meta=None, arrays=None, drop=()):
    with np.load(src, allow_pickle=False) as d:
        content = {k: d[k] for k in d.files if k not in drop}
    m = json.loads(str(content.pop("__meta__")))
    m.update(meta or {})
    for k, f in (arrays or {}).items():
        content[k] = f(content[k].copy())
    np.savez(dst, __meta__=np.array(json.dumps(m)), **content)
    return dst


TAMPERED = {
    "2-D tile_low": (dict(arrays={"tile_low": lambda a: a[None, :]}), "array 'tile_low' has shape (1, 2), expected (2,)"),
    "2-D tile_high": (dict(arrays={"tile_high": lambda a: a[None, :]}),
                      "array 'tile_high' has shape (1, 2), expected (2,)"),
    "few offsets": (dict(arrays={"tile_offsets": lambda a: a[:2]}),
                    "array 'tile_offsets' has shape (2, 2), expected (4, 2)"),
    "narrow weights": (dict(arrays={"weights": lambda w: w[:, :-1]}),
                       "array 'weights' has shape (3, 167), expected (3, 168)"),
    "2-D episode_lengths": (dict(arrays={"episode_lengths": lambda a: a[None, :]}),
                            "array 'episode_lengths' has shape (1, {n}), expected (n,)"),
    "negative episode length": (dict(arrays={"episode_lengths": lambda a: a - a - 1}),
                                "array 'episode_lengths' must be >= 0; its minimum is -1"),
    "float episode lengths": (dict(arrays={"episode_lengths": lambda a: a.astype(float)}),
                              "array 'episode_lengths' has dtype float64, expected int"),
    "unknown offsets": (dict(meta={"offsets": "diagonal"}), "its tile offsets are 'diagonal'"),
    "negative n_episodes": (dict(meta={"n_episodes": -1}),
                            "The 'n_episodes' parameter of SarsaLambda.load must be an int >= 0. Got -1 instead."),
    "negative n_timesteps": (dict(meta={"n_timesteps": -1}),
                             "The 'n_timesteps' parameter of SarsaLambda.load must be an int >= 0. Got -1 instead."),
}


@pytest.mark.parametrize("case", list(TAMPERED))
def test_tampered_field_is_refused_with_path_and_reason(saved, tmp_path, case):
    agent, path = saved
    change, reason = TAMPERED[case]
    bad = _tamper(path, tmp_path / "bad.npz", **change)
    with pytest.raises(FileFormatError) as ei:
        SarsaLambda.load(bad, gym.make(MC))
    reason = reason.format(n=len(agent.episode_lengths_))
    assert str(ei.value) == f"{str(bad)!r} is not a valid gym_transfer.SarsaLambda file: {reason}"


@pytest.mark.parametrize(("env", "got"), [
    (BoxEnv([0.0, 0.0], [1.0, 1.0], n_actions=2), "obs_dim=2, n_actions=2"),  # same width, fewer actions
    (BoxEnv([0.0], [1.0], n_actions=3), "obs_dim=1, n_actions=3"),  # same actions, narrower
    (gym.make("PoleSwingUp-v0"), None),
], ids=["actions", "width", "pole"])
def test_wrong_env_is_refused_with_both_shapes(saved, env, got):
    _, path = saved
    spec_n = env.action_space.n
    got = got or f"obs_dim={env.observation_space.shape[0]}, n_actions={spec_n}"
    with pytest.raises(ParameterValueError) as ei:
        SarsaLambda.load(path, env)
    assert str(ei.value) == (f"The 'env' parameter of SarsaLambda.load must be like the saved one "
                             f"(obs_dim=2, n_actions=3). Got {got!r} instead.")


def test_weights_that_are_not_a_table_are_refused_as_unknown_actions(saved, tmp_path):
    _, path = saved
    bad = _tamper(path, tmp_path / "flat.npz", arrays={"weights": lambda w: w.ravel()})
    with pytest.raises(ParameterValueError) as ei:
        SarsaLambda.load(bad, gym.make(MC))
    assert str(ei.value) == ("The 'env' parameter of SarsaLambda.load must be like the saved one "
                             "(obs_dim=2, n_actions=?). Got 'obs_dim=2, n_actions=3' instead.")


def test_env_without_discrete_actions_is_refused_naming_sarsa(saved):
    with pytest.raises(TypeError) as ei:
        SarsaLambda.load(saved[1], gym.make("Pendulum-v1"))
    assert str(ei.value).startswith("SarsaLambda needs a Discrete action space")


@pytest.mark.parametrize(("array", "reason"), [
    ("weights", "arrays ['weights'] are missing"), ("tile_low", "arrays ['tile_low'] are missing"),
    ("tile_high", "array 'tile_high' is missing"), ("tile_offsets", "array 'tile_offsets' is missing"),
    ("episode_lengths", "array 'episode_lengths' is missing"),
])
def test_file_missing_an_array_is_refused_with_its_path(saved, tmp_path, array, reason):
    """Until the fix, a file without 'weights' or 'tile_low' was blamed on the env
    ("must be like the saved one (obs_dim=2, n_actions=0)"), without the path, and
    `gym-transfer evaluate` reads those numbers to suggest tasks."""
    _, path = saved
    bad = _tamper(path, tmp_path / "missing.npz", drop=(array,))
    with pytest.raises(FileFormatError) as ei:
        SarsaLambda.load(bad, gym.make(MC))
    assert str(ei.value) == f"{str(bad)!r} is not a valid gym_transfer.SarsaLambda file: {reason}"
