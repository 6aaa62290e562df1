"""One benchmark run: ``(pair, regime, learner, arm, n, seed)`` → one CSV row.

Data flow of a run: the pair's π*_s (learned once per pair) → the seed's source pool
(greedy π*_s episodes, whose first n samples the transfer arms map) → the seed's χ
(fitted on target samples of the regime; built once per seed and saved) → the arm's
training :class:`~gym_transfer.Transitions` → LSPI / FQI → evaluation on the target task,
from start states shared by every arm at the same ``(pair, seed, n)``.

Seeds come from :func:`gym_transfer.experiments.seeding.derive_seed` and depend only on
the run's identity, never on the worker or the order of runs.
"""

from __future__ import annotations

import functools
import json
import math
import os
import time
import warnings
import zlib
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gym_transfer
from gym_transfer._io import atomic_write
from gym_transfer._threads import deterministic_threads
from gym_transfer.benchmark.config import LEARNED_MAPPINGS, LEARNERS, BenchmarkConfig, RunSpec
from gym_transfer.benchmark.pairs import BenchmarkPair, get_pair, reference_mapping
from gym_transfer.experiments.runs import run_error
from gym_transfer.experiments.seeding import derive_seed
from gym_transfer.mapping.fit import code_revision
from gym_transfer.transitions import Transitions, collect_transitions

__all__ = ["COLUMN_DOCS", "KEY", "execute_run", "build_mapping", "source_policy", "mapping_path"]

#: The settings χ depends on (its samples and its seed).
_CHI_KEY = ("n_source", "n_target", "base_seed")
# First spawn-key element of each stage's seed (0-2 are the reproduction sweep's).
_POLICY, _POOL, _CHI_SRC, _CHI_TGT, _CHI_FIT, _RUN, _EVAL = 10, 11, 12, 13, 14, 15, 16

COLUMN_DOCS: dict[str, tuple[type, str]] = {
    "pair": (str, "pair id (gym_transfer.benchmark.pairs)"),
    "regime": (str, "'generative' (target resettable to any state) or 'episodic' (reset()/step() only)"),
    "learner": (str, "learner family: 'lspi' (LSPI / TrLSPI), 'fqi' (FQI / TrFQI) or 'dqn' (SB3 DQN, n env steps)"),
    "arm": (str, "how the training samples were obtained: a baseline, or '<transfer>:<mapping>'"),
    "n_samples": (int, "raw sample count n given to the learner"),
    "seed": (int, "seed index (pairs runs across arms)"),
    "kind": (str, "'baseline' or 'transfer'"),
    "algorithm": (str, "the learner that ran: LSPI, TrLSPI, FQI, TrFQI, DQN or DQN-prefill"),
    "charged_samples": (int, "target samples spent in all: n plus those that fit χ / form its pool"),
    "score": (float, "mean over evaluation episodes of control steps (or steps to the goal), capped"),
    "score_median": (float, "median of the same"),
    "capped_frac": (float, "fraction of evaluation episodes that reached the cap"),
    "mean_return": (float, "mean undiscounted return of the evaluation episodes"),
    "eval_cap": (int, "evaluation episode cap"),
    "n_train": (int, "training transitions the learner saw"),
    "n_distinct": (int, "distinct (s, a, s') training triplets"),
    "action_share_min": (float, "share of the least used action in the training set"),
    "n_iter": (int, "learner iterations"),
    "learn_time_s": (float, "wall time of the learner fit"),
    "sample_time_s": (float, "wall time of producing the training samples"),
    "chi_fit_time_s": (float, "wall time of fitting χ for this seed (NaN when none)"),
    "run_time_s": (float, "wall time of the whole run"),
    "cpu_time_s": (float, "CPU time of the whole run in its process (time.process_time; one BLAS thread), "
                   "NaN in rows written before the column existed"),
    "error": (str, "empty, or the exception of a failed run (retried on resume)"),
    "version": (str, "gym_transfer version that produced the row"),
}
KEY: tuple[str, ...] = ("pair", "regime", "learner", "arm", "n_samples", "seed")


