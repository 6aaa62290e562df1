"""3-D Mountain Car against its equations written out here, on plain Python floats.

The reference is Taylor, Kuhlmann & Stone's (AAMAS 2008) domain as the module documents it:
per axis u in {x, y}, the 2-D Mountain Car's update in Gymnasium's order of operations
(``u̇ += a·force + cos(3u)·(−gravity)``, clip to ±max_speed, ``u += u̇``, clip to the track),
a stop at either end of the track (``u̇ = 0`` when the car is at the end moving into it),
``+goal_reward`` when both x and y are at least ``goal_position``, else ``wall_reward`` when
either axis hits its left wall, else 0. The single-step ``step`` path, the batch
``dynamics`` and the module function must all equal it bit for bit, including the exact
boundaries (a car resting at the wall, a car landing exactly on the goal line).

From the mutation triage of ``envs/mountain_car_3d`` (issue 15, session 7).
"""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import gym_transfer  # noqa: F401  (registers the ids)
from gym_transfer.envs import MountainCar3DEnv, mountain_car_3d_dynamics

DEFAULTS = {
    "min_position": -1.2, "max_position": 0.6, "max_speed": 0.07, "goal_position": 0.5,
    "force": 0.001, "gravity": 0.0025, "goal_reward": 1.0, "wall_reward": -1.0,
}
#: (a_x, a_y) of actions 0..4: neutral, west, east, south, north (Taylor et al.'s five actions)
THROTTLE = {0: (0.0, 0.0), 1: (-1.0, 0.0), 2: (1.0, 0.0), 3: (0.0, -1.0), 4: (0.0, 1.0)}


def ref_axis(u: float, du: float, a: float, c: dict) -> tuple[float, float, bool]:
    du += a * c["force"] + math.cos(3 * u) * (-c["gravity"])
    du = min(max(du, -c["max_speed"]), c["max_speed"])
    u = min(max(u + du, c["min_position"]), c["max_position"])
    wall = u == c["min_position"] and du < 0
    if wall or (u == c["max_position"] and du > 0):
        du = 0.0
    return u, du, wall


def ref_step(state, action: int, c: dict | None = None) -> tuple[list[float], float, bool]:
    c = DEFAULTS if c is None else {**DEFAULTS, **c}
    x, y, vx, vy = (float(v) for v in state)
    ax, ay = THROTTLE[action]
    x, vx, wall_x = ref_axis(x, vx, ax, c)
    y, vy, wall_y = ref_axis(y, vy, ay, c)
    goal = x >= c["goal_position"] and y >= c["goal_position"]
    reward = c["goal_reward"] if goal else c["wall_reward"] if (wall_x or wall_y) else 0.0
    return [x, y, vx, vy], reward, goal


def ref_batch(states: np.ndarray, actions: np.ndarray, c: dict | None = None):
    out = [ref_step(s, int(a), c) for s, a in zip(states, actions, strict=True)]
    return (np.array([o[0] for o in out]), np.array([o[1] for o in out]), np.array([o[2] for o in out]))


def rest_velocity(u: float, a: float, c: dict | None = None) -> float:
    """The velocity at position ``u`` after which throttle ``a`` leaves the car exactly at rest."""
    c = DEFAULTS if c is None else {**DEFAULTS, **c}
    return -(a * c["force"] + math.cos(3 * u) * (-c["gravity"]))


def _check_all_paths(states: np.ndarray, actions: np.ndarray, c: dict | None = None) -> None:
    kwargs = {} if c is None else c
    want_s, want_r, want_t = ref_batch(states, actions, c)
    for name, got in (("mountain_car_3d_dynamics", mountain_car_3d_dynamics(states, actions, **kwargs)),
                      ("MountainCar3DEnv.dynamics", MountainCar3DEnv(**kwargs).dynamics(states, actions))):
        nxt, rew, term = got
        assert nxt.dtype == np.float64 and rew.dtype == np.float64 and term.dtype == bool, name
        np.testing.assert_array_equal(nxt, want_s, err_msg=name)
        np.testing.assert_array_equal(rew, want_r, err_msg=name)
        np.testing.assert_array_equal(term, want_t, err_msg=name)
    env = MountainCar3DEnv(**kwargs)
    for s, a, ws, wr, wt in zip(states, actions, want_s, want_r, want_t, strict=True):
        env.reset(options={"state": s})
        obs, r, term, trunc, info = env.step(int(a))
        assert obs.tolist() == ws.tolist() and r == wr and term is bool(wt) and trunc is False and info == {}, (s, a)


