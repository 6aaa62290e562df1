"""TrLSPI with the learned correspondences of :func:`~gym_transfer.mapping.fit_mapping` in the sweep.

The paper's sweep methods (``trlspi-nearest``, ``trlspi-simulate``) transfer through the
seed's χ, Bou Ammar et al.'s :class:`~gym_transfer.mapping.InterTaskMapping`. The methods
here transfer through a mapping of another learner of
:data:`~gym_transfer.mapping.MAPPING_METHODS` (``"gromov-wasserstein"``, ``"dynamics"``),
fit once per seed on *the same* random samples and with the same fit seed as the seed's χ
(``art.mapping.source_`` / ``target_``, ``art.meta["seeds"]["chi_fit"]``), so only the
learner differs. Each fit is cached next to the seed's χ,
``<artefacts>/seed_k/mapping_<learner>_<tag>.npz`` plus a JSON with its fit time (a file
lock keeps parallel workers from fitting it twice); the row's ``chi_fit_time_s`` is that
learner's fit time. A cached fit is reused only while the mapping code that fitted it is
unchanged (:func:`~gym_transfer.mapping.fit.code_revision`, recorded in the JSON); after a
change to ``gym_transfer/mapping`` it is fitted again.

The paper's method stays the default: these methods run only when named (or with
``--methods all``).
"""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from collections.abc import Mapping as MappingABC
from pathlib import Path
from typing import Any, Literal

from filelock import FileLock

from gym_transfer._io import atomic_write
from gym_transfer._validation import param_error
from gym_transfer.experiments.methods import RunContext, Trained, _Builder, trlspi_method
from gym_transfer.experiments.variants import _ArtefactView, _tag

__all__ = ["LEARNED", "LEARNERS", "learned_mapping", "learned_method"]

#: The learners a sweep method can use here (the paper's χ is the seed's own, in trlspi-*).
LEARNERS: tuple[str, ...] = ("gromov-wasserstein", "dynamics")

_MEMO: dict[str, tuple[Any, float]] = {}


def _paths(root: Path, learner: str, options: MappingABC[str, Any]) -> tuple[Path, Path]:
    stem = f"mapping_{learner}_{_tag(dict(options))}"
    return root / f"{stem}.npz", root / f"{stem}.json"


def learned_mapping(art: Any, learner: str, options: MappingABC[str, Any] | None = None) -> tuple[Any, float]:
    """The seed's mapping by ``learner``, fit on the seed's χ samples (cached on disk and in memory).

    Parameters
    ----------
    art : SeedArtefacts
        Reads ``art.root``, ``art.mapping.source_`` / ``target_`` and
        ``art.meta["seeds"]["chi_fit"]``.
    learner : {"gromov-wasserstein", "dynamics"}
    options : dict, optional
        Constructor parameters of the learner (``fit_mapping``'s ``**options``).

    Returns
    -------
    mapping : Mapping
        Fitted (a ``GromovWassersteinMapping`` loads back as the paper's χ class it
        extends; the dynamics learner's as a ``HandCodedMapping``, its matrix form).
    fit_time_s : float
        Wall seconds of the fit (recorded when it was fit).
    """
    from gym_transfer.mapping import fit_mapping
    from gym_transfer.mapping.fit import code_revision, mapping_class

    if learner not in LEARNERS:
        raise param_error("learner", "learned_mapping", f"one of {LEARNERS}", learner)
    opts = dict(options or {})
    npz, meta_path = _paths(Path(art.root), learner, opts)
    key = str(npz.resolve())
    if key in _MEMO:
        return _MEMO[key]
    with FileLock(npz.with_suffix(".lock")):
        if npz.exists() and meta_path.exists() and json.loads(meta_path.read_text()).get("code") == code_revision():
            cls: Any = mapping_class(learner)
            chi = cls.load(npz)
            fit_time = float(json.loads(meta_path.read_text())["fit_time_s"])
        else:
            base = art.mapping
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                # the learners' solver notes (SPGP ConvergenceWarnings) would repeat once per worker
                warnings.simplefilter("ignore")
                chi = fit_mapping(base.source_, base.target_, method=learner,
                                  random_state=int(art.meta["seeds"]["chi_fit"]), **opts)
            fit_time = time.perf_counter() - t0
            chi.save(npz)
            with atomic_write(meta_path, "w") as fh:
                json.dump({"learner": learner, "options": opts, "fit_time_s": fit_time, "code": code_revision(),
                           "random_state": int(art.meta["seeds"]["chi_fit"])}, fh, indent=2, sort_keys=True)
    _MEMO[key] = (chi, fit_time)
    return chi, fit_time


