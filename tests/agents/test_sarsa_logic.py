"""SARSA(λ)'s update rule against an independently written tabular reference (issue 15),
fast: the only other check of the learning logic is the slow Mountain Car test.

On a scripted chain whose states sit in disjoint tiles, the tile-coded Q of
:class:`SarsaLambda` is a table: each state's ``n_tilings`` tiles each get
``alpha / n_tilings · δ · e``, so Q(s, a) moves by ``alpha · δ · e(s, a)``. The reference
below is Sutton & Barto (2018) Fig. 12.10's on-line SARSA(λ) with replacing traces on
that table — step cost subtracted from the reward, no bootstrap past a termination,
bootstrap but stop at a truncation, traces reset each episode — replaying the actions
the agent took (the env records them) and checking that each was greedy.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from gym_transfer.agents import SarsaLambda

POS = np.array([0.05, 0.5, 0.95])  # three states, 0.45 apart: no tile shared (checked below)
# one episode: s0 -> s1 -> s1 (a self-loop) -> s2 -> end; the reward depends on the action
SCRIPT_NEXT = [1, 1, 2, None]
SCRIPT_REWARD = [0.3, -0.2, 0.5, 5.0]


class ScriptedChain(gym.Env):
    observation_space = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)

    def __init__(self, n_actions: int = 2):
        self.action_space = gym.spaces.Discrete(n_actions)
        self.log: list[tuple[int, int]] = []  # (state, action) of every step taken

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t, self._s = 0, 0
        return POS[[0]].copy(), {}

    def step(self, action):
        self.log.append((self._s, int(action)))
        r = SCRIPT_REWARD[self._t] + 0.25 * int(action)
        nxt = SCRIPT_NEXT[self._t]
        self._t += 1
        if nxt is None:  # terminal: the observation is not used for a bootstrap
            return POS[[2]].copy(), r, True, False, {}
        self._s = nxt
        return POS[[nxt]].copy(), r, False, False, {}


def reference_q(log, n_episodes, n_actions, *, alpha, lam, gamma, cost, q_init, truncate_after=None, greedy=True, choices=None):
    """Tabular on-line SARSA(λ), replacing traces, replaying the logged actions."""
    Q = np.full((3, n_actions), float(q_init))
    steps = iter(log)
    for _ in range(n_episodes):
        e = np.zeros_like(Q)
        t, s = 0, 0
        s_logged, a = next(steps)
        assert s_logged == s
        q_s = Q[s].copy()
        assert not greedy or q_s[a] >= q_s.max() - 1e-9, "the agent's first action was not greedy"
        if choices is not None:  # (was the action greedy, was there a tie) at the time it was taken
            choices.append((q_s[a] >= q_s.max() - 1e-9, np.ptp(q_s) < 1e-9))
        while True:
            r = SCRIPT_REWARD[t] + 0.25 * a
            nxt = SCRIPT_NEXT[t]
            t += 1
            delta = r - cost - q_s[a]
            e[s, :] = 0.0  # replacing traces: the other actions of this state are cleared
            e[s, a] = 1.0
            if nxt is None:
                Q += alpha * delta * e
                break
            q_next = Q[nxt].copy()
            truncated = truncate_after is not None and t == truncate_after
            if truncated:  # the agent picks an action it never takes: take its greedy value
                a_next = int(np.argmax(q_next))
            else:
                s_logged, a_next = next(steps)
                assert s_logged == nxt
                assert not greedy or q_next[a_next] >= q_next.max() - 1e-9, "an action was not greedy"
                if choices is not None:
                    choices.append((q_next[a_next] >= q_next.max() - 1e-9, np.ptp(q_next) < 1e-9))
            delta += gamma * q_next[a_next]
            Q += alpha * delta * e
            if truncated:
                break
            e *= gamma * lam
            q_s = Q[nxt].copy()
            s, a = nxt, a_next
    assert next(steps, None) is None
    return Q


PARAMS = dict(alpha=0.4, lambda_=0.7, gamma=0.9, step_cost=1.0, q_init=0.5)


def _agent(env, seed=0, **kw):
    p = {**PARAMS, **kw}
    agent = SarsaLambda(env, n_tilings=8, tiles_per_dim=8, tile_bounds=([0.0], [1.0]), random_state=seed, **p)
    idx = [set(agent.tiles.index_one(POS[[k]]).tolist()) for k in range(3)]
    assert not (idx[0] & idx[1] or idx[1] & idx[2] or idx[0] & idx[2]), "states share a tile"
    return agent, p


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_updates_match_the_tabular_reference(seed):
    env = ScriptedChain()
    agent, p = _agent(env, seed=seed)
    agent.learn(total_episodes=6)
    Q = reference_q(env.log, 6, 2, alpha=p["alpha"], lam=p["lambda_"], gamma=p["gamma"],
                    cost=p["step_cost"], q_init=p["q_init"])
    np.testing.assert_allclose(agent.q_values(POS[:, None]), Q, rtol=0, atol=1e-12)
    assert agent.n_episodes_ == 6 and agent.episode_lengths_ == [4] * 6


@pytest.mark.parametrize("kw", [dict(step_cost=-0.5), dict(step_cost=0.0, lambda_=0.0), dict(lambda_=1.0, gamma=1.0)])
def test_other_parameters_match_the_reference(kw):
    env = ScriptedChain()
    agent, p = _agent(env, seed=3, **kw)
    agent.learn(total_episodes=4)
    Q = reference_q(env.log, 4, 2, alpha=p["alpha"], lam=p["lambda_"], gamma=p["gamma"],
                    cost=p["step_cost"], q_init=p["q_init"])
    np.testing.assert_allclose(agent.q_values(POS[:, None]), Q, rtol=0, atol=1e-12)


def test_one_episode_by_hand():
    """One action, one episode, q_init = 0: the closed form of the first episode."""
    env = ScriptedChain(n_actions=1)
    a, g, lam, c = 0.4, 0.9, 0.7, 1.0
    agent, _ = _agent(env, alpha=a, gamma=g, lambda_=lam, step_cost=c, q_init=0.0)
    agent.learn(total_episodes=1)
    r = np.array(SCRIPT_REWARD) - c  # the step cost is subtracted: r − c
    # step 1: δ1 = r0 (Q(s1) = 0); step 2 (s1 -> s1): δ2 = r1 + γ·0 − 0, e = (γλ, 1, 0)
    q0 = a * r[0]
    q0 += a * r[1] * g * lam
    q1 = a * r[1]
    # step 3 (s1 -> s2): δ3 = r2 + γ·0 − Q(s1); e = ((γλ)², 1, 0) (replaced)
    d3 = r[2] - q1
    q0 += a * d3 * (g * lam) ** 2
    q1 += a * d3
    # step 4 (s2 -> end): δ4 = r3 − 0, e = ((γλ)³, γλ, 1)
    d4 = r[3]
    q0 += a * d4 * (g * lam) ** 3
    q1 += a * d4 * g * lam
    q2 = a * d4
    np.testing.assert_allclose(agent.q_values(POS[:, None])[:, 0], [q0, q1, q2], rtol=0, atol=1e-12)


def test_truncation_bootstraps_and_ends_the_episode():
    """A time limit of 2 steps: the second step bootstraps from Q(s1) (truncated is not
    terminated) and the episode ends there; the terminal reward is never seen."""
    env = gym.wrappers.TimeLimit(ScriptedChain(n_actions=1), max_episode_steps=2)
    agent, p = _agent(env, seed=0)
    agent.learn(total_episodes=3)
    Q = reference_q(env.unwrapped.log, 3, 1, alpha=p["alpha"], lam=p["lambda_"], gamma=p["gamma"],
                    cost=p["step_cost"], q_init=p["q_init"], truncate_after=2)
    np.testing.assert_allclose(agent.q_values(POS[:, None]), Q, rtol=0, atol=1e-12)
    assert agent.episode_lengths_ == [2, 2, 2]
    assert agent.q_values(POS[:, None])[2, 0] == pytest.approx(p["q_init"])  # s2 never updated


def test_total_timesteps_stops_mid_episode():
    env = ScriptedChain()
    agent, _ = _agent(env)
    agent.learn(total_timesteps=6)
    assert agent.n_timesteps_ == 6 and agent.episode_lengths_ == [4, 2] and len(env.log) == 6


def test_exploration_rate_and_random_tie_breaking():
    """ε-greedy explores at rate ε (then uniformly), SARSA updates with the action it took,
    and exact ties are broken at random, not always to action 0."""
    env = ScriptedChain()
    agent, p = _agent(env, seed=4, epsilon=0.5)
    agent.learn(total_episodes=300)
    choices = []
    Q = reference_q(env.log, 300, 2, alpha=p["alpha"], lam=p["lambda_"], gamma=p["gamma"], cost=p["step_cost"],
                    q_init=p["q_init"], greedy=False, choices=choices)
    np.testing.assert_allclose(agent.q_values(POS[:, None]), Q, rtol=0, atol=1e-9)
    # non-greedy choices (where Q had no tie) at rate ε/2 = 0.25: an exploring step picks
    # the greedy action half the time. ~1,200 choices: standard error 0.013, ±0.06 > 4 of them
    off = np.mean([not g for g, tie in choices if not tie])
    assert len(choices) == 1200 and abs(off - 0.25) < 0.06, off
    # ties: with q_init the same everywhere and ε = 0, the very first action is a fair coin
    first = []
    for seed in range(60):
        e = ScriptedChain()
        _agent(e, seed=seed, epsilon=0.0)[0].learn(total_timesteps=1)
        first.append(e.log[0][1])
    assert 15 <= sum(first) <= 45, sum(first)  # Binomial(60, ½): mean 30, sd 3.9
