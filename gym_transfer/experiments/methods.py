"""The method registry: what a sweep can run at each (n, seed).

A method turns a :class:`RunContext` (the config, n, the run's seed, the seed's shared
artefacts) into a :class:`Trained` (a policy and the samples it learned from).

The built-in methods are declared in one place, :func:`_builtin_methods`: the four of the
paper's comparison, then the variants beyond the paper (:data:`.variants.VARIANTS`). The
registry registers them itself on its first use (:func:`register_method`,
:func:`get_method`, :func:`available_methods`), so importing ``gym_transfer.experiments``
imports no method module for its side effect. Your own methods register under new names
with :func:`register_method` and then appear in the CSV, plot, table and verdicts like the
others::

    from gym_transfer.experiments import register_method, trlspi_method
    register_method("trlspi-nearest-k5", trlspi_method("nearest", k_nearest=5),
                    kind="transfer", description="nearest among 5, without replacement")

``trlspi_method(mode, **kwargs)`` forwards ``kwargs`` to ``TrLSPI`` and records them in
the row's ``params`` column; the run's ``kind`` decides its role in the verdicts
("transfer" methods are tested against the "baseline" ones).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import gymnasium as gym

from gym_transfer._validation import param_error
from gym_transfer.transitions import Transitions, collect_transitions

if TYPE_CHECKING:  # pragma: no cover
    from gym_transfer.experiments.config import SweepConfig
    from gym_transfer.experiments.pipeline import SeedArtefacts

__all__ = [
    "RunContext",
    "Trained",
    "MethodSpec",
    "register_method",
    "get_method",
    "available_methods",
    "random_method",
    "trlspi_method",
]

Kind = Literal["baseline", "transfer"]


@dataclass
class RunContext:
    """What a method gets for one run.

    Attributes
    ----------
    config : SweepConfig
    n_samples : int
        The sample count n of this run.
    seed : int
        The seed index (shared artefacts belong to it).
    run_seed : int
        Seed of this run's own randomness, from ``seeding.run_seed``.
    artefacts : SeedArtefacts or None
        π*_s, χ and the source pool of this seed, loaded on first access; None for a
        method that declared ``needs_artefacts=False``.
    """

    config: SweepConfig
    n_samples: int
    seed: int
    run_seed: int
    artefacts: SeedArtefacts | None

    def make_target_env(self) -> gym.Env:
        """A fresh target env (the training env of LSPI / TrLSPI)."""
        return gym.make(self.config.target_env_id)


@dataclass
class Trained:
    """A method's output: a policy and what it took to learn it.

    Attributes
    ----------
    agent : object with ``predict(obs, deterministic=True)``
    transitions : Transitions
        The training samples LSPI saw (for the diagnostics columns).
    lspi_time_s, sample_time_s : float
        Wall times of LSPI and of producing the samples.
    n_iter : int
    converged : bool
    extra : dict
        Further row columns a method can fill (``diag_chi_std_mean``, ...).
    """

    agent: Any
    transitions: Transitions
    lspi_time_s: float
    sample_time_s: float
    n_iter: int
    converged: bool
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MethodSpec:
    """A registered method.

    Attributes
    ----------
    name : str
    build : callable RunContext -> Trained
        Must be picklable (a module-level function or a ``functools.partial`` of one) so
        that process and Dask workers can run it.
    kind : {"baseline", "transfer"}
    needs_artefacts : bool
        Whether the run needs the seed's π*_s / χ / source pool.
    description : str
    params : dict
        Recorded in each row's ``params`` column.
    """

    name: str
    build: Callable[[RunContext], Trained]
    kind: Kind
    needs_artefacts: bool
    description: str
    params: Mapping[str, Any] = field(default_factory=dict)


_REGISTRY: dict[str, MethodSpec] = {}
_BUILTINS_REGISTERED = False
_BUILTINS_REGISTERING = False
_BUILTINS_LOCK = threading.RLock()


def _builtin_methods() -> list[tuple[str, _Builder, Kind, str]]:
    """``(name, builder, kind, description)`` of every built-in method, in registry order.

    A new built-in method is one more entry here (or in a module whose table is read
    here, as :data:`.variants.VARIANTS`); its order is its place in ``--methods all``,
    the plot and the tables.
    """
    from gym_transfer.experiments.variants import VARIANTS  # the variants beyond the paper

    paper: list[tuple[str, _Builder, Kind, str]] = [
        ("random-uniform", random_method("uniform"), "baseline",
         "LSPI on n one-step samples from uniformly drawn states, random actions"),
        ("random-episodes", random_method("episodes"), "baseline",
         "LSPI on n samples of random-policy episodes from the start distribution"),
        ("trlspi-nearest", trlspi_method("nearest"), "transfer",
         "TrLSPI: χ-mapped π*_s samples replaced by the nearest real target samples"),
        ("trlspi-simulate", trlspi_method("simulate"), "transfer",
         "TrLSPI: χ-mapped state and action, successor from the target env as a generative model"),
    ]
    # TrLSPI through fit_mapping's other learners
    from gym_transfer.experiments.learned import LEARNED

    return (paper + [(name, build, "transfer", desc) for name, (build, desc) in VARIANTS.items()]
            + [(name, build, "transfer", desc) for name, (build, desc) in LEARNED.items()])


def _ensure_builtins() -> None:
    """Register the built-in methods once, before the registry's first use."""
    global _BUILTINS_REGISTERED, _BUILTINS_REGISTERING
    if _BUILTINS_REGISTERED:
        return
    with _BUILTINS_LOCK:  # the threading backend may look methods up from several threads
        # the lock is re-entrant: "registering" is this thread's own register_method calls below
        if _BUILTINS_REGISTERED or _BUILTINS_REGISTERING:
            return
        _BUILTINS_REGISTERING = True
        added: list[str] = []
        try:
            for name, build, kind, desc in _builtin_methods():
                register_method(name, build, kind=kind, description=desc)
                added.append(name)
            _BUILTINS_REGISTERED = True
        except BaseException:
            for name in added:  # all or nothing: a later lookup tries again
                _REGISTRY.pop(name, None)
            raise
        finally:
            _BUILTINS_REGISTERING = False


