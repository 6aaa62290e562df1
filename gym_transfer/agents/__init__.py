"""Agents: LSPI and its bases, SARSA(λ) with tile coding, TrLSPI, and evaluation.

- :class:`LSPI` — Least-Squares Policy Iteration (Lagoudakis & Parr 2003) on a fixed
  batch of :class:`~gym_transfer.Transitions`; :mod:`.lstdq` holds the pure solver.
- :class:`PolynomialBasis`, :class:`RBFBasis`, :class:`OneHotBasis` — state bases ψ.
- :class:`SarsaLambda` — on-line SARSA(λ) with a tile coder, for the source policy π*_s.
- :class:`TrLSPI` — Algorithm 5 of Bou Ammar et al.: LSPI on samples transferred by an
  :class:`~gym_transfer.InterTaskMapping`.
- :class:`FQI`, :class:`TrFQI` — Fitted Q Iteration with extra-trees (Ernst et al. 2005)
  and its transfer variant (Bou Ammar et al., AAMAS 2012).
- :func:`evaluate` — per-episode returns and lengths, vectorised through an env's
  ``dynamics`` when it has one.
"""

from gym_transfer.agents._common import ConvergenceWarning, NotFittedError  # noqa: F401  (home: gym_transfer.exceptions)
from gym_transfer.agents.basis import Basis, OneHotBasis, PolynomialBasis, RBFBasis, default_basis
from gym_transfer.agents.evaluation import EvalResult, evaluate
from gym_transfer.agents.fqi import FQI, TrFQI
from gym_transfer.agents.lspi import LSPI
from gym_transfer.agents.sarsa import SarsaLambda
from gym_transfer.agents.tile_coding import TileCoder  # noqa: F401  (not public API: SarsaLambda's features)
from gym_transfer.agents.trlspi import TrLSPI, transfer_diagnostics  # noqa: F401  (the latter: a kept wrapper)

# The public API. ConvergenceWarning and NotFittedError stay importable from here (their
# home is gym_transfer.exceptions), as do TileCoder and transfer_diagnostics, but are not
# part of it.
__all__ = [
    "LSPI",
    "SarsaLambda",
    "TrLSPI",
    "FQI",
    "TrFQI",
    "EvalResult",
    "evaluate",
    "Basis",
    "PolynomialBasis",
    "RBFBasis",
    "OneHotBasis",
    "default_basis",
]
