"""Silent mistakes that now warn, and where the warnings point."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN

import gym_transfer  # noqa: F401
from gym_transfer import TrLSPI, collect_transitions
from gym_transfer.mapping import HandCodedMapping
from gym_transfer.sb3 import TransferPrefillCallback, prefill_replay_buffer


def _dqn(env, learning_starts):
    return DQN("MlpPolicy", env, learning_starts=learning_starts, buffer_size=1_000,
               policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")


def test_learning_starts_beyond_the_prefill_warns_at_the_callers_line():
    env = gym.make("CartPole-v1")
    t = collect_transitions(env, 200, seed=0)
    with pytest.warns(UserWarning, match=r"learning_starts=5000 exceeds the 200 prefilled samples") as rec:
        prefill_replay_buffer(_dqn(env, 5000), t)
    assert rec[0].filename == __file__  # the user's line, not the package's
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        prefill_replay_buffer(_dqn(env, 0), t)
        prefill_replay_buffer(_dqn(env, 150), t)  # SB3's default order of size: starts within the prefill


def test_learning_starts_warning_through_the_callback():
    env = gym.make("CartPole-v1")
    model = _dqn(env, 10_000)
    with pytest.warns(UserWarning, match="SB3 counts learning_starts in environment steps"):
        model.learn(5, callback=TransferPrefillCallback(collect_transitions(env, 100, seed=0)))


def _mirror_psu() -> tuple[gym.Env, HandCodedMapping]:
    env = gym.make("PoleSwingUp-v0")
    chi = HandCodedMapping(-np.eye(4), [1, 0], source=env, target=env)
    chi.fit(collect_transitions(env, 300, seed=0, states="uniform"),
            collect_transitions(env, 300, seed=1, states="uniform"))
    return env, chi


@pytest.mark.filterwarnings("ignore:LSPI did not converge")
def test_n_transfer_beyond_the_source_samples_warns():
    env, chi = _mirror_psu()
    source = collect_transitions(env, 300, seed=2, states="uniform")
    agent = TrLSPI(env, chi, source_samples=source, n_transfer=1000, random_state=0, max_iter=3)
    with pytest.warns(UserWarning, match=r"n_transfer=1000 needs 1000 source samples but only 300 .* learns from 300") as rec:
        agent.learn()
    assert rec[0].filename == __file__
    assert len(agent.transferred_) == 300  # what the warning says is what happened
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", message="LSPI")  # max_iter=3 may stop early
        TrLSPI(env, chi, source_samples=source, n_transfer=300, random_state=0, max_iter=3).learn()


def test_convergence_warnings_point_at_the_callers_line():
    from sklearn.exceptions import ConvergenceWarning

    from gym_transfer import LSPI, InterTaskMapping

    env = gym.make("PoleSwingUp-v0")
    samples = collect_transitions(env, 300, seed=0, states="uniform")
    with pytest.warns(ConvergenceWarning, match="LSPI did not converge in max_iter=1") as rec:
        LSPI(env, max_iter=1, random_state=0).fit(samples)
    assert rec[0].filename == __file__  # not contextlib.py of the thread-pinning decorator
    chi = InterTaskMapping(n_atoms=4, n_pseudo_inputs=5, gp_max_iter=2, sc_max_iter=2, random_state=0, verbose=0)
    with pytest.warns(ConvergenceWarning, match="InterTaskMapping.fit") as rec:
        chi.fit(collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 100, seed=0), samples)
    assert {w.filename for w in rec if "InterTaskMapping.fit" in str(w.message)} == {__file__}


@pytest.mark.filterwarnings("ignore:LSPI did not converge")
def test_mapping_used_on_another_env_than_it_was_fit_on_warns():
    _, chi = _mirror_psu()  # fit on PoleSwingUp-v0 samples
    full = gym.make("gym_transfer/PoleSwingUpFull-v0")  # same widths and actions, another task
    source = collect_transitions(gym.make("PoleSwingUp-v0"), 200, seed=2, states="uniform")
    with pytest.warns(UserWarning, match=r"fit on target samples of 'PoleSwingUp-v0', but this agent's env is "
                                         r"'gym_transfer/PoleSwingUpFull-v0'") as rec:
        TrLSPI(full, chi, source_samples=source, n_transfer=200, random_state=0, max_iter=2).learn()
    assert rec[0].filename == __file__
    with warnings.catch_warnings():  # the namespaced id of the same task is not another task
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", message="LSPI")
        TrLSPI(gym.make("gym_transfer/PoleSwingUp-v0"), chi, source_samples=source, n_transfer=200,
               random_state=0, max_iter=2).learn()


def test_lspi_logs_each_iteration_through_logging_and_an_sb3_logger(caplog, tmp_path):
    import logging

    from stable_baselines3.common.logger import KVWriter, Logger

    from gym_transfer import LSPI

    class Capture(KVWriter):
        def __init__(self):
            self.rows = []

        def write(self, key_values, key_excluded, step=0):
            self.rows.append((step, dict(key_values)))

        def close(self):
            pass

    env = gym.make("PoleSwingUp-v0")
    samples = collect_transitions(env, 2000, seed=0, states="uniform")
    capture = Capture()
    with caplog.at_level(logging.DEBUG, logger="gym_transfer.agents.lspi"):
        agent = LSPI(env, random_state=0).set_logger(Logger(None, [capture])).fit(samples)
    iters = [r.getMessage() for r in caplog.records if r.levelno == logging.DEBUG]
    assert len(iters) == agent.n_iter_ and iters[0].startswith("LSPI iteration 1: ‖Δw‖ = ")
    assert any("LSPI converged after" in r.getMessage() or "stopped at max_iter" in r.getMessage()
               for r in caplog.records if r.levelno == logging.INFO)
    assert [step for step, _ in capture.rows] == list(range(1, agent.n_iter_ + 1))
    np.testing.assert_allclose([kv["lspi/delta_w"] for _, kv in capture.rows], agent.delta_history_)


def test_sparse_gp_convergence_warning_points_at_the_callers_line():
    from gym_transfer.exceptions import ConvergenceWarning
    from gym_transfer.mapping.spgp import SparseGP

    X = np.linspace(0, 1, 30)[:, None]
    with pytest.warns(ConvergenceWarning, match=r"SparseGP stopped after max_iter=1 L-BFGS iterations") as rec:
        SparseGP(n_pseudo_inputs=5, max_iter=1, random_state=0).fit(X, np.sin(6 * X[:, 0]))
    assert [w.filename for w in rec] == [__file__]  # not contextlib's, nor the package's


def test_transitions_from_another_env_warn_at_the_callers_line():
    # warn_other_env used a fixed stacklevel=3, which named sb3.py (the package's own
    # caller two frames up), not this line
    env = gym.make("PoleSwingUp-v0")
    t = collect_transitions(env, 50, seed=0)
    other = type(t)(t.obs, t.actions, t.rewards, t.next_obs, t.terminated, t.truncated, t.action_values,
                    env_id="Other-v0")
    with pytest.warns(UserWarning, match=r"the transitions come from 'Other-v0', the model's env from 'PoleSwingUp-v0'") as rec:
        prefill_replay_buffer(_dqn(env, 0), other)
    assert [w.filename for w in rec] == [__file__]
