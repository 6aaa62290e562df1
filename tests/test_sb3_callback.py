"""TransferPrefillCallback's own checks and what it passes on (from session 4's mutmut survivors)."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env

from gym_transfer import collect_transitions
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError
from gym_transfer.sb3 import TransferPrefillCallback


@pytest.fixture(scope="module")
def samples():
    return collect_transitions(gym.make("CartPole-v1"), 10, seed=0)


def _dqn(env):
    return DQN("MlpPolicy", env, learning_starts=0, buffer_size=100, policy_kwargs={"net_arch": [8]},
               seed=0, device="cpu")


def test_anything_but_transitions_is_refused_at_construction_exactly(samples):
    # (mutmut: every argument of this param_error, the TypeError kind included, survived)
    msg = "The 'transitions' parameter of TransferPrefillCallback must be a gym_transfer.Transitions. Got 'dict' instead."
    with pytest.raises(ParameterTypeError, match="^" + re.escape(msg) + "$"):
        TransferPrefillCallback(samples.to_dict())  # type: ignore[arg-type]
    msg = "The 'remainder' parameter of TransferPrefillCallback must be one of 'error', 'drop'. Got 'pad' instead."
    with pytest.raises(ParameterValueError, match="^" + re.escape(msg) + "$"):
        TransferPrefillCallback(samples, remainder="pad")  # type: ignore[arg-type]


def test_remainder_drop_is_accepted_and_reaches_the_prefill(samples):
    # 10 transitions into 4 envs: "error" (the default) refuses at learn; "drop" writes 8 and
    # warns (mutmut: "drop" misspelt in the accepted values, and remainder not passed on
    # at training start, survived)
    model = _dqn(make_vec_env("CartPole-v1", n_envs=4, seed=0))
    callback = TransferPrefillCallback(samples, remainder="drop")
    assert callback.remainder == "drop"
    with pytest.warns(UserWarning, match=r"dropped the last 2 of 10 transitions \(not a multiple of n_envs=4\)"):
        model.learn(4, callback=callback)
    assert callback.n_prefilled_ == 8
    np.testing.assert_array_equal(model.replay_buffer.observations[:2].reshape(8, 4), samples.obs[:8].astype(np.float32))


@pytest.mark.parametrize("verbose", [None, 0, 1, 2])
def test_verbose_prints_the_count_once(samples, capsys, verbose):
    # (mutmut: the default verbose 0 -> 1, `verbose >= 1` -> `> 1` / `>= 2`, and the printed
    # line, survived; None: not passed)
    model = _dqn(gym.make("CartPole-v1"))
    kw = {} if verbose is None else {"verbose": verbose}
    model.learn(2, callback=TransferPrefillCallback(samples, **kw))
    out = capsys.readouterr().out
    line = "TransferPrefillCallback: wrote 10 transitions into the replay buffer\n"
    assert out == (line if (verbose or 0) >= 1 else "")
