"""Motion for the cell: inverse kinematics (mink), collision-free joint paths (OMPL), timing.

- :class:`Kinematics` solves for the six UR5e joints that put the gripper's TCP (the 2F-85's
  ``pinch`` site) at a pose, by mink's differential IK iterated to convergence on the robot alone,
  from several seeds; it accepts a solution within :data:`POSITION_TOL` (1 mm) and
  :data:`ANGLE_TOL` (1 degree) inside the joint limits, else raises :class:`Unreachable` with the
  reason (beyond the arm's reach, or the best error it got).
- :class:`Planner` checks configurations with MuJoCo's own collision detection in the full cell
  (robot against table, bin and object; a held object moves with the TCP and may touch only the
  gripper), tries the straight joint-space segment first and otherwise plans with OMPL's
  RRTConnect, then shortcuts the path and checks every segment at :data:`CHECK_STEP`.
- :func:`time_parameterise` turns waypoints into a trajectory that stops at each waypoint, each
  segment a minimum-jerk profile no faster than :data:`MAX_VELOCITY` / :data:`MAX_ACCELERATION`.

OMPL's random generator can be seeded once per process (``ompl.util.RNG.setSeed``); it is seeded
with a constant on first use, so a run's plans repeat as long as the trials run in the same order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from graspkit.cell.world import ARM_JOINTS, HOME, TCP_SITE, Cell, robot_spec

POSITION_TOL = 1e-3  # m
ANGLE_TOL = np.deg2rad(1.0)
MAX_VELOCITY = 1.2  # rad/s, per joint (a UR5e allows 3.14)
MAX_ACCELERATION = 2.5  # rad/s^2
CHECK_STEP = 0.02  # rad: largest joint step between two collision checks along a segment
REACH = 0.88  # m from the shoulder joint: the UR5e's 850 mm reach plus the gripper's offset in line
SHOULDER = np.array([0.0, 0.0, 0.163])
OMPL_SEED = 1
#: how far (deg) the tool's approach axis may lean from straight down on a path that carries an
#: object (or, when the path starts or ends leaning more, no further than that; see
#: CARRY_TILT_LOOSE_DEG): a held object swung sideways turns in the jaws and falls, as a real load would
CARRY_TILT_DEG = 30.0
#: the lean allowed when no path within CARRY_TILT_DEG is found (a 17.5 cm box hanging from the
#: jaws found none from the camera station to its bin within 30 or 45 degrees, one within 60)
CARRY_TILT_LOOSE_DEG = 60.0
ARM_LAST_LINK = "wrist_3_link"  #: Menagerie's UR5e: the tools hang below it
PLAN_TIME = 2.0  # s OMPL may search for a path
CARRY_PLAN_TIME = 5.0  # s for a path that carries an object (its tool kept level: a narrower space)


class Unreachable(Exception):
    """A target the arm cannot get to; ``reason`` says why (out of reach, no IK solution, collision,
    no path)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def top_down_rotation(yaw: float) -> np.ndarray:
    """TCP orientation for a grasp from straight above, jaws closing along ``(cos yaw, sin yaw, 0)``:
    the site's z axis (the approach) points down, its y axis (the closing direction) along yaw."""
    approach = np.array([0.0, 0.0, -1.0])
    closing = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return np.stack([np.cross(closing, approach), closing, approach], axis=1)


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle (rad) of the rotation between two orientations."""
    c = (np.trace(Ra.T @ Rb) - 1) / 2
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


@lru_cache(maxsize=4)
def _robot_model(tool: str | None = None):
    if tool is None:
        return robot_spec().compile()
    from graspkit.cell.toolchanger import tool_robot_spec

    return tool_robot_spec(tool).compile()


class Kinematics:
    """Forward and inverse kinematics of a TCP site of the robot model alone: by default the
    UR5e + 2F-85 of the tabletop (its ``pinch`` site); with ``tool``, the UR5e with that changer
    tool locked on (:mod:`graspkit.cell.toolchanger`) and ``site`` (default: the tool's TCP)."""

    def __init__(self, tool: str | None = None, site: str | None = None) -> None:
        import mujoco

        self.model = _robot_model(tool)
        self.data = mujoco.MjData(self.model)
        if site is None:
            from graspkit.cell.toolchanger import TCP_SITES

            site = TCP_SITE if tool is None else TCP_SITES[tool]
        self.site_name = site
        self.site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, site)
        if self.site < 0:
            raise ValueError(f"no site {site!r} in the robot model of tool {tool!r}")
        jids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
        self.qadr = np.array([self.model.jnt_qposadr[j] for j in jids])
        self.lower = self.model.jnt_range[jids, 0].copy()
        self.upper = self.model.jnt_range[jids, 1].copy()

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (m) and rotation matrix of arm joints ``q`` (MuJoCo's kinematics)."""
        import mujoco

        self.data.qpos[:] = self.model.qpos0
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def inverse(self, position, rotation, seeds: list[np.ndarray] | None = None, iterations: int = 300) -> np.ndarray:
        """Arm joints putting the TCP at ``position`` / ``rotation`` within 1 mm / 1 degree, the
        solution nearest the first seed among those that converge; :class:`Unreachable` otherwise."""
        import mink

        p = np.asarray(position, dtype=float)
        R = np.asarray(rotation, dtype=float)
        dist = float(np.linalg.norm(p - SHOULDER))
        if dist > REACH:
            raise Unreachable(f"out of reach: the target is {dist:.3f} m from the shoulder, the arm reaches {REACH} m")
        seeds = [HOME] if not seeds else seeds
        config = mink.Configuration(self.model)
        task = mink.FrameTask(self.site_name, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3)
        task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), p))
        posture = mink.PostureTask(self.model, cost=1e-2)  # stay near the seed: no wild wrist turns
        limits = [mink.ConfigurationLimit(self.model),
                  mink.VelocityLimit(self.model, {n: 3.0 for n in ARM_JOINTS})]
        best: tuple[float, float] = (np.inf, np.inf)
        found = []
        for seed in seeds:
            q = self.model.qpos0.copy()
            q[self.qadr] = seed
            config.update(q)
            posture.set_target(q)
            # near the target with the posture term, then exact without it
            for tasks, tol_p, tol_r, n in (([task, posture], 5e-3, 0.05, iterations // 2),
                                           ([task], POSITION_TOL / 20, ANGLE_TOL / 20, iterations // 2)):
                for _ in range(n):
                    err = task.compute_error(config)
                    if np.linalg.norm(err[:3]) < tol_p and np.linalg.norm(err[3:]) < tol_r:
                        break
                    vel = mink.solve_ik(config, tasks, 0.05, "daqp", damping=1e-3, limits=limits)
                    config.integrate_inplace(vel, 0.05)
            qa = config.q[self.qadr].copy()
            pos, rot = self.forward(qa)
            e_p, e_r = float(np.linalg.norm(pos - p)), rotation_angle(rot, R)
            if e_p <= POSITION_TOL and e_r <= ANGLE_TOL and np.all(qa >= self.lower) and np.all(qa <= self.upper):
                found.append(qa)
                if len(found) >= 2:
                    break
            elif e_p + e_r * 0.1 < best[0] + best[1] * 0.1:
                best = (e_p, e_r)
        if not found:
            raise Unreachable(f"no IK solution within 1 mm / 1 deg (best {best[0] * 1e3:.1f} mm, "
                              f"{np.rad2deg(best[1]):.1f} deg)")
        return min(found, key=lambda qa: float(np.abs(qa - seeds[0]).sum()))


@dataclass
class Attachment:
    """A held object: its pose in the TCP frame (4x4), so it moves with the gripper in checks;
    ``qpos_adr``: its free joint's qpos address (``None``: the cell's object)."""

    T_tcp_object: np.ndarray
    qpos_adr: int | None = None


class Planner:
    """Collision checks in the full cell and joint-space paths between configurations."""

    def __init__(self, cell: Cell, kinematics: Kinematics | None = None) -> None:
        import mujoco

        self.cell = cell
        self.model = cell.model
        self.data = mujoco.MjData(cell.model)
        robot = np.zeros(cell.model.ngeom, bool)
        robot[cell.robot_geoms] = True
        self.robot = robot
        self.obj = np.zeros(cell.model.ngeom, bool)
        if len(cell.object_geoms):
            self.obj[cell.object_geoms] = True
        # the arm's links (base to wrist 3): a held object may touch the tool that holds it, never these
        link, chain = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, ARM_LAST_LINK), set()
        while link > 0:
            chain.add(link)
            link = int(cell.model.body_parentid[link])
        self.arm_links = robot & np.isin(cell.model.geom_bodyid, sorted(chain))
        self.kin = kinematics or Kinematics()
        self.lower, self.upper = self.kin.lower, self.kin.upper
        self.checks = 0
        #: bodies that always move with the flange (a tool locked on it; poses in the frame of the
        #: site ``carry_site``), placed before each check and before a held object
        self.carried: list[Attachment] = []
        self.carry_site: int = -1

    def snapshot(self, data) -> None:
        """Take the world's state (gripper opening, object pose) from a simulation's data."""
        self.data.qpos[:] = data.qpos
        self.data.qvel[:] = 0.0

    def collisions(self, q: np.ndarray, attached: Attachment | None = None) -> list[tuple[str, str]]:
        """Pairs of geom names in contact that a path may not have, with the arm at ``q``."""
        import mujoco

        m, d, c = self.model, self.data, self.cell
        d.qpos[c.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        for site, moved in ((self.carry_site, self.carried), (c.tcp_site, [attached] if attached is not None else [])):
            if not moved:
                continue
            T = np.eye(4)
            T[:3, :3] = d.site_xmat[site].reshape(3, 3)
            T[:3, 3] = d.site_xpos[site]
            for body in moved:
                To = T @ body.T_tcp_object
                a = c.object_qpos if body.qpos_adr is None else body.qpos_adr
                d.qpos[a:a + 3] = To[:3, 3]
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, To[:3, :3].ravel())
                d.qpos[a + 3:a + 7] = quat
            mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        self.checks += 1
        bad = []
        for i in range(d.ncon):
            g1, g2 = d.contact.geom1[i], d.contact.geom2[i]
            if d.contact.dist[i] > 0:
                continue
            r1, r2 = self.robot[g1], self.robot[g2]
            o1, o2 = self.obj[g1], self.obj[g2]
            if attached is not None and ((o1 and r2 and not self.arm_links[g2]) or (o2 and r1 and not self.arm_links[g1])):
                continue  # the held object in the tool (against the arm's links it is a collision)
            if r1 and r2:
                continue  # the gripper's own linkage (MuJoCo already skips parent-child pairs of the arm)
            if r1 or r2 or (attached is not None and (o1 or o2)):
                bad.append((mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g1) or f"geom{g1}",
                            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g2) or f"geom{g2}"))
        return bad

    def tilt(self, q: np.ndarray | None = None) -> float:
        """Angle (rad) between the TCP's approach axis and straight down, with the arm at ``q`` (by
        the kinematics of the tool on the flange) or, for ``None``, as the last collision check left
        the cell (its tool placed on the flange)."""
        if q is not None:
            R = self.kin.forward(q)[1]
        else:
            R = self.data.site_xmat[self.cell.tcp_site].reshape(3, 3)
        return float(np.arccos(np.clip(-R[2, 2], -1.0, 1.0)))

    def valid(self, q: np.ndarray, attached: Attachment | None = None, max_tilt: float | None = None) -> bool:
        """Inside the joint limits, free of collisions and, with ``max_tilt`` (rad), the tool leaning
        no more than that from straight down."""
        if not (np.all(q >= self.lower) and np.all(q <= self.upper)) or self.collisions(q, attached):
            return False
        return max_tilt is None or bool(self.tilt() <= max_tilt)

    def carry_limit(self, qa: np.ndarray, qb: np.ndarray, attached: Attachment | None) -> float | None:
        """The lean allowed on a path from ``qa`` to ``qb``: none without a held object, else
        :data:`CARRY_TILT_DEG` or the more leaning of the two ends (so that their own lean is allowed)."""
        if attached is None:
            return None
        return float(max(np.deg2rad(CARRY_TILT_DEG), self.tilt(qa) + 1e-3, self.tilt(qb) + 1e-3))

    def segment_free(self, qa: np.ndarray, qb: np.ndarray, attached: Attachment | None = None,
                     max_tilt: float | None = None) -> bool:
        n = max(2, int(np.ceil(np.abs(qb - qa).max() / CHECK_STEP)) + 1)
        return all(self.valid(qa + (qb - qa) * s, attached, max_tilt) for s in np.linspace(0.0, 1.0, n))

    def plan(self, qa: np.ndarray, qb: np.ndarray, attached: Attachment | None = None,
             time_limit: float | None = None) -> list[np.ndarray]:
        """Collision-free waypoints from ``qa`` to ``qb`` (both included); :class:`Unreachable` when
        the start or the goal collides or no path is found. With ``attached`` (a held object) the
        path also keeps the tool level (:meth:`carry_limit`), as a cell's path constraint would.
        ``time_limit`` (s) for OMPL: by default :data:`PLAN_TIME`, or :data:`CARRY_PLAN_TIME` for the
        narrower carrying space; when no carrying path is found, a second search allows
        :data:`CARRY_TILT_LOOSE_DEG`."""
        qa, qb = np.asarray(qa, float), np.asarray(qb, float)
        hit = self.collisions(qb, attached)
        if hit:
            raise Unreachable(f"the goal configuration collides ({hit[0][0]} with {hit[0][1]})")
        if not self.valid(qa, attached):
            # OMPL would fail too, after printing "start tree could not be initialized" to stderr
            hit = self.collisions(qa, attached)
            why = f"collides ({hit[0][0]} with {hit[0][1]})" if hit else "is outside the joint limits"
            raise Unreachable(f"the start configuration {why}")
        tilt = self.carry_limit(qa, qb, attached)
        if self.segment_free(qa, qb, attached, tilt):
            return [qa, qb]
        if time_limit is None:
            time_limit = PLAN_TIME if tilt is None else CARRY_PLAN_TIME
        try:
            return self._rrt(qa, qb, attached, time_limit, tilt)
        except Unreachable:
            if tilt is None or tilt >= np.deg2rad(CARRY_TILT_LOOSE_DEG):
                raise
        # no level path: one that leans farther beats letting go of the load where it is
        try:
            return self._rrt(qa, qb, attached, time_limit, np.deg2rad(CARRY_TILT_LOOSE_DEG))
        except Unreachable as exc:
            raise Unreachable(f"{exc.reason}, within {CARRY_TILT_DEG:g} deg of level nor within "
                              f"{CARRY_TILT_LOOSE_DEG:g} deg") from None

    def _rrt(self, qa, qb, attached, time_limit, max_tilt=None) -> list[np.ndarray]:
        from ompl import base as ob
        from ompl import geometric as og

        _seed_ompl()
        space = ob.RealVectorStateSpace(6)
        bounds = ob.RealVectorBounds(6)
        for i in range(6):
            bounds.setLow(i, float(self.lower[i]))
            bounds.setHigh(i, float(self.upper[i]))
        space.setBounds(bounds)
        setup = og.SimpleSetup(space)
        setup.setStateValidityChecker(lambda s: self.valid(np.array([s[i] for i in range(6)]), attached, max_tilt))
        si = setup.getSpaceInformation()
        si.setStateValidityCheckingResolution(CHECK_STEP / space.getMaximumExtent())
        start, goal = space.allocState(), space.allocState()
        for i in range(6):
            start[i], goal[i] = float(qa[i]), float(qb[i])
        setup.setStartAndGoalStates(start, goal)
        setup.setPlanner(og.RRTConnect(si))
        solved = setup.solve(time_limit) and setup.haveExactSolutionPath()
        path = []
        if solved:
            setup.simplifySolution()
            p = setup.getSolutionPath()
            path = [np.array([p.getState(k)[i] for i in range(6)]) for k in range(p.getStateCount())]
        del setup, si, space, bounds, start, goal
        if not solved:
            raise Unreachable(f"no collision-free path found in {time_limit:g} s (OMPL RRTConnect)")
        path[0], path[-1] = qa, qb
        if not all(self.segment_free(a, b, attached, max_tilt) for a, b in zip(path, path[1:])):
            raise Unreachable("the planned path failed the collision check at the finer step")
        return path

    def line(self, q0: np.ndarray, p1, R, steps: int = 10, check: bool = True,
             attached: Attachment | None = None) -> list[np.ndarray]:
        """Joint waypoints moving the TCP on a straight line from its pose at ``q0`` to ``p1`` with
        orientation ``R`` (IK at each step, seeded by the step before)."""
        p0, _ = self.kin.forward(q0)
        path = [np.asarray(q0, float)]
        for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
            q = self.kin.inverse(p0 + (np.asarray(p1) - p0) * s, R, seeds=[path[-1]])
            if np.abs(q - path[-1]).max() > 0.5:
                raise Unreachable("the straight line passes a wrist singularity (a joint would turn > 0.5 rad)")
            if check and self.collisions(q, attached):
                a, b = self.collisions(q, attached)[0]
                raise Unreachable(f"the straight move collides ({a} with {b})")
            path.append(q)
        return path


