"""Bases: hand-computed features, widths, layout of the per-action blocks."""

from __future__ import annotations

import numpy as np
import pytest

from gym_transfer.agents.basis import (
    OneHotBasis,
    PolynomialBasis,
    RBFBasis,
    action_blocks,
    basis_from_state,
    block_weights,
)


def test_polynomial_degree2_with_cross_terms():
    b = PolynomialBasis(obs_dim=2, degree=2)
    assert b.n_features == 6
    np.testing.assert_allclose(b.phi(np.array([[2.0, 3.0], [0.0, -1.0]])), [[1, 2, 3, 4, 6, 9], [1, 0, -1, 0, 0, 1]])
    assert PolynomialBasis(4, 2).n_features == 15  # C(4 + 2, 2)
    assert PolynomialBasis(4, 2, interaction=False, include_constant=False).n_features == 8


def test_polynomial_rescales_bounds_to_unit_box():
    b = PolynomialBasis(1, 1, low=[0.0], high=[4.0])
    np.testing.assert_allclose(b.phi([[0.0], [2.0], [4.0]]), [[1, -1], [1, 0], [1, 1]])


def test_rbf_grid_values():
    b = RBFBasis(low=[-1.0, 0.0], high=[1.0, 2.0], n_centers=[3, 2])
    assert b.n_features == 1 + 6
    phi = b.phi(np.array([[0.0, 0.0]]))
    # centre (0, 0): exp(0) = 1; centre (1, 2): dx = 1 (σ=1), dy = 2 (σ=2) -> exp(-½(1 + 1))
    i00 = 1 + 2 * 1 + 0
    i12 = 1 + 2 * 2 + 1
    assert phi[0, 0] == 1.0 and phi[0, i00] == pytest.approx(1.0) and phi[0, i12] == pytest.approx(np.exp(-1.0))


def test_rbf_given_centres_match_direct_formula():
    rng = np.random.default_rng(0)
    c, w, x = rng.normal(size=(7, 3)), rng.uniform(0.5, 2, size=(7, 3)), rng.normal(size=(11, 3))
    direct = np.exp(-0.5 * (((x[:, None, :] - c[None]) / w[None]) ** 2).sum(-1))
    np.testing.assert_allclose(RBFBasis(c, w, include_constant=False).phi(x), direct, atol=1e-12)


def test_onehot_and_errors():
    np.testing.assert_array_equal(OneHotBasis(3).phi([[1.0]]), [[0, 1, 0]])
    with pytest.raises(ValueError, match="integer state indices in"):
        OneHotBasis(3).phi([[3.0]])
    with pytest.raises(ValueError, match="'obs' parameter of PolynomialBasis must be of shape"):
        PolynomialBasis(2).phi(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="'widths' parameter of RBFBasis must be given"):
        RBFBasis(centers=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="'low/high' parameter of RBFBasis"):
        RBFBasis(low=[1.0], high=[0.0])


def test_single_observation_gives_one_row():
    assert PolynomialBasis(2).phi([1.0, 2.0]).shape == (6,)


def test_action_blocks_and_weights_layout_agree():
    psi = np.array([[1.0, 2.0], [3.0, 4.0]])
    feats = action_blocks(psi, np.array([1, 0]), 3)
    np.testing.assert_array_equal(feats, [[0, 0, 1, 2, 0, 0], [3, 4, 0, 0, 0, 0]])
    w = np.arange(6.0)
    q = psi @ block_weights(w, 3)  # Q(s, a) for every a
    np.testing.assert_allclose(q[[0, 1], [1, 0]], (feats * w).sum(1))


@pytest.mark.parametrize(
    "basis",
    [PolynomialBasis(3, 2, low=[-1, -2, -3], high=[1, 2, 3]), RBFBasis(low=[0, 0], high=[1, 1], n_centers=2), OneHotBasis(4)],
)
def test_state_round_trip(basis):
    cfg, arrays = basis.get_state()
    again = basis_from_state(cfg, arrays)
    # random points, not only 0: at the origin of a symmetric box a basis that lost its
    # bounds gives the same features
    x = np.random.default_rng(0).uniform(-3, 3, size=(20, basis.obs_dim))
    if isinstance(basis, OneHotBasis):
        x = np.arange(4.0)[:, None]
    np.testing.assert_array_equal(again.phi(x), basis.phi(x))
    assert type(again) is type(basis)


@pytest.mark.parametrize(
    ("cls", "kwargs", "param", "expected", "got"),
    [
        (RBFBasis, dict(centers=np.zeros((0, 2)), widths=np.ones(0)), "centers", "a non-empty (m, d) array",
         "'shape (0, 2)'"),
        (RBFBasis, dict(centers=np.zeros((2, 2))), "widths", "given together with 'centers'", "None"),
        (RBFBasis, dict(), "centers", "given, or 'low' and 'high' for a grid", "None"),
        (RBFBasis, dict(low=[0, 0], high=[1, 1], n_centers=0), "n_centers", "an int >= 1 or 2 of them", "0"),
        # a count per dimension of the wrong length (numpy's broadcast error before)
        (RBFBasis, dict(low=[0, 0], high=[1, 1], n_centers=[3, 3, 3]), "n_centers", "an int >= 1 or 2 of them",
         "[3, 3, 3]"),
        (RBFBasis, dict(centers=np.zeros((4, 2)), widths=[1.0, 1.0, 1.0]), "widths",
         "positive, a scalar or of shape (2,) or (4, 2)", "'shape (3,)'"),
        (RBFBasis, dict(low=[0, 0], high=[1, 1], width_scale=0), "width_scale", "a positive real number", "0"),
        (RBFBasis, dict(low=[1.0], high=[0.0]), "low/high", "arrays of one shape with low < high", "([1.0], [0.0])"),
        (PolynomialBasis, dict(obs_dim=0), "obs_dim", "an int >= 1", "0"),
        (PolynomialBasis, dict(obs_dim=2, degree=0), "degree", "an int >= 1", "0"),
        (PolynomialBasis, dict(obs_dim=2, low=[0, 0], high=[0, 1]), "low/high",
         "arrays of shape (2,) with low < high", "([0.0, 0.0], [0.0, 1.0])"),
        (OneHotBasis, dict(n_states=0), "n_states", "an int >= 1", "0"),
    ],
)
def test_constructor_errors_are_exact(cls, kwargs, param, expected, got):
    import re

    msg = f"The '{param}' parameter of {cls.__name__} must be {expected}. Got {got} instead."
    with pytest.raises(ValueError, match="^" + re.escape(msg) + "$"):
        cls(**kwargs)
