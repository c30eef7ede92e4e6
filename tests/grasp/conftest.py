"""Shared fixtures of the grasp tests: small simulated scenes written in the Jacquard format."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def sim_dir(tmp_path_factory):
    """12 simulated 96x96 scenes (Jacquard files), made once per test session."""
    from graspkit.sim.tabletop import SceneConfig, write_scenes

    out = tmp_path_factory.mktemp("grasp-sim")
    write_scenes(out, 12, seed=3, config=SceneConfig(size=96))
    return out
