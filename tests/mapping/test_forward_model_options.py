"""The dynamics learner's forward-model options beyond the default cubic least squares:
random Fourier features, Huber's loss, trimming of non-smooth transitions. Each against a
case the default gets wrong; the default unchanged; bad values refused by name."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
import torch

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer import Transitions, collect_transitions
from gym_transfer.mapping import fit_mapping
from gym_transfer.mapping.dynamics_consistent import (
    DynamicsConsistentMapping,
    _Batch,
    fit_forward_model,
    fourier_features,
    step_inliers,
)

TINY_DYN = dict(n_restarts=2, n_steps=10, screen_steps=2, max_candidates=16, polish_iter=3, gw_subsample=60, n_train=200)


def _r2(y: np.ndarray, p: np.ndarray) -> np.ndarray:
    return 1 - ((y - p) ** 2).sum(0) / ((y - y.mean(0)) ** 2).sum(0)  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def psu_pair() -> tuple[Transitions, Transitions]:
    env = gym.make("PoleSwingUp-v0")
    return (collect_transitions(env, 200, seed=0, states="uniform"),
            collect_transitions(env, 150, seed=1, states="uniform"))


def test_fourier_features_are_one_z_and_cosines() -> None:
    rng = np.random.default_rng(0)
    Z, om, ph = rng.normal(size=(7, 3)), rng.normal(size=(3, 5)), rng.uniform(0, 6, 5)
    F = fourier_features(torch.as_tensor(Z), torch.as_tensor(om), torch.as_tensor(ph)).numpy()
    assert F.shape == (7, 1 + 3 + 5)
    np.testing.assert_allclose(F[:, 0], 1.0)
    np.testing.assert_allclose(F[:, 1:4], Z)
    np.testing.assert_allclose(F[:, 4:], np.cos(Z @ om + ph), atol=1e-15)


def test_fourier_forward_model_follows_what_a_cubic_cannot() -> None:
    # Δ = 0.1 sin(3 z₀) on z ∈ [−2, 2]: two periods, beyond a cubic
    rng = np.random.default_rng(1)
    Z = rng.uniform(-2, 2, (1500, 2))
    a = rng.integers(0, 2, 1500)
    nxt = Z + 0.1 * np.stack([np.sin(3 * Z[:, 0]), 0.5 * (2 * a - 1) + Z[:, 1]], 1)
    Zh = rng.uniform(-2, 2, (500, 2))
    ah = rng.integers(0, 2, 500)
    nh = Zh + 0.1 * np.stack([np.sin(3 * Zh[:, 0]), 0.5 * (2 * ah - 1) + Zh[:, 1]], 1)
    cubic = fit_forward_model(Z, a, nxt, 2)
    om, ph = rng.normal(size=(2, 200)) / 0.5, rng.uniform(0, 2 * np.pi, 200)
    four = fit_forward_model(Z, a, nxt, 2, omega=om, phase=ph, ridge=1e-6)
    r2_cubic, r2_four = _r2(nh - Zh, cubic.predict(Zh, ah) - Zh), _r2(nh - Zh, four.predict(Zh, ah) - Zh)
    assert r2_cubic[0] < 0.5 < 0.99 < r2_four[0]
    assert r2_four[1] > 0.99
    assert four.features(torch.zeros(1, 2, dtype=torch.float64)).shape == (1, 203)


def test_huber_forward_model_ignores_rare_gross_outliers() -> None:
    # 5 % of the steps are wall hits (Δ = −z₁, as 3-D Mountain Car's velocity reset): least
    # squares bends the whole fit to them, Huber's loss does not
    rng = np.random.default_rng(2)
    Z = rng.uniform(-1, 1, (2000, 2))
    a = rng.integers(0, 2, 2000)
    step = np.stack([0.01 * Z[:, 1], 0.002 * np.cos(3 * Z[:, 0]) + 0.001 * (2 * a - 1)], 1)
    hit = rng.random(2000) < 0.05
    step[hit, 1] = -Z[hit, 1]
    nxt = Z + step
    smooth = ~hit
    sq = fit_forward_model(Z, a, nxt, 2)
    hu = fit_forward_model(Z, a, nxt, 2, loss="huber")
    r2_sq = _r2(step[smooth], sq.predict(Z, a)[smooth] - Z[smooth])
    r2_hu = _r2(step[smooth], hu.predict(Z, a)[smooth] - Z[smooth])
    # as good as least squares on the smooth steps alone (an oracle; a cubic's limit on
    # cos 3z is R² 0.96 here), where least squares on all steps is far off (−322)
    oracle = fit_forward_model(Z[smooth], a[smooth], nxt[smooth], 2)
    r2_or = _r2(step[smooth], oracle.predict(Z, a)[smooth] - Z[smooth])
    assert r2_sq[1] < 0 and r2_hu[1] > r2_or[1] - 0.01 and r2_or[1] > 0.9, (r2_sq, r2_hu, r2_or)
    # the wall hits are what a robust model of the task's own steps flags; without them, least
    # squares is the oracle's again
    keep = step_inliers(Z, a, nxt, 2, 5.0)
    assert (~keep[hit]).mean() > 0.95 and keep[smooth].mean() > 0.98
    trimmed = fit_forward_model(Z[keep], a[keep], nxt[keep], 2)
    assert _r2(step[smooth], trimmed.predict(Z, a)[smooth] - Z[smooth])[1] > r2_or[1] - 0.01
    # bounded: with max_iter=0 the Huber fit is the least-squares one
    np.testing.assert_allclose(fit_forward_model(Z, a, nxt, 2, loss="huber", max_iter=0).weights, sq.weights)


def test_default_forward_model_is_the_cubic_least_squares(psu_pair: tuple[Transitions, Transitions]) -> None:
    src, tgt = psu_pair
    a = fit_mapping(src, tgt, method="dynamics", random_state=4, **TINY_DYN)
    b = fit_mapping(src, tgt, method="dynamics", random_state=4, forward_model="polynomial", forward_loss="squared",
                    trim_outliers=0.0, **TINY_DYN)
    np.testing.assert_array_equal(a.state_matrix_, b.state_matrix_)
    assert a.forward_model_.omega is None and a.forward_model_.weights.shape[1] == 35
    assert a.n_trimmed_ == (0, 0) and a.n_train_ == 200

    def refit(m: DynamicsConsistentMapping, **kw: object) -> np.ndarray:
        # f̂_t as the mapping holds it, refit by hand from its target scaler: the options are wired through
        sc = m.target_scaler_
        return fit_forward_model(sc.transform(tgt.obs), tgt.actions, sc.transform(tgt.next_obs), 2,  # type: ignore[arg-type]
                                 **kw).weights

    np.testing.assert_allclose(a.forward_model_.weights, refit(a), rtol=1e-12)
    h = fit_mapping(src, tgt, method="dynamics", random_state=4, forward_loss="huber", **TINY_DYN)
    np.testing.assert_allclose(h.forward_model_.weights, refit(h, loss="huber"), rtol=1e-12)
    assert np.abs(h.forward_model_.weights - a.forward_model_.weights).max() > 1e-6
    c = fit_mapping(src, tgt, method="dynamics", random_state=4, forward_model="fourier", n_fourier=20, **TINY_DYN)
    assert c.forward_model_.omega.shape == (4, 20) and c.forward_model_.weights.shape[1] == 1 + 4 + 20
    d = fit_mapping(src, tgt, method="dynamics", random_state=4, forward_model="fourier", n_fourier=20, **TINY_DYN)
    np.testing.assert_array_equal(c.state_matrix_, d.state_matrix_)  # same seed, same Fourier draws
    assert not np.array_equal(a.state_matrix_, c.state_matrix_)
    w = fit_mapping(src, tgt, method="dynamics", random_state=4, forward_model="fourier", n_fourier=200,
                    fourier_lengthscale=0.25, **TINY_DYN)
    assert 3.6 < float(w.forward_model_.omega.std()) < 4.4  # frequencies ~ N(0, 1/ℓ²)
    e = fit_mapping(src, tgt, method="dynamics", random_state=4, trim_outliers=3.0, forward_loss="huber", **TINY_DYN)
    assert e.n_trimmed_[0] > 0 and e.n_train_ == 200 - e.n_trimmed_[0]  # all 200 drawn, the outliers left out


def test_fourier_jacobian_is_the_autograd_one() -> None:
    # Levenberg–Marquardt's Jacobian goes through the features' forward-mode derivative: exact
    # for the Fourier features too (the cosines' rows, against autograd of the residuals).
    rng = np.random.default_rng(3)
    Zt = rng.uniform(-1, 1, (120, 4))
    at = rng.integers(0, 3, 120)
    fm = fit_forward_model(Zt, at, Zt + 0.1 * np.sin(2 * Zt[:, ::-1]) + 0.05 * at[:, None], 3,
                           omega=rng.normal(size=(4, 20)), phase=rng.uniform(0, 6, 20))
    Zs = rng.normal(size=(50, 2))
    data = _Batch(Zs, rng.integers(0, 2, 50), Zs + 0.1 * rng.normal(size=(50, 2)), Zt, fm, 2, 3, -0.5)
    m = DynamicsConsistentMapping(w_centre=0.3, w_cycle=0.0, w_support=2.0)
    theta = torch.as_tensor(rng.normal(size=(3, 12)))
    H = torch.as_tensor(rng.integers(0, 3, (3, 2)))
    _, J = data.residual_vector(theta, H, m, (4, 2), False, jacobian=True)
    assert J is not None

    def unscaled(t: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        A, c = t[:8].reshape(4, 2), t[8:12]
        zt = data.z @ A.T + c
        pred = torch.einsum("nk,nkd->nd", fm.features(zt), data.W[h[data.a]])
        return ((data.dz @ A.T) / data.dscale - pred).flatten()

    r, _ = data.residual_vector(theta, H, m, (4, 2), False)
    U = torch.func.vmap(unscaled)(theta, H)
    n_dyn = 50 * 4
    scale = r[:, :n_dyn] / U
    J_auto = scale[:, :1, None] * torch.func.vmap(torch.func.jacfwd(unscaled))(theta, H)
    assert torch.allclose(J[:, :n_dyn], J_auto, atol=1e-11)
    assert J_auto.abs().max() > 0.1


@pytest.mark.parametrize(("kw", "match"), [
    ({"forward_model": "spline"}, "'forward_model' parameter of DynamicsConsistentMapping must be one of "
                                  "'polynomial', 'fourier'. Got 'spline' instead"),
    ({"forward_loss": "l1"}, "'forward_loss' parameter of DynamicsConsistentMapping must be one of 'squared', "
                             "'huber'. Got 'l1' instead"),
    ({"trim_outliers": -1.0}, "'trim_outliers' parameter of DynamicsConsistentMapping must be in"),
    ({"n_fourier": 0}, "'n_fourier' parameter of DynamicsConsistentMapping must be an int >= 1"),
    ({"fourier_lengthscale": 0.0}, "'fourier_lengthscale' parameter of DynamicsConsistentMapping must be in"),
])
def test_bad_forward_model_options(psu_pair: tuple[Transitions, Transitions], kw: dict, match: str) -> None:
    m = DynamicsConsistentMapping(**kw)
    with pytest.raises(ValueError, match=match):
        m.fit(*psu_pair)
    assert not hasattr(m, "action_map_")


def test_fit_forward_model_refuses_an_unknown_loss() -> None:
    # (an unknown loss used to fit least squares silently)
    Z = np.random.default_rng(0).uniform(-1, 1, (20, 2))
    a = np.arange(20) % 2
    with pytest.raises(ValueError, match="^" + re.escape(
            "The 'loss' parameter of fit_forward_model must be one of 'squared', 'huber'. Got 'hubr' instead.") + "$"):
        fit_forward_model(Z, a, Z + 0.01, 2, loss="hubr")
