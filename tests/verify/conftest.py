"""Fixtures of the verify tests: a tiny simulated data set made once per session."""

from __future__ import annotations

import pytest

from graspkit.sim.container import SimConfig, simulate_dataset


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """Five short simulated sequences (about 28 labelled pairs) in a temporary folder; with this seed
    every part of the 70/30 (and inner 85/15) split by sequence holds both classes."""
    out = tmp_path_factory.mktemp("verify-tiny")
    simulate_dataset(out, 5, seed=4, cfg=SimConfig(picks=(5, 6)))
    return out
