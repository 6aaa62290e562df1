"""Invalid input refused, not silently turned into something else (issue 12.6)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.agents import LSPI, SarsaLambda, evaluate
from gym_transfer.transitions import collect_transitions


@pytest.fixture(scope="module")
def lspi():
    env = gym.make("PoleSwingUp-v0")
    return LSPI(env, random_state=0, max_iter=3).fit(collect_transitions(env, 200, seed=0, states="uniform"))


@pytest.mark.filterwarnings("ignore::Warning")
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_lspi_predict_refuses_non_finite_observations(lspi, bad):
    obs = np.array([0.0, bad, 0.0, 0.0])
    with pytest.raises(ValueError, match="'obs' parameter of LSPI.q_values must be finite"):
        lspi.predict(obs)
    with pytest.raises(ValueError, match="must be finite"):
        lspi.predict(np.vstack([np.zeros(4), obs]))
    assert lspi.predict(np.zeros(4))[0] in (0, 1)  # a finite one still works


def test_sarsa_predict_refuses_complex_and_string_observations():
    agent = SarsaLambda(gym.make("gym_transfer/MountainCar-v0"), random_state=0).learn(total_episodes=1)
    with pytest.raises(TypeError, match="'obs' parameter of SarsaLambda[.a-z_]* must be real numbers"):
        agent.predict(np.array([-0.5 + 1j, 0.0]))
    with pytest.raises(TypeError, match="'obs' parameter of SarsaLambda"):
        agent.predict(np.array(["a", "b"]))


@pytest.mark.parametrize("action", [0.7, -1, 2, np.nan, "1"])
def test_collect_transitions_refuses_a_policy_action_env_step_would_refuse(action):
    env = gym.make("PoleSwingUp-v0")
    with pytest.raises((ValueError, TypeError), match="'policy' parameter of collect_transitions must be returning integer actions in \\[0, 2\\)"):
        collect_transitions(env, 5, policy=lambda obs: action, seed=0)


def test_collect_transitions_takes_integral_floats():
    t = collect_transitions(gym.make("PoleSwingUp-v0"), 5, policy=lambda obs: 1.0, seed=0)
    assert t.actions.tolist() == [1] * 5


@pytest.mark.parametrize("vectorized", [True, False])
def test_evaluate_refuses_a_fractional_action(vectorized):
    env = gym.make("PoleSwingUp-v0", max_episode_steps=5)
    with pytest.raises(ValueError, match="'agent_or_policy' parameter of evaluate must be returning integer actions"):
        evaluate(lambda obs: 0.7, env, n_episodes=1, seed=0, vectorized=vectorized)
    res = evaluate(lambda obs: 1, env, n_episodes=1, seed=0, vectorized=vectorized)
    assert res.lengths[0] >= 1


@pytest.mark.parametrize("env_id", ["PoleSwingUp-v0", "gym_transfer/MountainCar-v0"])
@pytest.mark.parametrize("kind", ["complex", "string"])
def test_reset_refuses_complex_and_string_states(env_id, kind):
    env = gym.make(env_id)
    d = env.observation_space.shape[0]
    state = np.zeros(d, dtype=complex) + 0.01j if kind == "complex" else ["0.0"] * d
    with pytest.raises(TypeError, match="'options\\['state'\\]' parameter .* must be an array of real numbers"):
        env.reset(seed=0, options={"state": state})
    env.reset(seed=0, options={"state": [-0.5, 0.0] if d == 2 else [0.0] * d})  # real ones still work


def _relabel(t, values):
    from gym_transfer import Transitions

    return Transitions(t.obs, t.actions, t.rewards, t.next_obs, t.terminated, t.truncated, np.asarray(values, float))


@pytest.fixture(scope="module")
def small_chi():
    from gym_transfer.mapping import InterTaskMapping

    src = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 120, seed=0, states="uniform")
    tgt = collect_transitions(gym.make("PoleSwingUp-v0"), 80, seed=1, states="uniform")
    chi = InterTaskMapping(n_atoms=8, n_pseudo_inputs=10, gp_max_iter=5, sc_max_iter=3, random_state=0, verbose=0)
    with pytest.warns(Warning):
        chi.fit(src, tgt)
    return chi, src, tgt


def test_transfer_refuses_a_pool_or_source_of_other_action_values(small_chi):
    # before: only the triplet width was checked, so a CartPole pool ([0, 1], 4-D) passed
    chi, src, tgt = small_chi
    cartpole_pool = collect_transitions(gym.make("CartPole-v1"), 50, seed=0)
    with pytest.raises(ValueError, match="'target_pool' parameter of InterTaskMapping.transfer must be from a task with the action values of the fit's target \\(\\[-1.0, 1.0\\]\\)"):
        chi.transfer(src[:10], target_pool=cartpole_pool)
    with pytest.raises(ValueError, match="'source_transitions' parameter .* action values of the fit's source"):
        chi.transfer(_relabel(src[:10], [-2.0, 0.0, 2.0]), target_pool=tgt)
    with pytest.raises(ValueError, match="'env' parameter .* fit's action values"):
        chi.transfer(src[:10], mode="simulate", env=gym.make("CartPole-v1"))
    assert len(chi.transfer(src[:10], target_pool=tgt)) == 10


def test_prefill_refuses_other_action_values_and_warns_where_undeclared():
    from stable_baselines3 import DQN

    from gym_transfer.sb3 import prefill_replay_buffer

    psu = gym.make("PoleSwingUp-v0")
    model = DQN("MlpPolicy", psu, learning_starts=0, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    t = collect_transitions(psu, 20, seed=0)
    with pytest.raises(ValueError, match="'transitions' parameter of prefill_replay_buffer must be from a task with the action values of the model's env \\(\\[-1.0, 1.0\\]\\)"):
        prefill_replay_buffer(model, _relabel(t, [0.0, 1.0]))
    assert model.replay_buffer.size() == 0
    assert prefill_replay_buffer(model, t) == 20
    cp = DQN("MlpPolicy", gym.make("CartPole-v1"), learning_starts=0, policy_kwargs={"net_arch": [8]}, seed=0,
             device="cpu")
    cp_t = collect_transitions(gym.make("CartPole-v1"), 20, seed=0)
    with pytest.warns(UserWarning, match="declares no action_values"):
        prefill_replay_buffer(cp, _relabel(cp_t, [-1.0, 1.0]))


def test_pickled_transitions_stay_read_only():
    # joblib and Dask pickle them; the copy must not become writeable (issue 12.8)
    import pickle

    t = collect_transitions(gym.make("PoleSwingUp-v0"), 10, seed=0)
    back = pickle.loads(pickle.dumps(t))
    for k in ("obs", "actions", "rewards", "next_obs", "terminated", "truncated", "action_values"):
        assert not getattr(back, k).flags.writeable, k
        np.testing.assert_array_equal(getattr(back, k), getattr(t, k))
    with pytest.raises(ValueError, match="read-only"):
        back.obs[0, 0] = 1.0


def test_transitions_record_their_env_id(tmp_path):
    import pickle

    from gym_transfer import Transitions

    t = collect_transitions(gym.make("PoleSwingUp-v0"), 10, seed=0)
    assert t.env_id == "PoleSwingUp-v0"
    assert t[2:5].env_id == "PoleSwingUp-v0" and (t + t).env_id == "PoleSwingUp-v0"
    assert Transitions.load(t.save(tmp_path / "t")).env_id == "PoleSwingUp-v0"
    assert pickle.loads(pickle.dumps(t)).env_id == "PoleSwingUp-v0"
    other = collect_transitions(gym.make("gym_transfer/PoleSwingUp-v0"), 10, seed=0)
    assert (t + other).env_id is None  # parts disagree
    # a file written before env_id existed (no key in its metadata) still loads
    old = Transitions(t.obs, t.actions, t.rewards, t.next_obs, t.terminated, t.truncated, t.action_values)
    assert Transitions.load(old.save(tmp_path / "old")).env_id is None
    with pytest.raises(TypeError, match="'env_id' parameter of Transitions"):
        Transitions(t.obs, t.actions, t.rewards, t.next_obs, t.terminated, t.truncated, t.action_values, env_id=3)


def test_transfer_and_prefill_warn_on_another_env_id(small_chi):
    from stable_baselines3 import DQN

    from gym_transfer.sb3 import prefill_replay_buffer

    chi, src, tgt = small_chi
    sibling_pool = collect_transitions(gym.make("gym_transfer/PoleSwingUp-v0"), 40, seed=0, states="uniform")
    with pytest.warns(UserWarning, match="target_pool come from 'gym_transfer/PoleSwingUp-v0', the fit's target samples from 'PoleSwingUp-v0'"):
        chi.transfer(src[:5], target_pool=sibling_pool)
    model = DQN("MlpPolicy", gym.make("PoleSwingUp-v0"), learning_starts=0, policy_kwargs={"net_arch": [8]}, seed=0,
                device="cpu")
    with pytest.warns(UserWarning, match="the transitions come from 'gym_transfer/PoleSwingUp-v0', the model's env from 'PoleSwingUp-v0'"):
        assert prefill_replay_buffer(model, sibling_pool) == 40


def test_a_saved_mapping_keeps_the_env_ids_of_its_fit(small_chi, tmp_path):
    from gym_transfer.mapping import InterTaskMapping

    chi, src, _ = small_chi
    loaded = InterTaskMapping.load(chi.save(tmp_path / "chi"))
    assert (loaded.source_.env_id, loaded.target_.env_id) == ("gym_transfer/MountainCar-v0", "PoleSwingUp-v0")
    sibling_pool = collect_transitions(gym.make("gym_transfer/PoleSwingUp-v0"), 20, seed=0, states="uniform")
    with pytest.warns(UserWarning, match="target_pool come from 'gym_transfer/PoleSwingUp-v0'"):
        loaded.transfer(src[:5], target_pool=sibling_pool)