def _crc(*names: str) -> int:
    return zlib.crc32("|".join(names).encode("utf-8"))


# --------------------------------------------------------------------------- π*_s
def _learn_source_policy(pair: BenchmarkPair, env: gym.Env, seed: int) -> Any:
    from gym_transfer.agents import FQI, LSPI, SarsaLambda

    kw = {k: v for k, v in pair.source_policy_kwargs.items() if k != "candidates"}
    if pair.source_policy == "sarsa":
        episodes = int(kw.pop("episodes"))
        return SarsaLambda(env, random_state=seed, **kw).learn(total_episodes=episodes)
    n, states = int(kw.pop("n_samples")), kw.pop("states")
    samples = collect_transitions(env, n, seed=seed, states=states)
    learner = LSPI if pair.source_policy == "lspi" else FQI
    return learner(env, random_state=seed + 1, **kw).fit(samples)


@functools.lru_cache(maxsize=8)
def source_policy(pair_id: str, base_seed: int) -> Any:
    """The pair's π*_s, learned on the source task (once per process; deterministic in
    ``(pair_id, base_seed)``, so every worker learns the same policy).

    π*_s must be near-optimal (the paper's premise), but a batch learner's outcome is
    bimodal across seeds: ``source_policy_kwargs["candidates"]`` policies are learned
    with different seeds and the one with the best mean episode length on the source
    task (longest for balancing, shortest for goal tasks; 5 episodes) is kept.
    """
    from gym_transfer.agents import evaluate

    pair = get_pair(pair_id)
    env = gym.make(pair.source_env_id)
    best, best_val = None, -math.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence of π*_s is judged by its own evaluation
        for k in range(int(pair.source_policy_kwargs.get("candidates", 1))):
            seed = derive_seed(base_seed, _POLICY, _crc(pair_id), k)
            policy = _learn_source_policy(pair, env, seed)
            if int(pair.source_policy_kwargs.get("candidates", 1)) == 1:
                return policy
            length = evaluate(policy, env, n_episodes=5, seed=seed).mean_length
            val = -length if pair.source_goal_task else length
            if val > best_val:
                best, best_val = policy, val
    return best


@functools.lru_cache(maxsize=64)
def source_pool(pair_id: str, base_seed: int, seed: int, n: int) -> Transitions:
    """``n`` greedy π*_s transitions of the seed (episodes from the start distribution)."""
    pair = get_pair(pair_id)
    return collect_transitions(
        gym.make(pair.source_env_id), n, policy=source_policy(pair_id, base_seed),
        seed=derive_seed(base_seed, _POOL, _crc(pair_id), seed),
    )


# --------------------------------------------------------------------------- χ
def _target_scheme(regime: str) -> str:
    return "uniform" if regime == "generative" else "episodes"


def _chi_source(config: BenchmarkConfig, pair: BenchmarkPair, regime: str, seed: int) -> Transitions:
    """χ's random source samples: uniform states where the source env allows it."""
    src_env = gym.make(pair.source_env_id)
    src_scheme = "uniform" if getattr(src_env.unwrapped, "sampling_bounds", None) is not None else "episodes"
    return collect_transitions(
        src_env, config.n_source, seed=derive_seed(config.base_seed, _CHI_SRC, _crc(pair.id, regime), seed),
        states=src_scheme,  # type: ignore[arg-type]
    )


@functools.lru_cache(maxsize=64)
def _chi_target_cached(pair_id: str, regime: str, n_target: int, base_seed: int, seed: int) -> Transitions:
    return collect_transitions(
        gym.make(get_pair(pair_id).target_env_id), n_target,
        seed=derive_seed(base_seed, _CHI_TGT, _crc(pair_id, regime), seed),
        states=_target_scheme(regime),  # type: ignore[arg-type]
    )


