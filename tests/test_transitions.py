"""Transitions (container, validation, save/load) and collect_transitions."""

from __future__ import annotations

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.transitions import Transitions, collect_transitions, env_action_values


def make(n: int = 5, d: int = 2, seed: int = 0, n_actions: int = 3) -> Transitions:
    rng = np.random.default_rng(seed)
    return Transitions(
        obs=rng.normal(size=(n, d)),
        actions=rng.integers(n_actions, size=n),
        rewards=rng.normal(size=n),
        next_obs=rng.normal(size=(n, d)),
        terminated=rng.random(n) < 0.3,
        truncated=rng.random(n) < 0.3,
        action_values=np.linspace(-1, 1, n_actions),
    )


# ------------------------------------------------------------------ container
def test_len_dims_and_readonly() -> None:
    t = make(5, 2)
    assert len(t) == 5 and t.obs_dim == 2 and t.n_actions == 3 and t.triplet_dim == 5
    assert t.obs.dtype == np.float64 and t.actions.dtype == np.int64 and t.terminated.dtype == bool
    with pytest.raises(ValueError, match="read-only"):
        t.obs[0, 0] = 1.0
    np.testing.assert_array_equal(t.dones, t.terminated | t.truncated)


def test_inputs_are_copied() -> None:
    obs = np.zeros((2, 1))
    t = Transitions(obs, [0, 1], [0.0, 0.0], np.zeros((2, 1)), [False, False], [False, False], [-1.0, 1.0])
    obs[0, 0] = 5.0
    assert t.obs[0, 0] == 0.0


def test_slicing_int_array_mask_and_int() -> None:
    t = make(6)
    assert t[1:4] == Transitions(t.obs[1:4], t.actions[1:4], t.rewards[1:4], t.next_obs[1:4],
                                 t.terminated[1:4], t.truncated[1:4], t.action_values)
    np.testing.assert_array_equal(t[np.array([5, 0])].obs, t.obs[[5, 0]])
    mask = np.array([True, False] * 3)
    assert len(t[mask]) == 3 and np.array_equal(t[mask].rewards, t.rewards[mask])
    one = t[2]
    assert len(one) == 1 and np.array_equal(one.obs[0], t.obs[2])


def test_concatenation() -> None:
    a, b = make(3, seed=1), make(4, seed=2)
    c = a + b
    assert len(c) == 7 and c == Transitions.concatenate([a, b])
    np.testing.assert_array_equal(c.obs[:3], a.obs)
    np.testing.assert_array_equal(c.next_obs[3:], b.next_obs)
    assert c[:3] == a and c[3:] == b
    with pytest.raises(ValueError, match=r"The 'parts\[1\]' parameter of Transitions.concatenate must be from the same env"):
        a + make(3, d=3)
    with pytest.raises(ValueError, match=r"The 'parts\[1\]' parameter .* must be from the same env"):
        a + make(3, n_actions=2)
    with pytest.raises(ValueError, match=r"The 'parts' parameter of Transitions.concatenate must be a non-empty sequence"):
        Transitions.concatenate([])
    with pytest.raises(TypeError, match=r"The 'parts\[0\]' parameter .* must be a Transitions"):
        Transitions.concatenate([np.zeros(3)])  # type: ignore[list-item]


def test_triplets_use_action_values() -> None:
    t = Transitions(obs=[[1.0, 2.0], [3.0, 4.0]], actions=[2, 0], rewards=[0.0, 0.0],
                    next_obs=[[5.0, 6.0], [7.0, 8.0]], terminated=[False, True], truncated=[False, False],
                    action_values=[-1.0, 0.0, 1.0])
    np.testing.assert_array_equal(t.triplets(), [[1, 2, 1, 5, 6], [3, 4, -1, 7, 8]])
    assert t.triplets().shape == (2, t.triplet_dim)


def test_to_dict_keeps_terminations_and_timeouts_apart() -> None:
    t = make(4)
    d = t.to_dict()
    assert set(d) == {"observations", "actions", "rewards", "next_observations", "terminals", "timeouts"}
    np.testing.assert_array_equal(d["terminals"], t.terminated)
    np.testing.assert_array_equal(d["timeouts"], t.truncated)


def _kwargs(**over):  # noqa: ANN003, ANN202
    kw = dict(obs=np.zeros((2, 2)), actions=[0, 1], rewards=[0.0, 1.0], next_obs=np.zeros((2, 2)),
              terminated=[False, True], truncated=[False, False], action_values=[-1.0, 1.0])
    kw.update(over)
    return kw