def test_every_path_equals_the_equations_over_the_whole_observation_space() -> None:
    rng = np.random.default_rng(20080512)
    # the whole space, right end included (where the 3-D stop at x = 0.6 acts), and the boxes
    # next to the goal corner and the walls, so that every case occurs; no terminal starts
    boxes = [((-1.2, 0.6), 400), ((0.42, 0.6), 150), ((-1.2, -1.1), 150)]
    s = np.vstack([np.column_stack([rng.uniform(*pos, (n, 2)), rng.uniform(-0.07, 0.07, (n, 2))])
                   for pos, n in boxes])
    s = s[(s[:, 0] < 0.5) | (s[:, 1] < 0.5)]
    a = rng.integers(0, 5, size=len(s))
    want_s, want_r, want_t = ref_batch(s, a)
    # the sample reaches every case the equations distinguish
    assert want_t.sum() > 5 and (want_r == -1.0).sum() > 5 and (want_r == 0.0).sum() > 300
    assert (want_s[:, :2] == 0.6).any() and (want_s[:, :2] == -1.2).any()
    _check_all_paths(s, a)


def test_nondefault_constants_reach_every_path() -> None:
    c = {"min_position": -1.0, "max_position": 0.8, "max_speed": 0.05, "goal_position": 0.3,
         "force": 0.004, "gravity": 0.0015, "goal_reward": 7.5, "wall_reward": -0.25}
    rng = np.random.default_rng(3)
    boxes = [((-1.0, 0.8), 200), ((0.25, 0.35), 100), ((-1.0, -0.95), 100)]
    s = np.vstack([np.column_stack([rng.uniform(*pos, (n, 2)), rng.uniform(-0.05, 0.05, (n, 2))])
                   for pos, n in boxes])
    s = s[(s[:, 0] < 0.3) | (s[:, 1] < 0.3)]
    a = rng.integers(0, 5, size=len(s))
    _, want_r, want_t = ref_batch(s, a, c)
    assert (want_r == 7.5).sum() > 5 and (want_r == -0.25).sum() > 5
    _check_all_paths(s, a, c)
    # and they differ from the defaults' results (the constants are not ignored)
    assert not np.array_equal(mountain_car_3d_dynamics(s, a)[0], mountain_car_3d_dynamics(s, a, **c)[0])


def test_a_car_resting_against_a_left_wall_has_not_hit_it() -> None:
    # x = -1.2 and a velocity that the step brings to exactly 0: the car stays at the wall, at
    # rest. Hitting the wall means arriving there moving left (u̇ < 0), as in the 2-D task: reward 0.
    rows, acts = [], []
    for act, (ax, ay) in THROTTLE.items():
        rows.append([-1.2, -0.5, rest_velocity(-1.2, ax), 0.0])
        rows.append([-0.5, -1.2, 0.0, rest_velocity(-1.2, ay)])
        acts += [act, act]
    s, a = np.array(rows), np.array(acts)
    want_s, want_r, _ = ref_batch(s, a)
    assert (want_s[0::2, 0] == -1.2).all() and (want_s[0::2, 2] == 0.0).all()
    assert (want_s[1::2, 1] == -1.2).all() and (want_s[1::2, 3] == 0.0).all()
    assert (want_r == 0.0).all()
    _check_all_paths(s, a)
    # one step moving into the wall, on either axis or both at once, is one -1
    s = np.array([[-1.19, -0.5, -0.07, 0.0], [-0.5, -1.19, 0.0, -0.07], [-1.19, -1.19, -0.07, -0.07]])
    nxt, rew, term = mountain_car_3d_dynamics(s, np.array([1, 3, 0]))
    assert rew.tolist() == [-1.0, -1.0, -1.0] and not term.any()
    assert nxt[:, :2].tolist() == [[-1.2, nxt[0, 1]], [nxt[1, 0], -1.2], [-1.2, -1.2]]
    _check_all_paths(s, np.array([1, 3, 0]))


