"""The paper's three conclusions, each tested on a sweep's rows (Section 6).

1. "TrLSPI has provided a better distribution of samples compared to random policy":
   control steps, transfer − baseline, averaged over the sample counts in
   ``fixed_n_window`` (the paper's examples: 2,000, 4,000, 9,000), > 0.
2. "TrLSPI converged faster provided a fixed amount of samples": LSPI iterations,
   transfer − baseline, averaged over all sample counts, < 0.
3. "TrLSPI converged faster to sub-optimal policy": LSPI wall time at the largest sample
   count (where the paper's curves meet near 1,300 steps), transfer − baseline, < 0, with
   control steps there not significantly worse (a faster run to a worse policy does not
   count). Also reported with χ's fit time added.

Each test is a paired bootstrap over seeds (:func:`~gym_transfer.experiments.stats.
paired_bootstrap`, 95%). The baseline is, at each sample count, the random scheme that is
*hardest to beat* on the metric tested (most control steps; fewest iterations; least
time) — the comparison the variants need. A transfer method's status is "holds" (interval
on the claimed side of 0), "reversed" (on the other side) or "inconclusive". The headline
verdict is over the paper's two modes: "holds" (both), "holds only in mode X", or "does
not hold".
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gym_transfer.experiments.stats import PairedTest, paired_bootstrap

__all__ = ["MethodVerdict", "Verdict", "conclusion_verdicts", "PAPER_TRANSFER_METHODS", "CLAIMS"]

PAPER_TRANSFER_METHODS = ("trlspi-nearest", "trlspi-simulate")

CLAIMS = {
    1: "TrLSPI gives a better distribution of samples than random sampling (more control steps at a fixed n)",
    2: "TrLSPI converges in fewer LSPI iterations at a fixed n",
    3: "TrLSPI converges faster (LSPI wall time) to a comparable policy",
}


@dataclass(frozen=True)
class MethodVerdict:
    """One transfer method's test for one conclusion."""

    conclusion: int
    method: str
    status: str  # "holds", "reversed", "inconclusive", "no data"
    test: PairedTest
    metric: str
    ns: tuple[int, ...]
    note: str = ""


@dataclass(frozen=True)
class Verdict:
    """The headline verdict of one conclusion."""

    conclusion: int
    claim: str
    verdict: str
    test: str
    methods: tuple[MethodVerdict, ...]


def _index(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[str, int, int], Mapping[str, Any]]:
    return {(r["method"], int(r["n_samples"]), int(r["seed"])): r for r in rows if not r.get("error")}


def _matrix(index: Mapping[tuple[str, int, int], Mapping[str, Any]], method: str, metric: str,
            ns: Sequence[int], seeds: Sequence[int]) -> np.ndarray:
    out = np.full((len(seeds), len(ns)), np.nan)
    for i, s in enumerate(seeds):
        for j, n in enumerate(ns):
            r = index.get((method, n, s))
            if r is not None:
                out[i, j] = float(r.get(metric, np.nan))
    return out


def _hardest_baseline(index: Mapping[tuple[str, int, int], Mapping[str, Any]], baselines: Sequence[str],
                      metric: str, ns: Sequence[int], seeds: Sequence[int], higher_is_better: bool) -> np.ndarray:
    """Per sample count, the baseline values of the scheme hardest to beat on ``metric``."""
    mats = [_matrix(index, b, metric, ns, seeds) for b in baselines]
    out = np.full((len(seeds), len(ns)), np.nan)
    for j in range(len(ns)):
        means = [np.nanmean(m[:, j]) if np.any(~np.isnan(m[:, j])) else np.nan for m in mats]
        if all(np.isnan(means)):
            continue
        k = int(np.nanargmax(means) if higher_is_better else np.nanargmin(means))
        out[:, j] = mats[k][:, j]
    return out


def _status(test: PairedTest, claimed_sign: int) -> str:
    if test.n_pairs < 2:
        return "no data" if test.n_pairs == 0 else "inconclusive"
    if test.sign == claimed_sign:
        return "holds"
    if test.sign == -claimed_sign:
        return "reversed"
    return "inconclusive"


def _headline(mvs: Sequence[MethodVerdict]) -> str:
    holds = [v.method for v in mvs if v.status == "holds"]
    if not mvs or all(v.status == "no data" for v in mvs):
        return "not tested (no transfer runs)"
    if len(holds) == len(mvs):
        return "holds"
    if holds:
        modes = ", ".join(m.removeprefix("trlspi-") for m in holds)
        return f"holds only in mode {modes}"
    reversed_ = [v.method for v in mvs if v.status == "reversed"]
    if reversed_:
        return f"does not hold (reversed: {', '.join(reversed_)})"
    return "does not hold (no significant difference)"


