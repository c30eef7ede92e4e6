"""Scenario bin: the truth the picks are scored with (true dimensions, paper 001's tool rule,
the target object behind a cluster, "in a bin"), the suction goal on a tilted patch, the pile's
repeatability, where to let go (the fixed spots; the bins' cameras: the lowest spot, the robot
filtered out, a full bin swapped), IK over a bin trying other arm poses before turning the tool, one two-object pile sorted end to end through the CLI (the pudding box, wider than
the 2F-85's stroke, by suction; a bottle by the gripper; a tool change between; its key frames as
an MP4), and the CLI's refusals."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

import graspkit.cell  # noqa: F401

mujoco = pytest.importorskip("mujoco")

from faultcheck import refused  # noqa: E402
from graspkit.cell import binpick  # noqa: E402
from graspkit.cell.bincell import (BIN_WALL, BINS, FLOOR_DEPTH, MANUAL_BIN, MANUAL_INNER, PLACE_MARGIN,  # noqa: E402
                                   SHOW_TCP, build_bin_cell, empty_bin, footprint, in_bin, lowest_spot,
                                   object_points, place_spot, shape_bounds, surface_under)
from graspkit.cell.objects import object_spec  # noqa: E402
from graspkit.cli.main import app  # noqa: E402
from graspkit.scene.config import ToolConfig  # noqa: E402

runner = CliRunner()


def _box_points(half, yaw, z0=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 2)]) * half
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return corners @ R.T + [0.1, 0.5, z0]


@pytest.mark.parametrize("yaw", [0.0, 0.6, 2.0])
def test_true_dimensions_of_a_turned_box(yaw):
    length, width, height = binpick.true_dimensions(_box_points((0.05, 0.03, 0.02), yaw, z0=0.01))
    assert length == pytest.approx(0.10, abs=1e-6) and width == pytest.approx(0.06, abs=1e-6)
    assert height == pytest.approx(0.05, abs=1e-9)  # its top above the table


def test_paper_001s_tool_rule_on_the_true_geometry():
    cfg = ToolConfig(gripper_opening=0.085, gripper_clearance=0.01, gripper_min_height=0.015)
    assert binpick.paper_tool((0.2, 0.074, 0.05), cfg) == "gripper"  # 74 + 10 mm <= 85 mm
    assert binpick.paper_tool((0.2, 0.076, 0.05), cfg) == "suction"  # 76 + 10 mm > 85 mm
    assert binpick.paper_tool((0.2, 0.05, 0.01), cfg) == "suction"  # too low for the fingers


def test_a_tall_object_is_lifted_until_its_bottom_clears_its_own_height():
    flat = SimpleNamespace(dimensions=np.array([0.11, 0.09, 0.04]))
    tall = SimpleNamespace(dimensions=np.array([0.09, 0.04, 0.176]))
    assert binpick.lift_for(flat) == binpick.LIFT
    assert binpick.lift_for(tall) == pytest.approx(0.176 + binpick.LIFT_CLEAR)


def test_the_lean_of_a_configuration_is_the_changer_tools_whatever_was_checked_before():
    """The tool on the flange is its own body: the lean of the path's ends (the carry limit) must be
    the tool's at those joints, not where the last collision check left it."""
    br = binpick.BinRun(["carton"], 0, 0, image_size=64)
    try:
        d = br.cell.new_data()
        br.set_tool("gripper")
        planner = br.planner
        planner.snapshot(d)
        q0 = d.qpos[br.cell.arm_qpos].copy()
        lean = q0 + [0, 0, 0, 0, 0.7, 0]  # wrist 2 turned 0.7 rad (40 degrees)
        planner.collisions(q0)  # the last check: upright
        assert np.degrees(planner.tilt(lean)) == pytest.approx(np.degrees(0.7), abs=0.1)
        planner.collisions(lean)
        assert np.degrees(planner.tilt()) == pytest.approx(np.degrees(0.7), abs=0.1)  # and as the check placed the tool
        assert np.degrees(planner.carry_limit(q0, q0, binpick.Attachment(np.eye(4), 0))) == pytest.approx(30.0)
    finally:
        br.close()


