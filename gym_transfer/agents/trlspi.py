"""Transfer Least-Squares Policy Iteration — Algorithm 5 of Bou Ammar et al.

Steps 1-4 of the algorithm (dimension unification, high-information representation,
sparse projection, similarity + χ) are :meth:`InterTaskMapping.fit`. This module does
steps 5-11: take source triplets sampled with the source policy π*_s, map them into the
target task with χ, take the closest real target triplets (``mode="nearest"``) or query
the target env as a generative model at the mapped state and action
(``mode="simulate"``), and run LSPI to convergence on them.

Data flow: source ``Transitions`` → (subsample ``n_transfer``) → ``mapping.transfer`` →
(+ random target samples when ``mix_fraction > 0``) → target ``Transitions``
(``transferred_``) → :class:`~gym_transfer.agents.lspi.LSPI`.

The options beyond the paper (``docs/variants.md``) are off by default: the
transfer's, one :class:`~gym_transfer.mapping.transfer.TransferOptions` passed to
``mapping.transfer`` (Alg. 5's transfer steps live in :mod:`gym_transfer.mapping.transfer`),
and ``mix_fraction``.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from gym_transfer._threads import deterministic_threads
from gym_transfer._validation import (
    check_in_range,
    check_positive_int,
    check_random_state,
    param_error,
)
from gym_transfer._warnings import warn
from gym_transfer.agents._common import EnvSpec, NotFittedError, check_fitted, env_spec
from gym_transfer.agents.basis import Basis
from gym_transfer.agents.lspi import LSPI, check_basis
from gym_transfer.env_protocol import sampling_bounds
from gym_transfer.mapping.base import Mapping
from gym_transfer.mapping.diagnostics import diagnostics
from gym_transfer.mapping.transfer import TransferOptions, check_mode
from gym_transfer.transitions import Transitions, collect_transitions

__all__ = ["TrLSPI", "transfer_diagnostics"]


def transfer_diagnostics(
    transferred: Transitions, mapping: Mapping | None = None, source: Transitions | None = None
) -> dict[str, Any]:
    """Spread and balance of a batch of transferred samples.

    The design's measured risk is χ collapsing towards the mean target triplet:
    "nearest" then picks few distinct pool samples and the decoded actions are
    unbalanced, and LSPI cannot estimate Q for an action it rarely sees. These numbers
    make that visible. A thin wrapper of :func:`gym_transfer.mapping.diagnostics`
    (without ``mapping`` the pool-relative entries are NaN).

    Returns
    -------
    dict
        ``n``; ``n_distinct`` (distinct (s, a, s′) rows); ``action_fractions``
        (list, per action); ``obs_std`` (list, per state dimension);
        ``terminated_fraction``; and the further keys of
        :func:`gym_transfer.mapping.diagnostics` (``spread_ratio``, ``coverage``,
        ``chi_std_mean``, ...).
    """
    return diagnostics(mapping, transferred, source=source)


class TrLSPI:
    """LSPI on samples transferred from a source task by an inter-task mapping χ.

    Bou Ammar, Taylor, Tuyls & Weiss, "Reinforcement Learning Transfer using a Sparse
    Coded Inter-Task Mapping", Algorithm 5.

    Parameters
    ----------
    env : gymnasium.Env
        The target task (e.g. ``PoleSwingUp-v0``).
    mapping : Mapping
        Any :class:`~gym_transfer.mapping.base.Mapping` for this target env (same triplet
        width and action values), e.g. a fitted
        :class:`~gym_transfer.mapping.InterTaskMapping`.
    source_samples : Transitions, optional
        Source-task transitions to transfer. The paper's algorithm uses samples taken
        greedily with a near-optimal source policy π*_s, e.g.
        ``collect_transitions(source_env, n, policy=SarsaLambda(...).learn(...))``.
        Default: the source transitions the mapping was fit on (``mapping.source_``,
        usually random-policy samples) — convenient but weaker than π*_s samples.
    n_transfer : int, default=5000
        Number of source samples transferred; a larger ``source_samples`` is subsampled
        without replacement (seeded), a smaller one is used whole.
    mode : {"nearest", "simulate"}, default="nearest"
        ``"nearest"``: the closest real target triplets to χ's predictions (Alg. 5,
        step 9). ``"simulate"``: the target env is queried at χ's mapped state and
        action (the black-box generative model of §5.1).
    basis : Basis, optional
        LSPI basis; default :func:`~gym_transfer.agents.basis.default_basis`.
    gamma : float in [0, 1), default=0.95
    random_state : None, int or Generator
        Seeds the subsampling, the mapping's transfer, the mixed-in samples and LSPI.
    transfer_options : TransferOptions, optional
        The options of ``mapping.transfer`` in one validated object (then leave the
        keywords ``actions`` … ``posterior_scale`` at their defaults, which build it
        otherwise). Only it also carries ``max_std``.
    actions : {"decoded", "all"}, default="decoded"
        ``"all"`` (``mode="simulate"`` only): every target action at each χ-mapped state.
        To keep the total at ``n_transfer``, ``⌈n_transfer / n_actions⌉`` source samples
        are transferred and the result is cut to ``n_transfer``.
    balance_actions : bool, default=False
        Rank-based re-balancing of χ's decoded actions (see ``InterTaskMapping.transfer``).
    replace : bool, default=True
        ``False``: ``"nearest"`` picks each pool sample at most once per pass.
    k_nearest : int, default=1
        ``"nearest"``: a pool sample drawn among the k nearest.
    std_quantile : float in (0, 1], optional
        Drop the transferred samples whose χ uncertainty is above this quantile. The set
        LSPI sees then has about ``std_quantile · n_transfer`` samples (fewer than the
        other methods at the same n; there is no refill).
    mix_fraction : float in [0, 1), default=0.0
        Mixing: ``round(mix_fraction · n_transfer)`` of the samples are random target
        samples (one step from uniformly drawn states in ``env.unwrapped.sampling_bounds``,
        random actions — the uniform random scheme), the rest transferred, so the total
        stays ``n_transfer`` and comparisons at equal n are fair.
    posterior : {"mean", "sample"}, default="mean"
        ``"sample"``: each mapped triplet is drawn from χ's SPGP predictive Gaussian
        instead of being its mean (see ``InterTaskMapping.transfer``); the paper uses
        the mean.
    posterior_scale : float >= 0, default=1.0
        ``posterior="sample"`` only: multiplies the predictive std.
    **lspi_kwargs
        Passed to :class:`LSPI` (``tol``, ``max_iter``, ``ridge``, ``verbose``).

    Attributes
    ----------
    transfer_options : TransferOptions
        The options passed to ``mapping.transfer``.
    transferred_ : Transitions
        The target-task samples LSPI learned from (the transferred ones first, then the
        ``n_mixed_`` random ones).
    source_used_ : Transitions
        The source samples that were transferred.
    n_mixed_ : int
        Random target samples mixed in.
    diagnostics_ : dict
        :func:`gym_transfer.mapping.diagnostics` of ``transferred_`` (with ``source_used_``
        for ``chi_std_mean``), plus ``n_mixed``.
    lspi_ : LSPI
        The fitted learner; ``predict``/``q_values`` delegate to it.
    n_iter_ : int
        LSPI iterations (the paper's convergence measure).
    converged_ : bool
    transfer_time_, lspi_time_ : float
        Wall seconds of ``mapping.transfer`` and of the LSPI fit in the last :meth:`learn`.
    """

    def __init__(
        self,
        env: gym.Env,
        mapping: Mapping,
        source_samples: Transitions | None = None,
        n_transfer: int = 5000,
        mode: Literal["nearest", "simulate"] = "nearest",
        basis: Basis | None = None,
        gamma: float = 0.95,
        random_state: int | np.random.Generator | None = None,
        *,
        transfer_options: TransferOptions | None = None,
        actions: Literal["decoded", "all"] = "decoded",
        balance_actions: bool = False,
        replace: bool = True,
        k_nearest: int = 1,
        std_quantile: float | None = None,
        mix_fraction: float = 0.0,
        posterior: Literal["mean", "sample"] = "mean",
        posterior_scale: float = 1.0,
        **lspi_kwargs: Any,
    ) -> None:
        owner = type(self).__name__
        self.env = env
        self._spec: EnvSpec = env_spec(env, owner)
        if not (hasattr(mapping, "transfer") and hasattr(mapping, "predict")):
            raise param_error("mapping", owner, "an InterTaskMapping or another gym_transfer.mapping.base.Mapping",
                              type(mapping).__name__, TypeError)
        self.mapping = mapping
        if source_samples is not None and not isinstance(source_samples, Transitions):
            raise param_error("source_samples", owner, "None or a Transitions", type(source_samples).__name__, TypeError)
        self.source_samples = source_samples
        self.n_transfer = check_positive_int(n_transfer, "n_transfer", owner)
        keywords = TransferOptions.from_kwargs(
            owner, mode, actions=actions, balance_actions=balance_actions, replace=replace, k_nearest=k_nearest,
            std_quantile=std_quantile, posterior=posterior, posterior_scale=posterior_scale,
        )
        if transfer_options is None:
            transfer_options = keywords
        elif not isinstance(transfer_options, TransferOptions):
            raise param_error("transfer_options", owner, "None or a TransferOptions",
                              type(transfer_options).__name__, TypeError)
        elif keywords != TransferOptions():
            raise param_error("transfer_options", owner, "None when transfer options are also given as keywords",
                              transfer_options)
        else:
            check_mode(transfer_options, mode, owner)
        self.mode = mode
        self.transfer_options = transfer_options
        check_in_range(mix_fraction, "mix_fraction", owner, 0.0, 1.0, high_closed=False)
        if mix_fraction > 0 and sampling_bounds(env) is None:
            raise param_error("env", owner, "an env with sampling_bounds when mix_fraction > 0", type(env.unwrapped).__name__)
        self.mix_fraction = float(mix_fraction)
        self.random_state = random_state
        self._rng = check_random_state(random_state, "random_state", owner)
        check_in_range(gamma, "gamma", owner, 0.0, 1.0, high_closed=False)
        if basis is not None:
            check_basis(basis, self._spec.obs_dim, owner)
        # Validates the LSPI options now rather than after a transfer.
        self._lspi_template = LSPI(env, basis=basis, gamma=gamma, random_state=0, **lspi_kwargs)
        self.basis = self._lspi_template.basis
        self.gamma = self._lspi_template.gamma
        self.lspi_kwargs = dict(lspi_kwargs)
        if getattr(mapping, "n_outputs_", None) is not None:
            self._check_mapping()
        self.lspi_: LSPI | None = None
        self.transferred_: Transitions | None = None
        self.source_used_: Transitions | None = None
        self.n_mixed_ = 0
        self.diagnostics_: dict[str, Any] | None = None
        self.n_iter_ = 0
        self.converged_ = False
        self.transfer_time_ = float("nan")
        self.lspi_time_ = float("nan")

    # ------------------------------------------------------------ checks
    def _check_mapping(self) -> Transitions:
        owner = type(self).__name__
        m = self.mapping
        n_out = getattr(m, "n_outputs_", None)
        target_av = getattr(m, "target_action_values_", None)
        if n_out is None or target_av is None:
            raise NotFittedError(f"The mapping given to {owner} is not fitted yet. Call mapping.fit(source, target) first.")
        target_av = np.asarray(target_av)
        width = 2 * self._spec.obs_dim + 1
        if int(n_out) != width or not np.array_equal(target_av, self._spec.action_values):
            raise param_error(
                "mapping", owner,
                f"fit for this target env (triplet width {width}, action values {self._spec.action_values.tolist()})",
                f"a mapping fit for triplet width {int(n_out)}, action values {target_av.tolist()}",
            )
        fit_target = getattr(m, "target_", None)
        spec = getattr(self.env, "spec", None)
        env_id = spec.id if spec is not None else None
        if isinstance(fit_target, Transitions) and not _same_task(fit_target.env_id, env_id):
            # Same widths and action values, so nothing else would catch it:
            # e.g. a PoleSwingUp χ used on PoleSwingUpFull, whose states it never saw.
            warn(f"{owner}: the mapping was fit on target samples of {fit_target.env_id!r}, but this agent's "
                 f"env is {env_id!r}. χ maps into the task it was fit on; fit one for {env_id!r} unless the two "
                 "are meant to be the same task.")
        # source_ (the samples χ was fit on) is not part of the Mapping protocol: optional.
        source: Transitions | None = self.source_samples if self.source_samples is not None else getattr(m, "source_", None)
        if source is None:
            raise param_error("source_samples", owner, "given when the mapping keeps no source_", None)
        n_in, source_av = int(m.n_features_in_), np.asarray(m.source_action_values_)
        if source.triplet_dim != n_in or not np.array_equal(source.action_values, source_av):
            raise param_error(
                "source_samples", owner,
                f"from the mapping's source task (triplet width {n_in}, action values {source_av.tolist()})",
                f"triplet width {source.triplet_dim}, action values {source.action_values.tolist()}",
            )
        return source

    # ------------------------------------------------------------ learning
    @deterministic_threads()
    def learn(self) -> TrLSPI:
        """Transfer ``n_transfer`` source samples through χ and run LSPI on them.

        Returns
        -------
        self
        """
        return self._learn()

    def _learn(self) -> TrLSPI:
        source = self._check_mapping()
        rng = self._rng
        n_mix = int(round(self.mix_fraction * self.n_transfer))
        n_tr = self.n_transfer - n_mix
        n_actions = len(self._spec.action_values)
        # actions="all" gives n_actions transitions per source sample: fewer sources, same n.
        all_actions = self.transfer_options.actions == "all"
        n_src = math.ceil(n_tr / n_actions) if all_actions else n_tr
        if len(source) < n_src:
            # Silent otherwise: 300 source samples would train LSPI on 300, not n_transfer.
            got = len(source) * (n_actions if all_actions else 1)
            warn(
                f"TrLSPI: n_transfer={self.n_transfer} needs {n_src} source samples but only {len(source)} "
                f"were given, so LSPI learns from {got + n_mix} samples, not {self.n_transfer}. Pass more "
                f"source samples or set n_transfer <= {got + n_mix}.",
            )
        if len(source) > n_src:
            # Without replacement: each source sample at most once (Alg. 5, step 5).
            idx = np.sort(rng.choice(len(source), size=n_src, replace=False))
            source = source[idx]
        t0 = time.perf_counter()
        transferred = self.mapping.transfer(
            source, mode=self.mode, env=self.env, random_state=int(rng.integers(2**31 - 1)),
            options=self.transfer_options,
        )
        if all_actions:
            transferred = transferred[: n_tr]
        if n_mix > 0:
            # The uniform random scheme (collect_transitions(states="uniform")).
            mixed = collect_transitions(self.env, n_mix, seed=int(rng.integers(2**31 - 1)), states="uniform")
            transferred = Transitions.concatenate([transferred, mixed])
        self.transfer_time_ = time.perf_counter() - t0
        if not isinstance(transferred, Transitions) or transferred.obs_dim != self._spec.obs_dim or not np.array_equal(
            transferred.action_values, self._spec.action_values
        ):
            raise RuntimeError("mapping.transfer did not return Transitions of the target env.")
        lspi = LSPI(
            self.env, basis=self.basis, gamma=self.gamma, random_state=int(rng.integers(2**31 - 1)), **self.lspi_kwargs
        )
        t0 = time.perf_counter()
        lspi.fit(transferred)
        self.lspi_time_ = time.perf_counter() - t0
        self.source_used_ = source
        self.transferred_ = transferred
        self.n_mixed_ = n_mix
        self.diagnostics_ = {
            **diagnostics(self.mapping, transferred, source=source, bounds=sampling_bounds(self.env)), "n_mixed": n_mix,
        }
        self.lspi_ = lspi
        self.n_iter_ = lspi.n_iter_
        self.converged_ = lspi.converged_
        return self

    # ------------------------------------------------------------ acting
    @property
    def weights_(self) -> np.ndarray | None:
        return None if self.lspi_ is None else self.lspi_.weights_

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·) of the learned policy; see :meth:`LSPI.q_values`."""
        check_fitted(self, "lspi_", type(self).__name__)
        assert self.lspi_ is not None
        return self.lspi_.q_values(obs)

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Greedy action(s); see :meth:`LSPI.predict`."""
        check_fitted(self, "lspi_", type(self).__name__)
        assert self.lspi_ is not None
        return self.lspi_.predict(obs, deterministic=deterministic)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save the learned policy to ``path`` (.npz, no pickle).

        The file is an LSPI file marked as TrLSPI's, with the transfer settings:
        :meth:`TrLSPI.load` reads it back as a TrLSPI, ``LSPI.load`` as the plain LSPI
        policy. The mapping is not included; it has its own ``save``.
        """
        check_fitted(self, "lspi_", type(self).__name__)
        assert self.lspi_ is not None
        extra = {"class": type(self).__name__,
                 "trlspi": {"mode": self.mode, "n_transfer": self.n_transfer, "mix_fraction": self.mix_fraction}}
        return self.lspi_._save(path, extra)

    @classmethod
    def load(cls, path: str | os.PathLike[str], env: gym.Env | None = None) -> TrLSPI:
        """Load a policy saved by :meth:`save`.

        The loaded agent predicts (``predict``, ``q_values``) but has no mapping: to learn
        again, build a new ``TrLSPI`` with one.

        Parameters
        ----------
        path : path-like
        env : gymnasium.Env, optional
            The target env; checked against the saved observation width and action values.

        Returns
        -------
        TrLSPI

        Raises
        ------
        ValueError
            On a corrupt or foreign file, a plain LSPI file (load it with ``LSPI.load``),
            or an ``env`` that does not match it.
        """
        from gym_transfer._io import read_npz

        meta, _ = read_npz(path, "gym_transfer.LSPI", 1, name="TrLSPI")
        if meta.get("class") != cls.__name__ or not isinstance(meta.get("trlspi"), dict):
            raise ValueError(f"{str(path)!r} holds a plain LSPI policy, not a TrLSPI one: load it with LSPI.load.")
        lspi = LSPI.load(path, env=env)
        agent = cls.__new__(cls)
        agent.env = env  # type: ignore[assignment]
        agent.mapping = None  # type: ignore[assignment]  # a loaded policy predicts; it cannot learn
        agent.source_samples = None
        settings = meta["trlspi"]
        agent.mode = "simulate" if settings.get("mode") == "simulate" else "nearest"
        agent.n_transfer = int(settings.get("n_transfer", 0))
        agent.mix_fraction = float(settings.get("mix_fraction", 0.0))
        agent.gamma = lspi.gamma
        agent.basis = lspi.basis
        agent._spec = lspi._spec
        agent.lspi_ = lspi
        agent.n_iter_ = lspi.n_iter_
        agent.converged_ = lspi.converged_
        return agent


def _same_task(a: str | None, b: str | None) -> bool:
    """Whether two env ids name the same task (unknown counts as the same): equal ids, or
    registrations with the same entry point and arguments (``PoleSwingUp-v0`` and
    ``gym_transfer/PoleSwingUp-v0``)."""
    if a is None or b is None or a == b:
        return True
    try:
        sa, sb = gym.spec(a), gym.spec(b)
    except gym.error.Error:
        return False
    return bool(sa.entry_point == sb.entry_point and sa.kwargs == sb.kwargs)
