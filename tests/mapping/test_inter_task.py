"""InterTaskMapping: MountainCar -> PoleSwingUp, generality, determinism, save/load, errors."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from sklearn.exceptions import ConvergenceWarning

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer import Transitions, collect_transitions
from gym_transfer.exceptions import ParameterTypeError
from gym_transfer.mapping import InterTaskMapping

SMALL = dict(n_atoms=20, n_pseudo_inputs=15, gp_max_iter=15, sc_max_iter=5, verbose=0)


def _fit(source, target, seed=0, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small budgets: convergence notes expected
        return InterTaskMapping(random_state=seed, **{**SMALL, **kw}).fit(source, target)


@pytest.fixture(scope="module")
def mc_psu():
    src = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 300, seed=0)
    env = gym.make("PoleSwingUp-v0")
    tgt = collect_transitions(env, 200, seed=0, states="uniform")
    return src, tgt, env, _fit(src, tgt)


def test_shapes_actions_and_diagnostics(mc_psu):
    src, tgt, _, chi = mc_psu
    assert (chi.n_features_in_, chi.n_outputs_) == (5, 9)
    Y, sd = chi.predict(src.triplets()[:7], return_std=True)
    assert Y.shape == sd.shape == (7, 9) and np.all(sd > 0)
    a = chi.decode_actions(Y)
    assert a.dtype == np.int64 and set(a) <= {0, 1}
    assert chi.pairs_.shape == (200, 2) and chi.pairs_[:, 0].max() < 300
    assert chi.source_codes_.shape == (300, 20) and chi.target_codes_.shape == (200, 20)
    assert chi.source_ is src and chi.target_ is tgt
    assert set(chi.fit_times_) >= {"alg1_unify", "alg2_high_info", "alg3_projection", "alg4_spgp"}


def test_decode_actions_nearest_value(mc_psu):
    chi = mc_psu[3]
    Y = np.zeros((3, 9))
    Y[:, 4] = [-5.0, 0.2, -0.1]
    assert chi.decode_actions(Y).tolist() == [0, 1, 0]


@pytest.mark.parametrize("mode", ["nearest", "simulate"])
def test_transfer_returns_valid_target_transitions(mc_psu, mode):
    src, tgt, env, chi = mc_psu
    out = chi.transfer(src[:50], mode=mode, env=env)
    assert isinstance(out, Transitions) and len(out) == 50
    assert out.obs_dim == 4 and np.array_equal(out.action_values, [-1.0, 1.0])
    if mode == "nearest":  # every sample is a real pool transition
        pool = {tuple(r) for r in tgt.triplets()}
        assert all(tuple(r) in pool for r in out.triplets())
    else:  # real dynamics from the mapped, clipped states
        lo, hi = env.unwrapped.sampling_bounds
        assert np.all(out.obs >= lo - 1e-12) and np.all(out.obs <= hi + 1e-12)
        nxt, rew, term = env.unwrapped.dynamics(out.obs, out.actions)
        np.testing.assert_array_equal(out.next_obs, nxt)
        np.testing.assert_array_equal(out.rewards, rew)
        np.testing.assert_array_equal(out.terminated, term)


def test_simulate_per_sample_path_matches_batch(mc_psu):
    src, _, env, chi = mc_psu

    class NoDynamics(gym.Wrapper):  # hides `dynamics` from transfer: reset/step per sample
        @property
        def unwrapped(self):
            return self

        @property
        def sampling_bounds(self):
            return env.unwrapped.sampling_bounds

    batch = chi.transfer(src[:10], mode="simulate", env=env)
    slow = chi.transfer(src[:10], mode="simulate", env=NoDynamics(gym.make("PoleSwingUp-v0")), random_state=0)
    np.testing.assert_allclose(slow.next_obs, batch.next_obs, atol=1e-12)
    np.testing.assert_allclose(slow.rewards, batch.rewards, atol=1e-12)


def test_same_random_state_same_predictions(mc_psu):
    src, tgt, _, chi = mc_psu
    again = _fit(src, tgt, seed=0)
    X = src.triplets()[:20]
    np.testing.assert_array_equal(chi.predict(X), again.predict(X))


def test_save_load_identical(mc_psu, tmp_path):
    src, _, _, chi = mc_psu
    path = chi.save(tmp_path / "chi")
    assert path.suffix == ".npz"
    loaded = InterTaskMapping.load(path)
    X = src.triplets()[:20]
    m0, s0 = chi.predict(X, return_std=True)
    m1, s1 = loaded.predict(X, return_std=True)
    np.testing.assert_array_equal(m0, m1)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_array_equal(chi.pairs_, loaded.pairs_)
    assert loaded.transfer(src[:5]) == chi.transfer(src[:5])


def test_corrupt_truncated_foreign_files(mc_psu, tmp_path):
    chi = mc_psu[3]
    good = chi.save(tmp_path / "chi.npz").read_bytes()
    (tmp_path / "trunc.npz").write_bytes(good[: len(good) // 2])
    with pytest.raises(ValueError, match="not a valid gym_transfer.InterTaskMapping file"):
        InterTaskMapping.load(tmp_path / "trunc.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="not a valid"):
        InterTaskMapping.load(tmp_path / "junk.npz")
    foreign = mc_psu[0].save(tmp_path / "transitions.npz")
    with pytest.raises(ValueError, match="format is 'gym_transfer.Transitions'"):
        InterTaskMapping.load(foreign)
    np.savez(tmp_path / "plain.npz", a=np.zeros(2))
    with pytest.raises(ValueError, match="no gym_transfer metadata"):
        InterTaskMapping.load(tmp_path / "plain.npz")
    with pytest.raises(FileNotFoundError):
        InterTaskMapping.load(tmp_path / "missing.npz")


def test_builtin_envs_and_wider_source():
    cp = collect_transitions(gym.make("CartPole-v1"), 150, seed=1)  # d_s = 4
    ac = collect_transitions(gym.make("Acrobot-v1"), 120, seed=1)   # d_s = 6
    chi = _fit(cp, ac)
    out = chi.transfer(cp[:20])
    assert chi.predict(cp.triplets()[:3]).shape == (3, 13) and out.obs_dim == 6
    back = _fit(ac, cp)  # source wider than target
    assert back.predict(ac.triplets()[:3]).shape == (3, 9)
    assert set(back.decode_actions(back.predict(ac.triplets()))) <= {0, 1}
    with pytest.raises(ParameterTypeError, match=r"^The 'env' parameter of InterTaskMapping.transfer must be an env "
                       r"whose reset\(.*sets the state exactly.*Got 'AcrobotEnv' instead.$"):
        chi.transfer(cp[:2], mode="simulate", env=gym.make("Acrobot-v1"))


def test_bad_input(mc_psu):
    src, tgt, env, chi = mc_psu
    with pytest.raises(RuntimeError, match="not fitted yet"):
        InterTaskMapping().predict(src.triplets())
    with pytest.raises(TypeError, match="'source' parameter of InterTaskMapping.fit must be a gym_transfer.Transitions"):
        InterTaskMapping().fit(src.triplets(), tgt)
    with pytest.raises(ValueError, match="at least 2 samples"):
        InterTaskMapping().fit(src[:0], tgt)
    with pytest.raises(ValueError, match="finite"):
        Transitions(obs=[[np.nan]], actions=[0], rewards=[0.0], next_obs=[[0.0]], terminated=[False],
                    truncated=[False], action_values=[0.0])
    bad = src.triplets()[:3].copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        chi.predict(bad)
    with pytest.raises(ValueError, match=r"of shape \(n, 5\)"):
        chi.predict(np.zeros((2, 9)))
    with pytest.raises(TypeError, match="use .triplets"):
        chi.predict(src)
    with pytest.raises(ValueError, match="'mode' parameter"):
        chi.transfer(src[:2], mode="teleport")
    with pytest.raises(ValueError, match="'env' parameter"):
        chi.transfer(src[:2], mode="simulate")
    with pytest.raises(ValueError, match="triplet width 5"):
        chi.transfer(tgt[:2])
    with pytest.raises(ValueError, match="'n_atoms' parameter"):
        InterTaskMapping(n_atoms=0).fit(src, tgt)
    with pytest.raises(TypeError, match="'beta' parameter"):
        InterTaskMapping(beta="big").fit(src, tgt)
    with pytest.raises(ValueError, match="'projection_solver' parameter"):
        InterTaskMapping(projection_solver="lars").fit(src, tgt)


def test_quiet_by_default_one_warning(mc_psu):
    src, tgt, _, _ = mc_psu
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chi = InterTaskMapping(random_state=0, **SMALL).fit(src, tgt)
    # SMALL's budgets stop every stage at its cap (measured: all four unconverged), and
    # the fit says so in exactly one ConvergenceWarning that names each stage and what to
    # change (a test that allowed zero warnings could not fail)
    assert not any(chi.converged_.values()), chi.converged_
    assert len(caught) == 1 and issubclass(caught[0].category, ConvergenceWarning)
    msg = str(caught[0].message)
    for stage in ("Alg. 1 and Alg. 2 at sc_max_iter=", "Alg. 3 left", "the SPGP at gp_max_iter=15"):
        assert stage in msg, msg
    # what to change, for each stage that stopped
    assert "increase sc_max_iter and gp_max_iter" in msg and "projection_solver='cvxpy'" in msg
