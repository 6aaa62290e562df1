"""evaluate: the lockstep path equals the step-by-step path; API and errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer import collect_transitions
from gym_transfer.agents import LSPI, EvalResult, evaluate


@pytest.fixture(scope="module")
def psu_agent():
    env = gym.make("PoleSwingUp-v0")
    return env, LSPI(env).fit(collect_transitions(env, 3000, seed=0, states="uniform"))


def test_lockstep_equals_step_path_on_pole_swing_up(psu_agent):
    env, agent = psu_agent
    fast = evaluate(agent, env, n_episodes=6, seed=3)
    slow = evaluate(agent, env, n_episodes=6, seed=3, vectorized=False)
    assert fast.vectorized and not slow.vectorized
    np.testing.assert_array_equal(fast.start_states, slow.start_states)
    np.testing.assert_array_equal(fast.lengths, slow.lengths)
    np.testing.assert_array_equal(fast.returns, slow.returns)
    np.testing.assert_array_equal(fast.terminated, slow.terminated)
    assert len(set(fast.lengths.tolist())) > 1  # episodes of different lengths: a real check


def test_lockstep_honours_the_time_limit_and_max_steps():
    env = gym.make("PoleSwingUp-v0", max_episode_steps=40)
    env2 = gym.make("gym_transfer/MountainCar-v0")
    # Pushing right forever never reaches the Mountain Car goal from the valley.
    for e, cap in ((env, 40), (env2, 1000)):
        fast = evaluate(lambda obs: 1, e, 3, seed=0, vectorized=True)
        slow = evaluate(lambda obs: 1, e, 3, seed=0, vectorized=False)
        assert fast.lengths.max() <= cap
        np.testing.assert_array_equal(fast.lengths, slow.lengths)
        np.testing.assert_array_equal(fast.returns, slow.returns)
    assert evaluate(lambda obs: 1, env2, 2, seed=0).lengths.tolist() == [1000, 1000]
    assert evaluate(lambda obs: 1, env2, 2, seed=0, max_steps=7).lengths.tolist() == [7, 7]


def test_callable_policy_and_result_fields(psu_agent):
    env, agent = psu_agent
    res = evaluate(lambda obs: int(agent.predict(obs)[0]), env, 3, seed=1)
    assert isinstance(res, EvalResult) and res.returns.shape == res.lengths.shape == (3,)
    assert res.mean_length == pytest.approx(res.lengths.mean())
    np.testing.assert_array_equal(res.lengths, evaluate(agent, env, 3, seed=1).lengths)


def test_wrapped_env_goes_down_the_step_path():
    env = gym.wrappers.TransformReward(gym.make("PoleSwingUp-v0", max_episode_steps=20), lambda r: 2 * r)
    res = evaluate(lambda obs: 0, env, 2, seed=0)
    assert not res.vectorized


def test_errors():
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match="'vectorized' parameter of evaluate must be False"):
        evaluate(lambda o: 0, env, vectorized=True)
    with pytest.raises(TypeError, match="'agent_or_policy' parameter of evaluate"):
        evaluate(42, env)
    with pytest.raises(ValueError, match="'n_episodes' parameter of evaluate must be an int >= 1"):
        evaluate(lambda o: 0, env, n_episodes=0)


# -------------------------------- against a hand-written loop (issue 15, mutation gaps)
def _reference(policy, env, n, seed, cap):
    """Gymnasium's own loop: episode i starts at the i-th reset after reset(seed)."""
    out = []
    for ep in range(n):
        obs, _ = env.reset(seed=seed) if ep == 0 else env.reset()
        start, ret, length, term = np.asarray(obs, float), 0.0, 0, False
        while length < cap:
            obs, r, term, trunc, _ = env.step(policy(obs))
            ret, length = ret + float(r), length + 1
            if term or trunc:
                break
        out.append((start, ret, length, bool(term)))
    return out