def test_a_failed_tool_gives_way_to_the_scene_jobs_other_tool():
    from graspkit.scene.pipeline import PlannedObject
    from graspkit.scene.tools import ToolChoice

    both = ToolChoice("gripper", "width fits", True, 1.0, 2.0, np.array([0.0, 0.5, 0.1]), "suction",
                      np.array([0.01, 0.5, 0.1]))
    planned = PlannedObject(0, 3, SimpleNamespace(), both)
    first, other = binpick.tool_options(planned)
    assert first is planned
    assert other.choice.tool == "suction" and np.allclose(other.choice.position, [0.01, 0.5, 0.1])
    assert other.choice.reason.startswith(binpick.FALLBACK) and other.cluster == 3
    cup_only = ToolChoice("suction", "too wide", False, 1.0, 0.0, np.zeros(3))  # no alternative named
    assert binpick.tool_options(PlannedObject(0, 3, None, cup_only)) == [PlannedObject(0, 3, None, cup_only)]
    assert binpick.tool_options(PlannedObject(0, 3, None, ToolChoice("none", "", False, 0.0, 0.0, np.zeros(3)))) == []
    # the right-tool figure judges the scene job's first choices only
    assert binpick.Pick(0, 0, tool="suction", right_tool="gripper").tool_ok is False
    assert binpick.Pick(0, 0, tool="suction", right_tool="gripper", fallback=True).tool_ok is None


def test_the_target_is_the_object_most_of_the_clusters_pixels_show():
    cell = SimpleNamespace(model=SimpleNamespace(ngeom=6), geoms_of=[np.array([1, 2]), np.array([4])])
    seg = np.array([[1, 2, 4], [4, -1, 0]])
    labels = np.array([0, 0, 0, 1, 1, -1])  # cluster 0: geoms 1, 2 (object 0) and 4 (object 1)
    assert binpick.target_object(cell, seg, labels, 0) == 0
    assert binpick.target_object(cell, seg, labels, 1) == 1  # geom 4 and nothing
    assert binpick.target_object(cell, seg, labels, 2) is None


def test_the_suction_goal_moves_onto_a_tilted_patch():
    a = np.deg2rad(30)
    n = np.array([np.sin(a), 0.0, np.cos(a)])  # a face tilted 30 deg through (0, 0.5, 0.05)
    plane = np.r_[n, -n @ [0.0, 0.5, 0.05]]
    # the scene job's goal: the centroid's x, y with the patch's highest point's height, 2 cm above
    target = SimpleNamespace(choice=SimpleNamespace(position=np.array([0.0, 0.5, 0.07])),
                             geometry=SimpleNamespace(normal=n, plane=plane))
    p, normal = binpick.suction_goal(target)
    assert abs(plane[:3] @ p + plane[3]) < 1e-12  # on the plane
    assert np.allclose(normal, n)
    R = binpick.suction_rotation(n)
    assert np.allclose(R[:, 2], -n) and np.allclose(R.T @ R, np.eye(3))  # the cup faces the patch


def test_in_a_bin_means_inside_its_walls_and_below_their_top():
    cell = build_bin_cell([object_spec("carton", np.random.default_rng(0))], image_size=64)
    d = cell.new_data()
    q = cell.object_qpos[0]
    cx, cy = BINS["plastic"]
    for z, expected in ((0.01, "plastic"), (BIN_WALL + 0.02, None)):
        d.qpos[q:q + 3] = [cx, cy, z]
        mujoco.mj_forward(cell.model, d)
        assert in_bin(cell, d, 0) == expected
    d.qpos[q:q + 3] = [0.0, 0.5, 0.01]  # on the table
    mujoco.mj_forward(cell.model, d)
    assert in_bin(cell, d, 0) is None
    mx, my = MANUAL_BIN  # the manual-sort bin: inside its (smaller) walls, not a step beyond them
    for dx, z, expected in ((0.0, 0.01, "manual"), (MANUAL_INNER + 0.01, 0.01, None), (0.0, -0.5, None)):
        d.qpos[q:q + 3] = [mx + dx, my, z]  # the last: under it, fallen through to the floor
        mujoco.mj_forward(cell.model, d)
        assert in_bin(cell, d, 0) == expected


