"""Fixtures shared by the benchmark tests."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import pytest

from gym_transfer.benchmark import pairs as pairs_mod


@pytest.fixture()
def cheap_source_policy(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A small π*_s for the pendulum (the benchmark's own is 3 FQI candidates of 2,000
    samples): the tests check the machinery, not π*_s."""
    from gym_transfer.benchmark import runs

    cheap = dataclasses.replace(pairs_mod.PAIRS["ip-to-cartpole"], source_policy_kwargs={
        "n_samples": 300, "states": "uniform", "n_estimators": 3, "max_iter": 5, "tol": 0.0})
    monkeypatch.setitem(pairs_mod.PAIRS, "ip-to-cartpole", cheap)
    runs.source_policy.cache_clear()
    runs.source_pool.cache_clear()
    yield
    runs.source_policy.cache_clear()
    runs.source_pool.cache_clear()
