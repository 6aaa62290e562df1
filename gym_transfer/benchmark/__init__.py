"""When does transfer help? The benchmark of task pairs × access regimes × learners.

- :mod:`.pairs` — the task pairs (envs, π*_s, evaluation, reference mapping).
- :mod:`.config` — :class:`BenchmarkConfig`: the arms of each regime, validated before
  any run.
- :mod:`.runs` — one run → one CSV row; :mod:`.runner` — :func:`run_benchmark`
  (parallel, resumable, on the reproduction sweep's machinery).
- :mod:`.metrics` — Taylor & Stone (2009) transfer metrics, paired verdicts, and the
  aggregate statistics of Agarwal et al. (2021) through ``rliable``.
- :mod:`.plots` — the per-pair and aggregate figures.
"""

from gym_transfer.benchmark.config import BenchmarkConfig
from gym_transfer.benchmark.pairs import PAIRS, BenchmarkPair, available_pairs, get_pair, regimes_of  # noqa: F401
from gym_transfer.benchmark.runner import BenchmarkResult, read_results, run_benchmark

# The public API (PAIRS, the registry's dict, and regimes_of stay importable, not part of it).
__all__ = [
    "BenchmarkConfig",
    "BenchmarkPair",
    "BenchmarkResult",
    "available_pairs",
    "get_pair",
    "read_results",
    "run_benchmark",
]