@pytest.mark.parametrize(
    ("over", "error", "match"),
    [
        ({"obs": [[0.0, np.nan], [0.0, 0.0]]}, ValueError, r"The 'obs' parameter of Transitions must be finite"),
        ({"next_obs": [[0.0, np.inf], [0.0, 0.0]]}, ValueError, r"The 'next_obs' parameter of Transitions must be finite"),
        ({"rewards": [np.nan, 0.0]}, ValueError, r"The 'rewards' parameter of Transitions must be finite"),
        ({"rewards": [0.0]}, ValueError, r"The 'rewards' parameter of Transitions must be of shape \(2,\)"),
        ({"next_obs": np.zeros((2, 3))}, ValueError, r"The 'next_obs' parameter of Transitions must be of the same shape"),
        ({"obs": np.zeros((2, 2, 1)), "next_obs": np.zeros((2, 2, 1))}, ValueError, r"The 'obs' parameter .* of shape \(n, d_s\)"),
        ({"actions": [0, 2]}, ValueError, r"The 'actions' parameter of Transitions must be action indices in \[0, 2\)"),
        ({"actions": [0.5, 1.0]}, TypeError, r"The 'actions' parameter of Transitions must be integer action indices"),
        ({"terminated": [0, 2]}, ValueError, r"The 'terminated' parameter of Transitions must be booleans"),
        ({"action_values": []}, ValueError, r"The 'action_values' parameter of Transitions must be a non-empty 1-D array"),
        # a repeated value makes decoding by nearest action value ambiguous (one is never decoded)
        ({"action_values": [1.0, 1.0]}, ValueError,
         r"The 'action_values' parameter of Transitions must be distinct values, one per action. Got '\[1.0, 1.0\]'"),
        ({"obs": "abc"}, TypeError, r"The 'obs' parameter of Transitions must be array-like"),
    ],
)
def test_validation(over: dict, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        Transitions(**_kwargs(**over))


# ------------------------------------------------------------------ save / load
def test_save_load_round_trip(tmp_path) -> None:  # noqa: ANN001
    t = make(50, 4, seed=3)
    path = t.save(tmp_path / "samples")
    assert path.name == "samples.npz" and path.exists()
    assert not list(tmp_path.glob("*.tmp"))
    back = Transitions.load(path)
    assert back == t
    assert Transitions.load(tmp_path / "samples") == t  # suffix optional
    with np.load(path, allow_pickle=False) as data:  # no pickled objects inside
        assert json.loads(str(data["__meta__"])) == {"format": "gym_transfer.Transitions", "version": 1}


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(0, 20),
    d=st.integers(1, 5),
    k=st.integers(1, 4),
    data=st.data(),
)
def test_save_load_round_trips_exactly_property(tmp_path_factory, n: int, d: int, k: int, data) -> None:  # noqa: ANN001
    floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
    t = Transitions(
        obs=data.draw(hnp.arrays(np.float64, (n, d), elements=floats)),
        actions=data.draw(hnp.arrays(np.int64, (n,), elements=st.integers(0, k - 1))),
        rewards=data.draw(hnp.arrays(np.float64, (n,), elements=floats)),
        next_obs=data.draw(hnp.arrays(np.float64, (n, d), elements=floats)),
        terminated=data.draw(hnp.arrays(np.bool_, (n,))),
        truncated=data.draw(hnp.arrays(np.bool_, (n,))),
        action_values=data.draw(hnp.arrays(np.float64, (k,), elements=floats, unique=True)),
    )
    back = Transitions.load(t.save(tmp_path_factory.mktemp("rt") / "t.npz"))
    assert back == t
    for name in ("obs", "rewards", "next_obs", "action_values"):  # bit for bit, signed zeros too
        np.testing.assert_array_equal(np.signbit(getattr(back, name)), np.signbit(getattr(t, name)))


