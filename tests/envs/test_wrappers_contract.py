"""StateActionTransform's contract beyond the coordinates: defaults, spec, spaces, seeding, ``random``, messages.

The expected values are worked out from the documented definition, observation
``i = scale[i] * s[permutation[i]] + offset[i]``, element by element in the test (not with the
wrapper's own ``from_inner`` or ``matrix``); the expected messages are written out in the
project's format ("The '<param>' parameter of <owner> must be <expected>. Got <got!r> instead.").
"""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import gym_transfer  # noqa: F401
from gym_transfer.envs import StateActionTransform
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

PERM, SCALE, OFFSET, APERM = [2, 0, 3, 1], [-2.0, 1.5, 0.5, -1.0], [0.1, -0.2, 0.0, 0.3], [1, 0]


def exactly(message: str) -> str:
    return "^" + re.escape(message) + "$"


def by_hand(state: np.ndarray) -> np.ndarray:
    """The documented observation of an inner state, one element at a time."""
    return np.array([SCALE[i] * state[PERM[i]] + OFFSET[i] for i in range(4)])


def _wrapped() -> StateActionTransform:
    return StateActionTransform(gym.make("PoleSwingUp-v0"), permutation=PERM, scale=SCALE, offset=OFFSET,
                                action_permutation=APERM)


