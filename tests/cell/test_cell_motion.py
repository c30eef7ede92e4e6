"""Motion: IK within 1 mm / 1 degree (checked by the full cell's own forward kinematics), planned
paths free of collisions (checked by MuJoCo's collision queries on a fresh state), unreachable
targets refused with a reason, and trajectories within their speed limits."""

from __future__ import annotations

import numpy as np
import pytest

import graspkit.cell  # noqa: F401

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mink")
pytest.importorskip("ompl")

from graspkit.cell import motion  # noqa: E402
from graspkit.cell.motion import Planner, Unreachable, time_parameterise, top_down_rotation  # noqa: E402
from graspkit.cell.world import BIN_CENTRE, HOME, PICK_CENTRE, build_cell  # noqa: E402


@pytest.fixture(scope="module")
def cell():
    return build_cell(None)


@pytest.fixture(scope="module")
def planner(cell):
    p = Planner(cell)
    p.snapshot(cell.new_data())
    return p


def _tcp_in_cell(cell, q):
    """The TCP pose with the arm at ``q`` in the full cell model (not the IK's robot-only model)."""
    d = cell.new_data()
    d.qpos[cell.arm_qpos] = q
    mujoco.mj_forward(cell.model, d)
    return d.site_xpos[cell.tcp_site].copy(), d.site_xmat[cell.tcp_site].reshape(3, 3).copy()


def test_ik_reaches_poses_within_1mm_and_1deg(cell, planner):
    rng = np.random.default_rng(3)
    targets = [(np.r_[PICK_CENTRE + rng.uniform(-0.1, 0.1, 2), rng.uniform(0.01, 0.25)], rng.uniform(-np.pi, np.pi))
               for _ in range(6)]
    targets.append((np.r_[BIN_CENTRE, 0.25], 0.3))
    for p, yaw in targets:
        R = top_down_rotation(yaw)
        q = planner.kin.inverse(p, R, seeds=[HOME])
        pos, rot = _tcp_in_cell(cell, q)
        assert np.linalg.norm(pos - p) <= 1e-3
        assert np.rad2deg(motion.rotation_angle(rot, R)) <= 1.0
        assert rot[:, 2] @ [0, 0, -1] > 0.999  # the approach axis points down
        assert abs(rot[:, 1] @ [np.cos(yaw), np.sin(yaw), 0]) > 0.999  # the jaws close along yaw


def test_unreachable_targets_are_refused_with_a_reason(planner):
    with pytest.raises(Unreachable, match="out of reach"):
        planner.kin.inverse([0.0, 1.3, 0.1], top_down_rotation(0.0))
    # a pose whose fingers are inside the table: IK finds it, the planner refuses it
    q = planner.kin.inverse([PICK_CENTRE[0], PICK_CENTRE[1], -0.01], top_down_rotation(0.0), seeds=[HOME])
    with pytest.raises(Unreachable, match="goal configuration collides .*table"):
        planner.plan(HOME, q)
    # from there back (a start in collision): refused naming the start, before OMPL is asked
    with pytest.raises(Unreachable, match="start configuration collides .*table"):
        planner.plan(q, HOME)


def _free_by_mujoco(cell, q) -> bool:
    d = cell.new_data()
    d.qpos[cell.arm_qpos] = q
    mujoco.mj_forward(cell.model, d)
    robot = set(cell.robot_geoms.tolist())
    for i in range(d.ncon):
        g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
        if (g1 in robot) != (g2 in robot) and d.contact.dist[i] <= 0:
            return False
    return True


def test_planned_path_around_the_bin_wall_is_collision_free(cell, planner):
    R = top_down_rotation(0.0)
    inside = planner.kin.inverse([BIN_CENTRE[0], BIN_CENTRE[1], 0.06], R, seeds=[HOME])
    outside = planner.kin.inverse([BIN_CENTRE[0], BIN_CENTRE[1] + 0.25, 0.06], R, seeds=[inside])
    assert not planner.segment_free(inside, outside)  # the straight move would go through the wall
    path = planner.plan(inside, outside, time_limit=5.0)
    assert len(path) > 2 and np.allclose(path[0], inside) and np.allclose(path[-1], outside)
    for a, b in zip(path, path[1:]):
        n = int(np.ceil(np.abs(b - a).max() / 0.005)) + 1
        assert all(_free_by_mujoco(cell, a + (b - a) * s) for s in np.linspace(0, 1, n))


