"""Bases against independently written references, at random points (issue 15).

Each reference below is written another way than ``basis.py``: the polynomial's monomials
come from filtering ``itertools.product`` and are evaluated as powers (the basis uses
``combinations_with_replacement`` and a product recurrence), the RBF grid from
``np.meshgrid`` and the Gaussians from the ``(n, m, d)`` difference array (the basis uses
``itertools.product`` and the expanded square). The points are random and lie inside and
outside the bounds, with a batch size unlike ``d`` and ``n_features``.
"""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer.agents.basis import (
    OneHotBasis,
    PolynomialBasis,
    RBFBasis,
    action_blocks,
    block_weights,
    default_basis,
    env_bounds,
)


def ref_exponents(d: int, degree: int, interaction: bool, include_constant: bool) -> np.ndarray:
    """Monomials by total degree; within a degree the exponent vectors in decreasing
    lexicographic order (x0², x0x1, x0x2, x1², ...), as the class docstring promises."""
    rows: list[tuple[int, ...]] = [(0,) * d] if include_constant else []
    for total in range(1, degree + 1):
        if interaction:
            rows += sorted((e for e in itertools.product(range(total + 1), repeat=d) if sum(e) == total), reverse=True)
        else:
            rows += [tuple(total if j == i else 0 for j in range(d)) for i in range(d)]
    return np.array(rows).reshape(-1, d)


def ref_polynomial(x: np.ndarray, exps: np.ndarray, low=None, high=None) -> np.ndarray:
    z = x if low is None else 2.0 * (x - np.asarray(low)) / (np.asarray(high) - np.asarray(low)) - 1.0
    return np.prod(z[:, None, :] ** exps[None, :, :], axis=2)


def ref_gaussians(x: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * (((x[:, None, :] - centers[None]) / widths[None]) ** 2).sum(axis=2))


def ref_grid(low, high, counts, scale):
    """Grid centres (last axis fastest) and widths σ_i = scale × spacing (half the range on a one-point axis)."""
    axes, sig = [], []
    for lo, hi, k in zip(low, high, counts, strict=True):
        if k == 1:
            axes.append(np.array([lo + (hi - lo) / 2.0]))
            sig.append((hi - lo) / 2.0)
        else:
            axes.append(lo + (hi - lo) * np.arange(k) / (k - 1))
            sig.append((hi - lo) / (k - 1))
    mesh = np.meshgrid(*axes, indexing="ij")
    centers = np.stack([m.ravel() for m in mesh], axis=1)
    return centers, np.tile(np.array(sig) * scale, (len(centers), 1))


POLY_CASES = {
    "d3-p4-bounds": dict(obs_dim=3, degree=4, low=[-1.0, 0.5, -6.0], high=[2.0, 4.0, -1.0]),
    "d3-p3-pure-powers-bounds": dict(obs_dim=3, degree=3, interaction=False, low=[-2.0, 1.0, 0.0], high=[1.0, 3.0, 0.5]),
    "d2-p3-no-constant": dict(obs_dim=2, degree=3, include_constant=False),
    "d4-p2-pure-no-constant": dict(obs_dim=4, degree=2, interaction=False, include_constant=False,
                                   low=[0.0, -1.0, -3.0, 1.0], high=[1.0, 2.0, -2.0, 5.0]),
    "d1-p5": dict(obs_dim=1, degree=5),
    "d3-p1-no-constant": dict(obs_dim=3, degree=1, include_constant=False, low=[0.0, 0.0, 0.0], high=[1.0, 2.0, 4.0]),
}


@pytest.mark.parametrize("name", list(POLY_CASES))
def test_polynomial_features_match_powers_at_random_points(name):
    kw = POLY_CASES[name]
    b = PolynomialBasis(**kw)
    exps = ref_exponents(kw["obs_dim"], kw["degree"], kw.get("interaction", True), kw.get("include_constant", True))
    np.testing.assert_array_equal(b.exponents, exps)
    assert b.n_features == len(exps) and isinstance(b.n_features, int)
    rng = np.random.default_rng(3)
    lo = np.asarray(kw.get("low", [-2.0] * kw["obs_dim"]))
    hi = np.asarray(kw.get("high", [2.0] * kw["obs_dim"]))
    x = rng.uniform(lo - 1.0, hi + 1.0, size=(7, kw["obs_dim"]))
    for _ in range(2):  # twice: np.empty's memory is then reused
        np.testing.assert_allclose(b.phi(x), ref_polynomial(x, exps, kw.get("low"), kw.get("high")), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.phi(x[2]), b.phi(x)[2], rtol=0, atol=0)