def test_the_lowering_into_a_bin_stops_when_the_held_object_or_the_tool_touches_anything():
    rng = np.random.default_rng(0)
    cell = build_bin_cell([object_spec("carton", rng), object_spec("carton", rng)], image_size=64)
    d = cell.new_data()
    cx, cy = BINS["plastic"]
    a, b = cell.object_qpos
    d.qpos[b:b + 3] = [0.0, 0.5, 0.3]  # the other object far away, in the air
    d.qpos[a:a + 3] = [cx, cy, 0.05]  # in the air over the bin's floor: touches nothing
    mujoco.mj_forward(cell.model, d)
    assert not binpick.touch_guard(cell, 0)(d)
    d.qpos[a:a + 3] = [cx, cy, -0.001]  # on the floor of the bin (its bottom is the body's origin)
    mujoco.mj_forward(cell.model, d)
    assert binpick.touch_guard(cell, 0)(d)
    d.qpos[a:a + 3] = [cx, cy, 0.05]
    top = float(binpick.object_points(cell, d, 0)[:, 2].max())
    d.qpos[b:b + 3] = [cx, cy, top - 0.001]  # the other one lies on it
    mujoco.mj_forward(cell.model, d)
    assert binpick.touch_guard(cell, 0)(d) and binpick.touch_guard(cell, 1)(d)
    # the jaws that hold it do not count: the object pushed into a pad, nothing else near
    d.qpos[b:b + 3] = [0.0, 0.5, 0.3]
    mujoco.mj_forward(cell.model, d)
    pad = d.geom_xpos[cell.pad_geoms[0]].copy()
    d.qpos[a:a + 3] = [pad[0], pad[1], pad[2] - 0.01]
    mujoco.mj_forward(cell.model, d)
    robot = set(cell.robot_geoms.tolist())
    mine = set(cell.geoms_of[0].tolist())
    pairs = {(int(d.contact.geom1[i]), int(d.contact.geom2[i])) for i in range(d.ncon)}
    assert any((g1 in mine and g2 in robot) or (g2 in mine and g1 in robot) for g1, g2 in pairs)
    assert not binpick.touch_guard(cell, 0)(d)
    # but the jaws running into another object do: the cell feels that too
    d.qpos[a:a + 3] = [0.0, 0.5, 0.3]
    d.qpos[b:b + 3] = [pad[0], pad[1], pad[2] - 0.01]
    mujoco.mj_forward(cell.model, d)
    assert binpick.touch_guard(cell, 0)(d)


def test_the_place_spot_keeps_the_held_objects_footprint_inside_the_walls():
    inner, c = 0.13, (0.47, 0.25)
    small = ((-0.02, -0.02), (0.02, 0.02))
    # a small object goes to the sent-th spot of the five, scaled to the bin (here 1:1)
    assert place_spot(c, inner, small, 0) == pytest.approx((0.41, 0.19))
    assert place_spot(c, inner, small, 1) == pytest.approx((0.53, 0.31))
    assert place_spot(c, inner, small, 4) == pytest.approx((0.47, 0.25))
    # a 17.5 cm box held at its middle (reach 9.5 cm): at +-6 cm it would stand 2.5 cm over a wall,
    # so only the middle spot keeps it inside (9.5 cm <= 13 - 1 cm)
    box = ((-0.095, -0.095), (0.095, 0.095))
    assert all(place_spot(c, inner, box, k) == pytest.approx(c) for k in range(5))
    # held off its middle: the spot that centres the footprint over the floor, wider than it or not
    lopsided = ((-0.02, -0.05), (0.20, 0.05))
    assert place_spot(c, inner, lopsided, 2) == pytest.approx((0.47 - 0.09, 0.25))
    # the smaller manual bin scales the spots: 0.06 x 9 / 13
    assert place_spot(c, 0.09, small, 1) == pytest.approx((0.47 + 0.06 * 9 / 13, 0.25 + 0.06 * 9 / 13))
    # a footprint that just fits at a corner spot is taken there, 1 mm more is not
    edge = 0.13 - PLACE_MARGIN - 0.06
    assert place_spot(c, inner, ((-edge, -edge), (edge, edge)), 0) == pytest.approx((0.41, 0.19))
    assert place_spot(c, inner, ((-edge - 0.001, -edge), (edge, edge)), 0) == pytest.approx(c)


def _bin_floor(c, inner, n=105):
    g = np.linspace(-inner, inner, n)
    return np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + c


def test_the_surface_under_a_disc_ignores_a_stray_pixel_and_is_unknown_where_nothing_is_seen():
    floor = np.c_[_bin_floor(np.array([0.0, 0.0]), 0.05, 41), np.zeros(41 * 41)]
    spiked = np.vstack([floor, [[0.0, 0.0, 0.5]]])
    assert surface_under(spiked, (0.0, 0.0), 0.03) == pytest.approx(0.0)  # 1 of ~450 points: above the 98th
    assert np.isinf(surface_under(floor, (0.3, 0.3), 0.03))  # no point within 3 cm


