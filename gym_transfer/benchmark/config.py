"""What a benchmark run covers: :class:`BenchmarkConfig`, validated before any run starts.

A run is one ``(pair, regime, learner, arm, n_samples, seed)``. The arms of each regime:

=============  ====================  =========  ==============================================
regime         arm                   kind       target samples it is charged
=============  ====================  =========  ==============================================
generative     ``uniform``           baseline   n (one step from uniform random states)
generative     ``simulate:<χ>``      transfer   n queries + χ's target samples
generative     ``nearest:<χ>``       transfer   χ's target samples (the pool it picks from)
episodic       ``random-episodes``   baseline   n (random-policy episodes)
episodic       ``eps-greedy``        baseline   n (n/2 random, then n/2 ε-greedy of the
                                                policy learned on them)
episodic       ``nearest:<χ>``       transfer   χ's target samples (episodes)
episodic       ``guided:<χ>``        transfer   n real episodes + χ's target samples
=============  ====================  =========  ==============================================

``<χ>`` is ``paper`` (the paper's :class:`~gym_transfer.mapping.InterTaskMapping`, fitted
on target samples of the regime: uniform states in the generative regime, random
episodes in the episodic one), ``dynamics`` (the
:class:`~gym_transfer.mapping.DynamicsConsistentMapping`, fitted on the same samples) or
``reference`` (the pair's hand-coded mapping, which needs no target samples to fit but
gets the same pool for "nearest"). Both learned mappings are charged their target
samples in every arm. ``guided`` maps the target state to the source, takes π*_s's
action and maps it back: it needs an *invertible* mapping, which ``reference`` and
``dynamics`` are and ``paper`` is not.

The ``dqn`` learner (SB3's DQN, :mod:`gym_transfer.benchmark.dqn`) is online: n is its
budget of environment steps, and it runs the episodic regime only, with its own arms:

=============  ====================  =========  ==============================================
regime         arm                   kind       target samples it is charged
=============  ====================  =========  ==============================================
episodic       ``online``            baseline   n (DQN's own ε-greedy steps, empty buffer)
episodic       ``prefill:<χ>``       transfer   n + χ's target samples (the buffer starts
                                                with ``dqn_prefill`` "nearest" χ-mapped π*_s
                                                samples picked from χ's pool)
=============  ====================  =========  ==============================================
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from gym_transfer._validation import check_in_range, check_positive_int, param_error
from gym_transfer.benchmark.pairs import REGIMES, get_pair, regimes_of

__all__ = [
    "BenchmarkConfig", "BASELINE_ARMS", "TRANSFER_ARMS", "LEARNERS", "MAPPINGS", "LEARNED_MAPPINGS", "RunSpec",
    "baseline_arms",
    "transfer_arms",
]

_OWNER = "BenchmarkConfig"
#: Baseline arms per regime (the fair baselines transfer must beat).
BASELINE_ARMS: dict[str, tuple[str, ...]] = {
    "generative": ("uniform",),
    "episodic": ("random-episodes", "eps-greedy"),
}
#: Transfer arms per regime (each combined with a mapping: ``"<arm>:<mapping>"``).
TRANSFER_ARMS: dict[str, tuple[str, ...]] = {
    "generative": ("simulate", "nearest"),
    "episodic": ("nearest", "guided"),
}
#: Learner families: the batch learner and its transfer version.
LEARNERS: dict[str, tuple[str, str]] = {
    "lspi": ("LSPI", "TrLSPI"), "fqi": ("FQI", "TrFQI"), "dqn": ("DQN", "DQN-prefill"),
}
#: The online learner's own arms (it collects its samples itself; episodic only).
_ONLINE_BASELINE_ARMS: dict[str, tuple[str, ...]] = {"generative": (), "episodic": ("online",)}
_ONLINE_TRANSFER_ARMS: dict[str, tuple[str, ...]] = {"generative": (), "episodic": ("prefill",)}


def baseline_arms(regime: str, learner: str | None = None) -> tuple[str, ...]:
    """The fair baselines of ``learner`` in ``regime`` (the batch learners share them)."""
    return (_ONLINE_BASELINE_ARMS if learner == "dqn" else BASELINE_ARMS)[regime]


def transfer_arms(regime: str, learner: str | None = None) -> tuple[str, ...]:
    """The transfer arms of ``learner`` in ``regime`` (before the mapping is attached)."""
    return (_ONLINE_TRANSFER_ARMS if learner == "dqn" else TRANSFER_ARMS)[regime]


#: Mapping kinds; whether each is invertible (the "guided" arm needs one).
MAPPINGS: dict[str, bool] = {"paper": False, "reference": True, "dynamics": True}

#: The mapping kinds fitted from samples (the rest are built): each is fitted once per
#: ``(pair, regime, seed)`` with :func:`gym_transfer.mapping.fit_mapping` and this method.
LEARNED_MAPPINGS: dict[str, str] = {"paper": "paper", "dynamics": "dynamics"}

#: ``(pair, regime, learner, arm, n_samples, seed)``
RunSpec = tuple[str, str, str, str, int, int]


def _tuple_of_str(values: Any, name: str) -> tuple[str, ...]:
    if isinstance(values, str) or not isinstance(values, Sequence):
        raise param_error(name, _OWNER, "a sequence of strings", values, TypeError)
    out = tuple(str(v) for v in values)
    if not out or len(set(out)) != len(out):
        raise param_error(name, _OWNER, "non-empty and free of duplicates", values)
    return out


def _int_tuple(values: Any, name: str, minimum: int) -> tuple[int, ...]:
    if isinstance(values, int | str) or not isinstance(values, Sequence):
        raise param_error(name, _OWNER, "a sequence of ints", values, TypeError)
    out = tuple(check_positive_int(v, name, _OWNER, minimum=minimum) for v in values)
    if not out or len(set(out)) != len(out):
        raise param_error(name, _OWNER, "non-empty and free of duplicates", values)
    return out


@dataclass(frozen=True)
class BenchmarkConfig:
    """Everything that decides the rows of a benchmark.

    Parameters
    ----------
    pairs : tuple of str
        Pair ids (:data:`gym_transfer.benchmark.pairs.PAIRS`).
    regimes : tuple of {"generative", "episodic"}
    learners : tuple of {"lspi", "fqi", "dqn"}
    mappings : tuple of {"paper", "reference", "dynamics"}
        The χ of the transfer arms; "reference" is skipped on pairs that have none.
    grid : tuple of int
        Raw sample counts n of the LSPI family.
    fqi_grid : tuple of int, optional
        Sub-grid of the FQI family (default ``grid``).
    dqn_grid : tuple of int, optional
        Environment-step budgets of the DQN arms (default ``grid``).
    seeds : tuple of int
    n_eval_episodes : int
        Evaluation episodes per learned policy (from the same start states for every arm
        at the same ``(pair, seed, n)``: the comparison is paired).
    n_source, n_target : int
        Random source / target samples that fit the paper's χ (the paper's 5,000 /
        2,000); ``n_target`` is also the "nearest" pool of the reference mapping.
    epsilon : float
        Exploration of the ε-greedy baseline and of the χ-guided behaviour policy.
    fqi_kwargs : dict
        Options of :class:`~gym_transfer.agents.FQI` in the benchmark.
    dqn_kwargs : dict
        SB3 ``DQN`` arguments, over :data:`gym_transfer.benchmark.dqn.DQN_DEFAULTS`
        (rl-baselines3-zoo's CartPole-v1 settings with SB3's default network); JSON.
    dqn_prefill : int
        Transferred samples the ``prefill`` arm writes into DQN's replay buffer.
    base_seed : int

    Raises
    ------
    ValueError
        Before any run: an unknown pair, regime, learner or mapping; a regime the pair's
        target cannot run (generative needs ``reset(options={"state"})``); a learner that
        does not fit the target's action space (LSPI, FQI and DQN need ``Discrete``
        actions; DQN also a ``Box`` observation space), ``dqn`` without the episodic regime.
    """

    pairs: tuple[str, ...] = ("ip-to-cartpole", "cartpole-to-psu")
    regimes: tuple[str, ...] = ("episodic",)
    learners: tuple[str, ...] = ("lspi",)
    mappings: tuple[str, ...] = ("paper", "reference")
    grid: tuple[int, ...] = tuple(range(500, 5001, 500))
    fqi_grid: tuple[int, ...] | None = None
    dqn_grid: tuple[int, ...] | None = None
    seeds: tuple[int, ...] = tuple(range(20))
    n_eval_episodes: int = 10
    n_source: int = 5000
    n_target: int = 2000
    epsilon: float = 0.1
    fqi_kwargs: dict[str, Any] = field(
        default_factory=lambda: {"n_estimators": 20, "max_iter": 30, "tol": 0.0, "min_samples_leaf": 2}
    )
    dqn_kwargs: dict[str, Any] = field(default_factory=dict)
    dqn_prefill: int = 5000
    base_seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "pairs", _tuple_of_str(self.pairs, "pairs"))
        set_(self, "regimes", _tuple_of_str(self.regimes, "regimes"))
        set_(self, "learners", _tuple_of_str(self.learners, "learners"))
        set_(self, "mappings", _tuple_of_str(self.mappings, "mappings"))
        set_(self, "grid", tuple(sorted(_int_tuple(self.grid, "grid", 2))))
        if self.fqi_grid is not None:
            set_(self, "fqi_grid", tuple(sorted(_int_tuple(self.fqi_grid, "fqi_grid", 2))))
        if self.dqn_grid is not None:
            set_(self, "dqn_grid", tuple(sorted(_int_tuple(self.dqn_grid, "dqn_grid", 2))))
        set_(self, "seeds", _int_tuple(self.seeds, "seeds", 0))
        for name in ("n_eval_episodes", "n_source", "n_target", "dqn_prefill"):
            check_positive_int(getattr(self, name), name, _OWNER)
        check_positive_int(self.base_seed, "base_seed", _OWNER, minimum=0)
        check_in_range(self.epsilon, "epsilon", _OWNER, 0.0, 1.0)
        if not isinstance(self.fqi_kwargs, Mapping):
            raise param_error("fqi_kwargs", _OWNER, "a dict", self.fqi_kwargs, TypeError)
        json.dumps(dict(self.fqi_kwargs))
        set_(self, "fqi_kwargs", dict(self.fqi_kwargs))
        if not isinstance(self.dqn_kwargs, Mapping):
            raise param_error("dqn_kwargs", _OWNER, "a dict", self.dqn_kwargs, TypeError)
        set_(self, "dqn_kwargs", dict(self.dqn_kwargs))
        for r in self.regimes:
            if r not in REGIMES:
                raise param_error("regimes", _OWNER, f"a subset of {list(REGIMES)}", list(self.regimes))
        for lr in self.learners:
            if lr not in LEARNERS:
                raise param_error("learners", _OWNER, f"a subset of {list(LEARNERS)}", list(self.learners))
        for m in self.mappings:
            if m not in MAPPINGS:
                raise param_error("mappings", _OWNER, f"a subset of {list(MAPPINGS)}", list(self.mappings))
        if "dqn" in self.learners:
            from gym_transfer.benchmark.dqn import check_dqn_kwargs

            check_dqn_kwargs(self.dqn_kwargs, _OWNER, self.dqn_prefill)  # JSON, DQN's arguments, room
            if "episodic" not in self.regimes:
                raise ValueError(
                    f"The learner 'dqn' runs the episodic regime only (it collects its own samples by "
                    f"reset()/step()); got regimes {list(self.regimes)}."
                )
        for p in self.pairs:
            pair = get_pair(p)  # unknown pair / unregistered env: ValueError naming it
            supported = regimes_of(pair)
            for r in self.regimes:
                if r not in supported:
                    raise ValueError(
                        f"The pair {p!r} cannot run the {r!r} regime: its target {pair.target_env_id} "
                        f"cannot be reset to a given state (no sampling_bounds / reset(options={{'state'}})). "
                        f"Regimes it supports: {', '.join(supported)}."
                    )
            env = gym.make(pair.target_env_id)
            if not isinstance(env.action_space, gym.spaces.Discrete):
                raise ValueError(
                    f"The learners {list(self.learners)} need a Discrete action space; the target of "
                    f"{p!r} ({pair.target_env_id}) has {env.action_space}."
                )
            if "dqn" in self.learners:
                from gym_transfer.benchmark.dqn import check_dqn_target

                check_dqn_target(env, p)
            if "fqi" in self.learners:
                self._check_fqi_kwargs(env)
            env.close()

    def _check_fqi_kwargs(self, env: gym.Env) -> None:
        """FQI's options are refused now (naming ``fqi_kwargs``), not in every run's error cell."""
        from gym_transfer.agents import FQI

        try:
            FQI(env, **self.fqi_kwargs)
        except TypeError as exc:
            raise param_error("fqi_kwargs", _OWNER, "options of gym_transfer.agents.FQI", f"{self.fqi_kwargs} ({exc})",
                              TypeError) from exc
        except ValueError as exc:
            raise param_error("fqi_kwargs", _OWNER, "valid options of gym_transfer.agents.FQI",
                              f"{self.fqi_kwargs} ({exc})") from exc

    # ------------------------------------------------------------------ derived
    def grid_of(self, learner: str) -> tuple[int, ...]:
        """The sample counts of a learner family."""
        if learner == "fqi" and self.fqi_grid is not None:
            return self.fqi_grid
        if learner == "dqn" and self.dqn_grid is not None:
            return self.dqn_grid
        return self.grid

    def arms(self, pair_id: str, regime: str, learner: str | None = None) -> tuple[str, ...]:
        """Arm names of a pair in a regime (for ``learner``; default the batch learners'):
        the baselines, then ``"<arm>:<mapping>"``. DQN has none in the generative regime."""
        pair = get_pair(pair_id)
        out = list(baseline_arms(regime, learner))
        for arm in transfer_arms(regime, learner):
            for m in self.mappings:
                if m == "reference" and pair.reference is None:
                    continue
                if arm == "guided" and not MAPPINGS[m]:
                    continue  # the paper's χ is not invertible
                out.append(f"{arm}:{m}")
        return tuple(out)

    def plan(self) -> list[RunSpec]:
        """Every run, grouped by ``(pair, seed, regime)`` (the order of ``pairs``, then
        ``seeds``), largest n first within a group.

        The grouping lets a worker reuse what a pair and seed share (π*_s's source pool,
        χ, its pool) from its in-process caches, and makes an interrupted run leave whole
        seeds of whole pairs behind; rows do not depend on the order.
        """
        runs = [
            (p, r, lr, a, n, s)
            for p in self.pairs for r in self.regimes for lr in self.learners
            for a in self.arms(p, r, lr) for n in self.grid_of(lr) for s in self.seeds
        ]
        pair_rank = {p: i for i, p in enumerate(self.pairs)}
        seed_rank = {s: i for i, s in enumerate(self.seeds)}
        return sorted(runs, key=lambda k: (pair_rank[k[0]], seed_rank[k[5]], k[1], -k[4], k))

    @property
    def n_runs(self) -> int:
        return len(self.plan())

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        for k, v in out.items():
            if isinstance(v, tuple):
                out[k] = list(v)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BenchmarkConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"Unknown BenchmarkConfig fields {sorted(unknown)}; known: {sorted(names)}.")
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**kwargs)

    def result_key(self) -> dict[str, Any]:
        """Fields that change what a single run computes (the rest only choose runs)."""
        d = self.to_dict()
        for k in ("pairs", "regimes", "learners", "mappings", "grid", "fqi_grid", "dqn_grid", "seeds"):
            d.pop(k)
        return d