_OMPL_SEEDED = False


def _seed_ompl() -> None:
    global _OMPL_SEEDED
    if not _OMPL_SEEDED:
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_ERROR)
        ou.RNG.setSeed(OMPL_SEED)
        _OMPL_SEEDED = True


@dataclass
class Trajectory:
    """Joint positions over time: moves, each a polyline of waypoints traversed with one
    minimum-jerk profile along its length (zero velocity and acceleration at both ends)."""

    moves: list[list[np.ndarray]]
    durations: list[float]

    @property
    def duration(self) -> float:
        return float(sum(self.durations))

    @property
    def end(self) -> np.ndarray:
        return self.moves[-1][-1]

    def sample(self, t: float) -> np.ndarray:
        for move, T in zip(self.moves, self.durations):
            if t <= T:
                tau = 1.0 if T <= 0 else t / T
                return _along(move, 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)
            t -= T
        return self.end

    def __add__(self, other: "Trajectory") -> "Trajectory":
        return Trajectory(self.moves + other.moves, self.durations + other.durations)


def _lengths(move: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum([np.abs(b - a).max() for a, b in zip(move, move[1:])])])


def _along(move: list[np.ndarray], s: float) -> np.ndarray:
    """The point at fraction ``s`` of a polyline's length (joint-space max-norm)."""
    cum = _lengths(move)
    if cum[-1] <= 0:
        return move[-1]
    x = s * cum[-1]
    k = int(min(np.searchsorted(cum, x, side="right") - 1, len(move) - 2))
    seg = cum[k + 1] - cum[k]
    f = 0.0 if seg <= 0 else (x - cum[k]) / seg
    return move[k] + (move[k + 1] - move[k]) * f


def move_time(move: list[np.ndarray], max_velocity: float = MAX_VELOCITY,
              max_acceleration: float = MAX_ACCELERATION) -> float:
    """The shortest minimum-jerk time over a polyline whose peak joint speed (1.875 L/T) and
    acceleration (5.77 L/T^2) stay within the limits (L: its length, the largest joint's travel)."""
    L = float(_lengths(move)[-1])
    if L <= 0:
        return 0.0
    return max(1.875 * L / max_velocity, float(np.sqrt(5.7735 * L / max_acceleration)))


def time_parameterise(waypoints: list[np.ndarray], line: bool = False, max_velocity: float = MAX_VELOCITY,
                      max_acceleration: float = MAX_ACCELERATION) -> Trajectory:
    """A trajectory through ``waypoints``: stopping at each (a planned path's corners), or, with
    ``line``, one move along all of them (the IK steps of a straight Cartesian line); within the
    joint speed and acceleration limits given (default: the cell's)."""
    w = [np.asarray(q, float) for q in waypoints]
    moves = [w] if line else [[a, b] for a, b in zip(w, w[1:])]
    return Trajectory(moves, [move_time(m, max_velocity, max_acceleration) for m in moves])
