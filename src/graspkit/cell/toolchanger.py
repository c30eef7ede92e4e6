"""The tool changer: the 2F-85 gripper and the suction tool wait on a rack; the arm fetches one.

Each tool is a free body (:func:`tool_spec`: a changer plate whose face is the frame ``mount``,
and the tool beneath it) with two weld equality constraints between sites: ``lock_<tool>``
(the UR5e's flange ``attachment_site`` to the tool's ``mount``, the changer's lock) and
``rack_<tool>`` (the rack slot's site to the tool's ``mount``: the stand's locating pins, which
in a real stand hold the tool by its plate). Exactly one of the two is active. A change
(:func:`change_tool`) is motion in the physics: a planned path above the slot of the tool on the
arm, a straight descent until the flange face sits on the slot's pose, the lock opened and the
stand's pins engaged (:data:`LOCK_S` of simulated time), a straight rise, a planned path above
the other tool's slot, a descent, the lock closed, a rise. While a tool is on the flange the
controller carries its weight (gravity compensation on its bodies, as a UR controller is told the
payload of the tool it changes to); on the rack it has none.

The IK of each tool uses the UR5e with that tool locked on rigidly (:func:`tool_robot_spec`,
same names under the same prefix), so the TCP the planner aims is the TCP the physics carries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.cell.motion import Attachment, Kinematics, Planner, time_parameterise
from graspkit.cell.world import _apply_contact, arm_spec, gripper_spec

TOOLS = ("gripper", "suction")
PREFIX = {"gripper": "gt_", "suction": "st_"}
TCP_SITES = {"gripper": "gt_g_pinch", "suction": "st_tcp"}
PLATE = 0.008  # m, the gripper's changer plate
#: rack slot of each tool: the (x, y) of its mount (the plate's face), facing down at RACK_HEIGHT
RACK_SLOTS = {"gripper": (-0.45, -0.12), "suction": (-0.45, -0.32)}
RACK_HEIGHT = 0.30
DOCK_ABOVE = 0.10  # m above the slot where the descent to lock starts
LOCK_S = 0.5  # s of simulated time to open or close the changer's lock
FLANGE_BODIES = ("wrist_3_link", "wrist_2_link")  # may touch a locked tool: their contacts are excluded


def gripper_tool_spec():
    """The 2F-85 on a changer plate: first body ``tool`` with its frame on the plate's face."""
    import mujoco

    spec = mujoco.MjSpec()
    _apply_contact(spec)
    tool = spec.worldbody.add_body(name="tool")
    tool.add_site(name="mount")
    tool.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.04, PLATE / 2, 0],
                  pos=[0, 0, PLATE / 2], mass=0.2, rgba=[0.25, 0.25, 0.28, 1])
    tool.add_site(name="flange_side", pos=[0, 0, PLATE]).attach_body(gripper_spec().worldbody.first_body(), "g_", "")
    return spec


def tool_spec(tool: str):
    from graspkit.cell.suction import BELLOWS_TRAVEL, suction_tool_spec

    if tool not in TOOLS:
        raise ValueError(f"unknown tool {tool!r}; tools: {', '.join(TOOLS)}")
    # the bin cell's 30 mm cup is a bellows cup (its lip follows curved plastic)
    return gripper_tool_spec() if tool == "gripper" else suction_tool_spec(travel=BELLOWS_TRAVEL)


def tool_robot_spec(tool: str):
    """The UR5e with ``tool`` locked rigidly on its flange (for IK), gravity-compensated."""
    arm = arm_spec()
    arm.site("attachment_site").attach_body(tool_spec(tool).worldbody.first_body(), PREFIX[tool], "")
    for body in arm.bodies:
        body.gravcomp = 1.0
    if tool == "suction":  # the cup's spring and swivel at rest: IK aims the TCP of the cup at rest
        for j in [j for j in arm.joints if j.name.startswith(PREFIX[tool])]:
            arm.delete(j)
    return arm


def slot_rotation() -> np.ndarray:
    """A tool's orientation on the rack: its axis (the mount's z) pointing down."""
    return np.diag([1.0, -1.0, -1.0])


def add_rack(spec) -> None:
    """The rack and both tools on it, each with its lock and its stand weld (see the module)."""
    import mujoco

    w = spec.worldbody
    rack = w.add_body(name="rack")
    for tool in TOOLS:
        x, y = RACK_SLOTS[tool]
        # a post beside the slot and an arm reaching under the plate's rim (what the planner avoids)
        rack.add_geom(name=f"rack_post_{tool}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.015, 0.015, RACK_HEIGHT / 2],
                      pos=[x - 0.09, y, RACK_HEIGHT / 2], rgba=[0.4, 0.4, 0.45, 1])
        rack.add_geom(name=f"rack_arm_{tool}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.012, 0.004],
                      pos=[x - 0.065, y, RACK_HEIGHT - 0.016], rgba=[0.4, 0.4, 0.45, 1])
        rack.add_site(name=f"slot_{tool}", pos=[x, y, RACK_HEIGHT], quat=[0, 1, 0, 0])
        frame = w.add_frame(pos=[x, y, RACK_HEIGHT], quat=[0, 1, 0, 0])
        body = frame.attach_body(tool_spec(tool).worldbody.first_body(), PREFIX[tool], "")
        body.add_freejoint(name=f"{PREFIX[tool]}free")
        p = PREFIX[tool]
        spec.add_equality(name=f"lock_{tool}", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_SITE,
                          name1="attachment_site", name2=f"{p}mount", active=False, solref=[0.004, 1.0])
        spec.add_equality(name=f"rack_{tool}", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_SITE,
                          name1=f"slot_{tool}", name2=f"{p}mount", active=True, solref=[0.004, 1.0])
    for tool in TOOLS:
        for b in spec.bodies:
            if b.name.startswith(PREFIX[tool]):
                for other in (*FLANGE_BODIES, "rack"):
                    spec.add_exclude(bodyname1=other, bodyname2=b.name)


