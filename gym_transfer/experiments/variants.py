"""Transfer variants beyond the paper: the table :data:`VARIANTS` that the method registry
reads for its built-in methods (``methods._builtin_methods``, on the registry's first use).

Each variant is TrLSPI with one or more of the options of ``InterTaskMapping`` /
``TrLSPI`` that the paper does not have (``docs/variants.md``). They were chosen on the
*tuning* seeds 1000-1009 (``benchmarks/tune_variants.py``; round 1 on 1000-1004), never on the reported
sweep's seeds 0-9.

Transfer-time options (``actions``, ``replace``, ``mix_fraction``, ...) reuse the seed's χ.
Fit-time options (``include_rewards``, ``metric``) need their own χ: :func:`variant_method`
refits it once per seed on *the same* random samples and seed as the seed's χ (so only the
option differs) and caches it next to it, ``<artefacts>/seed_k/mapping_<tag>.npz``
(a file lock keeps parallel workers from fitting it twice).
"""

from __future__ import annotations

import dataclasses
import json
import warnings
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from filelock import FileLock
from sklearn.exceptions import ConvergenceWarning

from gym_transfer.experiments.methods import (
    RunContext,
    Trained,
    _Builder,
    trlspi_method,
)

if TYPE_CHECKING:  # pragma: no cover
    from gym_transfer.mapping import InterTaskMapping

__all__ = ["variant_method", "VARIANTS"]

_MEMO: dict[str, Any] = {}


def _tag(changes: Mapping[str, Any]) -> str:
    text = json.dumps(dict(changes), sort_keys=True)
    return f"{zlib.crc32(text.encode()):08x}"


def variant_mapping(art: Any, changes: Mapping[str, Any]) -> InterTaskMapping:
    """The seed's χ refit with ``changes`` to its parameters (cached on disk and in memory).

    Same source/target samples (``art.mapping.source_``, ``target_``) and the same fit
    seed (``art.meta["seeds"]["chi_fit"]``) as the seed's own χ.
    """
    from gym_transfer.mapping import InterTaskMapping

    path = Path(art.root) / f"mapping_{_tag(changes)}.npz"
    key = str(path.resolve())
    if key in _MEMO:
        return _MEMO[key]
    # one fit per seed even with parallel workers (filelock: POSIX and Windows)
    with FileLock(path.with_suffix(".lock")):
        if path.exists():
            chi = InterTaskMapping.load(path)
        else:
            base = art.mapping
            params = base.get_params()
            params.pop("random_state")  # the fit seed below, as the seed's own χ
            params.update(changes)
            params["verbose"] = 0
            chi = InterTaskMapping(random_state=int(art.meta["seeds"]["chi_fit"]), **params)
            with warnings.catch_warnings():
                # the seed's own χ records its solver notes in meta.json; a refit's
                # (same budgets, same notes) would only repeat them once per worker
                warnings.simplefilter("ignore", ConvergenceWarning)
                chi.fit(base.source_, base.target_)
            chi.save(path)
    _MEMO[key] = chi
    return chi


@dataclass
class _ArtefactView:
    """The seed's artefacts with another χ (duck-types ``SeedArtefacts`` for the builder)."""

    mapping: InterTaskMapping
    source_pool: Any
    meta: dict[str, Any]
    root: Path
    chi_fit_time_s: float


def _variant_build(ctx: RunContext, *, mode: str, mapping_changes: Mapping[str, Any], **trlspi_kwargs: Any) -> Trained:
    art = ctx.artefacts
    assert art is not None, "variants declare needs_artefacts=True"
    if mapping_changes:
        chi = variant_mapping(art, mapping_changes)
        view = _ArtefactView(chi, art.source_pool, art.meta, Path(art.root),
                             float(sum(v for k, v in chi.fit_times_.items() if k != "total")))
        ctx = dataclasses.replace(ctx, artefacts=view)  # type: ignore[arg-type]
    return trlspi_method(mode, **trlspi_kwargs)(ctx)  # type: ignore[arg-type]


def variant_method(mode: str = "nearest", mapping_changes: Mapping[str, Any] | None = None,
                   **trlspi_kwargs: Any) -> _Builder:
    """Builder: TrLSPI with ``trlspi_kwargs`` on a χ refit with ``mapping_changes``.

    Parameters
    ----------
    mode : {"nearest", "simulate"}
    mapping_changes : dict, optional
        ``InterTaskMapping`` parameters that differ from the seed's χ (e.g.
        ``{"include_rewards": True}``); empty: the seed's χ itself.
    **trlspi_kwargs
        ``TrLSPI`` options (``actions``, ``replace``, ``mix_fraction``, ...).
    """
    params = {"mode": mode, "mapping_changes": dict(mapping_changes or {}), **trlspi_kwargs}
    return _Builder(_variant_build, params, needs_artefacts=True)


#: name -> (builder, description); the registry's built-in methods after the paper's four
#: (``methods._builtin_methods``), so ``--methods all`` includes them.
#: Chosen on tuning seeds 1000-1009 (docs/variants.md): none beat random-uniform there.
VARIANTS: dict[str, tuple[_Builder, str]] = {
    "trlspi-simulate-allactions": (
        variant_method("simulate", actions="all"),
        "TrLSPI simulate, χ for states only, both actions at each of n/2 mapped states "
        "(exact action balance; tests whether imbalance is the cause of negative transfer)",
    ),
    "trlspi-simulate-allactions-mix50": (
        variant_method("simulate", actions="all", mix_fraction=0.5),
        "n/2 samples as trlspi-simulate-allactions (n/4 mapped states) + n/2 uniform random target samples",
    ),
    "trlspi-nearest-unique-mix50": (
        variant_method("nearest", replace=False, mix_fraction=0.5),
        "n/2 nearest pool samples without replacement (the whole χ pool once n/2 >= its 2,000) "
        "+ n/2 uniform random target samples",
    ),
    "trlspi-simulate-posterior-allactions": (
        variant_method("simulate", actions="all", posterior="sample"),
        "as trlspi-simulate-allactions, but each mapped state drawn from χ's SPGP predictive Gaussian "
        "(mean + std·N(0,1), posterior_scale 1) instead of its mean, clipped into the sampling bounds",
    ),
}
