"""Pole swing-up / balancing on a cart: the target task of the transfer experiments.

Cart-pole physics with Gymnasium ``CartPole-v1``'s constants and Euler integration, a
wider track (|x| < 3 m), two full-throttle actions and the reward ``cos θ`` of Bou Ammar
et al.'s experiments. One class, two tasks (as dm_control's cartpole): the paper's setting
(``swing_up=False``; start near upright, the episode ends when the pole falls past π/9)
and the full swing-up (``swing_up=True``; start hanging, no angle limit, θ wrapped).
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

__all__ = ["PoleSwingUpEnv", "pole_swing_up_dynamics"]

# Defaults live here only; the env and the pure function both read them.
GRAVITY = 9.8  # m/s^2
MASSCART = 1.0  # kg
MASSPOLE = 0.1  # kg
LENGTH = 0.5  # m, half the pole's length (as in Gymnasium's CartPole)
FORCE_MAG = 10.0  # N, full throttle
TAU = 0.02  # s between state updates (Euler step)
X_THRESHOLD = 3.0  # m; the episode ends when |x| >= X_THRESHOLD
THETA_THRESHOLD = math.pi / 9  # rad (20°); the paper setting ends when |θ| >= this
BOUNDARY_REWARD = -1.0  # reward on the step the cart reaches the track boundary
RESET_NOISE = 0.05  # start: each state variable ~ U(-RESET_NOISE, RESET_NOISE) (around θ = π for swing-up)
SAMPLE_X_DOT = 2.0  # m/s, |ẋ| bound of the uniform sampling scheme
SAMPLE_THETA_DOT = 2.0  # rad/s, |θ̇| bound of the uniform sampling scheme
ACTION_VALUES = (-1.0, 1.0)  # action 0 pushes left (-FORCE_MAG), 1 right (+FORCE_MAG)

_TWO_PI = 2.0 * math.pi


def _equations(
    x: Any, x_dot: Any, theta: Any, theta_dot: Any, throttle: Any, p: Any, ops: Any
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """One Euler step for floats (``ops=SCALAR_OPS``) or arrays (``ARRAY_OPS``).

    ``p`` holds the constants (an env or a namespace) plus ``theta_threshold`` (``None``:
    no angle limit) and ``wrap`` (wrap θ to [-π, π]). Returns ``(x', ẋ', θ', θ̇', reward,
    terminated)``. The equations and their order are Gymnasium CartPole's
    (Florian 2007 corrected form); positions advance with the *old* velocities.
    """
    force = throttle * p.force_mag
    costheta = ops.cos(theta)
    sintheta = ops.sin(theta)
    total_mass = p.masspole + p.masscart
    polemass_length = p.masspole * p.length
    temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass
    thetaacc = (p.gravity * sintheta - costheta * temp) / (
        p.length * (4.0 / 3.0 - p.masspole * (costheta * costheta) / total_mass)
    )
    xacc = temp - polemass_length * thetaacc * costheta / total_mass
    # Euler as Gymnasium's CartPole: x and θ move with the velocities of the old state.
    x = x + p.tau * x_dot
    x_dot = x_dot + p.tau * xacc
    theta = theta + p.tau * theta_dot
    theta_dot = theta_dot + p.tau * thetaacc
    if p.wrap:
        theta = (theta + math.pi) % _TWO_PI - math.pi
    out = (x <= -p.x_threshold) | (x >= p.x_threshold)
    terminated = out
    if p.theta_threshold is not None:
        terminated = out | (theta <= -p.theta_threshold) | (theta >= p.theta_threshold)
    # cos θ of the state reached, replaced by the boundary reward when the cart hit the end.
    reward = ops.where(out, p.boundary_reward, ops.cos(theta))
    return x, x_dot, theta, theta_dot, reward, terminated


class _Constants:
    __slots__ = (
        "gravity", "masscart", "masspole", "length", "force_mag", "tau",
        "x_threshold", "theta_threshold", "wrap", "boundary_reward",
    )

    def __init__(self, **kw: Any) -> None:
        for name in self.__slots__:
            setattr(self, name, kw[name])


def pole_swing_up_dynamics(
    states: np.ndarray,
    actions: np.ndarray,
    *,
    gravity: float = GRAVITY,
    masscart: float = MASSCART,
    masspole: float = MASSPOLE,
    length: float = LENGTH,
    force_mag: float = FORCE_MAG,
    tau: float = TAU,
    x_threshold: float = X_THRESHOLD,
    theta_threshold: float | None = THETA_THRESHOLD,
    wrap: bool = False,
    boundary_reward: float = BOUNDARY_REWARD,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One Euler step of the cart-pole for a batch of states (pure, vectorised).

    Parameters
    ----------
    states : ndarray of shape (n, 4)
        ``(x, ẋ, θ, θ̇)`` with θ = 0 upright (m, m/s, rad, rad/s).
    actions : ndarray of shape (n,)
        Action indices: 0 pushes with ``-force_mag``, 1 with ``+force_mag``.
    gravity, masscart, masspole, length, force_mag, tau : float
        Physical constants as in :class:`PoleSwingUpEnv` (Gymnasium CartPole's).
    x_threshold : float
        Track boundary: terminated, with ``boundary_reward``, when ``|x'| >= x_threshold``.
    theta_threshold : float or None
        Terminated when ``|θ'| >= theta_threshold``; ``None`` for no angle limit.
    wrap : bool
        Wrap θ' to [-π, π] (the full swing-up).
    boundary_reward : float
        Reward instead of ``cos θ'`` when the cart reaches the boundary.

    Returns
    -------
    next_states : ndarray of shape (n, 4)
    rewards : ndarray of shape (n,)
        ``cos θ'``, or ``boundary_reward`` where ``|x'| >= x_threshold``.
    terminated : ndarray of shape (n,), bool

    Examples
    --------
    >>> import numpy as np
    >>> s2, r, term = pole_swing_up_dynamics(np.zeros((2, 4)), np.array([0, 1]))
    >>> s2[:, 1].round(4).tolist(), r.tolist(), term.tolist()
    ([-0.1951, 0.1951], [1.0, 1.0], [False, False])
    """
    s, a = check_batch(states, actions, 4, 2, "pole_swing_up_dynamics")
    p = _Constants(
        gravity=float(gravity), masscart=float(masscart), masspole=float(masspole), length=float(length),
        force_mag=float(force_mag), tau=float(tau), x_threshold=float(x_threshold),
        theta_threshold=None if theta_threshold is None else float(theta_threshold),
        wrap=bool(wrap), boundary_reward=float(boundary_reward),
    )
    throttle = np.asarray(ACTION_VALUES)[a]
    *nxt, reward, terminated = _equations(s[:, 0], s[:, 1], s[:, 2], s[:, 3], throttle, p, ARRAY_OPS)
    return np.stack(nxt, axis=1), np.asarray(reward, dtype=np.float64), np.asarray(terminated, dtype=bool)