def test_trajectory_stops_at_waypoints_within_speed_limits():
    w = [np.zeros(6), np.r_[1.0, 0, 0, 0, 0, 0], np.r_[1.0, -0.5, 0.3, 0, 0, 0]]
    traj = time_parameterise(w)
    dt = 1e-3
    t = np.arange(0, traj.duration + dt, dt)
    q = np.array([traj.sample(x) for x in t])
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    assert np.abs(v).max() <= motion.MAX_VELOCITY * 1.01
    assert np.abs(a).max() <= motion.MAX_ACCELERATION * 1.02
    assert np.allclose(q[0], w[0]) and np.allclose(q[-1], w[-1])
    assert np.allclose(traj.sample(traj.durations[0]), w[1])  # passes the corner at rest


def _lean_deg(cell, q) -> float:
    """How far the tool's approach axis leans from straight down, by the full cell model's kinematics."""
    _, rot = _tcp_in_cell(cell, q)
    return float(np.degrees(np.arccos(np.clip(-rot[2, 2], -1.0, 1.0))))


def test_a_carried_object_keeps_the_tool_level():
    from graspkit.cell.motion import CARRY_TILT_DEG, Attachment
    from graspkit.cell.objects import object_spec

    cell = build_cell(object_spec("carton", np.random.default_rng(0)))
    planner = Planner(cell)
    planner.snapshot(cell.new_data())
    T = np.eye(4)
    T[:3, :3], T[2, 3] = np.diag([1.0, -1.0, -1.0]), 0.03  # upright, its bottom 3 cm below the TCP
    held = Attachment(T)
    R = top_down_rotation(0.0)
    inside = planner.kin.inverse([BIN_CENTRE[0], BIN_CENTRE[1], 0.10], R, seeds=[HOME])
    outside = planner.kin.inverse([BIN_CENTRE[0], BIN_CENTRE[1] + 0.25, 0.10], R, seeds=[inside])
    assert not planner.segment_free(inside, outside, held)  # the wall is in the way: OMPL plans
    path = planner.plan(inside, outside, attached=held, time_limit=5.0)
    assert np.allclose(path[0], inside) and np.allclose(path[-1], outside)
    leans = [_lean_deg(cell, a + (b - a) * s) for a, b in zip(path, path[1:])
             for s in np.linspace(0, 1, int(np.ceil(np.abs(b - a).max() / 0.005)) + 1)]
    assert max(leans) <= CARRY_TILT_DEG + 0.01
    # a leaning arm is refused only while it carries, and a path may keep the lean it starts with
    q = HOME.copy()
    q[4] += np.deg2rad(40.0)  # wrist 2: the tool leans 40 degrees
    assert abs(_lean_deg(cell, q) - 40.0) < 0.5
    assert planner.valid(q) and planner.valid(q, held) and not planner.valid(q, held, planner.carry_limit(HOME, outside, held))
    assert planner.carry_limit(HOME, outside, None) is None
    assert np.degrees(planner.carry_limit(q, outside, held)) == pytest.approx(40.0, abs=0.5)


def test_a_held_object_may_touch_the_tool_that_holds_it_but_not_the_arm():
    from graspkit.cell.motion import Attachment
    from graspkit.cell.objects import object_spec

    cell = build_cell(object_spec("carton", np.random.default_rng(0)))
    planner = Planner(cell)
    planner.snapshot(cell.new_data())
    d = cell.new_data()
    d.qpos[cell.arm_qpos] = HOME
    mujoco.mj_forward(cell.model, d)
    T_tcp = np.eye(4)
    T_tcp[:3, :3], T_tcp[:3, 3] = d.site_xmat[cell.tcp_site].reshape(3, 3), d.site_xpos[cell.tcp_site]

    def held_at(world_point):
        T = np.eye(4)
        T[:3, 3] = world_point - [0, 0, 0.02]  # the carton's bottom just below the point: it covers it
        return Attachment(np.linalg.inv(T_tcp) @ T)

    forearm = d.xpos[mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, "forearm_link")]
    pairs = planner.collisions(HOME, held_at(forearm))
    assert any("object" in a + b for a, b in pairs)  # the carton inside the forearm is a collision
    pad = d.geom_xpos[cell.pad_geoms[0]]
    assert planner.collisions(HOME, held_at(pad)) == []  # between the jaws it is held, not colliding