def test_polynomial_counts_are_the_binomial_ones():
    from math import comb

    for d, p in [(1, 3), (2, 4), (4, 3), (5, 2)]:
        assert PolynomialBasis(d, p).n_features == comb(d + p, p)
        assert PolynomialBasis(d, p, include_constant=False).n_features == comb(d + p, p) - 1
        assert PolynomialBasis(d, p, interaction=False).n_features == 1 + d * p


@pytest.mark.parametrize(
    ("low", "high", "counts", "scale"),
    [
        ([-1.0, 0.5, 2.0], [1.0, 3.0, 5.0], [2, 3, 1], 0.7),
        ([-0.5, 10.0], [1.5, 14.0], [4, 2], 1.0),
        ([3.0], [7.0], [1], 2.5),
    ],
)
def test_rbf_grid_matches_meshgrid_reference(low, high, counts, scale):
    for include_constant in (True, False):
        b = RBFBasis(low=low, high=high, n_centers=counts, width_scale=scale, include_constant=include_constant)
        centers, widths = ref_grid(low, high, counts, scale)
        np.testing.assert_allclose(b.centers, centers, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(b.widths, widths, rtol=1e-13)
        assert b.obs_dim == len(low) and b.n_features == len(centers) + include_constant
        x = np.random.default_rng(5).uniform(np.array(low) - 1.0, np.array(high) + 1.0, size=(9, len(low)))
        want = ref_gaussians(x, centers, widths)
        if include_constant:
            want = np.hstack([np.ones((9, 1)), want])
        np.testing.assert_allclose(b.phi(x), want, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(b.phi(centers)[:, int(include_constant):].diagonal(), 1.0, atol=1e-12)


def test_rbf_defaults_are_3_per_axis_unit_scale_and_a_constant():
    b = RBFBasis(low=[0.0, -1.0], high=[2.0, 1.0])
    centers, widths = ref_grid([0.0, -1.0], [2.0, 1.0], [3, 3], 1.0)
    np.testing.assert_allclose(b.centers, centers)
    np.testing.assert_allclose(b.widths, widths)
    assert b.include_constant and b.n_features == 10
    given = RBFBasis(centers, 1.0)
    assert given.include_constant and given.n_features == 10
    np.testing.assert_array_equal(given.phi(np.zeros((2, 2)))[:, 0], 1.0)


def test_rbf_one_count_for_every_axis_and_widths_below_one():
    b = RBFBasis(low=[0.0, -4.0], high=[1.0, 4.0], n_centers=3, width_scale=0.5)
    centers, widths = ref_grid([0.0, -4.0], [1.0, 4.0], [3, 3], 0.5)
    np.testing.assert_allclose(b.centers, centers)
    np.testing.assert_allclose(b.widths, widths)  # σ = 0.25 and 2
    given = RBFBasis(centers[:4], 0.5)  # a scalar width below 1 is accepted
    np.testing.assert_array_equal(given.widths, np.full((4, 2), 0.5))


def test_rbf_given_centres_broadcast_every_width_shape():
    rng = np.random.default_rng(11)
    c = rng.normal(size=(5, 3))
    x = rng.normal(size=(6, 3))
    per_dim = np.array([0.4, 1.3, 2.0])
    for widths, full in [
        (0.8, np.full((5, 3), 0.8)),
        ([0.6], np.full((5, 3), 0.6)),  # shape (1,) with d = 3
        (per_dim, np.tile(per_dim, (5, 1))),
        (rng.uniform(0.3, 2.0, size=(5, 3)), None),
    ]:
        full = np.asarray(widths) if full is None else full
        b = RBFBasis(c, widths, include_constant=False)
        np.testing.assert_array_equal(b.widths, full)
        np.testing.assert_allclose(b.phi(x), ref_gaussians(x, c, full), rtol=1e-10, atol=1e-14)


def test_rbf_features_of_float32_input_are_computed_in_float64():
    """A float32 batch gives exactly the features of the same values as float64 (the
    expanded square cancels digits, so squaring in float32 would show)."""
    b = RBFBasis(low=[-1.0, 0.0, 2.0], high=[1.0, 3.0, 5.0], n_centers=3)
    x32 = np.random.default_rng(2).uniform(-1.0, 5.0, size=(8, 3)).astype(np.float32)
    np.testing.assert_array_equal(b.phi(x32), b.phi(x32.astype(np.float64)))
    assert b.phi(x32).dtype == np.float64


def test_onehot_with_constant_and_many_rows():
    b = OneHotBasis(4, include_constant=True)
    assert b.n_features == 5
    idx = np.array([3, 0, 2, 2, 1, 0, 3])
    want = np.hstack([np.eye(4)[idx], np.ones((7, 1))])
    np.testing.assert_array_equal(b.phi(idx[:, None].astype(float)), want)
    np.testing.assert_array_equal(OneHotBasis(4).phi(idx[:, None]), np.eye(4)[idx])  # integer input
    np.testing.assert_array_equal(OneHotBasis(1).phi([[0.0]]), [[1.0]])


def test_action_blocks_at_random_against_a_loop():
    rng = np.random.default_rng(4)
    n, k, n_a = 6, 4, 3
    psi = rng.normal(size=(n, k))
    a = rng.integers(n_a, size=n)
    feats = action_blocks(psi, a, n_a)
    want = np.zeros((n, k * n_a))
    for i in range(n):
        want[i, a[i] * k:(a[i] + 1) * k] = psi[i]
    np.testing.assert_array_equal(feats, want)
    w = rng.normal(size=k * n_a)
    W = block_weights(w, n_a)
    assert W.shape == (k, n_a)
    np.testing.assert_allclose(psi @ W, np.stack([psi @ w[j * k:(j + 1) * k] for j in range(n_a)], axis=1))


# ------------------------------------------------------------------ default_basis, env_bounds
class _Env(gym.Env):
    """An env with a given observation space and, optionally, sampling bounds."""

    action_space = gym.spaces.Discrete(2)

    def __init__(self, space, sampling_bounds=None):
        self.observation_space = space
        if sampling_bounds is not None:
            self.sampling_bounds = sampling_bounds

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


BOX = gym.spaces.Box(np.array([-5.0, -1.0], dtype=np.float32), np.array([5.0, 0.3], dtype=np.float32))
UNBOUNDED = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)


def test_env_bounds_prefers_sampling_bounds_then_a_finite_box():
    lo, hi = env_bounds(_Env(BOX, ([-1.0, -0.5], [2.0, 0.25])))
    np.testing.assert_array_equal(lo, [-1.0, -0.5])
    np.testing.assert_array_equal(hi, [2.0, 0.25])
    wrapped = gym.wrappers.TimeLimit(_Env(BOX, ([-1.0, -0.5], [2.0, 0.25])), 10)
    np.testing.assert_array_equal(env_bounds(wrapped)[1], [2.0, 0.25])
    lo, hi = env_bounds(_Env(BOX))
    assert lo.dtype == hi.dtype == np.float64  # as sampling_bounds gives them
    np.testing.assert_array_equal(lo, BOX.low.astype(np.float64))
    np.testing.assert_array_equal(hi, BOX.high.astype(np.float64))


@pytest.mark.parametrize(
    "space",
    [
        UNBOUNDED,
        gym.spaces.Box(np.array([-np.inf, 0.0]), np.array([1.0, 1.0]), dtype=np.float64),  # only low infinite
        gym.spaces.Box(np.array([0.0, 0.0]), np.array([1.0, np.inf]), dtype=np.float64),  # only high infinite
        gym.spaces.Discrete(5),
    ],
)
def test_env_bounds_none_without_finite_bounds(space):
    assert env_bounds(_Env(space)) is None


def test_default_basis_is_the_3_per_axis_rbf_grid_over_the_sampling_bounds():
    b = default_basis(_Env(BOX, ([-1.0, -0.5], [2.0, 0.25])))
    assert type(b) is RBFBasis and b.include_constant and b.n_features == 3**2 + 1
    centers, widths = ref_grid([-1.0, -0.5], [2.0, 0.25], [3, 3], 1.0)
    np.testing.assert_allclose(b.centers, centers)
    np.testing.assert_allclose(b.widths, widths)
    b = default_basis(_Env(BOX))  # no sampling bounds: the space's
    centers, _ = ref_grid(BOX.low.astype(float), BOX.high.astype(float), [3, 3], 1.0)
    np.testing.assert_allclose(b.centers, centers)


@pytest.mark.parametrize(
    "env",
    [
        _Env(UNBOUNDED),
        _Env(UNBOUNDED, ([-1.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0, 2.0])),  # sampling bounds of the wrong width
        _Env(UNBOUNDED, ([-1.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0])),  # a low of the wrong width
        _Env(UNBOUNDED, ([-1.0, 0.0, 0.0], [1.0, 0.0, 1.0])),  # an axis of zero width
    ],
)
def test_default_basis_falls_back_to_a_degree_2_polynomial(env):
    b = default_basis(env)
    assert type(b) is PolynomialBasis
    assert (b.obs_dim, b.degree, b.interaction, b.include_constant, b.low) == (3, 2, True, True, None)


@pytest.mark.parametrize("space", [gym.spaces.Discrete(4), gym.spaces.Box(0.0, 1.0, shape=(2, 2))])
def test_default_basis_refuses_what_is_not_a_1d_box(space):
    with pytest.raises(TypeError) as info:
        default_basis(_Env(space))
    assert str(info.value) == f"default_basis needs a 1-D Box observation space. Got {space} instead."