def test_the_lowest_spot_is_on_the_floor_the_bin_camera_sees_beside_a_box():
    c, inner, radius = np.array([0.47, 0.25]), 0.13, 0.05
    xy = _bin_floor(c, inner)
    seen = np.c_[xy, np.where(xy[:, 0] < c[0], 0.08, 0.0)]  # a box 8 cm tall over the bin's -x half
    x, y, h = lowest_spot(c, inner, radius, seen)
    # the spots (2 cm apart, symmetric about the middle: offsets +-0.01 ... +-0.07, the disc 1 cm
    # inside the walls) whose disc misses the box: x offsets 0.05 and 0.07; nearest the middle: 0.05
    assert h == pytest.approx(0.0) and x == pytest.approx(c[0] + 0.05) and abs(y - c[1]) == pytest.approx(0.01)
    # a level bin: one of the four spots next to the middle; a disc wider than the floor: the middle
    x, y, _ = lowest_spot(c, inner, radius, np.c_[xy, np.zeros(len(xy))])
    assert abs(x - c[0]) == pytest.approx(0.01) and abs(y - c[1]) == pytest.approx(0.01)
    assert lowest_spot(c, inner, 0.125, seen)[:2] == pytest.approx(tuple(c))


def test_a_bin_filled_from_its_walls_takes_the_level_spot_farthest_from_its_middle():
    c, inner, radius = np.array([0.47, 0.25]), 0.13, 0.05
    xy = _bin_floor(c, inner)
    level = np.c_[xy, np.zeros(len(xy))]
    # spots 2 cm apart, the disc 1 cm inside the walls: offsets +-0.01 ... +-0.07; the first corner
    x, y, h = lowest_spot(c, inner, radius, level, prefer="wall")
    assert h == pytest.approx(0.0) and (x - c[0], y - c[1]) == pytest.approx((-0.07, -0.07))
    # a box 8 cm tall over the -x half: the level spots are x offsets 0.05 and 0.07; the farthest corner
    seen = np.c_[xy, np.where(xy[:, 0] < c[0], 0.08, 0.0)]
    x, y, h = lowest_spot(c, inner, radius, seen, prefer="wall")
    assert h == pytest.approx(0.0) and (x - c[0], y - c[1]) == pytest.approx((0.07, -0.07))
    with pytest.raises(ValueError, match="prefer"):
        lowest_spot(c, inner, radius, seen, prefer="left")


def test_a_long_objects_footprint_finds_room_beside_a_tall_object_where_its_disc_reads_the_bin_full():
    # the twenty-seventh session's swaps: one bottle standing 18 cm tall 6 cm off the middle of a
    # bin (floor half side 13 cm), a held object 20 x 6 cm, its farthest point 10.4 cm from the TCP
    c, inner = np.array([0.47, 0.25]), 0.13
    xy = _bin_floor(c, inner, 261)  # 1 mm apart
    post = np.linalg.norm(xy - (c + [0.06, 0.0]), axis=1) <= 0.03
    seen = np.c_[xy, np.where(post, 0.18, 0.0)]
    held = np.array([[sx * 0.10, sy * 0.03] for sx in (-1, 1) for sy in (-1, 1)])
    disc = float(np.linalg.norm(held, axis=1).max())
    assert lowest_spot(c, inner, disc, seen)[2] == pytest.approx(0.18)  # every spot's disc covers the bottle
    along_x = footprint(held)  # grown by PLACE_MARGIN: 22 x 8 cm
    lo, hi = shape_bounds(along_x)
    assert lo == pytest.approx([-0.11, -0.04], abs=1e-3) and hi == pytest.approx([0.11, 0.04], abs=1e-3)
    # along x it keeps 1 cm inside the walls with the TCP within +-1 cm of the middle; along y +-8 cm:
    # the spots 2 cm apart, centred (offsets 0, +-0.02, ... +-0.08); clear of the bottle (y 3 cm either
    # side of the middle) only at |y| >= 0.08 (the footprint reaches 4 cm): the lowest, nearest the middle
    x, y, h = lowest_spot(c, inner, along_x, seen)
    assert h == pytest.approx(0.0) and abs(y - c[1]) == pytest.approx(0.08) and abs(x - c[0]) <= 0.01 + 1e-9
    # turned a quarter (along y): x offsets -0.08 ... 0.08 (y +-0.01); clear where its +x edge (4 cm
    # out) stays short of the bottle's side (3 cm off the middle): x <= -0.02, the nearest -0.02
    along_y = footprint(held[:, ::-1])
    x, y, h = lowest_spot(c, inner, along_y, seen)
    assert h == pytest.approx(0.0) and x - c[0] == pytest.approx(-0.02) and abs(y - c[1]) == pytest.approx(0.01)
    # a footprint wider than the floor along one axis is centred along it
    wide = footprint(np.array([[-0.15, -0.02], [0.13, 0.02]]))
    x, _, _ = lowest_spot(c, inner, wide, seen)
    assert x - c[0] == pytest.approx(0.01, abs=1e-6)  # the middle of its bounds (-0.16 .. 0.14) over the bin's