def test_load_missing_file(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(FileNotFoundError, match="No Transitions file"):
        Transitions.load(tmp_path / "nope.npz")


def _write_npz(path, **arrays) -> None:  # noqa: ANN001
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize(
    ("writer", "match"),
    [
        (lambda p: p.write_bytes(b"not a zip file at all"), "not a valid gym_transfer Transitions file"),
        (lambda p: _write_npz(p, x=np.zeros(3)), "it has no gym_transfer metadata"),
        (lambda p: _write_npz(p, __meta__=np.array(json.dumps({"format": "other", "version": 1}))), "its format is 'other'"),
        (lambda p: _write_npz(p, __meta__=np.array(json.dumps([1, 2]))), "metadata is not a JSON object"),
        (lambda p: _write_npz(p, __meta__=np.array("{not json")), "not a valid gym_transfer Transitions file"),
        (lambda p: _write_npz(p, __meta__=np.array(json.dumps({"format": "gym_transfer.Transitions", "version": 99}))),
         "format version 99 is newer"),
        (lambda p: _write_npz(p, __meta__=np.array(json.dumps({"format": "gym_transfer.Transitions", "version": 1}))),
         r"arrays \[.*\] are missing"),
    ],
)
def test_load_refuses_foreign_and_corrupt_files(tmp_path, writer, match: str) -> None:  # noqa: ANN001
    path = tmp_path / "bad.npz"
    writer(path)
    with pytest.raises(ValueError, match=match):
        Transitions.load(path)


def test_load_refuses_truncated_and_inconsistent_files(tmp_path) -> None:  # noqa: ANN001
    good = make(20).save(tmp_path / "good.npz")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(ValueError, match="not a valid gym_transfer Transitions file"):
        Transitions.load(cut)
    # Valid zip and metadata, but arrays that break the invariants (NaN, float actions).
    with np.load(good, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in (("obs", np.full((20, 2), np.nan)), ("actions", np.full(20, 0.5))):
        bad = dict(arrays, **{key: value})
        _write_npz(tmp_path / "bad.npz", **bad)
        with pytest.raises(ValueError, match=f"not a valid gym_transfer Transitions file: The '{key}' parameter"):
            Transitions.load(tmp_path / "bad.npz")
    # A pickled object array is refused, never unpickled.
    _write_npz(tmp_path / "pickled.npz", **dict(arrays, obs=np.array([object()], dtype=object)))
    with pytest.raises(ValueError, match="not a valid gym_transfer Transitions file"):
        Transitions.load(tmp_path / "pickled.npz")
    assert zipfile.is_zipfile(good)


# ------------------------------------------------------------------ collection
@pytest.mark.parametrize("env_id", ["gym_transfer/MountainCar-v0", "PoleSwingUp-v0", "CartPole-v1", "Acrobot-v1"])
def test_collect_episodes_exactly_n(env_id: str) -> None:
    env = gym.make(env_id)
    t = collect_transitions(env, 700, seed=0)
    assert len(t) == 700 and t.obs_dim == env.observation_space.shape[0]
    assert np.all(t.actions < env.action_space.n)
    np.testing.assert_array_equal(t.action_values, env_action_values(env))
    # Inside an episode, each next_obs is the following obs; after an episode end the
    # next obs is the real final one and the following obs is a fresh start.
    cont = ~t.dones[:-1]
    np.testing.assert_allclose(t.next_obs[:-1][cont], t.obs[1:][cont], rtol=0, atol=0)


def test_collect_resets_on_termination_with_the_real_final_obs() -> None:
    env = gym.make("PoleSwingUp-v0")
    t = collect_transitions(env, 2000, seed=1)
    ends = np.flatnonzero(t.terminated)
    assert ends.size > 10  # random actions drop the pole quickly
    base = env.unwrapped
    for i in ends[:-1]:
        assert base._is_terminal(t.next_obs[i])  # the real terminal state, not a reset one
        assert not base._is_terminal(t.obs[i + 1]) and np.all(np.abs(t.obs[i + 1]) <= 0.05)
    # The recorded next_obs are the env's dynamics from obs.
    nxt, rewards, terminated = base.dynamics(t.obs, t.actions)
    np.testing.assert_array_equal(nxt, t.next_obs)
    np.testing.assert_array_equal(rewards, t.rewards)
    np.testing.assert_array_equal(terminated, t.terminated)


def test_collect_resets_on_truncation() -> None:
    env = gym.make("gym_transfer/MountainCar-v0", max_episode_steps=50)
    t = collect_transitions(env, 230, seed=0)
    assert np.flatnonzero(t.truncated).tolist() == [49, 99, 149, 199]
    assert not t.terminated.any()
    for i in (49, 99, 149, 199):
        assert t.obs[i + 1, 1] == 0.0 and -0.6 <= t.obs[i + 1, 0] <= -0.4  # a fresh start


def test_collect_uniform_states_within_bounds() -> None:
    env = gym.make("PoleSwingUp-v0")
    t = collect_transitions(env, 3000, seed=0, states="uniform")
    low, high = env.unwrapped.sampling_bounds
    assert np.all(t.obs >= low) and np.all(t.obs <= high)
    # Uniform, not clustered at the start distribution: each coordinate spreads over its range.
    spread = (t.obs.max(axis=0) - t.obs.min(axis=0)) / (high - low)
    assert np.all(spread > 0.95)
    np.testing.assert_allclose(t.obs.mean(axis=0), (low + high) / 2, atol=0.1 * (high - low).max())
    np.testing.assert_array_equal(t.truncated, ~t.terminated)  # one step each
    nxt, rewards, _ = env.unwrapped.dynamics(t.obs, t.actions)
    np.testing.assert_array_equal(nxt, t.next_obs)
    np.testing.assert_array_equal(rewards, t.rewards)
    assert 0.4 < t.actions.mean() < 0.6


def test_collect_uniform_with_given_bounds() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    t = collect_transitions(env, 200, seed=0, states="uniform", low=[-0.6, -0.01], high=[-0.4, 0.01])
    assert np.all((t.obs[:, 0] >= -0.6) & (t.obs[:, 0] <= -0.4) & (np.abs(t.obs[:, 1]) <= 0.01))
    with pytest.raises(ValueError, match=r"The 'low/high' parameter of collect_transitions must be finite arrays of shape \(2,\)"):
        collect_transitions(env, 10, states="uniform", low=[0.0, 0.0], high=[-1.0, 0.0])


@pytest.mark.parametrize("states", ["episodes", "uniform"])
def test_collect_is_seeded(states: str) -> None:
    env = gym.make("PoleSwingUp-v0")
    a = collect_transitions(env, 300, seed=5, states=states)
    b = collect_transitions(env, 300, seed=5, states=states)
    c = collect_transitions(env, 300, seed=6, states=states)
    assert a == b and a != c
    g1 = collect_transitions(env, 100, seed=np.random.default_rng(9), states=states)
    g2 = collect_transitions(env, 100, seed=np.random.default_rng(9), states=states)
    assert g1 == g2


def test_collect_with_a_policy_callable_or_predict() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    t = collect_transitions(env, 50, policy=lambda obs: 2, seed=0)
    assert np.all(t.actions == 2)

    class Agent:
        def predict(self, obs, deterministic=True):  # noqa: ANN001, ANN201
            return np.array(0 if obs[1] < 0 else 2), None

    t = collect_transitions(env, 50, policy=Agent(), seed=0)
    np.testing.assert_array_equal(t.actions, np.where(t.obs[:, 1] < 0, 0, 2))
    with pytest.raises(TypeError, match=r"The 'policy' parameter of collect_transitions must be None, a callable"):
        collect_transitions(env, 5, policy=3)


def test_collect_refuses_unsupported_spaces() -> None:
    with pytest.raises(TypeError, match=r"needs an env with a Box observation space and a Discrete action space\. Got observation_space=Box.* and action_space=Box"):
        collect_transitions(gym.make("Pendulum-v1"), 10)
    with pytest.raises(TypeError, match=r"Got observation_space=Discrete\(16\) and action_space=Discrete\(4\)"):
        collect_transitions(gym.make("FrozenLake-v1"), 10)


def test_collect_uniform_refuses_envs_that_ignore_the_state() -> None:
    with pytest.raises(TypeError, match=r"states='uniform' needs an env whose reset accepts options=\{'state': \.\.\.\}; CartPoleEnv ignored it"):
        collect_transitions(gym.make("CartPole-v1"), 10, seed=0, states="uniform", low=[1.0] * 4, high=[2.0] * 4)
    with pytest.raises(ValueError, match=r"The 'low/high' parameter of collect_transitions must be given when the env has no 'sampling_bounds'"):
        collect_transitions(gym.make("CartPole-v1"), 10, states="uniform")


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n": 0}, ValueError, r"The 'n' parameter of collect_transitions must be an int >= 1"),
        ({"n": 2.5}, TypeError, r"The 'n' parameter of collect_transitions must be an int >= 1"),
        ({"n": 5, "states": "grid"}, ValueError, r"The 'states' parameter of collect_transitions must be one of"),
        ({"n": 5, "seed": -1}, TypeError, r"The 'seed' parameter of collect_transitions must be None, a non-negative int"),
    ],
)
def test_collect_bad_arguments(kwargs: dict, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        collect_transitions(gym.make("PoleSwingUp-v0"), **kwargs)


@pytest.mark.parametrize(
    ("over", "error", "msg"),
    [
        ({"obs": [[0.0, np.nan], [0.0, 0.0]]}, ValueError,
         "The 'obs' parameter of Transitions must be finite (no NaN or inf). Got '1 non-finite values' instead."),
        ({"rewards": [0.0]}, ValueError,
         "The 'rewards' parameter of Transitions must be of shape (2,) like obs. Got 'shape (1,)' instead."),
        ({"next_obs": np.zeros((2, 3))}, ValueError,
         "The 'next_obs' parameter of Transitions must be of the same shape as obs (2, 2). Got 'shape (2, 3)' instead."),
        ({"obs": np.zeros((2, 2, 1)), "next_obs": np.zeros((2, 2, 1))}, ValueError,
         "The 'obs' parameter of Transitions must be of shape (n, d_s). Got 'shape (2, 2, 1)' instead."),
        ({"actions": [0, 2]}, ValueError,
         "The 'actions' parameter of Transitions must be action indices in [0, 2). Got 'values in [0, 2]' instead."),
        ({"actions": [0.5, 1.0]}, TypeError,
         "The 'actions' parameter of Transitions must be integer action indices. Got 'dtype float64' instead."),
        ({"terminated": [0, 2]}, ValueError,
         "The 'terminated' parameter of Transitions must be booleans. Got 'values [0 2]' instead."),
        ({"action_values": []}, ValueError,
         "The 'action_values' parameter of Transitions must be a non-empty 1-D array. Got 'shape (0,)' instead."),
        ({"obs": "abc"}, TypeError, "The 'obs' parameter of Transitions must be array-like. Got 'str' instead."),
        ({"env_id": 3}, TypeError,
         "The 'env_id' parameter of Transitions must be None or a Gymnasium id (str). Got 3 instead."),
    ],
)
def test_validation_messages_are_exact(over: dict, error: type[Exception], msg: str) -> None:
    import re

    with pytest.raises(error, match="^" + re.escape(msg) + "$"):
        Transitions(**_kwargs(**over))


# ------------------------------------------------------------------ helpers the other stages call
# (mutmut found them reached by no test of this file; sb3 and InterTaskMapping call them)
def test_concatenate_errors_are_exact() -> None:
    import re

    a = make(3, seed=1)
    cases = [
        ([], ValueError, "The 'parts' parameter of Transitions.concatenate must be a non-empty sequence. Got [] instead."),
        ([a, np.zeros(3)], TypeError,
         "The 'parts[1]' parameter of Transitions.concatenate must be a Transitions. Got 'ndarray' instead."),
        ([a, make(3, d=3)], ValueError,
         "The 'parts[1]' parameter of Transitions.concatenate must be from the same env as parts[0] (obs_dim=2, "
         "action_values=[-1.0, 0.0, 1.0]). Got 'obs_dim=3, action_values=[-1.0, 0.0, 1.0]' instead."),
    ]
    for parts, error, msg in cases:
        with pytest.raises(error, match="^" + re.escape(msg) + "$"):
            Transitions.concatenate(parts)


def test_concatenate_keeps_the_env_id_only_when_all_parts_agree() -> None:
    a, b = make(2, seed=1), make(3, seed=2)
    x = Transitions(**{k: getattr(a, k) for k in ("obs", "actions", "rewards", "next_obs", "terminated",
                                                  "truncated", "action_values")}, env_id="X-v0")
    y = Transitions(**{k: getattr(b, k) for k in ("obs", "actions", "rewards", "next_obs", "terminated",
                                                  "truncated", "action_values")}, env_id="X-v0")
    assert (x + y).env_id == "X-v0" and x[1:].env_id == "X-v0"
    assert (x + b).env_id is None and (a + b).env_id is None


def test_check_action_values_refuses_another_table_exactly() -> None:
    import re

    from gym_transfer.transitions import check_action_values

    t = make(4, n_actions=2)  # action values [-1, 1]
    check_action_values(t, [-1.0, 1.0], "transitions", "Owner", "the model's env")  # equal: accepted
    check_action_values(t, np.array([[-1], [1]]), "transitions", "Owner", "the model's env")  # any shape, as floats
    # same count, other values (CartPole's [0, 1] against PoleSwingUp's [-1, 1]): another task
    msg = ("The 'transitions' parameter of Owner must be from a task with the action values of the model's env "
           "([0.0, 1.0]). Got 'action_values=[-1.0, 1.0]' instead.")
    with pytest.raises(ValueError, match="^" + re.escape(msg) + "$"):
        check_action_values(t, [0, 1], "transitions", "Owner", "the model's env")
    with pytest.raises(ValueError, match=re.escape("action values of the fit's source ([-1.0, 0.0, 1.0])")):
        check_action_values(t, [-1, 0, 1], "source", "Owner", "the fit's source")


def test_warn_other_env_warns_only_for_two_known_different_ids_at_the_callers_line() -> None:
    import warnings

    from gym_transfer.transitions import warn_other_env

    a = make(3)
    t = Transitions(a.obs, a.actions, a.rewards, a.next_obs, a.terminated, a.truncated, a.action_values,
                    env_id="A-v0")
    with pytest.warns(UserWarning) as rec:
        warn_other_env(t, "B-v0", "the transitions", "Owner", "the model's env")
    assert [str(w.message) for w in rec] == [
        "Owner: the transitions come from 'A-v0', the model's env from 'B-v0'; "
        "fine if intended (same action values and widths), a mistake otherwise."
    ]
    assert rec[0].category is UserWarning and rec[0].filename == __file__  # the caller's line, not the package's
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_other_env(t, "A-v0", "p", "Owner", "w")  # the same id
        warn_other_env(t, None, "p", "Owner", "w")  # the other unknown
        warn_other_env(a, "B-v0", "p", "Owner", "w")  # this one unknown (env_id None)


def test_repr_counts_and_copies_rebuild_through_the_constructor() -> None:
    import copy

    a = make(3)
    t = Transitions(a.obs, [0, 1, 1], a.rewards, a.next_obs, [True, False, False], [False, True, True],
                    [-1.0, 1.0], env_id="X-v0")
    assert repr(t) == "Transitions(n=3, obs_dim=2, n_actions=2, terminated=1, truncated=2)"
    for c in (copy.copy(t), copy.deepcopy(t)):  # __reduce__, as pickle (joblib) uses it
        assert type(c) is Transitions and c is not t and c == t and c.env_id == "X-v0"
        assert not c.obs.flags.writeable and not c.truncated.flags.writeable  # validated and read-only again


# ------------------------------------------------------------------ session 5: from mutmut's survivors
# (each test below was run against the mutants it was written from, under MUTANT_UNDER_TEST)


def _exact(msg: str) -> str:
    import re

    return "^" + re.escape(msg) + "$"


class _GridObsEnv(gym.Env):
    """A Discrete-action env with a 2-D Box observation space (not supported)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2, 2))
    action_space = gym.spaces.Discrete(2)


def test_collect_refuses_a_box_of_more_than_one_dimension_exactly() -> None:
    with pytest.raises(TypeError, match=_exact(
            "collect_transitions needs a 1-D Box observation space. Got Box(-1.0, 1.0, (2, 2), float32) instead.")):
        collect_transitions(_GridObsEnv(), 3)
    with pytest.raises(TypeError) as info:
        collect_transitions(_GridObsEnv(), 3)
    assert type(info.value) is TypeError  # a plain TypeError: not one parameter's fault


def test_check_actions_returns_int64_vectors_for_every_accepted_dtype() -> None:
    from gym_transfer.transitions import check_actions

    for value in (np.array([2, 0, 1], dtype=np.uint8), np.array([2, 0, 1], dtype=np.int32), [2.0, 0.0, 1.0],
                  np.array([True, False, True])):
        out = check_actions(value, 3, "o")
        assert out.dtype == np.int64 and out.shape == (3,), value
        assert out.tolist() == np.asarray(value, dtype=np.int64).tolist()
    for scalar in (np.int16(2), 2, 2.0):
        out = check_actions(scalar, 3, "o")
        assert out.dtype == np.int64 and out.tolist() == [2]
    assert check_actions(np.empty(0, dtype=np.int64), 3, "o").shape == (0,)


@pytest.mark.parametrize(("value", "error", "got"), [
    (0.7, ValueError, "0.7"),
    (np.nan, ValueError, "nan"),
    ("1", TypeError, "'1'"),
    (3, ValueError, "3"),
    (-1.0, ValueError, "-1.0"),
    ([0, 1, 3], ValueError, "[0, 1, 3]"),
])
def test_check_actions_errors_are_exact(value, error, got) -> None:  # noqa: ANN001
    from gym_transfer.exceptions import ParameterTypeError, ParameterValueError
    from gym_transfer.transitions import check_actions

    msg = f"The 'act' parameter of Owner must be returning integer actions in [0, 3). Got {got} instead."
    with pytest.raises(error, match=_exact(msg)) as info:
        check_actions(value, 3, "Owner", "act")
    assert type(info.value) is (ParameterTypeError if error is TypeError else ParameterValueError)


def test_collect_policy_errors_are_exact() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    with pytest.raises(ValueError, match=_exact(
            "The 'policy' parameter of collect_transitions must be returning one action per observation. "
            "Got [0, 1] instead.")):
        collect_transitions(env, 3, policy=lambda obs: [0, 1], seed=0)
    with pytest.raises(ValueError, match=_exact(
            "The 'policy' parameter of collect_transitions must be returning integer actions in [0, 3). "
            "Got 0.5 instead.")):
        collect_transitions(env, 3, policy=lambda obs: 0.5, seed=0)
    with pytest.raises(TypeError, match=_exact(
            "The 'policy' parameter of collect_transitions must be None, a callable obs -> action or an object "
            "with predict(). Got 'int' instead.")):
        collect_transitions(env, 3, policy=3)
    with pytest.raises(TypeError, match=_exact(
            "collect_transitions needs an env with a Box observation space and a Discrete action space. "
            "Got observation_space=Discrete(16) and action_space=Discrete(4) instead.")):
        collect_transitions(gym.make("FrozenLake-v1"), 3)
    with pytest.raises(ValueError, match=_exact(
            "The 'states' parameter of collect_transitions must be one of 'episodes', 'uniform'. Got 'grid' instead.")):
        collect_transitions(env, 3, states="grid")


def test_collect_asks_predict_for_its_deterministic_action_and_gives_callables_the_observation() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")

    class Agent:  # an SB3-like agent whose predict samples unless asked to be deterministic
        def predict(self, obs, deterministic=False):  # noqa: ANN001, ANN201
            return (np.array(2 if obs[1] >= 0 else 0) if deterministic is True else np.array(1)), None

    t = collect_transitions(env, 60, policy=Agent(), seed=0)
    np.testing.assert_array_equal(t.actions, np.where(t.obs[:, 1] >= 0, 2, 0))
    t = collect_transitions(env, 60, policy=lambda obs: 0 if obs[1] < 0 else 2, seed=0)
    np.testing.assert_array_equal(t.actions, np.where(t.obs[:, 1] < 0, 0, 2))
    assert 0 < np.count_nonzero(t.actions == 2) < 60  # both branches taken


def test_an_int_seed_is_the_envs_own_first_reset_seed() -> None:
    # "The env's first reset takes an int seed": collect_transitions(seed=s) starts where
    # env.reset(seed=s) does; a Generator supplies an int of its own
    env = gym.make("gym_transfer/MountainCar-v0")
    for s in (0, 7, 123):
        first = env.reset(seed=s)[0]
        t = collect_transitions(env, 2, seed=s)
        np.testing.assert_array_equal(t.obs[0], first)


def test_no_progress_bar_unless_asked(capsys) -> None:  # noqa: ANN001
    env = gym.make("gym_transfer/MountainCar-v0")
    collect_transitions(env, 5, seed=0)
    assert capsys.readouterr().err == ""
    collect_transitions(env, 5, seed=0, progress=True)
    assert "collect episodes" in capsys.readouterr().err


class _StateEnv(gym.Env):
    """A minimal env without a spec whose reset takes ``options={"state": s}`` and starts at
    ``s * (1 + rel) + offset``; its steps add ``noise`` from the env's own seeded RNG."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (2,), dtype=np.float64)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, noise: float = 0.0, rel: float = 0.0, offset: float = 0.0) -> None:
        self.noise, self.rel, self.offset = noise, rel, offset
        self.s = np.zeros(2)

    def reset(self, *, seed=None, options=None):  # noqa: ANN001, ANN201
        super().reset(seed=seed)
        if options and "state" in options:
            self.s = np.asarray(options["state"], dtype=np.float64) * (1 + self.rel) + self.offset
        else:
            self.s = self.np_random.uniform(-1, 1, 2)
        return self.s.copy(), {}

    def step(self, action):  # noqa: ANN001, ANN201
        self.s = self.s + 0.1 * (action - 0.5) + self.noise * self.np_random.normal(size=2)
        return self.s.copy(), float(action), False, False, {}


class _NoOptionsEnv(_StateEnv):
    def reset(self, *, seed=None):  # noqa: ANN001, ANN201
        return super().reset(seed=seed)


def test_uniform_with_one_bound_given_takes_the_other_from_the_env() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    env_low, env_high = env.unwrapped.sampling_bounds
    t = collect_transitions(env, 300, seed=0, states="uniform", low=[0.0, 0.05])
    assert np.all(t.obs >= [0.0, 0.05]) and np.all(t.obs <= env_high) and t.obs[:, 0].max() > 0.45
    t = collect_transitions(env, 300, seed=0, states="uniform", high=[-1.0, -0.05])
    assert np.all(t.obs >= env_low) and np.all(t.obs <= [-1.0, -0.05]) and t.obs[:, 0].min() < -1.15


def test_uniform_bounds_of_the_wrong_shape_are_refused_exactly() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    msg = ("The 'low/high' parameter of collect_transitions must be finite arrays of shape (2,) with low <= high. "
           "Got (array([-0.6]), array([-0.4 ,  0.01])) instead.")
    with pytest.raises(ValueError, match=_exact(msg)):  # (1,) would broadcast: it must not
        collect_transitions(env, 3, states="uniform", low=[-0.6], high=[-0.4, 0.01])
    with pytest.raises(ValueError, match=r"must be finite arrays of shape \(2,\) with low <= high\. Got \(array\("):
        collect_transitions(env, 3, states="uniform", low=[-0.6, 0.0], high=[-0.4])


def test_a_box_flat_in_one_dimension_is_accepted() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    t = collect_transitions(env, 50, seed=0, states="uniform", low=[-0.6, 0.0], high=[-0.4, 0.0])
    assert np.all(t.obs[:, 1] == 0.0) and np.ptp(t.obs[:, 0]) > 0.1  # low <= high, not <


def test_uniform_collection_of_a_stochastic_env_is_seeded() -> None:
    # the env's own RNG (its step noise) is seeded by the first reset, in uniform mode too
    a, b, c = (collect_transitions(_StateEnv(noise=0.1), 20, seed=s, states="uniform", low=[-1, -1], high=[1, 1])
               for s in (3, 3, 4))
    assert a == b and a != c and a.env_id is None  # an env without a spec has no id
    steps = a.next_obs - a.obs - 0.1 * (a.actions[:, None] - 0.5)
    assert 0.05 < steps.std() < 0.2  # the noise is there


def test_uniform_with_a_reset_that_takes_no_options_is_refused_exactly() -> None:
    msg = ("states='uniform' needs an env whose reset accepts options={'state': ...}; _NoOptionsEnv does not.")
    with pytest.raises(TypeError, match=_exact(msg)):
        collect_transitions(_NoOptionsEnv(), 3, seed=0, states="uniform", low=[-1, -1], high=[1, 1])


def test_an_env_that_ignores_the_state_is_refused_at_the_first_draw_exactly() -> None:
    low, high = [1.0] * 4, [2.0] * 4
    asked = np.random.default_rng(0).uniform(low, high)  # the first state drawn for seed=0
    ref = gym.make("CartPole-v1")
    ref.reset(seed=0)
    started = ref.reset(options={"state": asked})[0]  # CartPole's own start instead
    msg = (f"states='uniform' needs an env whose reset accepts options={{'state': ...}}; CartPoleEnv ignored it "
           f"(asked for {asked.tolist()}, started at {np.asarray(started).tolist()}).")
    with pytest.raises(TypeError, match=_exact(msg)):
        collect_transitions(gym.make("CartPole-v1"), 10, seed=0, states="uniform", low=low, high=high)


@pytest.mark.parametrize(("rel", "offset", "taken"), [
    (0.0, 5e-7, True),  # within atol=1e-6 of a state near 0
    (3e-6, 0.0, False),  # beyond rtol=1e-6 (float32 rounding is 6e-8)
    (0.0, 0.5, False),  # another start altogether
])
def test_the_state_check_tolerance(rel: float, offset: float, taken: bool) -> None:
    env = _StateEnv(rel=rel, offset=offset)
    kwargs = {"seed": 0, "states": "uniform", "low": [0.5, -1e-3], "high": [1.0, 1e-3]}
    if taken:
        t = collect_transitions(env, 5, **kwargs)
        assert len(t) == 5
    else:
        with pytest.raises(TypeError, match=r"_StateEnv ignored it \(asked for"):
            collect_transitions(env, 5, **kwargs)


def test_uniform_gives_the_policy_the_drawn_state() -> None:
    env = gym.make("gym_transfer/MountainCar-v0")
    t = collect_transitions(env, 80, seed=0, states="uniform", policy=lambda obs: 0 if obs[1] < 0 else 2)
    np.testing.assert_array_equal(t.actions, np.where(t.obs[:, 1] < 0, 0, 2))
    assert 0 < np.count_nonzero(t.actions == 2) < 80


@pytest.mark.parametrize("states", ["episodes", "uniform"])
@pytest.mark.parametrize("progress", [False, True])
def test_the_progress_bar_counts_each_transition_once(monkeypatch, states: str, progress: bool) -> None:  # noqa: ANN001
    import gym_transfer.transitions as module

    bars = []

    class Bar:
        def __init__(self, **kwargs) -> None:  # noqa: ANN003
            self.kwargs, self.updates, self.closed = kwargs, [], False
            bars.append(self)

        def update(self, k) -> None:  # noqa: ANN001
            self.updates.append(k)

        def close(self) -> None:
            self.closed = True

    monkeypatch.setattr(module, "tqdm", Bar)
    collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 7, seed=0, states=states, progress=progress)
    (bar,) = bars
    assert bar.kwargs == {"total": 7, "desc": f"collect {states}", "disable": not progress, "leave": False}
    assert bar.updates == [1] * 7 and bar.closed


