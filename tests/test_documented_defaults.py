"""Every ``default=...`` written in the numpydoc Parameters of the core public API is the
signature's default (issue 15: a changed default — the paper's value, for most — was
caught by no test; the docstrings are the contract users read)."""

from __future__ import annotations

import inspect
import math
import re

import pytest

from gym_transfer import agents, sb3
from gym_transfer.mapping import InterTaskMapping, assign_nearest
from gym_transfer.mapping import transfer as transfer_module
from gym_transfer.mapping.spgp import SparseGP

OBJECTS = [
    agents.TrLSPI, agents.LSPI, agents.SarsaLambda, agents.evaluate, agents.PolynomialBasis, agents.RBFBasis,
    InterTaskMapping, SparseGP, assign_nearest, transfer_module.TransferOptions,
    sb3.TransferReplayBuffer, sb3.prefill_replay_buffer,
]
# "name : type, default=value" (value up to a comma / space outside parentheses)
_DEFAULT = re.compile(r"^\s*(\w+) : [^\n]*?default[= ]\s*((?:[^\s,()]|\([^)]*\))+)", re.M)


def _documented(obj) -> list[tuple[str, str]]:
    return _DEFAULT.findall(inspect.getdoc(obj) or "")


def _value(text: str):
    return eval(text.rstrip("."), {"__builtins__": {}, "sqrt": math.sqrt, "inf": math.inf})  # noqa: S307


@pytest.mark.parametrize("obj", OBJECTS, ids=lambda o: o.__name__)
def test_documented_defaults_are_the_signatures(obj):
    params = inspect.signature(obj).parameters
    pairs = [(n, v) for n, v in _documented(obj) if n in params]
    assert pairs, f"{obj.__name__}: no documented default found (the pattern no longer matches)"
    for name, text in pairs:
        assert _value(text) == params[name].default, f"{obj.__name__}({name}): documented {text}"


def test_the_check_reads_most_defaults():
    # 64 documented defaults of these objects are read (measured): the test above cannot
    # pass by reading none
    assert sum(len(_documented(o)) for o in OBJECTS) >= 60
