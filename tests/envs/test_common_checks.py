"""The shared checks of ``envs/_common``: what each accepts, what it returns, its exact messages.

Every env's ``dynamics``, ``step`` and ``reset(options={"state": ...})`` goes through these three
checks, so a message that loses its parameter name, its owner or its "Got ..." part is wrong for
all of them at once. The expected messages are written out here in the project's format
("The '<param>' parameter of <owner> must be <expected>. Got <got!r> instead.") with the values
worked out by hand, not built by calling ``param_error``.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gym_transfer.envs._common import (
    ARRAY_OPS,
    SCALAR_OPS,
    check_action,
    check_batch,
    check_reset_state,
)
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError

OWNER = "Owner.dynamics"


def exactly(message: str) -> str:
    """A pattern that matches ``message`` and nothing longer or shorter."""
    return "^" + re.escape(message) + "$"


# ------------------------------------------------------------------ SCALAR_OPS
def test_scalar_clip_and_where_are_numpys_on_floats() -> None:
    # below, at and inside the bounds, at and above: lo=-1, hi=1
    values = [-2.0, -1.0, -0.5, 0.0, 1.0, 1.5]
    assert [SCALAR_OPS.clip(v, -1.0, 1.0) for v in values] == [-1.0, -1.0, -0.5, 0.0, 1.0, 1.0]
    assert [SCALAR_OPS.clip(v, -1.0, 1.0) for v in values] == ARRAY_OPS.clip(np.array(values), -1.0, 1.0).tolist()
    assert SCALAR_OPS.where(True, 3.0, 4.0) == 3.0 and SCALAR_OPS.where(False, 3.0, 4.0) == 4.0
    assert [SCALAR_OPS.where(c, 3.0, 4.0) for c in (True, False)] == ARRAY_OPS.where([True, False], 3.0, 4.0).tolist()


def test_scalar_clip_returns_a_value_on_a_bound_itself_as_numpys_clip_does() -> None:
    # A value equal to a bound is returned as it is, not replaced by the bound: the two differ only
    # in the sign of a zero (-0.0 == 0.0), which np.clip keeps, so step (SCALAR_OPS) and dynamics
    # (ARRAY_OPS) return the same bits. -0.0 at lo = 0.0 stays -0.0; 0.0 at hi = -0.0 stays 0.0.
    at_low = SCALAR_OPS.clip(-0.0, 0.0, 1.0)
    at_high = SCALAR_OPS.clip(0.0, -1.0, -0.0)
    assert at_low == 0.0 and math.copysign(1.0, at_low) == -1.0
    assert at_high == 0.0 and math.copysign(1.0, at_high) == 1.0
    assert np.signbit(ARRAY_OPS.clip(np.array([-0.0]), 0.0, 1.0)).tolist() == [True]
    assert np.signbit(ARRAY_OPS.clip(np.array([0.0]), -1.0, -0.0)).tolist() == [False]


# ------------------------------------------------------------------ check_batch
def test_check_batch_returns_float64_states_and_int64_actions() -> None:
    s, a = check_batch([[1, 2, 3, 4], [5, 6, 7, 8], [0, 0, 0, 0]], np.array([1, 0, 1], dtype=np.int32), 4, 2, OWNER)
    assert s.dtype == np.float64 and s.tolist() == [[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0], [0.0, 0.0, 0.0, 0.0]]
    assert a.dtype == np.int64 and a.tolist() == [1, 0, 1]
    # n (3) differs from d (4): the actions' shape is checked against n, the states' rows
    s, a = check_batch(np.zeros((3, 4)), [0, 1, 1], 4, 2, OWNER)
    assert s.shape == (3, 4) and a.tolist() == [0, 1, 1]


def test_check_batch_does_not_copy_a_batch_that_is_already_float64_and_int64() -> None:
    # the batch path is the bulk one: states and actions of the right dtypes are used in place
    states, actions = np.zeros((3, 4)), np.array([1, 0, 1], dtype=np.int64)
    s, a = check_batch(states, actions, 4, 2, OWNER)
    assert np.shares_memory(s, states) and np.shares_memory(a, actions)
    assert a.dtype == np.int64 and a.tolist() == [1, 0, 1]


def test_check_batch_accepts_an_empty_batch_given_as_plain_lists() -> None:
    # np.asarray([]) is float64: an empty batch has no action to check, whatever its dtype
    s, a = check_batch(np.zeros((0, 4)), [], 4, 2, OWNER)
    assert s.shape == (0, 4) and a.shape == (0,) and a.dtype == np.int64


def test_check_batch_accepts_both_ends_of_the_action_range() -> None:
    _, a = check_batch(np.zeros((2, 2)), [0, 2], 2, 3, OWNER)
    assert a.tolist() == [0, 2]


@pytest.mark.parametrize(
    ("states", "actions", "cls", "message"),
    [
        ([[0.0, "a"]], [0], ParameterTypeError,
         "The 'states' parameter of Owner.dynamics must be an array of real numbers. Got 'list' instead."),
        (np.zeros(4), [0], ParameterValueError,
         "The 'states' parameter of Owner.dynamics must be of shape (n, 4). Got 'shape (4,)' instead."),
        (np.zeros((3, 5)), [0, 0, 0], ParameterValueError,
         "The 'states' parameter of Owner.dynamics must be of shape (n, 4). Got 'shape (3, 5)' instead."),
        (np.zeros((1, 2, 4)), [0], ParameterValueError,
         "The 'states' parameter of Owner.dynamics must be of shape (n, 4). Got 'shape (1, 2, 4)' instead."),
        ([[np.nan, 0.0, 0.0, 0.0], [np.inf, -np.inf, 0.0, 0.0]], [0, 0], ParameterValueError,
         "The 'states' parameter of Owner.dynamics must be finite (no NaN or inf). Got '3 non-finite values' instead."),
        (np.zeros((3, 4)), [0, 1], ParameterValueError,
         "The 'actions' parameter of Owner.dynamics must be of shape (3,) like states. Got 'shape (2,)' instead."),
        (np.zeros((2, 4)), [0.0, 1.0], ParameterTypeError,
         "The 'actions' parameter of Owner.dynamics must be integer action indices. Got 'dtype float64' instead."),
        (np.zeros((2, 4)), [-1, 0], ParameterValueError,
         "The 'actions' parameter of Owner.dynamics must be action indices in [0, 2). Got 'values in [-1, 0]' instead."),
        (np.zeros((2, 4)), [0, 2], ParameterValueError,
         "The 'actions' parameter of Owner.dynamics must be action indices in [0, 2). Got 'values in [0, 2]' instead."),
    ],
)
def test_check_batch_messages(states, actions, cls: type, message: str) -> None:  # noqa: ANN001
    with pytest.raises(cls, match=exactly(message)) as info:
        check_batch(states, actions, 4, 2, OWNER)
    assert type(info.value) is cls


# ------------------------------------------------------------------ check_action
@pytest.mark.parametrize("action", [0, 2, np.int64(2), np.int32(1), np.uint8(0), np.array(1), np.array([2])])
def test_check_action_returns_a_python_int(action) -> None:  # noqa: ANN001
    a = check_action(action, 3, "Owner.step")
    assert type(a) is int and a == int(np.asarray(action).reshape(()))


@pytest.mark.parametrize(
    ("action", "got"),
    [
        (0.5, "0.5"),
        (True, "True"),
        ("1", "'1'"),
        (np.array([[1]]), "array([[1]])"),  # one entry, but 2-D
        (np.array([0, 1]), "array([0, 1])"),
        (np.array(1.0), "array(1.)"),
        (3, "3"),  # out of range: the same message
        (-1, "-1"),
        (np.int64(-1), "np.int64(-1)"),
        (np.array([3]), "array([3])"),
    ],
)
def test_check_action_messages(action, got: str) -> None:  # noqa: ANN001
    message = f"The 'action' parameter of Owner.step must be an integer in [0, 3). Got {got} instead."
    with pytest.raises(ParameterValueError, match=exactly(message)):
        check_action(action, 3, "Owner.step")


# ------------------------------------------------------------------ check_reset_state
LOW, HIGH = np.array([-1.0, -2.0]), np.array([1.0, 2.0])


def test_check_reset_state_returns_a_float64_copy_and_accepts_the_box_edges() -> None:
    for state, expected in [
        ([1, -2], [1.0, -2.0]),  # integers, exactly at high[0] and low[1]
        (np.array([0, 2], dtype=np.uint8), [0.0, 2.0]),
        ([-1.0, 2.0], [-1.0, 2.0]),
        (np.array([0.5, -0.25], dtype=np.float32), [0.5, -0.25]),
    ]:
        s = check_reset_state(state, LOW, HIGH, "Owner.reset")
        assert s.dtype == np.float64 and s.tolist() == expected


@pytest.mark.parametrize(
    ("state", "cls", "expected", "got"),
    [
        ([[0.0, 1.0], [2.0]], ParameterTypeError, "an array of real numbers", "'list'"),  # ragged: asarray raises
        (["a", "b"], ParameterTypeError, "an array of real numbers", "'dtype <U1'"),
        ([1j, 0.0], ParameterTypeError, "an array of real numbers", "'dtype complex128'"),
        ([True, False], ParameterTypeError, "an array of real numbers", "'dtype bool'"),
        ([0.0, 0.0, 0.0], ParameterValueError, "of shape (2,)", "'shape (3,)'"),
        ([0.0, np.nan], ParameterValueError, "finite (no NaN or inf)", "[0.0, nan]"),
        ([0.0, 2.5], ParameterValueError, "inside the observation space [[-1.0, -2.0], [1.0, 2.0]]", "[0.0, 2.5]"),
        ([-1.5, 0.0], ParameterValueError, "inside the observation space [[-1.0, -2.0], [1.0, 2.0]]", "[-1.5, 0.0]"),
    ],
)
def test_check_reset_state_messages(state, cls: type, expected: str, got: str) -> None:  # noqa: ANN001
    message = f"The 'options['state']' parameter of Owner.reset must be {expected}. Got {got} instead."
    with pytest.raises(cls, match=exactly(message)) as info:
        check_reset_state(state, LOW, HIGH, "Owner.reset")
    assert type(info.value) is cls
