"""Footprint dimensions: the minimum-area rectangle's sides, not a PCA of unevenly seen points."""

import numpy as np
import pytest

from graspkit.scene.grasp_goal import footprint_dimensions, rectangle_2d


def _uneven_box_top(yaw: float, rng) -> np.ndarray:
    """Points on an 89 x 73 mm rectangle turned by ``yaw``, as a camera sees them: dense along one
    long side and one short side (faces turned to it), sparse elsewhere."""
    u = rng.uniform(-0.0445, 0.0445, 6000)
    v = rng.uniform(-0.0365, 0.0365, 6000)
    keep = (v > 0.02) | (u > 0.03) | (rng.random(6000) < 0.15)
    uv = np.stack([u[keep], v[keep]], axis=1)
    c, s = np.cos(yaw), np.sin(yaw)
    return uv @ np.array([[c, -s], [s, c]]).T + [0.31, -0.12]


@pytest.mark.parametrize("yaw", [0.0, 0.4, 1.1, 2.5])
def test_the_rectangle_finds_the_sides_where_a_pca_turns_away(yaw):
    rng = np.random.default_rng(int(yaw * 10))
    pts = _uneven_box_top(yaw, rng)
    dirs, extents = rectangle_2d(pts)
    side = np.array([np.cos(yaw), np.sin(yaw)])
    assert abs(dirs[0] @ side) > np.cos(np.radians(1.0))  # the length along the 89 mm side
    np.testing.assert_allclose(extents, [0.089, 0.073], atol=0.0015)
    # the density-weighted PCA of the same points turns away and reads the width wider
    centred = pts - pts.mean(axis=0)
    major = np.linalg.eigh(np.cov(centred.T))[1][:, -1]
    assert abs(major @ side) < np.cos(np.radians(3.0))
    minor = np.array([-major[1], major[0]])
    across = centred @ minor
    assert np.percentile(across, 99.5) - np.percentile(across, 0.5) > 0.075


def test_footprint_dimensions_of_a_box_standing_on_a_tilted_support():
    """Points filling a 0.20 x 0.10 x 0.05 m box on a support tilted 20 degrees: length, width and
    height in the support's frame (robust extents: the 0.5-99.5 percentiles of uniform points span
    99 % of each side, the 99.5th of the heights 99.5 % of the height), the axes in the support."""
    rng = np.random.default_rng(3)
    local = rng.uniform([-0.1, -0.05, 0.0], [0.1, 0.05, 0.05], (4000, 3))
    t = np.radians(20)
    R = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    pts = local @ R.T
    up = R @ [0, 0, 1]
    dims, axes = footprint_dimensions(pts, np.array([*up, 0.0]))
    np.testing.assert_allclose(dims, [0.99 * 0.2, 0.99 * 0.1, 0.995 * 0.05], atol=0.001)
    assert abs(axes[0] @ (R @ [1, 0, 0])) > 0.999 and abs(axes @ up).max() < 1e-9


def test_a_few_points_give_an_answer_without_a_rectangle():
    dirs, extents = rectangle_2d(np.array([[0.0, 0.0], [0.01, 0.0]]))
    assert dirs.shape == (2, 2) and extents[0] == pytest.approx(0.01, abs=1e-3)
