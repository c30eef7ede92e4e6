"""The jaws' span at the goal (``ToolConfig.jaw_width``): what parallel jaws must open to, measured
where they close, with the support seen beyond both ends and no neighbour in their sweep."""

import numpy as np
import pytest

from graspkit.scene.config import PlaneConfig, ToolConfig, config_from_dict
from graspkit.scene.grasp_goal import jaw_span, object_geometry
from graspkit.scene.tools import choose_tool
from graspkit.io.errors import DataFormatError

UP = np.array([0.0, 0.0, 1.0])
SUPPORT = np.array([0.0, 0.0, 1.0, 0.0])
STEP = 0.005  # the scene job's voxel
JAWS = (0.022, 0.085 / 2 + 0.01, 0.01)  # the 2F-85's pads, its sweep, the clearance


def _top(x0: float, x1: float, y0: float, y1: float, z: float) -> np.ndarray:
    """Voxel centres on the top face ``[x0, x1] x [y0, y1]`` at height ``z``."""
    x = np.arange(x0 + STEP / 2, x1, STEP)
    y = np.arange(y0 + STEP / 2, y1, STEP)
    gx, gy = np.meshgrid(x, y)
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def _floor(objects: list[tuple[float, float, float, float]], holes=()) -> np.ndarray:
    """The support seen around ``objects`` (their footprints and ``holes`` left out)."""
    f = _top(-0.3, 0.3, -0.3, 0.3, 0.0)
    out = np.zeros(len(f), bool)
    for x0, x1, y0, y1 in [*objects, *holes]:
        out |= (f[:, 0] > x0) & (f[:, 0] < x1) & (f[:, 1] > y0) & (f[:, 1] < y1)
    return f[~out]


def _lying_cylinder(x0: float, x1: float, radius: float) -> np.ndarray:
    """Voxel centres on the upper half of a cylinder lying along x on the support (what a camera
    above sees of a lying bottle)."""
    pts = _top(x0, x1, -radius, radius, 0.0)
    pts[:, 2] = radius + np.sqrt(radius**2 - pts[:, 1] ** 2)
    return pts


# a lying bottle, 180 mm long and 52 mm across, and a lower box 60 x 100 mm touching its end: one
# cluster (the scene job's merged pair) whose footprint is 240 x 100 mm
BOTTLE = (-0.09, 0.09, -0.026, 0.026)
BOX = (0.09, 0.15, -0.05, 0.05)


def test_the_jaws_span_one_object_of_a_merged_pair_where_the_footprint_is_too_wide():
    pts = np.vstack([_lying_cylinder(-0.09, 0.09, 0.026), _top(*BOX, 0.03)])
    floor = _floor([BOTTLE, BOX])
    cfg = ToolConfig(gripper_opening=0.0854)
    plain = object_geometry(pts, SUPPORT, PlaneConfig())
    assert plain.dimensions[1] > 0.09 and choose_tool(plain, UP, cfg, STEP).tool != "gripper"
    geom = object_geometry(pts, SUPPORT, PlaneConfig(), jaws=JAWS, floor=floor)
    across = np.ptp(_lying_cylinder(-0.09, 0.09, 0.026)[:, 1])  # the bottle's voxel centres across it: 45 mm
    assert geom.grip_width == pytest.approx(across, abs=1e-3)
    assert abs(geom.closing_axis @ [0, 1, 0]) > np.cos(np.radians(1))
    assert geom.position[0] < 0.09 - 0.011  # the plane's goal lies on the bottle, its strip too
    # the jaws' middle: moved across the bottle onto its axis, not along it
    np.testing.assert_allclose(geom.grip_position[:2], [geom.position[0], 0.0], atol=STEP / 2)
    choice = choose_tool(geom, UP, cfg, STEP)
    assert choice.tool == "gripper" and f"jaws' span at the goal {across:.3f} m" in choice.reason
    np.testing.assert_allclose(geom.dimensions, plain.dimensions)  # the footprint itself is unchanged