def test_a_footprint_of_no_points_or_of_broken_points_is_refused():
    for bad in (np.zeros((0, 2)), np.array([[0.0, 0.01], [np.nan, 0.02]])):
        with pytest.raises(ValueError, match="footprint: expected finite"):
            footprint(bad)
    # one point still has a footprint: the margin's disc about it
    lo, hi = shape_bounds(footprint(np.array([[0.02, -0.01]])))
    assert lo == pytest.approx([0.02 - PLACE_MARGIN, -0.01 - PLACE_MARGIN], abs=1e-4)
    assert hi == pytest.approx([0.02 + PLACE_MARGIN, -0.01 + PLACE_MARGIN], abs=1e-4)


def test_held_footprints_turn_with_the_tool():
    import mujoco

    from graspkit.cell.motion import top_down_rotation

    br = binpick.BinRun(["carton"], 0, 0, image_size=64)
    try:
        cell, d = br.cell, br.cell.new_data()
        mujoco.mj_forward(cell.model, d)
        tcp = d.site_xpos[cell.tcp_site].copy()
        a = cell.object_qpos[0]
        d.qpos[a:a + 7] = [tcp[0] + 0.05, tcp[1], tcp[2] - 0.2, 1, 0, 0, 0]  # 5 cm off the TCP along world x
        mujoco.mj_forward(cell.model, d)
        rel = object_points(cell, d, 0)[:, :2] - tcp[:2]
        closing = d.site_xmat[cell.tcp_site].reshape(3, 3)[:, 1]
        now = float(np.arctan2(closing[1], closing[0]))
        assert top_down_rotation(now) == pytest.approx(d.site_xmat[cell.tcp_site].reshape(3, 3), abs=2e-3)  # home: within 0.1 deg of straight down
        same, quarter, half = binpick.held_footprints(cell, d, object_points(cell, d, 0),
                                                      [now, now + np.pi / 2, now + np.pi])
        lo, hi = shape_bounds(same)
        assert lo == pytest.approx(rel.min(axis=0) - PLACE_MARGIN, abs=1e-3)
        assert hi == pytest.approx(rel.max(axis=0) + PLACE_MARGIN, abs=1e-3)
        turned = rel @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # (x, y) -> (-y, x): a quarter turn about z
        assert shape_bounds(quarter)[0] == pytest.approx(turned.min(axis=0) - PLACE_MARGIN, abs=1e-3)
        assert shape_bounds(half)[1] == pytest.approx(-rel.min(axis=0) + PLACE_MARGIN, abs=1e-3)
    finally:
        br.close()


def test_the_bin_camera_sees_a_box_in_the_bin_not_the_arm_above_it_and_a_swap_empties_the_bin():
    from graspkit.cell.camera import CameraRig
    from graspkit.cell.objects import ObjectSpec, Primitive
    from graspkit.cell.world import HOME

    half = (0.04, 0.03, 0.025)
    box = ObjectSpec("carton", 0.1, (0.6, 0.4, 0.2, 1), parts=(Primitive("box", half, (0, 0, half[2]), 0.1),),
                     source="procedural", material="carton")
    cell = build_bin_cell([box], image_size=64)
    rig = CameraRig(cell.model, cell.bin_cameras["carton"], size=96)
    try:
        d = cell.new_data()
        c = np.array(BINS["carton"])
        a = cell.object_qpos[0]
        d.qpos[a:a + 7] = [c[0] - 0.06, c[1], 0.0, 1, 0, 0, 0]  # on the floor, 6 cm to the -x side
        planner = binpick.Planner(cell, binpick.Kinematics("gripper"))
        planner.snapshot(d)
        # the arm over the bin's +y side, the TCP 35 cm above its floor: in view of the bin's camera
        d.qpos[cell.arm_qpos] = binpick.reach(planner, [c[0], c[1] + 0.10, 0.35], 0.0, [HOME])
        mujoco.mj_forward(cell.model, d)
        seen = binpick.bin_view(cell, rig, d)
        top = float(object_points(cell, d, 0)[:, 2].max())
        assert top == pytest.approx(0.05)
        assert surface_under(seen, (c[0] - 0.06, c[1]), 0.02) == pytest.approx(top, abs=0.003)
        assert surface_under(seen, (c[0] + 0.07, c[1]), 0.02) == pytest.approx(0.0, abs=0.003)
        # over the floor, nothing higher than the box: the arm (its TCP at 0.35 m) is filtered out
        # (at the picture's edges the camera sees the walls' inner faces, 13 cm from the middle)
        floor = np.all(np.abs(seen[:, :2] - c) < 0.125, axis=1)
        assert seen[floor, 2].max() < top + 0.005
        x, _, h = lowest_spot(c, 0.13, 0.04, seen)
        assert h == pytest.approx(0.0, abs=0.003) and x - 0.04 >= c[0] - 0.06 + half[0]  # beside the box
        # the swap: the box is taken out of the bin and counted by the caller; the bin's floor is clear
        assert in_bin(cell, d, 0) == "carton" and empty_bin(cell, d, "carton") == [0]
        for _ in range(200):
            mujoco.mj_step(cell.model, d)
        assert in_bin(cell, d, 0) is None
        assert object_points(cell, d, 0)[:, 2].min() == pytest.approx(-FLOOR_DEPTH, abs=0.003)  # on the floor
        assert surface_under(binpick.bin_view(cell, rig, d), (c[0] - 0.06, c[1]), 0.02) == pytest.approx(0.0, abs=0.003)
    finally:
        rig.close()


