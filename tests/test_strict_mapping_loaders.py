"""HandCodedMapping.load is as strict as InterTaskMapping.load (format, version, metadata,
dtypes, shapes, whole pools), and GromovWassersteinMapping saves under its own format
while still reading the files it wrote under InterTaskMapping's."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from test_strict_loaders import VERSIONS, _del, _refused, _set, _tamper

import gym_transfer  # noqa: F401  (registers the envs)
from gym_transfer.mapping import HandCodedMapping, InterTaskMapping
from gym_transfer.mapping.gromov_wasserstein import GromovWassersteinMapping
from gym_transfer.transitions import collect_transitions


@pytest.fixture(scope="module")
def hand_coded_file(tmp_path_factory):
    env = gym.make("CartPole-v1")
    src, tgt = collect_transitions(env, 30, seed=0), collect_transitions(env, 20, seed=1)
    chi = HandCodedMapping(-np.eye(4), [1, 0], source=src, target=tgt, state_offset=np.arange(4.0),
                           name="mirror").fit(src, tgt)
    return chi, chi.save(tmp_path_factory.mktemp("hc") / "mirror.npz")


def test_untampered_hand_coded_mapping_round_trips(hand_coded_file):
    chi, path = hand_coded_file
    loaded = HandCodedMapping.load(path)
    x = chi.source_.triplets()[:7]
    np.testing.assert_array_equal(loaded.predict(x), chi.predict(x))
    np.testing.assert_array_equal(loaded.state_offset_, chi.state_offset_)
    assert loaded.name == "mirror" and loaded.action_map_.tolist() == [1, 0]
    assert len(loaded.source_) == 30 and len(loaded.target_) == 20


@pytest.mark.parametrize(("label", "change"), VERSIONS, ids=[v[0] for v in VERSIONS])
def test_hand_coded_bad_versions_are_refused(hand_coded_file, tmp_path, label, change):
    _, path = hand_coded_file
    _refused(HandCodedMapping.load, _tamper(path, tmp_path / "v.npz", meta=change))


HAND_CODED_CASES = {
    "another format": dict(meta=_set("format", "gym_transfer.InterTaskMapping")),
    "name removed": dict(meta=_del("name")),
    "class removed": dict(meta=_del("class")),
    "class not a str": dict(meta=_set("class", 3)),
    "name not a str": dict(meta=_set("name", 3)),
    "float action map": dict(arrays={"action_map": lambda a: a.astype(np.float64)}),
    "action map of the wrong length": dict(arrays={"action_map": lambda a: a[:-1]}),
    "action map out of range": dict(arrays={"action_map": lambda a: a + 5}),
    "bool state matrix": dict(arrays={"state_matrix": lambda a: a != 0}),
    "complex state matrix": dict(arrays={"state_matrix": lambda a: a.astype(np.complex128)}),
    "NaN state matrix": dict(arrays={"state_matrix": lambda a: a * np.nan}),
    "offset of the wrong width": dict(arrays={"state_offset": lambda a: a[:-1]}),
    "0-d offset": dict(arrays={"state_offset": lambda a: np.array(1.0)}),
    "2-D action values": dict(arrays={"source_action_values": lambda a: a[:, None]}),
    "inf action values": dict(arrays={"target_action_values": lambda a: a + np.inf}),
    "state matrix removed": dict(drop=("state_matrix",)),
    "part of a pool removed": dict(drop=("source.obs",)),
    "pool of the wrong width": dict(arrays={"target.obs": lambda a: a[:, :-1], "target.next_obs": lambda a: a[:, :-1]}),
    "pool with NaN rewards": dict(arrays={"source.rewards": lambda a: a * np.nan}),
}


@pytest.mark.parametrize("case", list(HAND_CODED_CASES))
def test_tampered_hand_coded_mapping_is_refused_with_its_path(hand_coded_file, tmp_path, case):
    _, path = hand_coded_file
    _refused(HandCodedMapping.load, _tamper(path, tmp_path / "bad.npz", **HAND_CODED_CASES[case]))


def test_a_pool_left_out_whole_still_loads(hand_coded_file, tmp_path):
    # save() writes a pool only when fit kept one: a file without it is valid
    chi, path = hand_coded_file
    keys = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated", "action_values")
    loaded = HandCodedMapping.load(_tamper(path, tmp_path / "nopool.npz", drop=[f"source.{k}" for k in keys]))
    assert loaded.source_ is None and len(loaded.target_) == 20


@pytest.fixture(scope="module")
def gw_file(tmp_path_factory):
    src = collect_transitions(gym.make("gym_transfer/MountainCar-v0"), 80, seed=0, states="uniform")
    tgt = collect_transitions(gym.make("PoleSwingUp-v0"), 60, seed=1, states="uniform")
    chi = GromovWassersteinMapping(n_subsample=30, gw_max_iter=5, sinkhorn_iter=10, n_pseudo_inputs=8,
                                   gp_max_iter=3, random_state=0, verbose=0)
    with pytest.warns(Warning):  # tiny budgets: convergence notes
        chi.fit(src, tgt)
    return chi, chi.save(tmp_path_factory.mktemp("gw") / "gw.npz")


def test_gw_saves_under_its_own_format_and_reads_its_old_files(gw_file, tmp_path):
    chi, path = gw_file
    with np.load(path, allow_pickle=False) as d:
        assert '"format": "gym_transfer.GromovWassersteinMapping"' in str(d["__meta__"])
    x = chi.source_.triplets()[:7]
    np.testing.assert_array_equal(GromovWassersteinMapping.load(path).predict(x), chi.predict(x))
    # a file written before it had its own format string
    old = _tamper(path, tmp_path / "old.npz", meta=_set("format", "gym_transfer.InterTaskMapping"))
    loaded = GromovWassersteinMapping.load(old)
    assert isinstance(loaded, GromovWassersteinMapping) and loaded.n_subsample == 30
    np.testing.assert_array_equal(loaded.predict(x), chi.predict(x))
    # the paper's loader names the format instead of failing on GW's parameters
    with pytest.raises(ValueError, match="its format is 'gym_transfer.GromovWassersteinMapping', "
                                         "not 'gym_transfer.InterTaskMapping'"):
        InterTaskMapping.load(path)
    _refused(GromovWassersteinMapping.load, _tamper(path, tmp_path / "f.npz", meta=_set("format", "gym_transfer.LSPI")))