def conclusion_verdicts(
    rows: Sequence[Mapping[str, Any]],
    *,
    fixed_n_window: tuple[int, int] = (1000, 10000),
    headline_methods: Sequence[str] = PAPER_TRANSFER_METHODS,
    level: float = 0.95,
    n_boot: int = 10_000,
) -> list[Verdict]:
    """Verdicts on the paper's three conclusions from a sweep's rows.

    Parameters
    ----------
    rows : sequence of dict
        Rows as :func:`~gym_transfer.experiments.records.read_rows` gives them.
    fixed_n_window : (int, int)
        Sample counts (inclusive) of Conclusion 1's test; all counts if none fall inside.
    headline_methods : sequence of str
        Transfer methods the headline verdict is over (the paper's two modes); other
        transfer methods (variants) get their own lines only.
    level, n_boot
        Of the paired bootstrap.

    Returns
    -------
    list of Verdict
        Conclusions 1, 2, 3 in order.
    """
    from gym_transfer.experiments.methods import available_methods

    index = _index(rows)
    kinds = {r["method"]: r["kind"] for r in rows}
    # Registry order (as the report's tables), not the rows' order, which is the order runs finished in.
    order = {m: i for i, m in enumerate(available_methods())}
    methods = sorted(kinds, key=lambda m: (order.get(m, len(order)), m))
    baselines = [m for m in methods if kinds[m] == "baseline"]
    transfers = [m for m in methods if kinds[m] == "transfer"]
    ns_all = sorted({int(r["n_samples"]) for r in rows})
    seeds = sorted({int(r["seed"]) for r in rows})
    lo, hi = fixed_n_window
    ns_window = [n for n in ns_all if lo <= n <= hi] or ns_all
    kw: dict[str, Any] = {"level": level, "n_boot": n_boot}
    base_name = " / ".join(baselines) if baselines else "none"
    per: dict[int, list[MethodVerdict]] = {1: [], 2: [], 3: []}
    if not baselines or not ns_all:
        transfers = []
    for m in transfers:
        # Conclusion 1: control steps over the fixed-n window
        b = _hardest_baseline(index, baselines, "control_steps", ns_window, seeds, True)
        t = paired_bootstrap(_matrix(index, m, "control_steps", ns_window, seeds) - b, **kw)
        per[1].append(MethodVerdict(1, m, _status(t, +1), t, "control_steps", tuple(ns_window)))
        # Conclusion 2: LSPI iterations over all n
        b = _hardest_baseline(index, baselines, "lspi_iterations", ns_all, seeds, False)
        t = paired_bootstrap(_matrix(index, m, "lspi_iterations", ns_all, seeds) - b, **kw)
        conv = _matrix(index, m, "converged", ns_all, seeds)
        capped = float(np.mean(conv[~np.isnan(conv)] == 0)) if np.any(~np.isnan(conv)) else float("nan")
        note = f"{capped:.0%} of its runs stopped at max_iter without converging" if capped > 0 else ""
        per[2].append(MethodVerdict(2, m, _status(t, -1), t, "lspi_iterations", tuple(ns_all), note))
        # Conclusion 3: LSPI wall time at the largest n, to a policy not significantly worse
        top = [ns_all[-1]]
        b = _hardest_baseline(index, baselines, "lspi_time_s", top, seeds, False)
        mt = _matrix(index, m, "lspi_time_s", top, seeds)
        t = paired_bootstrap(mt - b, **kw)
        chi = _matrix(index, m, "chi_fit_time_s", top, seeds)
        t_chi = paired_bootstrap(mt + np.nan_to_num(chi) - b, **kw)
        bp = _hardest_baseline(index, baselines, "control_steps", top, seeds, True)
        perf = paired_bootstrap(_matrix(index, m, "control_steps", top, seeds) - bp, **kw)
        status = _status(t, -1)
        note = (f"with χ's fit time added: {t_chi.mean:+.3g} s [{t_chi.low:+.3g}, {t_chi.high:+.3g}]; "
                f"control steps at n={top[0]}: {perf.mean:+.0f} [{perf.low:+.0f}, {perf.high:+.0f}]")
        if status == "holds" and perf.sign < 0:
            status = "inconclusive"
            note += " — faster, but to a significantly worse policy"
        per[3].append(MethodVerdict(3, m, status, t, "lspi_time_s", tuple(top), note))

    tests = {
        1: f"paired bootstrap over seeds ({int(level * 100)}%) of mean control steps, transfer − "
           f"best of [{base_name}] per n, averaged over n in {ns_window[0] if ns_window else '-'}–"
           f"{ns_window[-1] if ns_window else '-'}",
        2: f"paired bootstrap over seeds ({int(level * 100)}%) of LSPI iterations, transfer − fewest of "
           f"[{base_name}] per n, averaged over all n",
        3: f"paired bootstrap over seeds ({int(level * 100)}%) of LSPI wall time at n = "
           f"{ns_all[-1] if ns_all else '-'}, transfer − fastest of [{base_name}]; control steps there "
           "must not be significantly worse",
    }
    out = []
    for c in (1, 2, 3):
        head = [v for v in per[c] if v.method in headline_methods] or per[c]
        out.append(Verdict(c, CLAIMS[c], _headline(head), tests[c], tuple(per[c])))
    return out