def test_a_bin_filled_near_its_rim_is_swapped_before_the_place_and_its_contents_counted():
    br = binpick.BinRun(["carton", "carton"], 0, 0, image_size=64)
    try:
        cell, d = br.cell, br.cell.new_data()
        c = np.array(BINS["carton"])
        a = cell.object_qpos[0]
        d.qpos[a:a + 7] = [c[0], c[1], BIN_WALL - 0.03 - 2 * cell.objects[0].parts[0].size[2], 1, 0, 0, 0]
        mujoco.mj_forward(cell.model, d)  # a carton whose top is 3 cm under the rim, in the middle
        top = float(object_points(cell, d, 0)[:, 2].max())
        assert top == pytest.approx(BIN_WALL - 0.03)
        x, y, surface, swapped, turn = binpick.choose_place(br, d, "carton", None, [0.12])
        # the disc (12 cm) covers the middle: the surface is the carton's top, within the headroom
        assert swapped and br.emptied == {0: "carton"} and in_bin(cell, d, 0) is None and turn == 0
        assert surface == pytest.approx(0.0, abs=0.003) and (x, y) == pytest.approx(tuple(c))  # seen again: empty
        # the same bin with the carton 3 cm lower (6 cm under the rim) is not full
        d.qpos[a:a + 7] = [c[0], c[1], BIN_WALL - 0.06 - 2 * cell.objects[0].parts[0].size[2], 1, 0, 0, 0]
        mujoco.mj_forward(cell.model, d)
        br.emptied.clear()
        _, _, surface, swapped, _ = binpick.choose_place(br, d, "carton", None, [0.12])
        assert not swapped and surface == pytest.approx(BIN_WALL - 0.06, abs=0.003) and not br.emptied
    finally:
        br.close()


def test_over_a_bin_another_seeds_arm_pose_is_tried_before_the_tool_is_turned():
    """Over the plastic bin, the IK solution nearest the arm's pose at the camera station puts the
    upper arm into the bin's wall; reach() must find another solution at the same turn of the tool
    (before, it turned the tool; in a bin run, at every turn the nearest collided and the pick was
    given up as unreachable)."""
    from graspkit.cell.motion import rotation_angle, top_down_rotation
    from graspkit.cell.world import HOME

    br = binpick.BinRun([], 0, 0, image_size=64)
    try:
        d = br.cell.new_data()
        br.changer.reset(d)
        br.set_tool("gripper")
        br.planner.snapshot(d)
        yaw, p = -0.5, np.array([-0.47, 0.25, 0.291])
        q_show = binpick.reach(br.planner, SHOW_TCP, yaw, [HOME])
        nearest = br.planner.kin.inverse(p, top_down_rotation(yaw), seeds=[q_show, HOME])
        assert br.planner.collisions(nearest)  # the case: the nearest solution collides
        q = binpick.reach(br.planner, p, yaw, [q_show])
        assert not br.planner.collisions(q)
        pos, R = br.planner.kin.forward(q)
        assert np.linalg.norm(pos - p) < 1e-3 and np.degrees(rotation_angle(R, top_down_rotation(yaw))) < 1.0
    finally:
        br.close()