def test_generator_seeds_give_the_env_seeds_from_a_wide_range() -> None:
    # a Generator seed supplies the env's first reset seed: 40 generators, 40 different starts
    env = gym.make("gym_transfer/MountainCar-v0")
    starts = {collect_transitions(env, 1, seed=np.random.default_rng(k)).obs[0, 0] for k in range(40)}
    assert len(starts) == 40


def test_boolean_actions_are_refused_exactly() -> None:
    with pytest.raises(TypeError, match=_exact(
            "The 'actions' parameter of Transitions must be integer action indices. Got 'dtype bool' instead.")):
        Transitions(**_kwargs(actions=[True, False]))


def test_every_input_array_is_copied_and_the_callers_stay_writable() -> None:
    given = {"obs": np.zeros((2, 2)), "actions": np.array([0, 1], dtype=np.int64), "rewards": np.zeros(2),
             "next_obs": np.zeros((2, 2)), "terminated": np.array([False, True]),
             "truncated": np.array([False, False]), "action_values": np.array([-1.0, 1.0])}
    t = Transitions(**given)
    for name, arr in given.items():
        assert arr.flags.writeable, name  # the read-only flag is set on the copy only
        assert not np.shares_memory(getattr(t, name), arr), name


def test_integral_float_actions_and_0_1_flags_are_converted() -> None:
    for actions in ([0.0, 1.0], np.array([0.0, 1.0], dtype=np.float32), np.array([0, 1], dtype=np.int32)):
        t = Transitions(**_kwargs(actions=actions))
        assert t.actions.dtype == np.int64 and t.actions.tolist() == [0, 1], actions
    t = Transitions(**_kwargs(terminated=[0, 1], truncated=np.array([1, 0], dtype=np.uint8)))
    assert t.terminated.dtype == t.truncated.dtype == np.bool_
    assert t.terminated.tolist() == [False, True] and t.truncated.tolist() == [True, False]
    with pytest.raises(ValueError, match=_exact(
            "The 'truncated' parameter of Transitions must be booleans. Got 'values [0 1 2 3 4]' instead.")):
        Transitions(**_kwargs(truncated=[6, 5, 4, 3, 2, 1, 0]))  # the first five distinct values


def test_scalar_states_become_one_column() -> None:
    # a batch of scalar states, (n,), is read as (n, 1), for obs and next_obs alike
    t = Transitions(obs=[0.5, -1.0, 2.0], actions=[0, 1, 0], rewards=[0.0, 1.0, 2.0], next_obs=[1.5, 0.0, 3.0],
                    terminated=[False, False, True], truncated=[False, True, False], action_values=[-1.0, 1.0])
    assert t.obs.shape == t.next_obs.shape == (3, 1) and t.obs_dim == 1 and t.triplet_dim == 3
    assert t.obs[:, 0].tolist() == [0.5, -1.0, 2.0] and t.next_obs[:, 0].tolist() == [1.5, 0.0, 3.0]
    assert not t.obs.flags.writeable and not t.next_obs.flags.writeable
    with pytest.raises(ValueError, match=_exact(
            "The 'next_obs' parameter of Transitions must be of the same shape as obs (3, 1). "
            "Got 'shape (3, 2)' instead.")):
        Transitions(obs=[0.5, -1.0, 2.0], actions=[0, 1, 0], rewards=[0.0] * 3, next_obs=np.zeros((3, 2)),
                    terminated=[False] * 3, truncated=[False] * 3, action_values=[-1.0, 1.0])
