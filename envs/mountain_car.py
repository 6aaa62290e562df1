"""Mountain Car with the paper's reward: the source task of the transfer experiments.

Physics of Sutton's mountain car exactly as Gymnasium's ``MountainCar-v0`` (same update
order, same constants); the reward is Bou Ammar et al.'s: +1 at the goal, -1 on the step
the car hits the left wall, 0 elsewhere.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gym_transfer._validation import check_in_range, param_error
from gym_transfer.envs._common import (
    ARRAY_OPS,
    SCALAR_OPS,
    check_action,
    check_batch,
    check_reset_state,
    close_render,
    render_frame,
)

__all__ = ["MountainCarEnv", "mountain_car_dynamics"]

# Defaults live here only; the env and the pure function both read them.
MIN_POSITION = -1.2  # m (left wall)
MAX_POSITION = 0.6  # m (right end of the track)
MAX_SPEED = 0.07  # m per step
GOAL_POSITION = 0.5  # m; the episode ends at x >= GOAL_POSITION
FORCE = 0.001  # velocity change per step per unit of throttle
GRAVITY = 0.0025  # velocity change per step from the slope, times cos(3x)
GOAL_REWARD = 1.0  # reward on reaching the goal
WALL_REWARD = -1.0  # reward on the step the car hits the left wall
ACTION_VALUES = (-1.0, 0.0, 1.0)  # throttle of actions 0, 1, 2


def _equations(x: Any, v: Any, throttle: Any, p: Any, ops: Any) -> tuple[Any, Any, Any, Any]:
    """One step for floats (``ops=SCALAR_OPS``) or arrays (``ARRAY_OPS``).

    ``p`` holds the constants (an env or a namespace). Returns ``(x', v', reward,
    terminated)``. Same order of floating-point operations as Gymnasium's
    ``MountainCarEnv.step``, so the trajectories agree bit for bit.
    """
    v = v + (throttle * p.force + ops.cos(3 * x) * (-p.gravity))
    v = ops.clip(v, -p.max_speed, p.max_speed)
    x = ops.clip(x + v, p.min_position, p.max_position)
    # After the clip, x <= min_position means x == min_position: the car is at the wall.
    hit_wall = (x <= p.min_position) & (v < 0)
    v = ops.where(hit_wall, 0.0, v)
    terminated = x >= p.goal_position
    reward = ops.where(terminated, p.goal_reward, ops.where(hit_wall, p.wall_reward, 0.0))
    return x, v, reward, terminated


def mountain_car_dynamics(
    states: np.ndarray,
    actions: np.ndarray,
    *,
    min_position: float = MIN_POSITION,
    max_position: float = MAX_POSITION,
    max_speed: float = MAX_SPEED,
    goal_position: float = GOAL_POSITION,
    force: float = FORCE,
    gravity: float = GRAVITY,
    goal_reward: float = GOAL_REWARD,
    wall_reward: float = WALL_REWARD,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of Mountain Car for a batch of states (pure, vectorised).

    ``v ← clip(v + force·a − gravity·cos 3x, ±max_speed)``, ``x ← clip(x + v,
    [min_position, max_position])``, ``v ← 0`` when the car hits the left wall, where
    ``a ∈ {-1, 0, +1}`` is the throttle of action index 0, 1, 2.

    Parameters
    ----------
    states : ndarray of shape (n, 2)
        Positions and velocities ``(x, v)``.
    actions : ndarray of shape (n,)
        Action indices in {0, 1, 2}.
    min_position, max_position, max_speed, goal_position, force, gravity, goal_reward, wall_reward : float
        The constants, as in :class:`MountainCarEnv`.

    Returns
    -------
    next_states : ndarray of shape (n, 2)
    rewards : ndarray of shape (n,)
        ``goal_reward`` where ``x' >= goal_position``, ``wall_reward`` on a wall hit,
        0 elsewhere.
    terminated : ndarray of shape (n,), bool
        ``x' >= goal_position``.

    Examples
    --------
    >>> import numpy as np
    >>> s2, r, term = mountain_car_dynamics(np.array([[0.49, 0.07], [-1.19, -0.07]]), np.array([2, 0]))
    >>> s2.tolist(), r.tolist(), term.tolist()
    ([[0.56, 0.07], [-1.2, 0.0]], [1.0, -1.0], [True, False])
    """
    s, a = check_batch(states, actions, 2, 3, "mountain_car_dynamics")
    p = _Constants(min_position, max_position, max_speed, goal_position, force, gravity, goal_reward, wall_reward)
    throttle = np.asarray(ACTION_VALUES)[a]
    x, v, reward, terminated = _equations(s[:, 0], s[:, 1], throttle, p, ARRAY_OPS)
    return np.stack([x, v], axis=1), np.asarray(reward, dtype=np.float64), np.asarray(terminated, dtype=bool)


