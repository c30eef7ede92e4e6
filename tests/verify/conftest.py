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


@pytest.fixture
def postgres_url():
    """A PostgreSQL database for the tests (``GRASPKIT_TEST_POSTGRES``, as ``.ci/run`` exports it).

    Outside CI the tests that need it are skipped when it is unset; in CI (``CI=true``) they fail,
    so that a broken server start cannot pass as a skip.
    """
    import os

    url = os.environ.get("GRASPKIT_TEST_POSTGRES")
    if not url:
        reason = "GRASPKIT_TEST_POSTGRES is not set (a postgresql:// URL of a throwaway database; .ci/run starts one)"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"in CI the PostgreSQL tests must run: {reason}")
        pytest.skip(reason)
    return url