def _learned_build(ctx: RunContext, *, learner: str, mode: Literal["nearest", "simulate"],
                   mapping_options: MappingABC[str, Any], **trlspi_kwargs: Any) -> Trained:
    art = ctx.artefacts
    assert art is not None, "learned-mapping methods declare needs_artefacts=True"
    chi, fit_time = learned_mapping(art, learner, mapping_options)
    view = _ArtefactView(chi, art.source_pool, art.meta, Path(art.root), fit_time)
    trained = trlspi_method(mode, **trlspi_kwargs)(dataclasses.replace(ctx, artefacts=view))  # type: ignore[arg-type]
    trained.extra["chi_fit_time_s"] = fit_time  # this learner's fit, not the seed's χ
    return trained


def learned_method(learner: str, mode: Literal["nearest", "simulate"] = "nearest",
                   mapping_options: MappingABC[str, Any] | None = None, **trlspi_kwargs: Any) -> _Builder:
    """Builder: TrLSPI on ``n`` π*_s samples mapped by the seed's ``learner`` mapping.

    Parameters
    ----------
    learner : {"gromov-wasserstein", "dynamics"}
        A learner of :func:`~gym_transfer.mapping.fit_mapping` other than the paper's.
    mode : {"nearest", "simulate"}
    mapping_options : dict, optional
        The learner's constructor parameters (JSON-serialisable; part of the cache tag).
    **trlspi_kwargs
        ``TrLSPI`` options, as for :func:`~gym_transfer.experiments.trlspi_method`.

    Raises
    ------
    ValueError
        For a learner not in :data:`LEARNERS` or a mode other than "nearest"/"simulate".
    TypeError
        For options that are not JSON-serialisable (they go into the CSV's ``params``).
    """
    if learner not in LEARNERS:
        raise param_error("learner", "learned_method", f"one of {LEARNERS} (the paper's χ is trlspi_method's)",
                          learner)
    if mode not in ("nearest", "simulate"):
        raise param_error("mode", "learned_method", "one of 'nearest', 'simulate'", mode)
    opts = dict(mapping_options or {})
    try:
        json.dumps(opts)
    except TypeError as exc:
        raise param_error("mapping_options", "learned_method", "JSON-serialisable", opts, TypeError) from exc
    params = {"learner": learner, "mode": mode, "mapping_options": opts, **trlspi_kwargs}
    return _Builder(_learned_build, params, needs_artefacts=True)


#: name -> (builder, description), appended to the registry's built-in methods after the variants.
LEARNED: dict[str, tuple[_Builder, str]] = {
    "trlspi-gw-nearest": (
        learned_method("gromov-wasserstein", "nearest"),
        "TrLSPI nearest through χ = entropic Gromov–Wasserstein pairing + the paper's SPGP "
        "(fit_mapping('gromov-wasserstein'), same samples and seed as the seed's χ)",
    ),
    "trlspi-gw-simulate": (
        learned_method("gromov-wasserstein", "simulate"),
        "TrLSPI simulate through the Gromov–Wasserstein + SPGP χ",
    ),
    "trlspi-dynamics-nearest": (
        learned_method("dynamics", "nearest"),
        "TrLSPI nearest through the dynamics-consistent affine χ (fit_mapping('dynamics'), same samples and "
        "seed as the seed's χ)",
    ),
    "trlspi-dynamics-simulate": (
        learned_method("dynamics", "simulate"),
        "TrLSPI simulate through the dynamics-consistent affine χ",
    ),
}
