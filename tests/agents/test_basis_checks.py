"""Bases: every refusal's exact message, ``repr``, ``get_state`` and the rebuild from it (issue 15).

Messages are the project's "The '<param>' parameter of <owner> must be <expected>. Got
<got> instead." (``_validation.param_error``), matched whole, so a wrong parameter name,
owner, expectation or reported value each fails.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from gym_transfer.agents.basis import OneHotBasis, PolynomialBasis, RBFBasis, basis_from_state
from gym_transfer.exceptions import ParameterTypeError, ParameterValueError


def _msg(param: str, owner: str, expected: str, got: str) -> str:
    return "^" + re.escape(f"The '{param}' parameter of {owner} must be {expected}. Got {got} instead.") + "$"


@pytest.mark.parametrize(
    ("basis", "obs", "got"),
    [
        (PolynomialBasis(2), np.zeros((4, 3)), "'shape (4, 3)'"),
        (PolynomialBasis(2), np.zeros((2, 2, 2)), "'shape (2, 2, 2)'"),
        (RBFBasis(low=[0.0, 0.0, 0.0], high=[1.0, 1.0, 1.0]), [1.0, 2.0], "'shape (2,)'"),
        (OneHotBasis(3), np.zeros((2, 2)), "'shape (2, 2)'"),
    ],
)
def test_phi_refuses_a_wrong_width_naming_the_class(basis, obs, got):
    d = basis.obs_dim
    with pytest.raises(ParameterValueError, match=_msg("obs", type(basis).__name__, f"of shape (n, {d}) or ({d},)", got)):
        basis.phi(obs)


@pytest.mark.parametrize(
    ("obs", "got"),
    [
        ([[1.5]], "[1.5]"),
        ([[-1.0]], "[-1.0]"),
        ([[3.0]], "[3.0]"),  # == n_states
        ([[3]], "[3.0]"),  # integer input is reported as the float64 it was converted to
        ([[np.nan]], "[nan]"),
        ([[0.0], [1.0], [2.0], [0.0], [1.0], [2.0], [7.0]], "[0.0, 1.0, 2.0, 0.0, 1.0]"),  # the first 5
    ],
)
def test_onehot_refuses_what_is_not_a_state_index(obs, got):
    with pytest.raises(ParameterValueError, match=_msg("obs", "OneHotBasis", "integer state indices in [0, 3)", got)):
        OneHotBasis(3).phi(obs)


@pytest.mark.parametrize(
    ("cls", "kwargs", "param", "expected", "got"),
    [
        # PolynomialBasis
        (PolynomialBasis, dict(obs_dim=2, low=[0.0, 1.0]), "low/high", "both given or both None", "([0.0, 1.0], None)"),
        (PolynomialBasis, dict(obs_dim=2, high=[1.0, 2.0]), "low/high", "both given or both None", "(None, [1.0, 2.0])"),
        (PolynomialBasis, dict(obs_dim=2, low=[[0.0, 0.0]], high=[1.0, 1.0]), "low", "a 1-D array",
         "'an array of shape (1, 2)'"),
        (PolynomialBasis, dict(obs_dim=2, low=[0.0, 0.0], high=[[1.0, 1.0]]), "high", "a 1-D array",
         "'an array of shape (1, 2)'"),
        (PolynomialBasis, dict(obs_dim=2, low=[0.0, np.nan], high=[1.0, 1.0]), "low", "finite (no NaN or inf)",
         "'1 non-finite values'"),
        (PolynomialBasis, dict(obs_dim=2, low=[0.0, 0.0], high=[np.inf, np.inf]), "high", "finite (no NaN or inf)",
         "'2 non-finite values'"),
        (PolynomialBasis, dict(obs_dim=3, low=[0.0, 0.0], high=[1.0, 1.0]), "low/high",
         "arrays of shape (3,) with low < high", "([0.0, 0.0], [1.0, 1.0])"),
        # RBFBasis, given centres
        (RBFBasis, dict(centers=[1.0, 2.0], widths=1.0), "centers", "a 2-D array", "'an array of shape (2,)'"),
        (RBFBasis, dict(centers=[[0.0, np.inf]], widths=1.0), "centers", "finite (no NaN or inf)",
         "'1 non-finite values'"),
        (RBFBasis, dict(centers=np.zeros((4, 2)), widths=[1.0, np.nan]), "widths", "finite (no NaN or inf)",
         "'1 non-finite values'"),
        (RBFBasis, dict(centers=np.zeros((4, 2)), widths=0.0), "widths",
         "positive, a scalar or of shape (2,) or (4, 2)", "'shape (4, 2)'"),
        (RBFBasis, dict(centers=np.zeros((4, 2)), widths=[1.0, -0.5]), "widths",
         "positive, a scalar or of shape (2,) or (4, 2)", "'shape (4, 2)'"),
        (RBFBasis, dict(centers=np.zeros((4, 3)), widths=[1.0, 1.0]), "widths",
         "positive, a scalar or of shape (3,) or (4, 3)", "'shape (2,)'"),
        (RBFBasis, dict(centers=np.zeros((4, 2)), widths=np.ones((2, 2))), "widths",
         "positive, a scalar or of shape (2,) or (4, 2)", "'shape (2, 2)'"),
        # RBFBasis, grid
        (RBFBasis, dict(low=[0.0]), "centers", "given, or 'low' and 'high' for a grid", "None"),
        (RBFBasis, dict(high=[1.0]), "centers", "given, or 'low' and 'high' for a grid", "None"),
        (RBFBasis, dict(low=[[0.0, 0.0]], high=[1.0, 1.0]), "low", "a 1-D array", "'an array of shape (1, 2)'"),
        (RBFBasis, dict(low=[0.0, 0.0], high=[1.0, np.nan]), "high", "finite (no NaN or inf)", "'1 non-finite values'"),
        (RBFBasis, dict(low=[0.0, 0.0], high=[1.0, 1.0, 1.0]), "low/high", "arrays of one shape with low < high",
         "([0.0, 0.0], [1.0, 1.0, 1.0])"),
        (RBFBasis, dict(low=[0.0, 1.0], high=[1.0, 1.0]), "low/high", "arrays of one shape with low < high",
         "([0.0, 1.0], [1.0, 1.0])"),
        (RBFBasis, dict(low=[0.0, 0.0], high=[1.0, 1.0], n_centers=2.0), "n_centers", "an int >= 1 or 2 of them", "2.0"),
        (RBFBasis, dict(low=[0.0, 0.0], high=[1.0, 1.0], n_centers=[2, 0]), "n_centers", "an int >= 1 or 2 of them",
         "[2, 0]"),
        (RBFBasis, dict(low=[0.0, 0.0], high=[1.0, 1.0], n_centers=True), "n_centers", "an int >= 1 or 2 of them",
         "True"),
        (RBFBasis, dict(low=[0.0], high=[1.0], width_scale=True), "width_scale", "a positive real number", "True"),
        (RBFBasis, dict(low=[0.0], high=[1.0], width_scale="1"), "width_scale", "a positive real number", "'1'"),
        (RBFBasis, dict(low=[0.0], high=[1.0], width_scale=-0.5), "width_scale", "a positive real number", "-0.5"),
    ],
)
def test_constructor_refusals_are_exact(cls, kwargs, param, expected, got):
    with pytest.raises(ParameterValueError, match=_msg(param, cls.__name__, expected, got)):
        cls(**kwargs)


@pytest.mark.parametrize(
    ("cls", "kwargs", "param", "expected", "got"),
    [
        (PolynomialBasis, dict(obs_dim=True), "obs_dim", "an int >= 1", "True"),
        (PolynomialBasis, dict(obs_dim=2, degree=2.0), "degree", "an int >= 1", "2.0"),
        (PolynomialBasis, dict(obs_dim=2, low=["a", "b"], high=[1.0, 1.0]), "low", "an array of real numbers", "'list'"),
        (RBFBasis, dict(centers=[["a"]], widths=1.0), "centers", "an array of real numbers", "'list'"),
        (RBFBasis, dict(centers=np.zeros((2, 1)), widths="wide"), "widths", "an array of real numbers", "'str'"),
        (RBFBasis, dict(low=[0.0], high=[object()]), "high", "an array of real numbers", "'list'"),
        (OneHotBasis, dict(n_states=3.0), "n_states", "an int >= 1", "3.0"),
    ],
)
def test_constructor_type_refusals_are_exact(cls, kwargs, param, expected, got):
    with pytest.raises(ParameterTypeError, match=_msg(param, cls.__name__, expected, got)):
        cls(**kwargs)


def test_repr_lists_the_saved_config():
    assert repr(PolynomialBasis(3, 4, interaction=False)) == (
        "PolynomialBasis(obs_dim=3, degree=4, interaction=False, include_constant=True)"
    )
    # n_centers is the number of centres m (6 here), not the width d (2)
    assert repr(RBFBasis(low=[0.0, 0.0], high=[1.0, 1.0], n_centers=[3, 2], include_constant=False)) == (
        "RBFBasis(include_constant=False, n_centers=6)"
    )
    assert repr(OneHotBasis(5, include_constant=True)) == "OneHotBasis(n_states=5, include_constant=True)"


def test_get_state_is_exactly_the_config_and_arrays():
    cfg, arrays = PolynomialBasis(2, 3, include_constant=False).get_state()
    assert cfg == {"type": "PolynomialBasis", "obs_dim": 2, "degree": 3, "interaction": True, "include_constant": False}
    assert arrays == {}  # no None entries: they could not be saved without pickle
    cfg, arrays = PolynomialBasis(2, 1, interaction=False, low=[0.0, -1.0], high=[3.0, 1.0]).get_state()
    assert cfg["interaction"] is False and sorted(arrays) == ["high", "low"]
    np.testing.assert_array_equal(arrays["low"], [0.0, -1.0])
    np.testing.assert_array_equal(arrays["high"], [3.0, 1.0])
    rbf = RBFBasis(low=[0.0, 0.0, 0.0], high=[1.0, 2.0, 3.0], n_centers=[2, 1, 2])
    cfg, arrays = rbf.get_state()
    assert cfg == {"type": "RBFBasis", "include_constant": True, "n_centers": 4}
    assert sorted(arrays) == ["centers", "widths"]
    np.testing.assert_array_equal(arrays["centers"], rbf.centers)
    np.testing.assert_array_equal(arrays["widths"], rbf.widths)
    assert OneHotBasis(2).get_state() == ({"type": "OneHotBasis", "n_states": 2, "include_constant": False}, {})


ROUND_TRIP = {
    "poly-pure-no-constant": PolynomialBasis(2, 3, interaction=False, include_constant=False),
    "poly-bounds-degree-1": PolynomialBasis(3, 1, low=[0.0, -1.0, 2.0], high=[1.0, 1.0, 3.0]),
    "rbf-grid-no-constant": RBFBasis(low=[0.0, -2.0], high=[1.0, 2.0], n_centers=[3, 2], width_scale=0.5,
                                     include_constant=False),
    "rbf-per-centre-widths": RBFBasis([[0.0, 1.0], [2.0, -1.0], [1.0, 1.0]], [[0.5, 1.0], [2.0, 0.3], [1.0, 1.0]]),
    "onehot-constant": OneHotBasis(5, include_constant=True),
}


@pytest.mark.parametrize("name", list(ROUND_TRIP))
def test_rebuilt_from_state_with_every_option(name):
    basis = ROUND_TRIP[name]
    again = basis_from_state(*basis.get_state())
    assert type(again) is type(basis) and repr(again) == repr(basis) and again.n_features == basis.n_features
    if isinstance(basis, OneHotBasis):
        x = np.array([[4.0], [0.0], [2.0]])
    else:
        x = np.random.default_rng(8).uniform(-3.0, 3.0, size=(10, basis.obs_dim))
    np.testing.assert_array_equal(again.phi(x), basis.phi(x))


@pytest.mark.parametrize(
    ("config", "arrays", "error", "match"),
    [
        ({"type": "SplineBasis"}, {}, ValueError, "^" + re.escape("Unknown basis type 'SplineBasis' in saved file.") + "$"),
        ({}, {}, ValueError, "^" + re.escape("Unknown basis type None in saved file.") + "$"),
        ({"type": "PolynomialBasis", "obs_dim": 2, "degree": 2, "interaction": True, "include_constant": True},
         {"low": np.zeros(2)}, ParameterValueError,
         _msg("low/high", "PolynomialBasis", "both given or both None", "(array([0., 0.]), None)")),
        ({"type": "PolynomialBasis", "obs_dim": 2, "degree": 0, "interaction": True, "include_constant": True},
         {}, ParameterValueError, _msg("degree", "PolynomialBasis", "an int >= 1", "0")),
        ({"type": "RBFBasis", "include_constant": True, "n_centers": 1},
         {"centers": np.array([[0.0, np.nan]]), "widths": np.ones((1, 2))}, ParameterValueError,
         _msg("centers", "RBFBasis", "finite (no NaN or inf)", "'1 non-finite values'")),
        ({"type": "RBFBasis", "include_constant": True, "n_centers": 1},
         {"centers": np.zeros((1, 2)), "widths": np.zeros((1, 2))}, ParameterValueError,
         _msg("widths", "RBFBasis", "positive, a scalar or of shape (2,) or (1, 2)", "'shape (1, 2)'")),
        ({"type": "OneHotBasis", "n_states": 0, "include_constant": False}, {}, ParameterValueError,
         _msg("n_states", "OneHotBasis", "an int >= 1", "0")),
    ],
)
def test_corrupt_states_are_refused(config, arrays, error, match):
    with pytest.raises(error, match=match):
        basis_from_state(config, arrays)


@pytest.mark.parametrize(
    ("config", "param", "owner", "got"),
    [
        ({"type": "PolynomialBasis", "obs_dim": 2, "degree": 2.5, "interaction": True, "include_constant": True},
         "degree", "PolynomialBasis", "2.5"),
        ({"type": "PolynomialBasis", "obs_dim": True, "degree": 2, "interaction": True, "include_constant": True},
         "obs_dim", "PolynomialBasis", "True"),
        ({"type": "OneHotBasis", "n_states": 3.7, "include_constant": False}, "n_states", "OneHotBasis", "3.7"),
        ({"type": "OneHotBasis", "n_states": "3", "include_constant": False}, "n_states", "OneHotBasis", "'3'"),
    ],
)
def test_a_saved_count_that_is_not_an_int_is_refused_not_truncated(config, param, owner, got):
    with pytest.raises(ParameterTypeError, match=_msg(param, owner, "an int >= 1", got)):
        basis_from_state(config, {})
