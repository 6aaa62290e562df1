"""evaluate's contract, from its mutation survivors (issue 15, session 6): where the time
limit is found, which path runs, what reaches ``predict``, the result's dtypes and the
exact messages. The env is a tiny drift written out below, so every number has a
reference: its ``step`` applies its own ``dynamics`` to a float64 state, as the
package's envs do, and returns the observation as float32 (Gymnasium's default ``Box``
dtype)."""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

from gym_transfer.agents import evaluate
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError


class Drift(gym.Env[np.ndarray, int]):
    """x starts at 0, 0.25 or 0.5; action 0 adds 0.1, action 1 adds 0.3; the reward is the
    new x; the episode terminates once x >= 1. ``int_flags``: ``dynamics`` returns the
    terminations as 0/1 int64 instead of bool."""

    def __init__(self, int_flags: bool = False):
        self.observation_space = gym.spaces.Box(-10.0, 10.0, shape=(1,))  # float32
        self.action_space = gym.spaces.Discrete(2)
        self.int_flags = int_flags
        self._x = 0.0

    def dynamics(self, states: np.ndarray, actions: np.ndarray):
        x = states[:, 0] + np.where(np.asarray(actions) == 1, 0.3, 0.1)
        term = x >= 1.0
        return x[:, None], x.copy(), term.astype(np.int64) if self.int_flags else term

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._x = 0.25 * int(self.np_random.integers(3))  # exact in float32 too
        return np.array([self._x], dtype=np.float32), {}

    def step(self, action: int):
        nxt, r, term = self.dynamics(np.array([[self._x]]), np.array([action]))
        self._x = float(nxt[0, 0])
        return np.array([self._x], dtype=np.float32), float(r[0]), bool(term[0]), False, {}


def drift_reference(policy, n: int, seed: int, cap: int):
    """The episodes written out: starts, returns, lengths, terminated (float64 x)."""
    rng = np.random.default_rng(seed)  # what Env.reset(seed=seed) seeds np_random with
    starts, rets, lens, terms = [], [], [], []
    for _ in range(n):
        x = 0.25 * int(rng.integers(3))
        starts.append(x)
        ret, length, term = 0.0, 0, False
        while length < cap and not term:
            x = x + (0.3 if policy(np.array([x], dtype=np.float32)) == 1 else 0.1)
            ret, length, term = ret + x, length + 1, x >= 1.0
        rets.append(ret), lens.append(length), terms.append(term)
    return np.array(starts)[:, None], np.array(rets), lens, terms


def below(obs) -> int:
    """Action 1 (big step) below 0.52, else 0: episodes of different lengths."""
    return int(np.asarray(obs).reshape(-1)[0] < 0.52)


def test_the_drift_reference_is_right():
    # the reference and the env agree, so the tests below check evaluate, not the env
    env = Drift()
    starts, rets, lens, terms = drift_reference(below, 6, 5, 50)
    obs, _ = env.reset(seed=5)
    assert obs[0] == starts[0, 0]
    assert sorted(set(starts[:, 0].tolist())) == [0.0, 0.25, 0.5] and len(set(lens)) > 1 and all(terms)


@pytest.mark.parametrize("vectorized", [True, False])
def test_both_paths_on_float32_observations_equal_the_reference(vectorized):
    res = evaluate(below, Drift(), 6, seed=5, max_steps=50, vectorized=vectorized)
    starts, rets, lens, terms = drift_reference(below, 6, 5, 50)
    assert res.vectorized is vectorized
    # start states are float64 on both paths, whatever the observation dtype
    assert res.start_states.dtype == np.float64 and res.start_states.shape == (6, 1)
    np.testing.assert_array_equal(res.start_states, starts)
    # exact: the lockstep path keeps the state in float64, as the env's own step does
    np.testing.assert_array_equal(res.returns, rets)
    assert res.lengths.tolist() == lens
    assert res.terminated.dtype == np.bool_ and res.terminated.tolist() == terms


