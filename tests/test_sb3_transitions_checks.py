"""prefill_replay_buffer's checks of the transitions against the model, each message exact
(from session 4's mutmut survivors of ``_check_transitions`` and ``_model_action_values``)."""

from __future__ import annotations

import re
import warnings
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control import CartPoleEnv
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer

from gym_transfer import Transitions, collect_transitions
from gym_transfer.exceptions import ParameterValueError
from gym_transfer.sb3 import prefill_replay_buffer


@pytest.fixture(scope="module")
def cartpole_samples():
    return collect_transitions(gym.make("CartPole-v1"), 20, seed=0)


def _dqn(env):
    return DQN("MlpPolicy", env, learning_starts=0, buffer_size=100, policy_kwargs={"net_arch": [8]},
               seed=0, device="cpu")


def _exactly(text: str) -> str:
    return "^" + re.escape(text) + "$"


def _with(t: Transitions, **changes) -> Transitions:
    kw = {k: getattr(t, k) for k in ("obs", "actions", "rewards", "next_obs", "terminated", "truncated",
                                     "action_values", "env_id")}
    return Transitions(**{**kw, **changes})


def _user_warnings(fn):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = fn()
    return out, [str(w.message) for w in rec if issubclass(w.category, UserWarning)]


def test_another_width_is_refused_with_the_whole_message(cartpole_samples):
    t = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 8, seed=0)
    model = _dqn(gym.make("CartPole-v1"))
    space = model.observation_space
    with pytest.raises(ValueError, match=_exactly(
            f"The transitions' observations have 2 dimensions but the model's observation_space {space} has 4; "
            "they come from another task (transfer them into the model's task first).")):
        prefill_replay_buffer(model, t)


def test_a_discrete_space_not_starting_at_0_is_refused_exactly(cartpole_samples):
    box = gym.make("CartPole-v1").observation_space
    shifted = gym.spaces.Discrete(2, start=1)
    model = SimpleNamespace(replay_buffer=ReplayBuffer(10, box, shifted, device="cpu"), action_space=shifted,
                            observation_space=box)
    with pytest.raises(ParameterValueError, match=_exactly(
            "The 'model.action_space' parameter of prefill_replay_buffer must be a Discrete space starting at 0. "
            "Got Discrete(2, start=1) instead.")):
        prefill_replay_buffer(model, cartpole_samples)


def test_samples_of_another_env_id_warn_naming_both(cartpole_samples):
    # CartPole-v0 and -v1 have the same spaces: a warning, not an error
    n, msgs = _user_warnings(lambda: prefill_replay_buffer(_dqn(gym.make("CartPole-v0")), cartpole_samples))
    assert n == 20
    assert msgs == ["prefill_replay_buffer: the transitions come from 'CartPole-v1', the model's env from "
                    "'CartPole-v0'; fine if intended (same action values and widths), a mistake otherwise."]
    # the same id, or an env with no spec (not made by gym.make): no warning
    assert _user_warnings(lambda: prefill_replay_buffer(_dqn(gym.make("CartPole-v1")), cartpole_samples))[1] == []
    assert CartPoleEnv().spec is None
    assert _user_warnings(lambda: prefill_replay_buffer(_dqn(CartPoleEnv()), cartpole_samples))[1] == []


def test_a_model_loaded_without_an_env_is_filled(cartpole_samples, tmp_path):
    # get_env() is None: no env id and no declared action values to check against
    path = tmp_path / "dqn.zip"
    _dqn(gym.make("CartPole-v1")).save(path)
    model = DQN.load(path, device="cpu")
    assert model.get_env() is None
    n, msgs = _user_warnings(lambda: prefill_replay_buffer(model, cartpole_samples))
    assert (n, msgs, model.replay_buffer.size()) == (20, [], 20)


def test_other_action_values_refused_exactly_or_warned_where_undeclared():
    psu = gym.make("PoleSwingUp-v0")
    t = collect_transitions(psu, 10, seed=0)
    model = _dqn(psu)
    with pytest.raises(ParameterValueError, match=_exactly(
            "The 'transitions' parameter of prefill_replay_buffer must be from a task with the action values of "
            "the model's env ([-1.0, 1.0]). Got 'action_values=[0.0, 1.0]' instead.")):
        prefill_replay_buffer(model, _with(t, action_values=np.array([0.0, 1.0])))
    assert model.replay_buffer.size() == 0
    # CartPole declares none: its actions are taken as 0..n-1, so other values warn
    cp = collect_transitions(gym.make("CartPole-v1"), 10, seed=0)
    n, msgs = _user_warnings(lambda: prefill_replay_buffer(_dqn(gym.make("CartPole-v1")),
                                                           _with(cp, action_values=np.array([-1.0, 1.0]))))
    assert n == 10
    assert msgs == ["prefill_replay_buffer: the model's env declares no action_values (its actions are 0..1); the "
                    "transitions' are [-1.0, 1.0]. Check that action i means the same in both."]


def test_bounds_are_inclusive_and_compared_in_the_space_dtype(cartpole_samples):
    env = gym.make("CartPole-v1")
    space = env.observation_space
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    obs = np.repeat(cartpole_samples.obs[:1], 4, axis=0)
    obs[0, 0], obs[1, 0] = low[0], high[0]  # on the bounds: inside
    # above the float32 bound in float64, but equal to it once cast to the space's float32
    obs[2, 0] = np.nextafter(high[0], np.inf)
    assert obs[2, 0] > high[0] and np.float32(obs[2, 0]) == space.high[0]
    t = _with(cartpole_samples[:4], obs=obs, next_obs=obs)
    assert prefill_replay_buffer(_dqn(env), t) == 4


def test_the_first_point_outside_is_named(cartpole_samples):
    env = gym.make("CartPole-v1")
    obs = np.repeat(cartpole_samples.obs[:1], 6, axis=0)
    obs[3, 0] = -10.0  # below: rows 3 and 5 outside, row 3 first
    obs[5, 0] = 10.0
    t = _with(cartpole_samples[:6], obs=obs)
    model = _dqn(env)
    with pytest.raises(ValueError, match=_exactly(
            "2 of the transitions' obs lie outside the model's observation_space (first: row 3, dimension 0 = "
            "-10.0 not in [-4.8, 4.8]).")):  # plain numbers, not np.float64(-10.0) / np.float32(4.8)
        prefill_replay_buffer(model, t)
    assert model.replay_buffer.size() == 0