class _Constants:
    __slots__ = (
        "min_position", "max_position", "max_speed", "goal_position",
        "force", "gravity", "goal_reward", "wall_reward",
    )

    def __init__(self, *values: float) -> None:
        for name, value in zip(self.__slots__, values, strict=True):
            setattr(self, name, float(value))


class MountainCarEnv(gym.Env[np.ndarray, np.int64]):
    """Mountain Car with the reward of Bou Ammar et al. (the transfer source task).

    ## Description

    A car sits in a valley between two hills and must reach the flag on the right hill;
    its engine is too weak to drive straight up, so it has to swing back and forth to
    build up momentum (Moore 1990; Sutton & Barto's formulation). The physics is that of
    Gymnasium's ``MountainCar-v0``; the reward is the paper's.

    ## Action Space

    ``Discrete(3)``; :attr:`action_values` gives the throttle of each action.

    | Num | Action                 | Action value |
    |-----|------------------------|--------------|
    | 0   | Accelerate to the left | -1           |
    | 1   | Do not accelerate      | 0            |
    | 2   | Accelerate to the right| +1           |

    ## Observation Space

    ``Box`` of shape ``(2,)``, float64 (the exact internal state):

    | Num | Observation  | Min  | Max  | Unit       |
    |-----|--------------|------|------|------------|
    | 0   | Position x   | -1.2 | 0.6  | m          |
    | 1   | Velocity v   | -0.07| 0.07 | m per step |

    Both are clipped by the dynamics, so every state the env returns lies in this box.
    :attr:`sampling_bounds` (x ∈ [-1.2, 0.5], v ∈ [-0.07, 0.07]) are the bounds of the
    uniform "random sampling scheme" (non-terminal states).

    ## Transition

    ``v ← clip(v + 0.001·a − 0.0025·cos 3x, ±0.07)``, ``x ← clip(x + v, [-1.2, 0.6])``,
    and ``v ← 0`` when the car hits the left wall (``x = -1.2`` with ``v < 0``), with
    ``a`` the action value. :meth:`dynamics` does this for a batch.

    ## Rewards

    ``+1`` on the step that reaches ``x >= 0.5``, ``-1`` on the step the car hits the
    left wall, ``0`` elsewhere.

    ## Starting State

    ``x ~ U(-0.6, -0.4)``, ``v = 0``; or exactly ``options["state"]`` (a non-terminal state
    inside the observation space).

    ## Episode End

    1. Termination: ``x >= 0.5`` (the flag). Step again only after ``reset``.
    2. Truncation: after 1000 steps, by the ``max_episode_steps`` of the registered id
       ``gym_transfer/MountainCar-v0`` (the env itself always returns ``truncated=False``).

    ## Arguments

    >>> import gymnasium as gym
    >>> import gym_transfer
    >>> env = gym.make("gym_transfer/MountainCar-v0")
    >>> env.reset(seed=0, options={"state": [-0.5, 0.0]})
    (array([-0.5,  0. ]), {})
    >>> obs, reward, terminated, truncated, info = env.step(2)
    >>> round(float(obs[0]), 6), reward, terminated
    (-0.499177, 0.0, False)
    >>> env.unwrapped.action_values
    array([-1.,  0.,  1.])

    | Parameter       | Type   | Default | Description                                  |
    |-----------------|--------|---------|----------------------------------------------|
    | `min_position`  | float  | -1.2    | left wall (m)                                |
    | `max_position`  | float  | 0.6     | right end of the track (m)                   |
    | `max_speed`     | float  | 0.07    | speed limit (m per step)                     |
    | `goal_position` | float  | 0.5     | the flag (m)                                 |
    | `force`         | float  | 0.001   | throttle gain (velocity change per step)     |
    | `gravity`       | float  | 0.0025  | slope gain (velocity change per step)        |
    | `goal_reward`   | float  | 1.0     | reward at the goal                           |
    | `wall_reward`   | float  | -1.0    | reward on a wall hit                         |
    | `start_low`     | float  | -0.6    | start positions ~ U(start_low, start_high)   |
    | `start_high`    | float  | -0.4    |                                              |
    | `render_mode`   | str    | None    | "rgb_array" or "human" (needs pygame-ce)     |

    ## Version History

    * v0: Initial version (Gymnasium's physics, the paper's reward, float64 observations,
      exact start states through ``reset(options={"state": ...})``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(
        self,
        min_position: float = MIN_POSITION,
        max_position: float = MAX_POSITION,
        max_speed: float = MAX_SPEED,
        goal_position: float = GOAL_POSITION,
        force: float = FORCE,
        gravity: float = GRAVITY,
        goal_reward: float = GOAL_REWARD,
        wall_reward: float = WALL_REWARD,
        start_low: float = -0.6,
        start_high: float = -0.4,
        render_mode: str | None = None,
    ) -> None:
        owner = "MountainCarEnv"
        inf = math.inf
        self.min_position = check_in_range(min_position, "min_position", owner, -inf, inf)  # m
        self.max_position = check_in_range(max_position, "max_position", owner, self.min_position, inf, low_closed=False)  # m
        self.goal_position = check_in_range(goal_position, "goal_position", owner, self.min_position, self.max_position, low_closed=False)  # m
        self.max_speed = check_in_range(max_speed, "max_speed", owner, 0.0, inf, low_closed=False)  # m/step
        self.force = check_in_range(force, "force", owner, 0.0, inf)  # (m/step)/step
        self.gravity = check_in_range(gravity, "gravity", owner, 0.0, inf)  # (m/step)/step
        self.goal_reward = check_in_range(goal_reward, "goal_reward", owner, -inf, inf)
        self.wall_reward = check_in_range(wall_reward, "wall_reward", owner, -inf, inf)
        self.start_low = check_in_range(start_low, "start_low", owner, self.min_position, self.goal_position, high_closed=False)  # m
        self.start_high = check_in_range(start_high, "start_high", owner, self.start_low, self.goal_position, high_closed=False)  # m
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise param_error("render_mode", owner, f"None or one of {self.metadata['render_modes']}", render_mode)
        self.render_mode = render_mode

        self.action_values = np.array(ACTION_VALUES)
        self._throttle = list(ACTION_VALUES)
        self.action_space = spaces.Discrete(3)
        self._low = np.array([self.min_position, -self.max_speed])
        self._high = np.array([self.max_position, self.max_speed])
        self.observation_space = spaces.Box(self._low, self._high, dtype=np.float64)
        #: Bounds ``(low, high)`` of the uniform "random sampling scheme": the non-terminal states.
        self.sampling_bounds = (
            np.array([self.min_position, -self.max_speed]),
            np.array([self.goal_position, self.max_speed]),
        )

        self.screen_width, self.screen_height = 600, 400  # pixels
        self.screen: Any = None
        self.clock: Any = None
        self.state: np.ndarray | None = None
        self._x = self._v = 0.0
        self._needs_reset = True

    # ------------------------------------------------------------------ API
    def dynamics(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step for a batch, with this env's constants (pure; the env is untouched).

        Parameters
        ----------
        states : ndarray of shape (n, 2)
        actions : ndarray of shape (n,), int

        Returns
        -------
        next_states : ndarray of shape (n, 2)
        rewards : ndarray of shape (n,)
        terminated : ndarray of shape (n,), bool
        """
        s, a = check_batch(states, actions, 2, 3, "MountainCarEnv.dynamics")
        x, v, reward, terminated = _equations(s[:, 0], s[:, 1], self.action_values[a], self, ARRAY_OPS)
        return np.stack([x, v], axis=1), np.asarray(reward, dtype=np.float64), np.asarray(terminated, dtype=bool)

    def step(self, action: int | np.integer) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError(
                "MountainCarEnv.step was called before reset() or after the episode terminated; call reset() first."
            )
        a = check_action(action, 3, "MountainCarEnv.step")
        # The single-state fast path: the same equations as `dynamics`, on floats.
        x, v, reward, terminated = _equations(self._x, self._v, self._throttle[a], self, SCALAR_OPS)
        self._x, self._v = x, v
        self._needs_reset = terminated
        self.state = np.array([x, v])
        if self.render_mode == "human":
            self.render()
        # truncated=False: time limits come from max_episode_steps at registration.
        return self.state.copy(), float(reward), bool(terminated), False, {}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        owner = "MountainCarEnv.reset"
        if options is not None and (not isinstance(options, dict) or set(options) - {"state"}):
            raise param_error("options", owner, "None or a dict whose only key is 'state'", options)
        if options and "state" in options:
            s = check_reset_state(options["state"], self._low, self._high, owner)
            if s[0] >= self.goal_position:
                raise param_error("options['state']", owner, f"a non-terminal state (x < {self.goal_position})", s.tolist())
        else:
            s = np.array([self.np_random.uniform(self.start_low, self.start_high), 0.0])
        self._x, self._v = float(s[0]), float(s[1])
        self.state = s
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return s.copy(), {}

    # ------------------------------------------------------------ rendering
    def _height(self, xs: Any) -> Any:
        return np.sin(3 * xs) * 0.45 + 0.55

    def render(self) -> np.ndarray | None:
        """Draw the car: an RGB array of shape (400, 600, 3) for ``"rgb_array"``."""
        return render_frame(self, self._draw, "gym_transfer/MountainCar-v0")

    def _draw(self, surf: Any, pygame: Any, gfxdraw: Any) -> None:
        scale = self.screen_width / (self.max_position - self.min_position)
        carwidth, carheight, clearance = 40, 20, 10  # pixels
        pos = self._x
        xs = np.linspace(self.min_position, self.max_position, 100)
        ys = self._height(xs)
        pygame.draw.aalines(surf, (0, 0, 0), False, list(zip((xs - self.min_position) * scale, ys * scale, strict=True)))

        coords = []
        for c in [(-carwidth / 2, 0), (-carwidth / 2, carheight), (carwidth / 2, carheight), (carwidth / 2, 0)]:
            c = pygame.math.Vector2(c).rotate_rad(math.cos(3 * pos))
            coords.append((c[0] + (pos - self.min_position) * scale, c[1] + clearance + self._height(pos) * scale))
        gfxdraw.aapolygon(surf, coords, (0, 0, 0))
        gfxdraw.filled_polygon(surf, coords, (0, 0, 0))
        for c in [(carwidth / 4, 0), (-carwidth / 4, 0)]:
            c = pygame.math.Vector2(c).rotate_rad(math.cos(3 * pos))
            wx = int(c[0] + (pos - self.min_position) * scale)
            wy = int(c[1] + clearance + self._height(pos) * scale)
            gfxdraw.aacircle(surf, wx, wy, int(carheight / 2.5), (128, 128, 128))
            gfxdraw.filled_circle(surf, wx, wy, int(carheight / 2.5), (128, 128, 128))

        flagx = int((self.goal_position - self.min_position) * scale)
        flagy1 = int(self._height(self.goal_position) * scale)
        flagy2 = flagy1 + 50
        gfxdraw.vline(surf, flagx, flagy1, flagy2, (0, 0, 0))
        flag = [(flagx, flagy2), (flagx, flagy2 - 10), (flagx + 25, flagy2 - 5)]
        gfxdraw.aapolygon(surf, flag, (204, 204, 0))
        gfxdraw.filled_polygon(surf, flag, (204, 204, 0))

    def close(self) -> None:
        close_render(self)