class Spaces(gym.Env):
    """An env that only declares its spaces."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space


# ------------------------------------------------------------------ defaults, spaces, spec
def test_the_defaults_are_the_identity_transform() -> None:
    env, inner = StateActionTransform(gym.make("PoleSwingUp-v0")), gym.make("PoleSwingUp-v0")
    np.testing.assert_array_equal(env.matrix, np.eye(4))
    assert env.permutation.tolist() == [0, 1, 2, 3] and env.scale.tolist() == [1.0] * 4
    assert env.offset.tolist() == [0.0] * 4 and env.action_permutation.tolist() == [0, 1]
    assert env.action_map.tolist() == [0, 1] and env.action_map.dtype == np.int64
    np.testing.assert_array_equal(env.observation_space.low, inner.observation_space.low)
    np.testing.assert_array_equal(env.observation_space.high, inner.observation_space.high)
    o, _ = env.reset(seed=4)
    np.testing.assert_array_equal(o, inner.reset(seed=4)[0])
    for a in (0, 1, 1):
        np.testing.assert_array_equal(env.step(a)[0], inner.step(a)[0])


def test_observation_space_is_the_inner_box_transformed_in_float64() -> None:
    env, inner = _wrapped(), gym.make("PoleSwingUp-v0")
    low, high = inner.observation_space.low, inner.observation_space.high  # [-6, -inf, -0.698, -inf], +
    lo = [min(SCALE[i] * low[PERM[i]], SCALE[i] * high[PERM[i]]) + OFFSET[i] for i in range(4)]
    hi = [max(SCALE[i] * low[PERM[i]], SCALE[i] * high[PERM[i]]) + OFFSET[i] for i in range(4)]
    assert env.observation_space.dtype == np.float64
    np.testing.assert_array_equal(env.observation_space.low, lo)
    np.testing.assert_array_equal(env.observation_space.high, hi)
    assert env.observation_space.low[0] == -2.0 * high[2] + 0.1 and env.observation_space.high[1] == 1.5 * 6.0 - 0.2
    assert env.action_space == spaces.Discrete(2)
    assert env.action_map.tolist() == [1, 0] and env.action_map.dtype == np.int64


def test_the_spec_rebuilds_the_same_transform() -> None:
    env = _wrapped()
    (wspec,) = env.spec.additional_wrappers
    assert wspec.kwargs == {"permutation": PERM, "scale": SCALE, "offset": OFFSET, "action_permutation": APERM}
    rebuilt = gym.make(env.spec)
    assert isinstance(rebuilt, StateActionTransform)
    np.testing.assert_array_equal(rebuilt.matrix, env.matrix)
    np.testing.assert_array_equal(rebuilt.offset, env.offset)
    np.testing.assert_array_equal(rebuilt.action_map, env.action_map)


def test_reset_passes_the_seed_and_step_the_relabelled_action() -> None:
    env, inner = _wrapped(), gym.make("PoleSwingUp-v0")
    o, info = env.reset(seed=7)
    s, inner_info = inner.reset(seed=7)
    np.testing.assert_allclose(o, by_hand(s), rtol=0, atol=1e-15)
    assert info == inner_info
    assert not np.array_equal(o, _wrapped().reset(seed=8)[0])
    for a in (0, 1, 0):  # wrapper action a is inner action APERM[a]
        o2, r, term, trunc, _ = env.step(a)
        s2, r2, term2, trunc2, _ = inner.step(APERM[a])
        np.testing.assert_allclose(o2, by_hand(s2), rtol=0, atol=1e-15)
        assert (r, term, trunc) == (r2, term2, trunc2)


class Walk(gym.Env):
    """A 1-D walk whose actions are -1, 0, 1 (``Discrete(3, start=-1)``); it records each action it gets."""

    observation_space = spaces.Box(-10.0, 10.0, (1,), np.float64)
    action_space = spaces.Discrete(3, start=-1)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x, self.received = 0.0, []
        return np.array([self.x]), {}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict]:
        assert self.action_space.contains(action), action
        self.received.append(int(action))
        self.x += float(action)
        return np.array([self.x]), 0.0, False, False, {}


def test_an_inner_space_that_does_not_start_at_0_gets_its_own_actions() -> None:
    # wrapper actions are the indices 0..2 (Discrete(3), as the agents ask); index k is the inner
    # space's k-th action, start + k = -1, 0, 1, before and after a relabelling
    identity = StateActionTransform(Walk())
    assert identity.action_space == spaces.Discrete(3) and identity.action_space.start == 0
    assert identity.action_values.tolist() == [-1.0, 0.0, 1.0]
    identity.reset(seed=0)
    assert [identity.step(a)[0].tolist() for a in (0, 1, 2, 2)] == [[-1.0], [-1.0], [0.0], [1.0]]
    assert identity.unwrapped.received == [-1, 0, 1, 1]
    relabelled = StateActionTransform(Walk(), action_permutation=[2, 0, 1])
    relabelled.reset(seed=0)
    for a in (0, 1, 2):
        relabelled.step(a)
    assert relabelled.unwrapped.received == [1, -1, 0]
    assert relabelled.action_map.tolist() == [1, 2, 0]


class LongDouble(gym.Env):
    """A 2-D env whose spaces and observations are long doubles (80-bit on x86-64 Linux)."""

    observation_space = spaces.Box(np.array([-1.0, -4.0]), np.array([1.0, 4.0]), dtype=np.longdouble)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.s = np.array([0.5, -2.0], dtype=np.longdouble)
        return self.s.copy(), {}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.s = self.s + np.array([0.25, 1.0], dtype=np.longdouble) * (1 if action == 1 else -1)
        return self.s.copy(), 0.0, False, False, {}


def test_an_inner_env_in_long_double_is_seen_in_float64() -> None:
    # The wrapper's coordinates are float64 whatever the inner dtype: its observation space is
    # built from float64 bounds (Gymnasium warns when a Box is given long-double bounds to cast
    # down), and each observation is float64, so it lies in that space (Box.contains refuses a
    # long double, which cannot be cast to float64 safely). Where np.longdouble is float64 this
    # checks nothing more than the float64 case.
    inner = LongDouble()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = StateActionTransform(inner, permutation=[1, 0], scale=[2.0, -0.5], offset=[0.25, 0.0])
    # o = (2 s1 + 0.25, -0.5 s0): s1 in [-4, 4] gives [-7.75, 8.25], s0 in [-1, 1] gives [-0.5, 0.5]
    space = env.observation_space
    assert space.dtype == np.float64 and space.low.tolist() == [-7.75, -0.5] and space.high.tolist() == [8.25, 0.5]
    obs, _ = env.reset(seed=0)  # s = (0.5, -2)
    assert obs.dtype == np.float64 and obs.tolist() == [-3.75, -0.25] and space.contains(obs)
    obs = env.step(1)[0]  # s = (0.75, -1)
    assert obs.dtype == np.float64 and obs.tolist() == [-1.75, -0.375] and space.contains(obs)
    for convert, given, expected in [
        (env.from_inner, [0.75, -1.0], [-1.75, -0.375]),
        (env.to_inner, [-1.75, -0.375], [0.75, -1.0]),
    ]:
        out = convert(np.array(given, dtype=np.longdouble))
        assert out.dtype == np.float64 and out.tolist() == expected


# ------------------------------------------------------------------ random
def test_random_draws_spread_scales_random_signs_and_honours_its_switches() -> None:
    env = gym.make("PoleSwingUp-v0")
    scales = np.array([StateActionTransform.random(env, seed=s).scale for s in range(30)])
    # 120 draws of U(0.5, 2): the extremes come near both ends (P(max < 1.8) = (13/15)^120 < 1e-7)
    assert np.abs(scales).max() > 1.8 and np.abs(scales).min() < 0.7
    negative = np.mean(scales < 0)
    assert 0.3 < negative < 0.7  # 1/2 with sd 0.046 over 120 signs
    assert any(0 < np.sum(row < 0) < 4 for row in scales)  # signs drawn per dimension, not once
    for s in range(5):
        default = StateActionTransform.random(env, seed=s)
        unsigned = StateActionTransform.random(env, seed=s, flip_signs=False)
        np.testing.assert_array_equal(unsigned.scale, np.abs(default.scale))  # the same draws, unsigned
        np.testing.assert_array_equal(unsigned.permutation, default.permutation)
        kept = StateActionTransform.random(env, seed=s, relabel_actions=False)
        assert kept.action_permutation.tolist() == [0, 1]
        np.testing.assert_array_equal(kept.matrix, default.matrix)
    ones = StateActionTransform.random(env, seed=0, scale_range=(1.0, 1.0))
    assert np.abs(ones.scale).tolist() == [1.0] * 4


# ------------------------------------------------------------------ messages
@pytest.mark.parametrize(
    ("inner", "message"),
    [
        (Spaces(spaces.Discrete(3), spaces.Discrete(2)),
         "an env with a 1-D Box observation space. Got Discrete(3) instead."),
        (Spaces(spaces.Box(-1.0, 1.0, (2, 2), np.float64), spaces.Discrete(2)),
         "an env with a 1-D Box observation space. Got Box(-1.0, 1.0, (2, 2), float64) instead."),
        (Spaces(spaces.Box(-1.0, 1.0, (3,), np.float64), spaces.Box(-2.0, 2.0, (1,), np.float32)),
         "an env with a Discrete action space. Got Box(-2.0, 2.0, (1,), float32) instead."),
    ],
)
def test_unsupported_envs(inner: gym.Env, message: str) -> None:
    with pytest.raises(ParameterTypeError, match=exactly("The 'env' parameter of StateActionTransform must be " + message)):
        StateActionTransform(inner)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"permutation": [0, 0, 1, 2]}, "The 'permutation' parameter of StateActionTransform must be a permutation of 0..3. Got [0, 0, 1, 2] instead."),
        ({"permutation": [0, 1, 2]}, "The 'permutation' parameter of StateActionTransform must be a permutation of 0..3. Got [0, 1, 2] instead."),
        ({"permutation": [0.0, 1.0, 2.0, 3.0]}, "The 'permutation' parameter of StateActionTransform must be a permutation of 0..3. Got [0.0, 1.0, 2.0, 3.0] instead."),
        ({"action_permutation": [1, 1]}, "The 'action_permutation' parameter of StateActionTransform must be a permutation of 0..1. Got [1, 1] instead."),
        ({"action_permutation": [0, 1, 2]}, "The 'action_permutation' parameter of StateActionTransform must be a permutation of 0..1. Got [0, 1, 2] instead."),
        ({"scale": [1.0, 0.0, 1.0, 1.0]}, "The 'scale' parameter of StateActionTransform must be 4 non-zero finite factors. Got [1.0, 0.0, 1.0, 1.0] instead."),
        ({"scale": [1.0, 2.0, 3.0]}, "The 'scale' parameter of StateActionTransform must be 4 non-zero finite factors. Got [1.0, 2.0, 3.0] instead."),
        ({"scale": [[1.0, 1.0, 1.0, 1.0]]}, "The 'scale' parameter of StateActionTransform must be a 1-D array. Got 'an array of shape (1, 4)' instead."),
        ({"scale": [1.0, np.inf, 1.0, 1.0]}, "The 'scale' parameter of StateActionTransform must be finite (no NaN or inf). Got '1 non-finite values' instead."),
        ({"offset": [1.0]}, "The 'offset' parameter of StateActionTransform must be of shape (4,). Got 'shape (1,)' instead."),
        ({"offset": [[0.0, 0.0, 0.0, 0.0]]}, "The 'offset' parameter of StateActionTransform must be a 1-D array. Got 'an array of shape (1, 4)' instead."),
        ({"offset": [np.nan, 0.0, 0.0, 0.0]}, "The 'offset' parameter of StateActionTransform must be finite (no NaN or inf). Got '1 non-finite values' instead."),
    ],
)
def test_bad_arguments_exactly(kwargs: dict, message: str) -> None:
    with pytest.raises(ParameterValueError, match=exactly(message)):
        StateActionTransform(gym.make("PoleSwingUp-v0"), **kwargs)


@pytest.mark.parametrize("scale_range", [(0.0, 1.0), (2.0, 1.0), (1.0, np.inf), (-1.0, 1.0)])
def test_random_bad_scale_range_exactly(scale_range: tuple[float, float]) -> None:
    message = ("The 'scale_range' parameter of StateActionTransform.random must be (low, high) with "
               f"0 < low <= high. Got {scale_range!r} instead.")
    with pytest.raises(ParameterValueError, match=exactly(message)):
        StateActionTransform.random(gym.make("PoleSwingUp-v0"), seed=0, scale_range=scale_range)


def test_random_bad_seed_exactly() -> None:
    message = ("The 'seed' parameter of StateActionTransform.random must be None, a non-negative int or a numpy "
               "Generator. Got -1 instead.")
    with pytest.raises(ParameterTypeError, match=exactly(message)):
        StateActionTransform.random(gym.make("PoleSwingUp-v0"), seed=-1)


@pytest.mark.parametrize(("action", "got"), [(2, "2"), (-1, "-1"), (0.5, "0.5")])
def test_bad_step_action_exactly(action: object, got: str) -> None:
    env = _wrapped()
    env.reset(seed=0)
    message = f"The 'action' parameter of StateActionTransform.step must be an integer in [0, 2). Got {got} instead."
    with pytest.raises(ParameterValueError, match=exactly(message)):
        env.step(action)


@pytest.mark.parametrize(
    ("state", "cls", "expected", "got"),
    [
        ([0.1], ParameterValueError, "of shape (4,)", "'shape (1,)'"),  # would broadcast over the 4 dimensions
        ([0.0, 0.0, 0.0], ParameterValueError, "of shape (4,)", "'shape (3,)'"),
        ([[0.0, 0.0, 0.0, 0.0]], ParameterValueError, "of shape (4,)", "'shape (1, 4)'"),
        ([True, False, False, False], ParameterTypeError, "an array of real numbers", "'dtype bool'"),
        (["0.1", "0", "0", "0"], ParameterTypeError, "an array of real numbers", "'dtype <U3'"),
        (np.array([0.1 + 1j, 0, 0, 0]), ParameterTypeError, "an array of real numbers", "'dtype complex128'"),
        ([0.1, 0.0, 0.0, [0.0]], ParameterTypeError, "an array of real numbers", "'list'"),  # ragged
    ],
)
def test_bad_reset_state_exactly(state: object, cls: type, expected: str, got: str) -> None:
    # refused as the inner env's own reset refuses them, before the change of coordinates
    message = f"The 'options['state']' parameter of StateActionTransform.reset must be {expected}. Got {got} instead."
    env = _wrapped()
    with pytest.raises(cls, match=exactly(message)) as info:
        env.reset(options={"state": state})
    assert type(info.value) is cls


def test_reset_state_of_integers_is_taken_as_floats() -> None:
    # wrapper coordinates o_i = SCALE[i] * s[PERM[i]] (no offset): o = (0, 1, 0, -1) is the inner
    # s = (x, x_dot, theta, theta_dot) = (1 / 1.5, -1 / -1, 0 / -2, 0 / 0.5)
    env = StateActionTransform(gym.make("PoleSwingUp-v0"), permutation=PERM, scale=SCALE)
    obs, _ = env.reset(options={"state": np.array([0, 1, 0, -1], dtype=np.int32)})
    assert env.unwrapped.state.tolist() == [1 / 1.5, 1.0, 0.0, 0.0]
    assert obs.dtype == np.float64 and obs.tolist() == [0.0, 1.0, 0.0, -1.0]