def test_a_hole_in_the_depth_is_no_end_of_the_object():
    """A 90 mm box whose points past y = 10 mm near the middle are missing (a hole in the depth,
    neither object nor support seen there): the chord across the middle would read 55 mm."""
    box = (-0.06, 0.06, -0.045, 0.045)
    pts = _top(*box, 0.04)
    hole = (-0.03, 0.03, 0.01, 0.08)
    keep = ~((pts[:, 0] > hole[0]) & (pts[:, 0] < hole[1]) & (pts[:, 1] > hole[2]))
    centre = np.array([0.0, 0.0, 0.04])
    seen = jaw_span(pts[keep], centre, np.array([0.0, 1.0, 0.0]), UP, *JAWS, np.zeros((0, 3)),
                    _floor([box], holes=[hole]))
    assert seen is None or seen[0] > 0.085  # no short chord ending at the hole
    # with the support seen where the hole was, the same points do end there (a notched object)
    notched = jaw_span(pts[keep], centre, np.array([0.0, 1.0, 0.0]), UP, *JAWS, np.zeros((0, 3)),
                       _floor([(-0.06, 0.06, -0.045, 0.01)]))
    assert notched is not None and notched[0] == pytest.approx(0.050, abs=1e-6)  # voxel centres -42.5 to 7.5 mm


def test_a_neighbour_in_the_jaws_sweep_rules_that_direction_out():
    pts = _top(*BOTTLE, 0.052)
    centre = np.array([0.0, 0.0, 0.052])
    free = jaw_span(pts, centre, np.array([0.0, 1.0, 0.0]), UP, *JAWS, np.zeros((0, 3)), _floor([BOTTLE]))
    assert free is not None and abs(free[1] @ [0, 1, 0]) > np.cos(np.radians(1))
    neighbour = (-0.03, 0.03, 0.04, 0.09)  # 14 mm beside the bottle, inside the 52.7 mm sweep
    blocked = jaw_span(pts, centre, np.array([0.0, 1.0, 0.0]), UP, *JAWS, _top(*neighbour, 0.05),
                       _floor([BOTTLE, neighbour]))
    assert blocked is None or abs(blocked[1] @ [0, 1, 0]) < np.cos(np.radians(10))
    # and object_geometry then keeps the footprint's width rather than a longer chord
    geom = object_geometry(pts, SUPPORT, PlaneConfig(), jaws=JAWS, others=_top(*neighbour, 0.05),
                           floor=_floor([BOTTLE, neighbour]))
    assert geom.grip_width == pytest.approx(geom.dimensions[1])


def test_without_a_jaw_width_the_grip_is_the_footprint_width():
    pts = _top(*BOTTLE, 0.052)
    geom = object_geometry(pts, SUPPORT, PlaneConfig())
    assert geom.grip_width == geom.dimensions[1]
    np.testing.assert_allclose(geom.closing_axis, geom.axes[1])


def test_jaw_width_in_a_config_file_is_checked():
    assert config_from_dict({"tool": {"jaw_width": None}}).tool.jaw_width is None
    assert config_from_dict({"tool": {"jaw_width": 0.022}}).tool.jaw_width == 0.022
    with pytest.raises(DataFormatError, match="tool.jaw_width"):
        config_from_dict({"tool": {"jaw_width": -0.01}})
    with pytest.raises(DataFormatError, match="tool.jaw_width"):
        config_from_dict({"tool": {"jaw_width": "wide"}})


@pytest.mark.parametrize("n", [1, 2, 5, 400])
def test_column_percentiles_are_numpys_nanpercentile(n):
    from graspkit.scene.grasp_goal import _column_percentiles

    rng = np.random.default_rng(n)
    values = rng.normal(size=(n, 37))
    values[rng.random(values.shape) < 0.5] = np.nan
    values[:, 0] = np.nan  # a column with nothing in it
    lo, hi = _column_percentiles(values, np.isfinite(values).sum(axis=0), (0.5, 99.5))
    with np.errstate(invalid="ignore"), pytest.warns(RuntimeWarning):
        ref = np.nanpercentile(values, (0.5, 99.5), axis=0)
    np.testing.assert_array_equal(lo, ref[0])
    np.testing.assert_array_equal(hi, ref[1])
