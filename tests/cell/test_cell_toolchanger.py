"""The tool changer: both tools start on the rack; a change is planned motion in the physics that
costs simulated time; afterwards the locked tool follows the flange (its mount on the flange's
site within 1 mm, while the arm moves) and the other stays in its slot; the planner's collision
model carries the locked tool where the physics has it, and puts it on its slot when the other tool
is planned; the controller carries only the locked
tool's weight."""

from __future__ import annotations

import numpy as np
import pytest

import graspkit.cell  # noqa: F401

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mink")
pytest.importorskip("ompl")

from graspkit.cell.binpick import BinRun  # noqa: E402
from graspkit.cell.execute import Executor  # noqa: E402
from graspkit.cell.motion import time_parameterise  # noqa: E402
from graspkit.cell.tabletop import _check_env  # noqa: E402
from graspkit.cell.toolchanger import PREFIX, RACK_HEIGHT, RACK_SLOTS, change_tool  # noqa: E402
from graspkit.cell.world import HOME  # noqa: E402


def _site(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)


@pytest.fixture(scope="module")
def changed():
    """A cell without objects: the suction tool fetched, the arm moved about, then the gripper fetched."""
    br = BinRun([], seed=0, run=0, image_size=64)
    cell, m = br.cell, br.cell.model
    d = cell.new_data()
    br.changer.reset(d)
    br.set_tool(None)
    ex = Executor(cell, d)
    ex.target = HOME.copy()
    ex.hold(0.5)
    flange = _site(m, "attachment_site")
    mount = {t: _site(m, PREFIX[t] + "mount") for t in PREFIX}
    rec = {"start": {t: d.site_xpos[mount[t]].copy() for t in PREFIX}}

    def gap(tool):
        return float(np.linalg.norm(d.site_xpos[flange] - d.site_xpos[mount[tool]]))

    t0 = d.time
    change_tool(ex, br.planner, br.changer, "suction", cell.arm_geoms, br.kin, _check_env)
    rec["suction_change_s"] = d.time - t0
    rec["suction_gravcomp"] = (m.body_gravcomp[br.changer.tools["suction"].bodies].copy(),
                               m.body_gravcomp[br.changer.tools["gripper"].bodies].copy())
    # the planner's model carries the tool where the physics has it
    br.planner.snapshot(d)
    br.planner.collisions(ex.target)
    root = br.changer.tools["suction"].bodies[0]
    rec["planner_vs_physics"] = float(np.linalg.norm(br.planner.data.xpos[root] - d.xpos[root]))
    # move the arm: the suction tool follows, the gripper stays
    gaps, away = [], []
    move = time_parameterise([ex.target, HOME, ex.target + np.r_[0.5, 0.3, -0.3, 0.2, 0.0, 1.0]])
    dt = m.opt.timestep
    for k in range(int(move.duration / dt)):
        q = move.sample((k + 1) * dt)
        ex._step(q, (move.sample((k + 2) * dt) - q) / dt)
        if k % 25 == 0:
            gaps.append(gap("suction"))
            away.append(float(np.linalg.norm(d.site_xpos[mount["gripper"]] - rec["start"]["gripper"])))
    ex.target = move.end
    # a gripper pick planned while the suction tool is on the flange: the suction tool is where it
    # will be then, on its slot, not hanging from the flange's pose of the snapshot
    br.planner.snapshot(d)
    br.set_tool("gripper")
    rec["ghost_hits"] = br.planner.collisions(ex.target)
    # ... and the suction tool checked again at the same pose (the scene job's other tool on the same
    # object): the gripper is back on its slot, not where its own check had put it
    br.set_tool("suction")
    rec["ghost_left"] = br.planner.collisions(ex.target)
    rec["suction_gaps"], rec["gripper_moved"] = np.array(gaps), np.array(away)
    rec["suction_far_from_slot"] = float(np.linalg.norm(d.site_xpos[mount["suction"]] - rec["start"]["suction"]))
    t0 = d.time
    change_tool(ex, br.planner, br.changer, "gripper", cell.arm_geoms, br.kin, _check_env)
    rec["gripper_change_s"] = d.time - t0
    ex.follow(time_parameterise([ex.target, HOME]))
    rec["gripper_gap"] = gap("gripper")
    rec["suction_back"] = float(np.linalg.norm(d.site_xpos[mount["suction"]] - rec["start"]["suction"]))
    rec["active"] = br.changer.active
    br.close()
    return rec


def test_both_tools_start_in_their_rack_slots(changed):
    for tool, (x, y) in RACK_SLOTS.items():
        assert np.allclose(changed["start"][tool], [x, y, RACK_HEIGHT], atol=1e-3)


def test_a_change_is_motion_that_costs_simulated_time(changed):
    assert changed["suction_change_s"] > 2.0  # from home to the slot, down, lock, up
    assert changed["gripper_change_s"] > changed["suction_change_s"]  # drop one tool, then fetch the other


def test_the_locked_tool_follows_the_flange_and_the_other_stays_on_the_rack(changed):
    assert changed["suction_gaps"].max() < 1e-3  # mount on the flange within 1 mm while the arm moves
    assert changed["suction_far_from_slot"] > 0.2  # it really left the rack
    assert changed["gripper_moved"].max() < 1e-3  # the gripper never left its slot
    assert changed["active"] == "gripper" and changed["gripper_gap"] < 1e-3
    assert changed["suction_back"] < 2e-3  # the suction tool is back in its slot


def test_the_planner_carries_the_locked_tool_and_the_controller_its_weight(changed):
    assert changed["planner_vs_physics"] < 1e-3
    assert changed["ghost_hits"] == []  # planning the other tool: the one on the flange is on its slot
    assert changed["ghost_left"] == []  # and a tool checked before is on its slot again
    on_flange, on_rack = changed["suction_gravcomp"]
    assert np.all(on_flange == 1.0) and np.all(on_rack == 0.0)
