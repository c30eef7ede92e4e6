"""Running motions in the physics: the arm's position servos follow a trajectory, the gripper
opens or closes, and the simulation records what the scenarios judge by (contacts, object pose).

The arm's six actuators are Menagerie's position servos; each physics step sets their targets to
the trajectory's joints at that time. The 2F-85's one actuator takes 0 (open) to 255 (closed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from graspkit.cell.motion import Trajectory
from graspkit.cell.world import Cell

OPEN, CLOSED = 0.0, 255.0


@dataclass
class Monitor:
    """What happened while a motion ran: the largest force (N) of a robot-table/bin contact, and
    of a contact between the robot's non-pad parts and the object."""

    table_force: float = 0.0
    object_hit_force: float = 0.0
    steps: int = 0


@dataclass
class Executor:
    """Steps one cell's simulation; ``on_frame(data, label)`` is called where key frames are wanted."""

    cell: Cell
    data: object
    on_frame: Callable | None = None
    grip: float = OPEN
    monitor: Monitor = field(default_factory=Monitor)
    target: np.ndarray | None = None  # the arm's commanded joints at rest
    planning_ms: float = 0.0  # planning done between motions (kept for the trial's timing)
    #: called with the data before every physics step (the suction cup's seal and force)
    before_step: list = field(default_factory=list)

    def __post_init__(self) -> None:
        m = self.cell.model
        self._robot = np.zeros(m.ngeom, bool)
        self._robot[self.cell.robot_geoms] = True
        self._env = np.zeros(m.ngeom, bool)
        self._env[[self.cell.table_geom, *self.cell.bin_geoms]] = True
        self._obj = np.zeros(m.ngeom, bool)
        if len(self.cell.object_geoms):
            self._obj[self.cell.object_geoms] = True
        self._pad = np.zeros(m.ngeom, bool)
        self._pad[self.cell.pad_geoms] = True
        # the servos' damping over stiffness: commanding q + (kd / kp) * qdot makes them a PD
        # controller on the trajectory's position and velocity (no lag while moving)
        a = self.cell.arm_ctrl
        self._lead = -m.actuator_biasprm[a, 2] / m.actuator_gainprm[a, 0]

    @property
    def time(self) -> float:
        return float(self.data.time)

    def frame(self, label: str) -> None:
        if self.on_frame is not None:
            self.on_frame(self.data, label)

    def _step(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        import mujoco

        d = self.data
        d.ctrl[self.cell.arm_ctrl] = q if qdot is None else q + self._lead * qdot
        if self.cell.grip_ctrl >= 0:  # a cell without a gripper (the conveyor's suction cup) has -1
            d.ctrl[self.cell.grip_ctrl] = self.grip
        for f in self.before_step:
            f(d)
        mujoco.mj_step(self.cell.model, d)
        self.monitor.steps += 1
        if d.ncon:
            self._watch()

    def _watch(self) -> None:
        import mujoco

        d, m = self.data, self.cell.model
        g1, g2 = d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon]
        robot_env = (self._robot[g1] & self._env[g2]) | (self._robot[g2] & self._env[g1])
        hit = ((self._robot[g1] & ~self._pad[g1] & self._obj[g2]) | (self._robot[g2] & ~self._pad[g2] & self._obj[g1]))
        f = np.zeros(6)
        for i in np.flatnonzero(robot_env | hit):
            mujoco.mj_contactForce(m, d, int(i), f)
            if robot_env[i]:
                self.monitor.table_force = max(self.monitor.table_force, abs(f[0]))
            else:
                self.monitor.object_hit_force = max(self.monitor.object_hit_force, abs(f[0]))

    def follow(self, trajectory: Trajectory, settle: float = 0.15, until: Callable | None = None) -> bool:
        """Track ``trajectory`` from the current time, then hold its end for ``settle`` seconds.
        ``until(data)``: a guarded move, stopped (and held where it is commanded) as soon as it is
        true; returns whether it stopped so."""
        dt = self.cell.model.opt.timestep
        n = int(np.ceil((trajectory.duration + settle) / dt))
        for k in range(n):
            q, q_next = trajectory.sample((k + 1) * dt), trajectory.sample((k + 2) * dt)
            self._step(q, (q_next - q) / dt)
            if until is not None and until(self.data):
                self.target = q
                return True
        self.target = trajectory.end
        return False

    def hold(self, seconds: float) -> None:
        """Keep the arm where it is commanded for ``seconds``."""
        q = self.target if self.target is not None else self.data.qpos[self.cell.arm_qpos].copy()
        for _ in range(int(round(seconds / self.cell.model.opt.timestep))):
            self._step(q)

    def set_gripper(self, value: float, seconds: float = 0.8) -> None:
        """Command the gripper (0 open .. 255 closed) and wait ``seconds`` for the fingers."""
        self.grip = float(value)
        self.hold(seconds)

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.cell.arm_qpos].copy()

    def tcp(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        return d.site_xpos[self.cell.tcp_site].copy(), d.site_xmat[self.cell.tcp_site].reshape(3, 3).copy()

    def pads_touch_object(self) -> tuple[bool, bool]:
        """Whether a right pad and a left pad each touch the object."""
        d = self.data
        right, left = set(self.cell.pad_geoms[:2].tolist()), set(self.cell.pad_geoms[2:].tolist())
        r = l = False
        for i in range(d.ncon):
            a, b = int(d.contact.geom1[i]), int(d.contact.geom2[i])
            for pad, other in ((a, b), (b, a)):
                if self._obj[other]:
                    r |= pad in right
                    l |= pad in left
        return r, l


@dataclass(frozen=True)
class OpenJaws:
    """The open 2F-85 about its TCP (m), measured in the physics by :func:`open_jaws`: the pads'
    outer faces lie ``pad_outer`` either side of the TCP along the closing line; every other part
    of the gripper (the fingers' links, its base) lies at least ``links_above`` above the TCP (along
    the approach axis), out to ``links_outer`` either side."""

    pad_outer: float
    links_above: float
    links_outer: float


def _geom_corners(m, d, g: int) -> np.ndarray:
    """World points bounding geom ``g``: a mesh's vertices, a box's corners, else its bounding box."""
    if m.geom_type[g] == 7:  # mjGEOM_MESH
        k = m.geom_dataid[g]
        local = m.mesh_vert[m.mesh_vertadr[k]:m.mesh_vertadr[k] + m.mesh_vertnum[k]]
    else:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        local = signs * (m.geom_size[g] if m.geom_type[g] == 6 else m.geom_rbound[g])
    return d.geom_xpos[g] + local @ d.geom_xmat[g].reshape(3, 3).T


@lru_cache(maxsize=1)
def open_jaws() -> OpenJaws:
    """The open gripper's shape about the TCP (see :class:`OpenJaws`), measured once with the arm at
    rest and the jaws open: what a grasp's descent must find free of the object around it."""
    from graspkit.cell.world import GRIPPER_PREFIX, _has_ancestor, build_cell

    cell = build_cell(None)
    d = cell.new_data()
    ex = Executor(cell, d)
    ex.target = d.qpos[cell.arm_qpos].copy()
    ex.grip = OPEN
    ex.hold(0.5)
    m = cell.model
    R = d.site_xmat[cell.tcp_site].reshape(3, 3)
    tcp = d.site_xpos[cell.tcp_site]
    approach, closing = R[:, 2], R[:, 1]
    pad_outer = 0.0
    links_above, links_outer = np.inf, 0.0
    pads = set(cell.pad_geoms.tolist())
    mount = m.body(GRIPPER_PREFIX + "base_mount").id
    for g in cell.robot_geoms:
        if not _has_ancestor(m, int(m.geom_bodyid[g]), mount):
            continue  # the arm and the tool changer's parts
        rel = _geom_corners(m, d, int(g)) - tcp
        below = float((rel @ approach).max())  # how far the part reaches beyond the TCP (down)
        out = float(np.abs(rel @ closing).max())
        if g in pads:
            pad_outer = max(pad_outer, out)
        else:  # the fingers' links and the gripper's base
            links_above = min(links_above, -below)
            links_outer = max(links_outer, out)
    return OpenJaws(pad_outer, links_above, links_outer)


@lru_cache(maxsize=1)
def tip_profile() -> tuple[np.ndarray, np.ndarray]:
    """How far the 2F-85's pad tips reach beyond the TCP as it closes on nothing, measured once in
    the physics: ``(gap, drop)``, the gap between the pads' inner faces (m, decreasing) and the
    tips' distance beyond the TCP along the approach axis (m). Its four-bar linkage swings the tips
    forward as they close: a grasp's height must leave room for that."""
    from graspkit.cell.world import build_cell

    cell = build_cell(None)
    d = cell.new_data()
    ex = Executor(cell, d)
    ex.target = d.qpos[cell.arm_qpos].copy()
    ex.grip = CLOSED
    m = cell.model
    gaps, drops = [], []
    for _ in range(300):
        ex.hold(m.opt.timestep)
        approach = d.site_xmat[cell.tcp_site].reshape(3, 3)[:, 2]
        closing = d.site_xmat[cell.tcp_site].reshape(3, 3)[:, 1]
        tcp = d.site_xpos[cell.tcp_site]
        reach = max(float(np.max((_geom_corners(m, d, int(g)) - tcp) @ approach)) for g in cell.pad_geoms)
        right, left = cell.pad_geoms[0], cell.pad_geoms[2]
        sep = abs(float((d.geom_xpos[right] - d.geom_xpos[left]) @ closing))
        gaps.append(sep - m.geom_size[right][1] - m.geom_size[left][1])
        drops.append(reach)
    order = np.argsort(gaps)
    return np.asarray(gaps)[order], np.asarray(drops)[order]