def _chi_target(config: BenchmarkConfig, pair: BenchmarkPair, regime: str, seed: int) -> Transitions:
    """χ's random target samples of the regime (uniform states / random-policy episodes);
    the pool of "nearest". Cached in the process: the reference mapping of every run of a
    seed gets the same pool, which costs nothing to fit."""
    return _chi_target_cached(pair.id, regime, config.n_target, config.base_seed, seed)


@functools.lru_cache(maxsize=16)
def _load_chi(path: str, mtime_ns: int, mapping: str) -> Any:
    from gym_transfer.mapping.fit import mapping_class

    # the learner's own loader (a DynamicsConsistentMapping loads as its affine HandCodedMapping)
    cls: Any = mapping_class(LEARNED_MAPPINGS[mapping])
    return cls.load(path)


def mapping_path(out_dir: str | os.PathLike[str], pair_id: str, regime: str, mapping: str, seed: int) -> Path:
    return Path(out_dir) / "artefacts" / pair_id / regime / f"{mapping}_seed{seed:04d}.npz"


def build_mapping(
    config: BenchmarkConfig, out_dir: str | os.PathLike[str], pair_id: str, regime: str, mapping: str, seed: int
) -> tuple[Any, float]:
    """The seed's fitted χ and its fit time; a learned χ (:data:`LEARNED_MAPPINGS`) is
    saved under ``out_dir`` and loaded again by later runs (the reference mapping is
    rebuilt: it costs nothing).

    χ's source samples are random source samples, its target samples random target
    samples of the regime (uniform states / random-policy episodes); they are the pool of
    "nearest".
    """
    from gym_transfer.mapping import InterTaskMapping, fit_mapping

    pair = get_pair(pair_id)
    if mapping == "reference":
        # only the pool: the hand-coded map learns nothing from the source samples
        return reference_mapping(pair).fit(None, _chi_target(config, pair, regime, seed)), math.nan
    if mapping not in LEARNED_MAPPINGS:
        raise ValueError(f"unknown mapping kind {mapping!r}")
    path = mapping_path(out_dir, pair_id, regime, mapping, seed)
    meta_path = path.with_suffix(".json")
    if path.exists() and meta_path.exists():
        meta = json.loads(meta_path.read_text())
        key = meta.get("key")
        # χ depends on these settings only (a learner's options leave it unchanged), and on
        # the code that fitted it
        if (isinstance(key, dict) and all(key.get(k) == config.result_key()[k] for k in _CHI_KEY)
                and meta.get("code") == code_revision()):
            # loaded once per process and seed (transfer does not change a fitted χ)
            chi = _load_chi(str(path), path.stat().st_mtime_ns, mapping)
            if mapping != "paper":  # a HandCodedMapping saves its map, not its pools
                chi.fit(None, _chi_target(config, pair, regime, seed))
            return chi, float(meta["fit_time_s"])
    src, tgt = _chi_source(config, pair, regime, seed), _chi_target(config, pair, regime, seed)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if mapping == "paper":  # the seed of the suite's first runs, kept so that their χ stay valid
            chi = InterTaskMapping(random_state=derive_seed(config.base_seed, _CHI_FIT, _crc(pair_id, regime), seed),
                                   verbose=0).fit(src, tgt)
        else:
            chi = fit_mapping(src, tgt, method=LEARNED_MAPPINGS[mapping],
                              random_state=derive_seed(config.base_seed, _CHI_FIT, _crc(pair_id, regime, mapping), seed))
    fit_time = time.perf_counter() - t0
    path.parent.mkdir(parents=True, exist_ok=True)
    chi.save(path)
    with atomic_write(meta_path, "w") as fh:
        fh.write(json.dumps({"key": config.result_key(), "fit_time_s": fit_time, "code": code_revision()}))
    return chi, fit_time


# --------------------------------------------------------------------------- learners
def _make_learner(config: BenchmarkConfig, pair: BenchmarkPair, learner: str, env: gym.Env, seed: int) -> Any:
    from gym_transfer.agents import FQI, LSPI, RBFBasis

    if learner == "fqi":
        return FQI(env, random_state=seed, **config.fqi_kwargs)
    basis = None
    if pair.basis_bounds is not None:
        basis = RBFBasis(low=np.array(pair.basis_bounds[0]), high=np.array(pair.basis_bounds[1]), n_centers=3)
    return LSPI(env, basis=basis, random_state=seed)