class PoleSwingUpEnv(gym.Env[np.ndarray, np.int64]):
    """Cart-pole with full-throttle actions and reward cos θ (the transfer target task).

    ## Description

    A pole is hinged on a cart that moves on a frictionless track of ±3 m. The agent
    pushes the cart with full force left or right. With ``swing_up=False`` (the setting
    of Bou Ammar et al.'s experiments, ids ``PoleSwingUp-v0`` and
    ``gym_transfer/PoleSwingUp-v0``) the pole starts near upright and must be kept within
    ±π/9 rad; with ``swing_up=True`` (``gym_transfer/PoleSwingUpFull-v0``) it starts
    hanging down and has to be swung up. The physics is Gymnasium ``CartPole-v1``'s
    (same constants, same Euler order).

    ## Action Space

    ``Discrete(2)``; :attr:`action_values` gives the throttle of each action.

    | Num | Action                        | Action value |
    |-----|-------------------------------|--------------|
    | 0   | Push the cart left, -10 N     | -1           |
    | 1   | Push the cart right, +10 N    | +1           |

    ## Observation Space

    ``Box`` of shape ``(4,)``, float64 (the exact internal state), θ = 0 upright:

    | Num | Observation          | Min            | Max           | Unit  |
    |-----|----------------------|----------------|---------------|-------|
    | 0   | Cart position x      | -6             | 6             | m     |
    | 1   | Cart velocity ẋ      | -Inf           | Inf           | m/s   |
    | 2   | Pole angle θ         | -2π/9 (-π)     | 2π/9 (π)      | rad   |
    | 3   | Pole angular vel. θ̇  | -Inf           | Inf           | rad/s |

    The position and angle limits are twice the termination thresholds (as in
    CartPole) so that terminal states lie inside the box; the values in brackets are
    those of ``swing_up=True``, where θ is wrapped to [-π, π].
    :attr:`sampling_bounds` (x ∈ ±3, ẋ ∈ ±2, θ ∈ ±π/9 (±π), θ̇ ∈ ±2) are the bounds
    of the uniform "random sampling scheme".

    ## Rewards

    ``cos θ`` of the state reached, or ``-1`` instead on the step the cart reaches the
    boundary ``|x| >= 3``.

    ## Starting State

    Each state variable ~ U(-0.05, 0.05); with ``swing_up=True`` θ ~ π + U(-0.05, 0.05)
    (wrapped). Or exactly ``options["state"]``: a non-terminal state inside the
    observation space with ``|ẋ| <= x_threshold / tau`` (and ``|θ̇| <= theta_threshold / tau``
    in the paper setting), so that one step cannot leave the observation space.

    ## Episode End

    1. Termination: ``|x| >= 3`` (either variant) or ``|θ| >= π/9`` (``swing_up=False``
       only). Step again only after ``reset``.
    2. Truncation: by ``max_episode_steps`` at registration: 3000 for ``PoleSwingUp-v0``
       (the LSPI benchmark horizon), 1000 for ``PoleSwingUpFull-v0``. The env itself
       always returns ``truncated=False``.

    ## Arguments

    >>> import gymnasium as gym
    >>> import gym_transfer
    >>> env = gym.make("PoleSwingUp-v0")
    >>> obs, info = env.reset(seed=0, options={"state": [0.0, 0.0, 0.1, 0.0]})
    >>> obs, reward, terminated, truncated, info = env.step(1)
    >>> obs.round(4), round(reward, 4), terminated
    (array([ 0.    ,  0.1936,  0.1   , -0.2595]), 0.995, False)
    >>> gym.make("gym_transfer/PoleSwingUpFull-v0").reset(seed=0)[0].round(3)
    array([ 0.014, -0.023,  3.096, -0.048])

    | Parameter           | Type  | Default | Description                                        |
    |---------------------|-------|---------|----------------------------------------------------|
    | `swing_up`          | bool  | False   | start hanging, no angle limit, θ wrapped           |
    | `gravity`           | float | 9.8     | m/s²                                               |
    | `masscart`          | float | 1.0     | kg                                                 |
    | `masspole`          | float | 0.1     | kg                                                 |
    | `length`            | float | 0.5     | half the pole's length, m                          |
    | `force_mag`         | float | 10.0    | full throttle, N                                   |
    | `tau`               | float | 0.02    | time step, s                                       |
    | `x_threshold`       | float | 3.0     | track boundary, m                                  |
    | `theta_threshold`   | float | π/9     | angle limit of the paper setting, rad              |
    | `boundary_reward`   | float | -1.0    | reward when the cart reaches the boundary          |
    | `reset_noise`       | float | 0.05    | half-width of the uniform start distribution       |
    | `sample_x_dot`      | float | 2.0     | ẋ bound of ``sampling_bounds``, m/s                |
    | `sample_theta_dot`  | float | 2.0     | θ̇ bound of ``sampling_bounds``, rad/s              |
    | `render_mode`       | str   | None    | "rgb_array" or "human" (needs pygame-ce)           |

    ## Version History

    * v0: Initial version (CartPole-v1 physics, ±3 m track, reward cos θ with -1 at the
      boundary, float64 observations, exact start states through ``reset(options=...)``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        swing_up: bool = False,
        gravity: float = GRAVITY,
        masscart: float = MASSCART,
        masspole: float = MASSPOLE,
        length: float = LENGTH,
        force_mag: float = FORCE_MAG,
        tau: float = TAU,
        x_threshold: float = X_THRESHOLD,
        theta_threshold: float = THETA_THRESHOLD,
        boundary_reward: float = BOUNDARY_REWARD,
        reset_noise: float = RESET_NOISE,
        sample_x_dot: float = SAMPLE_X_DOT,
        sample_theta_dot: float = SAMPLE_THETA_DOT,
        render_mode: str | None = None,
    ) -> None:
        owner = "PoleSwingUpEnv"
        inf = math.inf
        if not isinstance(swing_up, bool | np.bool_):
            raise param_error("swing_up", owner, "a bool", swing_up, TypeError)
        self.swing_up = bool(swing_up)
        self.gravity = check_in_range(gravity, "gravity", owner, -inf, inf)  # m/s^2
        self.masscart = check_in_range(masscart, "masscart", owner, 0.0, inf, low_closed=False)  # kg
        self.masspole = check_in_range(masspole, "masspole", owner, 0.0, inf, low_closed=False)  # kg
        self.length = check_in_range(length, "length", owner, 0.0, inf, low_closed=False)  # m (half length)
        self.force_mag = check_in_range(force_mag, "force_mag", owner, 0.0, inf)  # N
        self.tau = check_in_range(tau, "tau", owner, 0.0, inf, low_closed=False)  # s
        self.x_threshold = check_in_range(x_threshold, "x_threshold", owner, 0.0, inf, low_closed=False)  # m
        self.theta_threshold_radians = check_in_range(
            theta_threshold, "theta_threshold", owner, 0.0, math.pi / 2, low_closed=False
        )  # rad
        self.boundary_reward = check_in_range(boundary_reward, "boundary_reward", owner, -inf, inf)
        self.reset_noise = check_in_range(reset_noise, "reset_noise", owner, 0.0, inf)
        self.sample_x_dot = check_in_range(sample_x_dot, "sample_x_dot", owner, 0.0, inf)  # m/s
        self.sample_theta_dot = check_in_range(sample_theta_dot, "sample_theta_dot", owner, 0.0, inf)  # rad/s
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise param_error("render_mode", owner, f"None or one of {self.metadata['render_modes']}", render_mode)
        self.render_mode = render_mode
        # What the shared equations read: the angle limit only in the paper setting.
        self.theta_threshold = None if self.swing_up else self.theta_threshold_radians
        self.wrap = self.swing_up

        self.action_values = np.array(ACTION_VALUES)
        self._throttle = list(ACTION_VALUES)
        self.action_space = spaces.Discrete(2)
        # Twice the thresholds (as CartPole) so that terminal states are inside the box.
        theta_max = math.pi if self.swing_up else 2 * self.theta_threshold_radians
        self._high = np.array([2 * self.x_threshold, np.inf, theta_max, np.inf])
        self.observation_space = spaces.Box(-self._high, self._high, dtype=np.float64)
        theta_sample = math.pi if self.swing_up else self.theta_threshold_radians
        hi = np.array([self.x_threshold, self.sample_x_dot, theta_sample, self.sample_theta_dot])
        #: Bounds ``(low, high)`` of the uniform "random sampling scheme".
        self.sampling_bounds = (-hi, hi.copy())
        # Largest start velocities for which one step stays inside the observation space.
        self._max_x_dot = self.x_threshold / self.tau
        self._max_theta_dot = inf if self.swing_up else self.theta_threshold_radians / self.tau

        self.screen_width, self.screen_height = 600, 400  # pixels
        self.screen: Any = None
        self.clock: Any = None
        self.state: np.ndarray | None = None
        self._s = (0.0, 0.0, 0.0, 0.0)
        self._needs_reset = True

    # ------------------------------------------------------------------ API
    def dynamics(self, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step for a batch, with this env's constants (pure; the env is untouched).

        Parameters
        ----------
        states : ndarray of shape (n, 4)
        actions : ndarray of shape (n,), int

        Returns
        -------
        next_states : ndarray of shape (n, 4)
        rewards : ndarray of shape (n,)
        terminated : ndarray of shape (n,), bool
        """
        s, a = check_batch(states, actions, 4, 2, "PoleSwingUpEnv.dynamics")
        *nxt, reward, terminated = _equations(
            s[:, 0], s[:, 1], s[:, 2], s[:, 3], self.action_values[a], self, ARRAY_OPS
        )
        return np.stack(nxt, axis=1), np.asarray(reward, dtype=np.float64), np.asarray(terminated, dtype=bool)

    def step(self, action: int | np.integer) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError(
                "PoleSwingUpEnv.step was called before reset() or after the episode terminated; call reset() first."
            )
        a = check_action(action, 2, "PoleSwingUpEnv.step")
        # The single-state fast path: the same equations as `dynamics`, on floats.
        x, x_dot, theta, theta_dot, reward, terminated = _equations(*self._s, self._throttle[a], self, SCALAR_OPS)
        self._s = (x, x_dot, theta, theta_dot)
        self._needs_reset = terminated
        self.state = np.array(self._s)
        if self.render_mode == "human":
            self.render()
        # truncated=False: time limits come from max_episode_steps at registration.
        return self.state.copy(), float(reward), bool(terminated), False, {}

    def _is_terminal(self, s: np.ndarray) -> bool:
        out = abs(s[0]) >= self.x_threshold
        if self.theta_threshold is not None:
            out = out or abs(s[2]) >= self.theta_threshold
        return bool(out)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        owner = "PoleSwingUpEnv.reset"
        if options is not None and (not isinstance(options, dict) or set(options) - {"state"}):
            raise param_error("options", owner, "None or a dict whose only key is 'state'", options)
        if options and "state" in options:
            s = check_reset_state(options["state"], -self._high, self._high, owner)
            if self._is_terminal(s):
                raise param_error("options['state']", owner, "a non-terminal state", s.tolist())
            if abs(s[1]) > self._max_x_dot or abs(s[3]) > self._max_theta_dot:
                raise param_error(
                    "options['state']", owner,
                    f"a state with |x_dot| <= {self._max_x_dot:g} and |theta_dot| <= {self._max_theta_dot:g}",
                    s.tolist(),
                )
        else:
            s = self.np_random.uniform(-self.reset_noise, self.reset_noise, size=4)
            if self.swing_up:  # hanging down, θ ≈ π, wrapped to [-π, π]
                s[2] = (s[2] + _TWO_PI) % _TWO_PI - math.pi
        self._s = (float(s[0]), float(s[1]), float(s[2]), float(s[3]))
        self.state = np.array(self._s)
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return self.state.copy(), {}

    # ------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """Draw the cart and pole: an RGB array of shape (400, 600, 3) for ``"rgb_array"``."""
        return render_frame(self, self._draw, "PoleSwingUp-v0")

    def _draw(self, surf: Any, pygame: Any, gfxdraw: Any) -> None:
        world_width = self.x_threshold * 2 + 1.0  # m shown: the track plus a margin
        scale = self.screen_width / world_width
        polewidth, cartwidth, cartheight = 10.0, 50.0, 30.0  # pixels
        polelen = scale * (2 * self.length)
        x, _, theta, _ = self._s

        carty = self.screen_height // 2  # top of the cart; room below for the hanging pole
        cartx = x * scale + self.screen_width / 2.0
        left, right, top, bottom = -cartwidth / 2, cartwidth / 2, cartheight / 2, -cartheight / 2
        cart = [(c[0] + cartx, c[1] + carty) for c in [(left, bottom), (left, top), (right, top), (right, bottom)]]
        gfxdraw.aapolygon(surf, cart, (0, 0, 0))
        gfxdraw.filled_polygon(surf, cart, (0, 0, 0))

        axle = cartheight / 4.0
        left, right, top, bottom = -polewidth / 2, polewidth / 2, polelen - polewidth / 2, -polewidth / 2
        pole = []
        for c in [(left, bottom), (left, top), (right, top), (right, bottom)]:
            v = pygame.math.Vector2(c).rotate_rad(-theta)
            pole.append((v[0] + cartx, v[1] + carty + axle))
        gfxdraw.aapolygon(surf, pole, (202, 152, 101))
        gfxdraw.filled_polygon(surf, pole, (202, 152, 101))
        gfxdraw.aacircle(surf, int(cartx), int(carty + axle), int(polewidth / 2), (129, 132, 203))
        gfxdraw.filled_circle(surf, int(cartx), int(carty + axle), int(polewidth / 2), (129, 132, 203))
        gfxdraw.hline(surf, 0, self.screen_width, carty, (0, 0, 0))
        for bound in (-self.x_threshold, self.x_threshold):  # the track ends
            bx = int(bound * scale + self.screen_width / 2.0)
            gfxdraw.vline(surf, bx, carty - 20, carty + 20, (200, 0, 0))

    def close(self) -> None:
        close_render(self)