@pytest.mark.slow
def test_an_unsure_answer_is_set_aside_in_the_manual_bin():
    from types import SimpleNamespace

    class Unsure:  # a material job that is never sure: every object must go to the manual-sort bin
        def predict(self, image):
            assert image.ndim == 3 and image.shape[2] == 3
            return SimpleNamespace(material="carton", confidence=0.55, unsure=True)

    run = binpick.run_bin(0, 0, Unsure(), names=["carton"], image_size=96, verify=False)
    (p,) = [p for p in run.picks if p.predicted is not None]
    assert p.destination == p.landed == "manual" and p.success and p.right_bin is None, p
    assert run.objects[0]["bin"] == "manual"
    s = binpick.summarise([run])
    assert s["clearance"] == 1.0 and s["set_aside"] == 1 and s["set_aside_rate"] == 1.0
    assert s["right_bin_rate"] is None and s["sorted_right_rate"] == 0.0
    # without manual sorting the same answer is placed by its guess, the carton bin
    run = binpick.run_bin(0, 0, Unsure(), names=["carton"], image_size=96, verify=False, manual_sort=False)
    (p,) = [p for p in run.picks if p.predicted is not None]
    assert p.destination == p.landed == "carton" and p.right_bin is True


def test_an_object_lost_on_the_way_to_the_camera_is_a_drop_not_a_classification(monkeypatch):
    """Let go (gripper open, vacuum off) while the arm waits at the camera station: the pick ends
    as dropped before the material job is asked, instead of classifying an empty picture and
    planning the place from where the object fell."""
    from types import SimpleNamespace

    from graspkit.cell.execute import OPEN, Executor

    asked = []

    class Material:
        def predict(self, image):
            asked.append(image.shape)
            return SimpleNamespace(material="carton", confidence=0.99, unsure=False)

    hold = Executor.hold

    def let_go_at_the_station(self, seconds):
        if seconds == 0.3 and self.tcp()[0][1] < 0.0:  # the pause at the camera station (y -0.22 m)
            self.grip = OPEN
            for f in self.before_step:
                if hasattr(getattr(f, "__self__", None), "vacuum"):
                    f.__self__.vacuum = False
        hold(self, seconds)

    monkeypatch.setattr(Executor, "hold", let_go_at_the_station)
    run = binpick.run_bin(0, 0, Material(), names=["carton"], image_size=96, verify=False)
    lifted = [p for p in run.picks if p.lifted]
    assert lifted, run.picks  # (the first pick at this size misses; a later one lifts it)
    for p in lifted:
        assert p.cause == "dropped" and "lost on the way to the camera" in p.reason, p
        assert p.predicted is None
    assert not asked and run.objects[0]["bin"] is None


def test_the_station_lamp_exposes_the_backdrop_at_its_albedo():
    from graspkit.cell.bincell import BACKDROP_RGBA

    br = binpick.BinRun(["carton"], seed=0, run=0, image_size=64)
    try:
        img = br.classify_rig.view(br.cell.new_data(), br.cell.classify_camera)
    finally:
        br.close()
    middle = img[40:120, 40:120].reshape(-1, 3).mean(axis=0)
    # the arm is at home, out of the picture: the middle is the board, lit to its albedo (0.86 -> 219)
    assert np.allclose(middle, np.array(BACKDROP_RGBA[:3]) * 255, atol=12), middle


def test_a_drawn_pile_is_half_carton_half_plastic_on_average():
    from graspkit.cell.objects import MATERIAL

    names = binpick.pile_names(np.random.default_rng(0), 2000)
    share = np.mean([MATERIAL[n] == "carton" for n in names])
    assert abs(share - 0.5) < 0.04 and set(names) == set(binpick.DEFAULT_BIN)


def test_the_pile_repeats_with_the_seed():
    def pile(seed):
        br = binpick.BinRun(["carton", "bottle", "009_gelatin_box"], seed=seed, run=0, image_size=96)
        try:
            d = br.cell.new_data()
            binpick.drop_pile(br, d, np.random.default_rng([seed, 0]))
            return d.qpos[br.cell.object_qpos[0]:].copy()
        finally:
            br.close()

    a, b, c = pile(4), pile(4), pile(5)
    assert np.array_equal(a, b) and not np.allclose(a, c)