@pytest.mark.parametrize("vectorized", [False, True])
def test_both_paths_equal_a_hand_written_loop(vectorized):
    # PoleSwingUp with a short limit: a bang-bang cart-centring rule leaves the track in
    # some episodes (terminated) and the time limit cuts the others (measured: 6 and 2)
    env = gym.make("PoleSwingUp-v0", max_episode_steps=60)
    rng_policy = lambda obs: int(obs[0] + obs[1] < 0)  # noqa: E731
    res = evaluate(rng_policy, env, 8, seed=5, vectorized=vectorized)
    ref = _reference(rng_policy, gym.make("PoleSwingUp-v0", max_episode_steps=60), 8, 5, 60)
    np.testing.assert_array_equal(res.start_states, np.stack([r[0] for r in ref]))
    np.testing.assert_allclose(res.returns, [r[1] for r in ref], rtol=1e-12)
    assert res.lengths.tolist() == [r[2] for r in ref] and res.lengths.dtype == np.int64
    assert res.terminated.tolist() == [r[3] for r in ref]
    assert res.vectorized is vectorized
    assert 0 < res.terminated.sum() < 8 and res.lengths.max() == 60 and len(set(res.lengths.tolist())) > 3
    assert res.mean_return == pytest.approx(np.mean([r[1] for r in ref]), rel=1e-12)
    assert res.median_length == float(np.median([r[2] for r in ref]))
    assert repr(res) == (f"EvalResult(n_episodes=8, mean_return={res.mean_return:.4g}, "
                         f"mean_length={res.mean_length:.4g}, vectorized={vectorized})")


def test_cartpole_terminations_and_caps_on_the_step_path():
    env = gym.make("CartPole-v1")
    res = evaluate(lambda obs: int(obs[2] > 0), env, 4, seed=0)  # a decent balancer
    ref = _reference(lambda obs: int(obs[2] > 0), gym.make("CartPole-v1"), 4, 0, 500)
    assert res.lengths.tolist() == [r[2] for r in ref] and res.terminated.tolist() == [r[3] for r in ref]
    always_left = evaluate(lambda obs: 0, env, 3, seed=0)
    assert always_left.terminated.all() and (always_left.lengths < 20).all()
    assert not evaluate(lambda obs: int(obs[2] > 0), env, 2, seed=0, max_steps=5).terminated.any()


def test_the_cap_is_the_smaller_of_max_steps_and_the_time_limit():
    env = gym.make("PoleSwingUp-v0", max_episode_steps=30)
    hold = lambda obs: 0  # noqa: E731
    # the cart-centring rule stays on the track for more than 30 steps from these starts
    # (measured: holding action 0 leaves it after 13 and 11, which no cap would test)
    centre = lambda obs: int(obs[0] + obs[1] < 0)  # noqa: E731
    for vec in (True, False):
        for max_steps, cap in ((500, 30), (29, 29)):
            res = evaluate(centre, env, 4, seed=0, max_steps=max_steps, vectorized=vec)
            assert res.lengths.tolist() == [cap] * 4 and not res.terminated.any()
    capped = evaluate(hold, env, 2, seed=0, max_steps=3)
    assert capped.lengths.tolist() == [3, 3] and not capped.terminated.any()
    # a TimeLimit applied by hand (no spec) is found by walking the wrappers
    from ._chain import ChainWalk

    walked = gym.wrappers.TimeLimit(ChainWalk(4), max_episode_steps=9)
    assert evaluate(lambda obs: 1, walked, 2, seed=0).lengths.tolist() == [9, 9]


def test_more_errors_are_exact():
    import re

    from ._chain import ChainWalk

    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match=re.escape(
            "The 'max_steps' parameter of evaluate must be given for an env without a time limit. Got None instead.")):
        evaluate(lambda o: 0, ChainWalk(4))
    assert evaluate(lambda o: 0, ChainWalk(4), 1, seed=0, max_steps=4).lengths.tolist() == [4]
    for bad in (True, -1, 1.5, "3"):
        with pytest.raises(TypeError, match=re.escape(
                f"The 'seed' parameter of evaluate must be None or a non-negative int. Got {bad!r} instead.")):
            evaluate(lambda o: 0, env, seed=bad)
    assert evaluate(lambda o: 0, env, 1, seed=np.int64(3)).lengths.shape == (1,)
    with pytest.raises(TypeError, match=re.escape("The 'env' parameter of evaluate must be a gymnasium.Env. Got 'str'")):
        evaluate(lambda o: 0, "CartPole-v1")
    with pytest.raises(TypeError, match=re.escape(
            "The 'env' parameter of evaluate must be an env with a Discrete action space. Got 'Box(")):
        evaluate(lambda o: 0, gym.make("Pendulum-v1"))
    with pytest.raises(TypeError, match=re.escape(
            "The 'agent_or_policy' parameter of evaluate must be an object with predict() or a callable obs -> "
            "action. Got 'int' instead.")):
        evaluate(42, env, vectorized=False)
    with pytest.raises(ValueError, match="'agent_or_policy' parameter of evaluate"):
        evaluate(lambda o: 2, env)  # CartPole has actions 0 and 1
    with pytest.raises(ValueError, match="'agent_or_policy' parameter of evaluate"):
        evaluate(lambda o: 2, gym.make("PoleSwingUp-v0", max_episode_steps=5), 1, vectorized=True)
