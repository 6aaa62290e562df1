"""PoleSwingUpEnv.reset: the seeded starts value for value, exact start states and each of
their refusals with its exact message and boundary, and what reset/step hand back.

Gymnasium seeds ``np_random`` with ``PCG64(SeedSequence(seed))``, which is
``np.random.default_rng(seed)``: the documented start is four draws of
U(-reset_noise, reset_noise) from it, with θ moved to π + u and wrapped to [-π, π] in the
swing-up, so the expected starts are computed here from that generator.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gym_transfer.envs import PoleSwingUpEnv
from gym_transfer.exceptions import ParameterValueError

OWNER = "PoleSwingUpEnv.reset"


def refusal(param: str, expected: str, got: object) -> str:
    return "^" + re.escape(f"The '{param}' parameter of {OWNER} must be {expected}. Got {got!r} instead.") + "$"


def hanging(u: float) -> float:
    """π + u written into [-π, π]: u - π for u >= 0 (just past π), π + u below."""
    return u - math.pi if u >= 0 else math.pi + u


@pytest.mark.parametrize("noise", [0.05, 0.3])
def test_seeded_starts_are_uniform_draws_value_for_value(noise: float) -> None:
    kw = {} if noise == 0.05 else {"reset_noise": noise}  # the default is 0.05
    for swing_up in (False, True):
        env = PoleSwingUpEnv(swing_up=swing_up, **kw)
        for seed in (0, 1, 7):
            rng = np.random.default_rng(seed)
            obs, info = env.reset(seed=seed)
            # the next reset without a seed continues the same stream
            obs2, _ = env.reset()
            for got in (obs, obs2):
                u = rng.uniform(-noise, noise, size=4)
                expected = u.copy()
                if swing_up:
                    expected[2] = hanging(u[2])
                np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)
                assert got.dtype == np.float64 and got.shape == (4,)
            assert info == {}


def test_a_zero_noise_start_is_exactly_upright_or_hanging() -> None:
    obs, _ = PoleSwingUpEnv(reset_noise=0.0).reset(seed=3)
    assert obs.tolist() == [0.0, 0.0, 0.0, 0.0]
    obs, _ = PoleSwingUpEnv(swing_up=True, reset_noise=0.0).reset(seed=3)
    assert obs.tolist() == [0.0, 0.0, -math.pi, 0.0]  # π wrapped to the closed end -π


@pytest.mark.parametrize("swing_up", [False, True])
def test_an_exact_start_is_returned_as_is_and_copied(swing_up: bool) -> None:
    env = PoleSwingUpEnv(swing_up=swing_up)
    state = [0.5, -1.0, 0.2, 0.3]
    obs, info = env.reset(options={"state": state})
    assert obs.tolist() == state and obs.dtype == np.float64 and info == {}
    obs[:] = 99.0  # the caller's array is not the env's
    np.testing.assert_array_equal(env.state, state)
    # an empty options dict is the random start
    a, _ = env.reset(seed=4, options={})
    b, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a, b)


def test_the_options_dict_takes_only_state() -> None:
    env = PoleSwingUpEnv()
    expected = "None or a dict whose only key is 'state'"
    for bad in ([0.0, 0.0, 0.0, 0.0], {"state": [0.0] * 4, "seed": 1}, {"low": -0.1}):
        with pytest.raises(ParameterValueError, match=refusal("options", expected, bad)):
            env.reset(options=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("swing_up", [False, True])
def test_a_terminal_start_is_refused_at_the_track_ends(swing_up: bool) -> None:
    env = PoleSwingUpEnv(swing_up=swing_up)
    for x in (3.0, -3.0, 4.5):
        state = [x, 0.0, 0.1, 0.0]
        with pytest.raises(ParameterValueError, match=refusal("options['state']", "a non-terminal state", state)):
            env.reset(options={"state": state})
    for x in (np.nextafter(3.0, 0.0), np.nextafter(-3.0, 0.0)):  # just inside
        assert env.reset(options={"state": [x, 0.0, 0.1, 0.0]})[0][0] == x


def test_a_fallen_start_is_refused_in_the_paper_setting_only() -> None:
    limit = math.pi / 9
    env, full = PoleSwingUpEnv(), PoleSwingUpEnv(swing_up=True)
    for theta in (limit, -limit, 0.5):
        state = [0.0, 0.0, theta, 0.0]
        with pytest.raises(ParameterValueError, match=refusal("options['state']", "a non-terminal state", state)):
            env.reset(options={"state": state})
        assert full.reset(options={"state": state})[0][2] == theta
    for theta in (np.nextafter(limit, 0.0), np.nextafter(-limit, 0.0)):
        assert env.reset(options={"state": [0.0, 0.0, theta, 0.0]})[0][2] == theta
    assert full.reset(options={"state": [0.0, 0.0, math.pi, 0.0]})[0][2] == math.pi
    # a custom limit: 0.3 is refused under 0.25, 0.2 is not
    narrow = PoleSwingUpEnv(theta_threshold=0.25)
    with pytest.raises(ParameterValueError, match="a non-terminal state"):
        narrow.reset(options={"state": [0.0, 0.0, 0.3, 0.0]})
    assert narrow.reset(options={"state": [0.0, 0.0, 0.2, 0.0]})[0][2] == 0.2


def test_a_start_outside_the_observation_space_is_refused_with_its_bounds() -> None:
    env = PoleSwingUpEnv()
    box = 2 * math.pi / 9
    state = [0.0, 0.0, 0.7, 0.0]  # past 2π/9 ≈ 0.698
    bounds = f"inside the observation space [{[-6.0, -math.inf, -box, -math.inf]}, {[6.0, math.inf, box, math.inf]}]"
    with pytest.raises(ParameterValueError, match=refusal("options['state']", bounds, state)):
        env.reset(options={"state": state})
    full = PoleSwingUpEnv(swing_up=True)
    state = [0.0, 0.0, 3.2, 0.0]  # past π
    bounds = f"inside the observation space [{[-6.0, -math.inf, -math.pi, -math.inf]}, {[6.0, math.inf, math.pi, math.inf]}]"
    with pytest.raises(ParameterValueError, match=refusal("options['state']", bounds, state)):
        full.reset(options={"state": state})


def test_start_velocities_are_bounded_so_one_step_stays_in_the_space() -> None:
    # |ẋ| <= x_threshold / tau = 150 m/s, |θ̇| <= (π/9) / tau ≈ 17.4533 rad/s (paper setting only)
    env = PoleSwingUpEnv()
    max_theta_dot = (math.pi / 9) / 0.02
    expected = "a state with |x_dot| <= 150 and |theta_dot| <= 17.4533"
    for state in ([0.0, float(np.nextafter(150.0, 200.0)), 0.0, 0.0], [0.0, -150.5, 0.0, 0.0],
                  [0.0, 0.0, 0.0, float(np.nextafter(max_theta_dot, 20.0))], [0.0, 0.0, 0.0, -18.0]):
        with pytest.raises(ParameterValueError, match=refusal("options['state']", expected, state)):
            env.reset(options={"state": state})
    for state in ([0.0, 150.0, 0.0, max_theta_dot], [0.0, -150.0, 0.0, -max_theta_dot]):
        assert env.reset(options={"state": state})[0].tolist() == state
    # the swing-up has no angle limit, so no θ̇ bound
    full = PoleSwingUpEnv(swing_up=True)
    assert full.reset(options={"state": [0.0, 0.0, 0.0, 1e6]})[0][3] == 1e6
    with pytest.raises(ParameterValueError,
                       match=refusal("options['state']", "a state with |x_dot| <= 150 and |theta_dot| <= inf",
                                     [0.0, 151.0, 0.0, 0.0])):
        full.reset(options={"state": [0.0, 151.0, 0.0, 0.0]})
    # the bounds follow the constants: 2.5 / 0.125 = 20 m/s and 0.25 / 0.125 = 2 rad/s (exact in binary)
    custom = PoleSwingUpEnv(x_threshold=2.5, tau=0.125, theta_threshold=0.25)
    with pytest.raises(ParameterValueError, match=re.escape("|x_dot| <= 20 and |theta_dot| <= 2. Got")):
        custom.reset(options={"state": [0.0, 20.5, 0.0, 0.0]})
    with pytest.raises(ParameterValueError, match=re.escape("|x_dot| <= 20 and |theta_dot| <= 2. Got")):
        custom.reset(options={"state": [0.0, 0.0, 0.0, -2.5]})
    assert custom.reset(options={"state": [0.0, 20.0, 0.0, 2.0]})[0].tolist() == [0.0, 20.0, 0.0, 2.0]


def test_step_hands_back_a_copy_and_python_scalars() -> None:
    env = PoleSwingUpEnv()
    env.reset(options={"state": [0.0, 0.0, 0.1, 0.0]})
    obs, reward, terminated, truncated, info = env.step(np.int64(1))
    assert type(reward) is float and type(terminated) is bool and truncated is False and info == {}
    np.testing.assert_array_equal(env.state, obs)
    obs[:] = 0.0
    assert env.state[2] == 0.1  # θ moved with the old θ̇ = 0
    # the next step continues from the env's state, not the caller's array
    nxt, *_ = env.step(1)
    assert nxt[1] > 0.3


def test_reset_after_termination_allows_stepping_again() -> None:
    env = PoleSwingUpEnv()
    env.reset(options={"state": [2.99, 1.0, 0.0, 0.0]})
    assert env.step(1)[2] is True
    with pytest.raises(RuntimeError, match="after the episode terminated"):
        env.step(1)
    env.reset(options={"state": [0.0, 0.0, 0.0, 0.0]})
    assert env.step(0)[2] is False
    assert env.step(0)[2] is False  # a non-terminal step keeps the episode open