def test_landing_exactly_on_the_goal_line_ends_the_episode() -> None:
    # x' = 0.5 exactly (the step leaves the car at rest on the line) while y crosses it, and the
    # same with the axes swapped: the goal is x >= 0.5 and y >= 0.5, closed on both.
    s = np.array([
        [0.5, 0.49, rest_velocity(0.5, 0.0), 0.02],   # neutral: x stays at 0.5, y crosses
        [0.49, 0.5, 0.02, rest_velocity(0.5, 0.0)],   # and the other way round
        [0.5, 0.49, 0.0, 0.02],
    ])
    s[2, 2] = rest_velocity(0.5, 1.0)  # east, with x still at rest on the line
    a = np.array([0, 0, 2])
    want_s, want_r, want_t = ref_batch(s, a)
    assert want_s[0, 0] == 0.5 and want_s[1, 1] == 0.5 and want_s[2, 0] == 0.5
    assert (want_s[[0, 2], 1] > 0.5).all() and want_s[1, 0] > 0.5
    assert want_t.all() and (want_r == 1.0).all()
    _check_all_paths(s, a)
    # the same with x at rest just short of the line: not the goal
    short = np.nextafter(0.5, 0.0)
    s2 = np.array([[short, 0.49, rest_velocity(short, 0.0), 0.02]])
    want_s, want_r, want_t = ref_batch(s2, np.array([0]))
    assert want_s[0, 0] == short and not want_t[0] and want_r[0] == 0.0
    _check_all_paths(s2, np.array([0]))


def test_at_rest_at_the_right_end_and_running_into_it() -> None:
    s = np.array([[0.6, -0.5, rest_velocity(0.6, 0.0), 0.0],   # at rest at the end
                  [0.59, -0.5, 0.07, 0.0],                      # runs into the end: stopped there
                  [-0.5, 0.59, 0.0, 0.07],
                  [0.6, -0.5, -0.01, 0.0]])                     # at the end moving away: keeps going
    a = np.array([0, 2, 4, 1])
    want_s, _, _ = ref_batch(s, a)
    assert want_s[1, 0] == 0.6 and want_s[1, 2] == 0.0 and want_s[2, 1] == 0.6 and want_s[2, 3] == 0.0
    assert want_s[3, 0] < 0.6 and want_s[3, 2] < 0.0
    _check_all_paths(s, a)


def test_step_after_the_goal_is_refused_until_reset() -> None:
    env = gym.make("gym_transfer/MountainCar3D-v0")
    env.reset(options={"state": [0.49, 0.55, 0.07, 0.0]})
    obs, r, term, trunc, _ = env.step(2)
    assert term and r == 1.0 and not trunc
    with pytest.raises(RuntimeError, match="^" + re.escape(
            "MountainCar3DEnv.step was called before reset() or after the episode terminated; call reset() first.")
            + "$"):
        env.step(0)
    env.reset(seed=0)
    env.step(0)  # a reset makes it steppable again


def test_a_seeded_episode_is_the_reference_rollout_from_the_documented_start() -> None:
    # start x, y ~ U(start_low, start_high) from the env's seeded Generator, velocities 0
    env = MountainCar3DEnv(start_low=-0.55, start_high=-0.45)
    obs, _ = env.reset(seed=11)
    u = np.random.Generator(np.random.PCG64(11)).uniform(-0.55, -0.45, size=2)  # Gymnasium's np_random
    assert obs.tolist() == [u[0], u[1], 0.0, 0.0]
    state = obs.tolist()
    rng = np.random.default_rng(5)
    for _ in range(300):
        a = int(rng.integers(5))
        want, wr, wt = ref_step(state, a)
        obs, r, term, _, _ = env.step(a)
        assert obs.tolist() == want and r == wr and term is wt
        if term:
            break
        state = want