@pytest.mark.slow
def test_cli_bin_sorts_a_two_object_pile_with_both_tools(tmp_path):
    out = tmp_path / "bin"
    r = runner.invoke(app, ["cell", "run", "--scenario", "bin", "--trials", "1", "--seed", "0",
                            "--objects", "008_pudding_box,bottle", "--out", str(out), "--json", "--video",
                            "--station"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    for key in ("scenario", "trials", "success_rate", "per_object", "clearance", "attempts_per_object",
                "right_tool_rate", "right_bin_rate", "picks_per_hour_sim", "perception_ms", "classify_ms"):
        assert key in s
    assert s["scenario"] == "bin" and s["trials"] == 1 and s["objects"] == 2
    picks = {p["object"]: p for p in map(json.loads, (out / "picks.jsonl").read_text().splitlines())}
    box, bottle = picks["008_pudding_box"], picks["bottle"]
    # the pudding box lies flat, 89 mm wide: too wide for the stroke, so suction; the bottle fits the jaws
    assert box["tool"] == box["right_tool"] == "suction" and box["grasp"]["seal"] == 1.0
    assert bottle["tool"] == bottle["right_tool"] == "gripper"
    assert box["material"] == "carton" and bottle["material"] == "plastic"
    for p in picks.values():  # each lies in the bin the material job named, or the manual one when it was unsure;
        # right bin = named its true material (None when set aside)
        assert p["success"] and p["landed"] == p["destination"] == ("manual" if p["unsure"] else p["predicted"]), p
        assert p["right_bin"] == (None if p["unsure"] else p["predicted"] == p["material"])
        assert p["perception_ms"] > 0 and p["classify_ms"] > 0 and p["execution_s"] > 5
    assert s["clearance"] == 1.0 and s["attempts_per_object"] == 1.0 and s["tool_changes"] == 2
    assert s["stops"]["clear"] == 1
    sorted_ = [p for p in picks.values() if p["right_bin"] is not None]
    assert s["set_aside"] == 2 - len(sorted_)
    assert s["right_bin_rate"] == (pytest.approx(sum(p["right_bin"] for p in sorted_) / len(sorted_)) if sorted_
                                   else None)
    # every pick went to its object, so each has the camera's verdict: both left the pile, both are
    # judged picked, and the summary's counts are those of the lines
    for p in picks.values():
        assert p["verified"] is True and p["left_pile"] is True and p["verify"]["removed_share"] >= 0.5, p
    v = s["verification"]
    assert v["picks"] == 2 and v["against_success"]["tn"] == 2 and v["against_success"]["fp_rate"] == 0.0
    assert v["against_success"]["fn_rate"] is None and v["out_of_view_failures"] == 0
    assert len(list((out / "images").glob("*verify.png"))) == 2
    html = (out / "index.html").read_text()
    frames = sorted((out / "images").glob("key-frames*.png"))
    assert "Key frames" in html and list((out / "images").glob("*classify.png"))
    import cv2

    cap = cv2.VideoCapture(str(out / "video.mp4"))  # the key frames, one video frame each
    n = 0
    while cap.read()[0]:
        n += 1
    assert s["video"] == str(out / "video.mp4") and n == len(frames) > 0
    # --station: each classification picture, filed under its object's true material, as the station saw it
    kept = sorted((out / "station").rglob("*.png"))
    assert s["station"] == str(out / "station") and s["material_model"] == "material-station"
    assert sorted((p.parent.name, p.name) for p in kept) == sorted(
        (q["material"], f"s0-r0-a{q['attempt']}.png") for q in picks.values())
    shot = cv2.imread(str(kept[0]))
    assert shot.shape == (160, 160, 3) and shot.std() > 5


@pytest.mark.parametrize("args,names", [
    (["--objects", "025_mug"], ["--objects", "025_mug", "neither carton nor plastic"]),
    (["--pile", "0"], ["--pile"]),
    (["--model", "grasp-default"], ["--model", "grasp model", "material model"]),
    (["--model", "no_such_model"], ["--model", "no_such_model"]),
])
def test_cli_bin_refuses_bad_input_naming_the_option(tmp_path, args, names):
    r = runner.invoke(app, ["cell", "run", "--scenario", "bin", "--out", str(tmp_path / "o"), *args])
    refused(r, *names)
    assert not (tmp_path / "o" / "summary.json").exists()


def test_the_cells_material_model_is_the_default_fine_tuned_on_its_station():
    """The bin cell sorts with material-station: material-default's classes and preprocessing (an
    --init fine-tune keeps both), trained on the station's pictures, whose card says so."""
    from graspkit.cell.binpick import MATERIAL_MODEL
    from graspkit.nn.bundle import read_config
    from graspkit.nn.contract import resolve_bundle

    station, default = (read_config(resolve_bundle(n, "")) for n in (MATERIAL_MODEL, "material-default"))
    assert MATERIAL_MODEL == "material-station" and station["job"] == default["job"] == "material"
    assert station["classes"] == default["classes"] and station["preprocessing"] == default["preprocessing"]
    assert station["architecture"] == default["architecture"]
    card = (resolve_bundle(MATERIAL_MODEL, "") / "card.md").read_text()
    assert "Fine-tuned from `material-default`" in card and "STATION" in card