def test_one_lockstep_episode_keeps_the_state_in_float64():
    # a single episode: no later start state promotes the stack to float64, so this is
    # where a float32 start state would make the lockstep path round the state each step
    for seed in range(3):
        res = evaluate(below, Drift(), 1, seed=seed, max_steps=50, vectorized=True)
        starts, rets, lens, _ = drift_reference(below, 1, seed, 50)
        assert res.start_states.dtype == np.float64
        np.testing.assert_array_equal(res.returns, rets)
        assert res.lengths.tolist() == lens


def test_lockstep_takes_dynamics_with_integer_termination_flags():
    # 0/1 int64 flags must mean what bool flags mean (a bitwise ~ on them would not)
    fast = evaluate(below, Drift(int_flags=True), 6, seed=5, max_steps=50, vectorized=True)
    _, rets, lens, terms = drift_reference(below, 6, 5, 50)
    assert fast.lengths.tolist() == lens and fast.terminated.tolist() == terms
    np.testing.assert_array_equal(fast.returns, rets)


@pytest.mark.parametrize("vectorized", [True, False])
def test_terminated_is_a_boolean_mask(vectorized):
    # cut at 4 steps: episodes from 0.5 terminate (0.8, 0.9, 1.0, ...), the others do not
    res = evaluate(below, gym.wrappers.TimeLimit(Drift(), 4), 8, seed=1, vectorized=vectorized)
    _, rets, lens, terms = drift_reference(below, 8, 1, 4)
    assert res.terminated.dtype == np.bool_
    assert 0 < sum(terms) < 8
    ended = [n for i, n in enumerate(lens) if terms[i]]
    cut = [n for i, n in enumerate(lens) if not terms[i]]
    assert res.lengths[res.terminated].tolist() == ended and res.lengths[~res.terminated].tolist() == cut


# ------------------------------------------------------------------ where the cap comes from
def test_max_steps_above_the_time_limit_is_cut_to_it_on_the_lockstep_path():
    # always the small step: no episode terminates within 3 steps, so the cap alone ends them
    env = gym.wrappers.TimeLimit(Drift(), 3)
    for vec in (True, False):
        res = evaluate(lambda obs: 0, env, 4, seed=0, max_steps=500, vectorized=vec)
        assert res.lengths.tolist() == [3, 3, 3, 3] and not res.terminated.any()


def test_a_time_limit_under_another_wrapper_is_found():
    # TransformReward over TimeLimit, no spec (Drift is not registered): the walk goes
    # past the outer wrapper to the TimeLimit
    env = gym.wrappers.TransformReward(gym.wrappers.TimeLimit(Drift(), 5), lambda r: r)
    assert env.spec is None
    assert evaluate(lambda obs: 0, env, 2, seed=0).lengths.tolist() == [5, 5]


def test_a_non_transparent_wrapper_under_a_time_limit_means_the_step_path():
    # the reward transform sits below the TimeLimit: lockstep would skip it
    env = gym.wrappers.TimeLimit(gym.wrappers.TransformReward(Drift(), lambda r: 2 * r), 50)
    res = evaluate(below, env, 5, seed=2)
    _, rets, lens, _ = drift_reference(below, 5, 2, 50)
    assert res.vectorized is False
    np.testing.assert_array_equal(res.returns, 2 * rets)
    assert res.lengths.tolist() == lens


def test_the_default_cap_is_the_specs_max_episode_steps():
    # an env that carries its own spec with a limit and no TimeLimit wrapper: the spec's
    # max_episode_steps is the documented default
    env = Drift()
    env.spec = EnvSpec("Drift-v0", max_episode_steps=4)
    for vec in (True, False):
        res = evaluate(lambda obs: 0, env, 3, seed=0, vectorized=vec)
        assert res.lengths.tolist() == [4, 4, 4] and not res.terminated.any()