class _GuidedPolicy:
    """χ-guided behaviour: target state → χ⁻¹ → π*_s's action → χ's action map, with
    ε-exploration (a seeded Generator of its own)."""

    def __init__(self, mapping: Any, policy: Any, n_actions: int, epsilon: float, seed: int) -> None:
        self.mapping, self.policy, self.n_actions, self.epsilon = mapping, policy, n_actions, epsilon
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> int:
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.n_actions))
        s_src = self.mapping.inverse_states(np.asarray(obs, dtype=np.float64)[None])
        a_src = np.asarray(self.policy.predict(s_src[0], deterministic=True)[0]).reshape(1).astype(np.int64)
        return int(self.mapping.map_actions(a_src)[0])


class _EpsGreedy:
    def __init__(self, agent: Any, n_actions: int, epsilon: float, seed: int) -> None:
        self.agent, self.n_actions, self.epsilon = agent, n_actions, epsilon
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> int:
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.n_actions))
        return int(np.asarray(self.agent.predict(obs)[0]).item())


def _train(config: BenchmarkConfig, out_dir: str, spec: RunSpec, row: dict[str, Any]) -> Any:
    """Produce the arm's training samples, fit the learner; fill the row; return the agent."""
    from gym_transfer.agents import TrFQI, TrLSPI

    pair_id, regime, learner, arm, n, seed = spec
    if learner == "dqn":  # online: its own module
        from gym_transfer.benchmark.dqn import train_dqn

        return train_dqn(config, out_dir, spec, row)
    pair = get_pair(pair_id)
    env = gym.make(pair.target_env_id)
    n_actions = int(env.action_space.n)  # type: ignore[attr-defined]
    run_seed = derive_seed(config.base_seed, _RUN, _crc(pair_id, regime, learner, arm), seed, n)
    rng = np.random.default_rng(run_seed)
    base_name, tr_name = LEARNERS[learner]
    t0 = time.perf_counter()
    if ":" not in arm:  # a baseline
        row.update(kind="baseline", algorithm=base_name, charged_samples=n)
        scheme = "uniform" if arm == "uniform" else "episodes"
        if arm == "eps-greedy":
            # Half random episodes, then ε-greedy episodes of the policy learned on them.
            first = collect_transitions(env, n // 2, seed=int(rng.integers(2**31 - 1)))
            warm = _make_learner(config, pair, learner, env, int(rng.integers(2**31 - 1))).fit(first)
            behaviour = _EpsGreedy(warm, n_actions, config.epsilon, int(rng.integers(2**31 - 1)))
            rest = collect_transitions(env, n - n // 2, policy=behaviour, seed=int(rng.integers(2**31 - 1)))
            train = Transitions.concatenate([first, rest])
        else:
            train = collect_transitions(env, n, seed=int(rng.integers(2**31 - 1)), states=scheme)  # type: ignore[arg-type]
        sample_time = time.perf_counter() - t0
        agent = _make_learner(config, pair, learner, env, int(rng.integers(2**31 - 1)))
        t1 = time.perf_counter()
        agent.fit(train)
        row.update(learn_time_s=time.perf_counter() - t1, sample_time_s=sample_time)
        row["n_iter"] = int(agent.n_iter_)
        return agent, train
    how, mapping_kind = arm.split(":")
    chi, fit_time = build_mapping(config, out_dir, pair_id, regime, mapping_kind, seed)
    # a learned χ is charged its target samples in every arm; the hand-coded one only
    # where "nearest" draws from its pool
    n_chi_target = len(chi.target_) if mapping_kind in LEARNED_MAPPINGS or how == "nearest" else 0
    row.update(kind="transfer", chi_fit_time_s=fit_time)
    if how == "guided":
        policy = _GuidedPolicy(chi, source_policy(pair_id, config.base_seed), n_actions, config.epsilon,
                               int(rng.integers(2**31 - 1)))
        train = collect_transitions(env, n, policy=policy, seed=int(rng.integers(2**31 - 1)))
        sample_time = time.perf_counter() - t0
        agent = _make_learner(config, pair, learner, env, int(rng.integers(2**31 - 1)))
        t1 = time.perf_counter()
        agent.fit(train)
        row.update(algorithm=base_name, charged_samples=n + n_chi_target, learn_time_s=time.perf_counter() - t1,
                   sample_time_s=sample_time, n_iter=int(agent.n_iter_))
        return agent, train
    source = source_pool(pair_id, config.base_seed, seed, max(config.grid_of(learner)))[:n]
    # "simulate" queries the target n times; "nearest" only reuses χ's pool.
    charged = n_chi_target + (n if how == "simulate" else 0)
    tr_seed = int(rng.integers(2**31 - 1))
    if learner == "lspi":
        basis = _make_learner(config, pair, learner, env, 0).basis
        agent = TrLSPI(env, chi, source_samples=source, n_transfer=n, mode=how, basis=basis, random_state=tr_seed)  # type: ignore[arg-type]
        agent.learn()
        learn_time, transfer_time = agent.lspi_time_, agent.transfer_time_
    else:
        agent = TrFQI(env, chi, source, n_transfer=n, mode=how, random_state=tr_seed, **config.fqi_kwargs)  # type: ignore[arg-type]
        agent.learn()
        learn_time, transfer_time = agent.fqi_time_, agent.transfer_time_
    assert agent.transferred_ is not None
    row.update(algorithm=tr_name, charged_samples=charged, learn_time_s=learn_time, sample_time_s=transfer_time,
               n_iter=int(agent.n_iter_))
    return agent, agent.transferred_


def empty_row(spec: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMN_DOCS, math.nan)
    pair_id, regime, learner, arm, n, seed = spec
    row.update(pair=pair_id, regime=regime, learner=learner, arm=arm, n_samples=int(n), seed=int(seed),
               kind="transfer" if ":" in arm else "baseline", algorithm="", error="",
               version=gym_transfer.__version__)
    return row


def execute_run(
    config: BenchmarkConfig, out_dir: str, spec: RunSpec, *, raise_errors: bool = False
) -> dict[str, Any]:
    """Run one ``(pair, regime, learner, arm, n, seed)`` and return its row (with one BLAS /
    torch thread, so that the row does not depend on where it runs)."""
    from gym_transfer.agents import evaluate

    row = empty_row(spec)
    t_start, cpu_start = time.perf_counter(), time.process_time()
    try:
        with deterministic_threads(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # non-convergence is in n_iter; rows, not logs
            agent, train = _train(config, out_dir, spec, row)
            pair = get_pair(spec[0])
            env = gym.make(pair.target_env_id, max_episode_steps=pair.eval_cap)
            eval_seed = derive_seed(config.base_seed, _EVAL, _crc(spec[0]), spec[5], spec[4])
            res = evaluate(agent, env, n_episodes=config.n_eval_episodes, seed=eval_seed)
        lengths = np.minimum(np.asarray(res.lengths, dtype=np.float64), pair.eval_cap)
        triplets = np.column_stack([train.obs, train.actions, train.next_obs])
        shares = np.bincount(train.actions, minlength=train.n_actions) / len(train)
        row.update(
            score=float(lengths.mean()), score_median=float(np.median(lengths)),
            capped_frac=float(np.mean(lengths >= pair.eval_cap)), mean_return=float(np.mean(res.returns)),
            eval_cap=pair.eval_cap, n_train=len(train), n_distinct=len(np.unique(triplets, axis=0)),
            action_share_min=float(shares.min()),
        )
    except Exception as exc:  # a failed run is a row; it is retried on resume
        if raise_errors:
            raise
        row["error"] = run_error(exc)
    row["run_time_s"] = time.perf_counter() - t_start
    row["cpu_time_s"] = time.process_time() - cpu_start
    return row
