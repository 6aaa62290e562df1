"""Save/load of non-default bases, evaluated at random points (issue 15).

At the origin a polynomial basis with symmetric bounds gives the same features with
and without its bounds, so a round trip checked only at 0 misses a lost ``low``/``high``;
these tests use asymmetric bounds, every non-default option and random points.
"""

from __future__ import annotations

import json
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer import collect_transitions
from gym_transfer.agents import LSPI, PolynomialBasis, RBFBasis
from gym_transfer.agents.basis import basis_from_state

RNG_POINTS = np.random.default_rng(7)

BASES = {
    "poly-bounds": PolynomialBasis(3, 3, low=[-1.0, 0.0, -5.0], high=[2.0, 4.0, -1.0]),
    "poly-pure-powers": PolynomialBasis(3, 4, interaction=False, include_constant=False,
                                        low=[-2.0, -1.0, 0.5], high=[1.0, 3.0, 2.5]),
    "poly-no-bounds": PolynomialBasis(3, 2, include_constant=False),
    "rbf-grid": RBFBasis(low=[-1.0, 0.0, 2.0], high=[1.0, 3.0, 5.0], n_centers=[2, 3, 1], width_scale=0.7,
                         include_constant=False),
    "rbf-given": RBFBasis(RNG_POINTS.normal(size=(5, 3)), RNG_POINTS.uniform(0.3, 2.0, size=(5, 3))),
}


@pytest.mark.parametrize("name", list(BASES))
def test_state_round_trip_at_random_points(name):
    basis = BASES[name]
    again = basis_from_state(*basis.get_state())
    x = np.random.default_rng(0).uniform(-3, 3, size=(50, 3))
    np.testing.assert_array_equal(again.phi(x), basis.phi(x))
    assert type(again) is type(basis) and again.n_features == basis.n_features


def test_a_lost_bound_would_show():
    """The reference the round trip is held to: without its bounds the basis differs at
    random points (and not at the origin of a symmetric box — why 0 is not enough)."""
    b = BASES["poly-bounds"]
    x = np.random.default_rng(0).uniform(-3, 3, size=(50, 3))
    assert not np.allclose(PolynomialBasis(3, 3).phi(x), b.phi(x))
    sym = PolynomialBasis(2, 2, low=[-2.0, -2.0], high=[2.0, 2.0])
    np.testing.assert_array_equal(PolynomialBasis(2, 2).phi(np.zeros((1, 2))), sym.phi(np.zeros((1, 2))))


@pytest.mark.parametrize("name", ["poly-bounds", "poly-pure-powers", "rbf-grid", "rbf-given"])
def test_lspi_save_load_keeps_the_basis(name, tmp_path):
    """LSPI on a 3-D toy task with each basis: the loaded agent's Q-values equal the
    saved one's at random points."""
    env = _ToyEnv()
    basis = BASES[name]
    t = collect_transitions(env, 300, seed=0)
    agent = LSPI(env, basis=basis, max_iter=5, ridge=1e-3).fit(t)
    again = LSPI.load(agent.save(tmp_path / name), env)
    x = np.random.default_rng(1).uniform(-3, 3, size=(40, 3))
    np.testing.assert_array_equal(again.q_values(x), agent.q_values(x))
    np.testing.assert_array_equal(again.predict(x)[0], agent.predict(x)[0])
    assert np.ptp(agent.q_values(x)) > 0  # a non-trivial Q, so equality means something


@pytest.mark.parametrize(
    ("basis", "key", "value", "got"),
    [
        # int(2.5) made this a degree-2 basis again, whose weights then fitted: the file loaded
        (PolynomialBasis(3, 2, low=[-1.0, 0.0, -5.0], high=[2.0, 4.0, -1.0]), "degree", 2.5, "2.5"),
        (BASES["poly-pure-powers"], "degree", "4", "'4'"),
        (BASES["poly-no-bounds"], "obs_dim", 3.0, "3.0"),
    ],
)
def test_lspi_load_refuses_a_saved_count_that_is_not_an_int(basis, key, value, got, tmp_path):
    """A loader is as strict as the constructor (``_io.loading``): a tampered count is
    refused with the constructor's message, not truncated by ``int()`` into a basis that
    loads (each case loaded before the fix)."""
    env = _ToyEnv()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # max_iter=2: not converged
        agent = LSPI(env, basis=basis, max_iter=2, ridge=1e-3).fit(collect_transitions(env, 100, seed=0))
    with np.load(agent.save(tmp_path / "agent"), allow_pickle=False) as d:
        content = {k: d[k] for k in d.files}
    meta = json.loads(str(content.pop("__meta__")))
    meta["basis"][key] = value
    np.savez(tmp_path / "tampered.npz", __meta__=np.array(json.dumps(meta)), **content)
    reason = f"The '{key}' parameter of PolynomialBasis must be an int >= 1. Got {got} instead."
    with pytest.raises(ValueError, match=re.escape(reason) + "$"):
        LSPI.load(tmp_path / "tampered.npz", env)


class _ToyEnv(gym.Env):
    """A 3-D random walk with two actions and a state-dependent reward."""

    observation_space = gym.spaces.Box(-3.0, 3.0, shape=(3,), dtype=np.float64)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._s = self.np_random.uniform(-2, 2, size=3)
        return self._s.copy(), {}

    def step(self, action):
        self._s = np.clip(self._s + (0.3 if action else -0.3) + 0.1 * self.np_random.normal(size=3), -3, 3)
        return self._s.copy(), float(-np.abs(self._s).sum()), False, False, {}