def test_a_registered_env_without_a_time_limit_takes_max_steps():
    import dataclasses

    spec = dataclasses.replace(gym.spec("PoleSwingUp-v0"), max_episode_steps=None)
    env = gym.make(spec)
    assert env.spec is not None and env.spec.max_episode_steps is None
    for vec in (True, False):
        assert evaluate(lambda obs: 1, env, 2, seed=0, max_steps=6, vectorized=vec).lengths.tolist() == [6, 6]
    with pytest.raises(ParameterValueError, match=re.escape(
            "The 'max_steps' parameter of evaluate must be given for an env without a time limit. Got None instead.")):
        evaluate(lambda obs: 1, env, 2, seed=0)


def test_the_default_is_ten_episodes_from_consecutive_resets():
    env = gym.wrappers.TimeLimit(Drift(), 2)
    res = evaluate(lambda obs: 0, env, seed=7)
    starts, *_ = drift_reference(lambda obs: 0, 10, 7, 2)
    assert res.lengths.shape == (10,)
    np.testing.assert_array_equal(res.start_states, starts)


# ----------------------------------------------------------- what reaches an agent's predict
class RecordingAgent:
    """An SB3-like ``predict(obs, state, episode_start, deterministic=False)`` that records
    each call; deterministic or not, it acts like :func:`below` (so only the record shows
    what evaluate asked for)."""

    def __init__(self, action: int | None = None):
        self.calls: list[tuple[tuple[int, ...], Any]] = []
        self.action = action

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        obs = np.asarray(observation)
        self.calls.append((obs.shape, deterministic))
        if self.action is not None:
            return np.full(obs.shape[:-1], self.action), None
        return (obs[..., 0] < 0.52).astype(np.int64), None


@pytest.mark.parametrize("vectorized", [True, False])
def test_predict_is_asked_for_deterministic_actions_in_batches_or_one_by_one(vectorized):
    agent = RecordingAgent()
    res = evaluate(agent, Drift(), 6, seed=5, max_steps=50, vectorized=vectorized)
    _, rets, lens, _ = drift_reference(below, 6, 5, 50)
    assert res.lengths.tolist() == lens
    np.testing.assert_array_equal(res.returns, rets)
    assert [d for _, d in agent.calls] == [True] * len(agent.calls)
    shapes = [s for s, _ in agent.calls]
    if vectorized:  # one batch per time step over the episodes still running
        assert shapes == [(sum(n > t for n in lens), 1) for t in range(max(lens))]
    else:
        assert shapes == [(1,)] * sum(lens)


@pytest.mark.parametrize("vectorized", [True, False])
def test_an_agents_invalid_action_is_refused_naming_agent_or_policy(vectorized):
    with pytest.raises(ParameterValueError) as info:
        evaluate(RecordingAgent(action=2), Drift(), 3, seed=0, max_steps=5, vectorized=vectorized)
    got = "array([2, 2, 2])" if vectorized else "2"
    assert str(info.value) == (
        f"The 'agent_or_policy' parameter of evaluate must be returning integer actions in [0, 2). Got {got} instead.")


@pytest.mark.parametrize("vectorized", [True, False])
def test_a_policy_that_is_neither_an_agent_nor_callable_is_refused_on_both_paths(vectorized):
    with pytest.raises(ParameterTypeError) as info:
        evaluate(42, Drift(), 3, seed=0, max_steps=5, vectorized=vectorized)
    assert str(info.value) == (
        "The 'agent_or_policy' parameter of evaluate must be an object with predict() or a callable obs -> action. "
        "Got 'int' instead.")


def test_the_max_steps_and_vectorized_messages_are_exact():
    env = gym.wrappers.TimeLimit(Drift(), 5)
    with pytest.raises(ParameterValueError) as info:
        evaluate(below, env, max_steps=0)
    assert str(info.value) == "The 'max_steps' parameter of evaluate must be an int >= 1. Got 0 instead."
    with pytest.raises(ParameterTypeError) as info:
        evaluate(below, env, max_steps=2.5)
    assert str(info.value) == "The 'max_steps' parameter of evaluate must be an int >= 1. Got 2.5 instead."
    with pytest.raises(ParameterValueError) as info:
        evaluate(below, gym.make("CartPole-v1"), vectorized=True)
    assert str(info.value) == (
        "The 'vectorized' parameter of evaluate must be False for an env without a 'dynamics' method. Got True instead.")