@dataclass
class ToolIds:
    bodies: np.ndarray  # the tool's bodies
    geoms: np.ndarray  # its colliding geoms
    qpos: int  # its free joint's qpos address
    lock: int  # equality ids
    rack: int
    tcp_site: int


class ToolChanger:
    """Which tool is on the flange, and the switch of locks and payload (:meth:`lock`, :meth:`unlock`)."""

    def __init__(self, model) -> None:
        import mujoco

        self.model = model
        self.tools: dict[str, ToolIds] = {}
        collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        for tool in TOOLS:
            p = PREFIX[tool]
            bodies = np.array([b for b in range(model.nbody) if model.body(b).name.startswith(p)])
            geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in set(bodies.tolist()) and collide[g]])
            jnt = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{p}free")
            self.tools[tool] = ToolIds(
                bodies=bodies, geoms=geoms, qpos=int(model.jnt_qposadr[jnt]),
                lock=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"lock_{tool}"),
                rack=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"rack_{tool}"),
                tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TCP_SITES[tool]))
            model.body_gravcomp[bodies] = 0.0
        self.flange_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "attachment_site")
        self.active: str | None = None

    def lock(self, data, tool: str) -> None:
        """Close the lock on ``tool`` (at its slot) and release the stand's pins; the controller takes its payload."""
        t = self.tools[tool]
        data.eq_active[t.rack], data.eq_active[t.lock] = 0, 1
        self.model.body_gravcomp[t.bodies] = 1.0
        self.active = tool

    def unlock(self, data, tool: str) -> None:
        t = self.tools[tool]
        data.eq_active[t.lock], data.eq_active[t.rack] = 0, 1
        self.model.body_gravcomp[t.bodies] = 0.0
        self.active = None

    def reset(self, data) -> None:
        """Both tools on the rack (a fresh run)."""
        for tool in TOOLS:
            self.unlock(data, tool)


def seed_towards(kin: Kinematics, xy) -> np.ndarray:
    """An IK seed: HOME with the base turned so that the flange points at ``xy``."""
    from graspkit.cell.world import HOME

    p, _ = kin.forward(HOME)
    q = HOME.copy()
    q[0] += np.arctan2(xy[1], xy[0]) - np.arctan2(p[1], p[0])
    q[0] = (q[0] + np.pi) % (2 * np.pi) - np.pi
    return q


def set_planner_tool(planner: Planner, changer: ToolChanger, tool: str | None, arm_geoms: np.ndarray,
                     kinematics: dict) -> None:
    """The planner's robot becomes the arm plus ``tool`` (carried with the TCP in its checks); the
    other tool is an obstacle on the rack."""
    robot = np.zeros(planner.model.ngeom, bool)
    robot[arm_geoms] = True
    planner.carried = []
    if tool is not None:
        t = changer.tools[tool]
        robot[t.geoms] = True
        # the tool's frame is its mount, which the lock holds on the flange's site
        planner.carried = [Attachment(np.eye(4), qpos_adr=t.qpos)]
        planner.carry_site = changer.flange_site
        planner.cell.tcp_site = t.tcp_site
    planner.robot = robot
    planner.kin = kinematics[tool]
    for other, t in changer.tools.items():
        if other != tool:
            # a tool not in use is on its slot (qpos0: where it was attached) when this one is used.
            # Left alone it stayed where the snapshot or the last check of it had put it: hanging
            # from the flange's pose of the snapshot, or at the grasp pose its own check had tried
            # on the same object, where a suction approach then collided with the ghost gripper
            planner.data.qpos[t.qpos:t.qpos + 7] = planner.model.qpos0[t.qpos:t.qpos + 7]


def change_tool(ex, planner: Planner, changer: ToolChanger, tool: str, arm_geoms, kinematics: dict,
                check_env) -> float:
    """Put the tool on the flange back on its slot (when another) and fetch ``tool``: planned paths,
    straight docking moves, the locks (see the module). Returns the wall seconds spent planning."""
    import time

    if changer.active == tool:
        return 0.0
    planning = 0.0
    R = slot_rotation()
    todo = ([(changer.active, "drop")] if changer.active is not None else []) + [(tool, "fetch")]
    for which, what in todo:
        t0 = time.perf_counter()
        x, y = RACK_SLOTS[which]
        slot = np.array([x, y, RACK_HEIGHT])
        dock_kin = kinematics[("mount", which)]
        q_now = ex.target if ex.target is not None else ex.arm_q()
        q_above = dock_kin.inverse(slot + [0, 0, DOCK_ABOVE], R, seeds=[seed_towards(dock_kin, slot), q_now])
        planner.snapshot(ex.data)
        path = planner.plan(q_now, q_above)
        saved = planner.kin
        planner.kin = dock_kin
        down = planner.line(q_above, slot, R, check=False)
        planner.kin = saved
        check_env(planner, down)
        planning += time.perf_counter() - t0
        ex.follow(time_parameterise(path))
        ex.follow(time_parameterise(down, line=True))
        if what == "drop":
            changer.unlock(ex.data, which)
            set_planner_tool(planner, changer, None, arm_geoms, kinematics)
        else:
            changer.lock(ex.data, which)
            set_planner_tool(planner, changer, which, arm_geoms, kinematics)
        ex.hold(LOCK_S)
        ex.frame(f"{what} {which}")
        ex.follow(time_parameterise(list(reversed(down)), line=True))
    return planning
