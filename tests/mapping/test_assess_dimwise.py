"""assess's dimension-wise dynamics score (an option beside ``dynamics_score``): today's score
is unchanged bit for bit (the same formula, the same random draws), and the new per-dimension
scores are each dimension's own residual over its own random-pairing residual, averaged with
equal weights."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gym_transfer import Transitions, env_protocol
from gym_transfer.mapping import HandCodedMapping, assess
from gym_transfer.mapping.assess import _decode, dimensionwise_scores, dimwise_mean, energy_distance
from gym_transfer.pairs import get_pair

PSU = get_pair("psu-to-psu")


@pytest.fixture(scope="module")
def psu_data() -> tuple[Transitions, Transitions]:
    return PSU.collect(0, n_source=600, n_target=700)


class OffsetNext:
    """The reference with ``offset`` added to target state dimension ``dim`` of s' only."""

    def __init__(self, dim: int, offset: float) -> None:
        self.ref = PSU.reference_mapping()
        self.dim, self.offset = dim, offset
        self.n_features_in_, self.n_outputs_ = 9, 9

    def predict(self, X: np.ndarray) -> np.ndarray:
        Y = np.array(self.ref.predict(X), dtype=np.float64)
        Y[:, 5 + self.dim] += self.offset
        return Y


def _todays_score_and_floor(mapping, src: Transitions, tgt: Transitions, seed: int) -> tuple[float, float]:
    """assess's dynamics score and energy floor as they were computed before the option was added
    (the same expressions, the same sequence of draws; no subsampling at these sizes)."""
    rng = np.random.default_rng(seed)
    d = tgt.obs_dim
    Y = np.asarray(mapping.predict(src.triplets()), dtype=np.float64)
    a = _decode(Y[:, d], tgt.action_values)
    s, s2 = Y[:, :d], Y[:, d + 1:]
    step = tgt.next_obs - tgt.obs
    step_sc = np.where(step.std(axis=0) > 1e-12, step.std(axis=0), 1.0)
    f_s = np.asarray(env_protocol.batch_dynamics(PSU.make_target())(s, a)[0], dtype=np.float64)
    resid = float(np.mean(((f_s - s2) / step_sc) ** 2))
    ms = s2 - s
    rand = [float(np.mean(((f_s - s - ms[rng.permutation(len(s))]) / step_sc) ** 2)) for _ in range(5)]
    score = resid / float(np.mean(rand))
    mu, sd = tgt.obs.mean(axis=0), np.where(tgt.obs.std(axis=0) > 1e-12, tgt.obs.std(axis=0), 1.0)
    Zp = (tgt.obs - mu) / sd
    half = rng.permutation(len(Zp))
    return score, energy_distance(Zp[half[: len(Zp) // 2]], Zp[half[len(Zp) // 2:]])


@pytest.mark.parametrize("name", ["swap", "offset"])
def test_todays_dynamics_score_is_unchanged_bit_for_bit(psu_data, name: str) -> None:
    src, tgt = psu_data
    chi = (HandCodedMapping(np.eye(4)[[2, 1, 0, 3]], [0, 1], source=src, target=tgt) if name == "swap"
           else OffsetNext(1, 0.01))
    r = assess(chi, src, tgt, pair=PSU, random_state=4)
    score, floor = _todays_score_and_floor(chi, src, tgt, 4)
    assert r.dynamics_score == score  # exact: the same floating-point expression
    assert r.state_distance_floor == floor  # exact: the option draws no random numbers of its own


@pytest.mark.parametrize("dim", [0, 1, 2, 3])
def test_dimwise_score_weights_every_dimension_once(psu_data, dim: int) -> None:
    src, tgt = psu_data
    step_sd = (tgt.next_obs - tgt.obs).std(axis=0)
    r = assess(OffsetNext(dim, float(step_sd[dim])), src, tgt, pair=PSU, random_state=1)
    per = np.array(r.dynamics_score_per_dim)
    res, rnd = np.array(r.dynamics_residual_per_dim), np.array(r.dynamics_residual_random_per_dim)
    assert per.shape == res.shape == rnd.shape == (4,)
    # the offset is one pool step std on s'_dim: residual 1 there (step units), 0 elsewhere
    assert res[dim] == pytest.approx(1.0, rel=1e-9)
    assert np.all(np.delete(per, dim) < 1e-12) and int(np.argmax(per)) == dim
    np.testing.assert_allclose(per, res / rnd, rtol=1e-12)
    # the same residuals and random pairings as today's score: their means are today's two
    assert res.mean() == pytest.approx(r.dynamics_residual, rel=1e-12)
    assert rnd.mean() == pytest.approx(r.dynamics_residual_random, rel=1e-12)
    # the random pairing adds the step's own spread (~2 pool step variances) to the offset's 1
    assert 2.0 < rnd[dim] < 5.0 and 0.2 < per[dim] < 0.5
    # equal weights: a quarter of the one corrupted dimension's score, not the ratio of means
    assert r.dynamics_score_dimwise == pytest.approx(per[dim] / 4, rel=1e-9)
    assert abs(r.dynamics_score_dimwise - r.dynamics_score) > 0.01 * r.dynamics_score
    d = r.to_dict()
    json.dumps(d)
    assert d["dynamics_score_dimwise"] == r.dynamics_score_dimwise and d["dynamics_score_per_dim"] == per.tolist()


def test_the_reference_scores_zero_dimensionwise(psu_data) -> None:
    src, tgt = psu_data
    r = assess(PSU.reference_mapping(), src, tgt, pair=PSU, random_state=0)
    assert len(r.dynamics_score_per_dim) == 4 and max(r.dynamics_score_per_dim) < 1e-12
    assert 0.0 <= r.dynamics_score_dimwise < 1e-12


def test_dimensionwise_helpers() -> None:
    got = dimensionwise_scores(np.array([0.5, 3.0, 1.0, 0.0]), np.array([2.0, 3.0, 0.0, 4.0]))
    np.testing.assert_array_equal(got[[0, 1, 3]], [0.25, 1.0, 0.0])
    assert np.isnan(got[2])  # a dimension random pairing does not disturb has no scale
    assert dimwise_mean(got) == pytest.approx((0.25 + 1.0 + 0.0) / 3, rel=1e-15)
    assert np.isnan(dimwise_mean(np.array([np.nan, np.nan])))
    with pytest.raises(ValueError, match="'residual' parameter of dimensionwise_scores"):
        dimensionwise_scores(np.ones(3), np.ones(4))