def register_method(
    name: str,
    build: Callable[[RunContext], Trained] | _Builder,
    *,
    kind: Kind,
    description: str,
    needs_artefacts: bool | None = None,
    params: Mapping[str, Any] | None = None,
    overwrite: bool = False,
) -> MethodSpec:
    """Add a method to the registry and return its spec.

    Parameters
    ----------
    name : str
        The name used in ``SweepConfig.methods``, the CSV and ``--methods``.
    build : callable
        ``RunContext -> Trained``; :func:`random_method` and :func:`trlspi_method` make one.
    kind : {"baseline", "transfer"}
    description : str
    needs_artefacts : bool, optional
        Defaults to ``kind == "transfer"`` (or the builder's own declaration).
    params : dict, optional
        Defaults to the builder's parameters.
    overwrite : bool
        Replace an existing method of the same name.
    """
    if not isinstance(name, str) or not name or "," in name or name != name.strip():
        raise param_error("name", "register_method", "a non-empty string without commas", name)
    if kind not in ("baseline", "transfer"):
        raise param_error("kind", "register_method", "one of 'baseline', 'transfer'", kind)
    _ensure_builtins()
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"A method named {name!r} is already registered; pass overwrite=True.")
    if needs_artefacts is None:
        needs_artefacts = getattr(build, "needs_artefacts", kind == "transfer")
    if params is None:
        params = dict(getattr(build, "params", {}))
    spec = MethodSpec(name, build, kind, bool(needs_artefacts), description, dict(params))
    _REGISTRY[name] = spec
    return spec


def get_method(name: str) -> MethodSpec:
    """The registered spec of ``name``; ``ValueError`` naming the known methods otherwise."""
    _ensure_builtins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"Unknown method {name!r}. Registered methods: {', '.join(available_methods())}."
        ) from None


def available_methods() -> list[str]:
    """Names of the registered methods: the built-in ones, then the others in registration order."""
    _ensure_builtins()
    return list(_REGISTRY)


# --------------------------------------------------------------------------- builders
@dataclass(frozen=True)
class _Builder:
    """Picklable ``RunContext -> Trained`` with its parameters attached."""

    fn: Callable[..., Trained]
    params: Mapping[str, Any]
    needs_artefacts: bool

    def __call__(self, ctx: RunContext) -> Trained:
        return self.fn(ctx, **self.params)


def _random_build(ctx: RunContext, *, states: str) -> Trained:
    from gym_transfer.agents import LSPI

    env = ctx.make_target_env()
    t0 = time.perf_counter()
    train = collect_transitions(env, ctx.n_samples, seed=ctx.run_seed, states=states)  # type: ignore[arg-type]
    sample_time = time.perf_counter() - t0
    agent = LSPI(env, random_state=ctx.run_seed, **ctx.config.lspi_kwargs)
    t0 = time.perf_counter()
    agent.fit(train)
    lspi_time = time.perf_counter() - t0
    return Trained(agent, train, lspi_time, sample_time, int(agent.n_iter_), bool(agent.converged_))


def _trlspi_build(ctx: RunContext, *, mode: Literal["nearest", "simulate"], **trlspi_kwargs: Any) -> Trained:
    from gym_transfer.agents import TrLSPI

    art = ctx.artefacts
    assert art is not None, "TrLSPI methods declare needs_artefacts=True"
    env = ctx.make_target_env()
    # The first n samples of the seed's π*_s pool: a longer pool (a wider grid) keeps the
    # same prefix, so the run at n does not change when the grid is extended.
    source = art.source_pool[: ctx.n_samples]
    kwargs = {**ctx.config.lspi_kwargs, **ctx.config.trlspi_kwargs, **trlspi_kwargs}
    agent = TrLSPI(
        env, art.mapping, source_samples=source, n_transfer=ctx.n_samples, mode=mode,
        random_state=ctx.run_seed, **kwargs,
    )
    agent.learn()
    assert agent.transferred_ is not None and agent.source_used_ is not None  # set by learn()
    assert agent.diagnostics_ is not None
    # χ's uncertainty on the transferred source, from TrLSPI's own diagnostics (one SPGP pass)
    extra: dict[str, Any] = {"diag_chi_std_mean": agent.diagnostics_["chi_std_mean"]}
    return Trained(
        agent, agent.transferred_, float(agent.lspi_time_), float(agent.transfer_time_),
        int(agent.n_iter_), bool(agent.converged_), extra,
    )


def random_method(states: Literal["uniform", "episodes"]) -> _Builder:
    """Builder: LSPI on ``n`` random-action target samples (``collect_transitions(states=...)``)."""
    return _Builder(_random_build, {"states": states}, needs_artefacts=False)


def trlspi_method(mode: Literal["nearest", "simulate"] = "nearest", **trlspi_kwargs: Any) -> _Builder:
    """Builder: TrLSPI on ``n`` samples of π*_s mapped by the seed's χ.

    ``trlspi_kwargs`` go to ``TrLSPI`` (JSON-serialisable values, recorded in ``params``).
    """
    return _Builder(_trlspi_build, {"mode": mode, **trlspi_kwargs}, needs_artefacts=True)

