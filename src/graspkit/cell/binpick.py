"""Scenario ``bin``: paper 001's recycling cell in physics.

A pile of mixed objects (procedural cartons and bottles, YCB boxes and bottles; :data:`DEFAULT_BIN`)
is dropped on the table. Each cycle:

1. the overhead camera takes an RGB-D picture (the stereo sensor model of the tabletop);
2. the **scene** job (:func:`graspkit.scene.pipeline.plan_picks`, its public pipeline: support
   plane, clusters at :data:`CLUSTER_TOLERANCE`, per object a RANSAC plane, PCA dimensions and
   paper 001's tool choice) plans one pick per object, highest first; the cell takes the first
   whose tool is not ``none``, whose approach IK and straight moves accept, and where that tool has
   not already missed (:func:`plan_approach`);
3. the **tool changer** (:mod:`.toolchanger`) puts the tool on the flange back on the rack and
   fetches the chosen one, when they differ;
4. the pick: the 2F-85 from straight above, closing across the object's PCA width (the tabletop's
   height rule), or the suction cup along the patch's normal onto its plane (:func:`suction_goal`),
   a descent guarded by the cup's spring (stopped at :data:`SUCTION_PRESS`), vacuum on; a straight
   lift;
5. the held object is shown to the classification camera (paper 001's webcam) and the **material**
   job (:data:`MATERIAL_MODEL`, its predictor) names carton or plastic;
6. it is placed in the bin of that material, at the spot and turn of the tool where the depth
   camera above that bin sees the lowest surface under the held object's footprint (its hull about
   the TCP at each turn :func:`reach` may take, :func:`held_footprints`; :func:`bin_view`, the robot
   filtered out; :func:`~graspkit.cell.bincell.lowest_spot`); a bin filled to within
   :data:`~graspkit.cell.bincell.BIN_HEADROOM` of its rim there is swapped for an empty one first
   (:func:`~graspkit.cell.bincell.empty_bin`: an operator's bin change; the objects taken away count
   as sorted into it); the arm returns home.

A run ends when the scene job sees no object on the table, after :data:`MAX_FAILURES` failed picks
in a row, when every object left that has a tool already failed at its goal with that tool (the
goal of a missed pick, or of one refused before anything moved, is passed over within
:data:`RETRY_RADIUS`), or after
``2 x objects + MAX_FAILURES`` attempts.

What the cell knows comes from perception only; the truth (which object the target was, its
material, what rose, where it landed) comes from the simulation and is used only to score:

- **object**: the object most of the target cluster's pixels show (MuJoCo's segmentation render);
- **right tool**: paper 001's rule (section 4.2) applied to the object's *true* geometry: its
  footprint's PCA width (of its geometry's vertices, projected on the table) plus the scene
  config's clearance within the gripper's opening, and at least its minimum height, means the
  gripper; otherwise the suction cup. The same thresholds as the scene job's, so a wrong tool is a
  perception error, not a different rule. It says nothing of whether the tool then holds;
- **success**: the object lies in the bin it was sent to; **right bin**: in the bin of its true
  material. Failure causes: ``no_tool`` (the scene job found no tool for any object),
  ``unreachable`` (IK or the planner refused; the reason is kept), ``missed`` (nothing rose),
  ``dropped`` (it rose, but lies in no bin after the place). When another object rose than the
  target (a cluster of two touching objects), the cell carries on with what it holds, as a real
  cell would: the pick records it as ``other_object`` and scores that object.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from graspkit.cell.bincell import (ALL_BINS, BIN_CAMERA_SIZE, BIN_HEADROOM, BIN_WALL, BINS, CLASSIFY_SIZE, MANUAL,
                                   PLACE_LEVEL, PLACE_PREFER, SHOW_TCP, BinCell, build_bin_cell, empty_bin, footprint, in_bin,
                                   lowest_spot, object_points, place_spot, shape_bounds)
from graspkit.cell.camera import CameraRig
from graspkit.cell.execute import CLOSED, OPEN, Executor
from graspkit.cell.motion import (Attachment, Kinematics, Planner, Unreachable, rotation_angle, time_parameterise,
                                  top_down_rotation)
from graspkit.cell.objects import DEFAULT_BIN, object_spec
from graspkit.cell.world import HOME, PICK_CENTRE

PILE_SPREAD = (0.13, 0.10)  # m, half sides of the area the pile is dropped on (the scene workspace: +-0.26 x 0.22)
N_OBJECTS = 6
#: the material bundle the cell sorts with: ``material-default`` fine-tuned on this cell's own
#: classification station (its card: the pictures of seeds 100-107 and the command), as a cell
#: integrator adapts the material job to a station's camera. ``material-default`` is the model for
#: real photos (issue 20) and reads the station's renders at about two in three.
MATERIAL_MODEL = "material-station"
MAX_FAILURES = 3
APPROACH = 0.10  # m above the pick point along the approach
SUCTION_PRESS = 0.006  # m the cup is pushed into its 15 mm spring: the guarded descent stops there
SEARCH = 0.025  # m the guarded descent may go beyond the patch's plane looking for contact
SEARCH_FLOOR = 0.008  # m above the table the search stops at the lowest
VACUUM_S = 0.3  # s the vacuum is given before lifting
LIFT = 0.12
LIFT_CLEAR = 0.03  # m a lifted object's bottom rises above the height it stood to (a tall one lifts farther)
HELD_RISE = 0.06  # m an object must have risen after the lift to count as held
CAUSES = ("no_tool", "unreachable", "missed", "dropped")
#: why a run ended: the scene job saw nothing left; MAX_FAILURES failed picks in a row; every
#: object left with a tool had failed at its goal before; the attempt limit
STOPS = ("clear", "failures", "given_up", "attempts")
RETRY_RADIUS = 0.03  # m: a goal this near one that failed with the same tool is passed over
VERIFY_STREAM = 7  # the verification pictures' noise: np.random.default_rng([seed, run, attempt, 7])
BIN_STREAM = 11  # the bin cameras' noise: np.random.default_rng([seed, run, attempt, 11])


@dataclass
class Pick:
    run: int
    attempt: int
    object: str | None = None  # the target's true object (None: the cluster showed none)
    material: str | None = None  # its true material
    tool: str = "none"  # chosen by the scene job
    right_tool: str | None = None  # paper 001's rule on the true geometry
    fallback: bool = False  # the scene job's other tool, its first one having failed on this object
    tool_reason: str = ""
    grasp: dict = field(default_factory=dict)
    predicted: str | None = None  # the material job's answer
    confidence: float | None = None
    unsure: bool | None = None  # the material job's "unsure" (below its bundle's threshold): sent to the
    # manual-sort bin when the run sorts manually (the default), else placed by the best guess
    destination: str | None = None  # the bin it was sent to (a material's or "manual")
    landed: str | None = None  # the bin it lies in afterwards
    bin_swapped: bool = False  # its bin was full (the bin's camera) and was swapped for an empty one first
    success: bool = False
    right_bin: bool | None = None  # in its material's bin (None: in no bin, or set aside in the manual one)
    cause: str | None = None
    reason: str = ""
    verified: bool | None = None  # the camera's verdict: the target left the pile (None: not judged)
    verify: dict = field(default_factory=dict)  # its measures (graspkit.cell.pickcheck.PickVerdict)
    left_pile: bool | None = None  # truth: the scored object is gone from the camera's view of the pile
    lifted: list = field(default_factory=list)  # objects that rose with the pick
    other_object: str | None = None  # what was held instead of the target (then ``object``, ``material``)
    final: list = field(default_factory=list)  # where the held object lies at the end (m, world), truth
    refused: list = field(default_factory=list)  # objects of the scene's plan passed over: rank, tool, reason
    tool_change: bool = False
    render_ms: float = 0.0
    perception_ms: float = 0.0  # the scene job (cloud, segmentation, planes, PCA, tool choice)
    classify_ms: float = 0.0  # the material network on the classification picture
    planning_ms: float = 0.0
    change_s: float = 0.0  # simulated seconds of the tool change
    execution_s: float = 0.0  # simulated seconds of the whole cycle
    wall_s: float = 0.0

    @property
    def tool_ok(self) -> bool | None:
        """The scene job's first choice against paper 001's rule on the truth (a fallback is not judged)."""
        if self.right_tool is None or self.tool == "none" or self.fallback:
            return None
        return self.tool == self.right_tool

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tool_ok"] = self.tool_ok
        for k in ("render_ms", "perception_ms", "classify_ms", "planning_ms"):
            d[k] = round(d[k], 2)
        for k in ("change_s", "execution_s", "wall_s"):
            d[k] = round(d[k], 3)
        if d["confidence"] is not None:
            d["confidence"] = round(d["confidence"], 4)
        return d


@dataclass
class Run:
    run: int
    objects: list[dict]  # name, material, where it ended (bin or None), attempts on it
    picks: list[Pick]
    sim_s: float
    wall_s: float
    stop: str  # one of STOPS


# --- truth ----------------------------------------------------------------------------------------

def true_dimensions(points: np.ndarray) -> tuple[float, float, float]:
    """Length, width (PCA of the footprint, full extents) and height above the table of ``points``."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov(xy.T))
    proj = xy @ vecs[:, ::-1]
    ext = proj.max(axis=0) - proj.min(axis=0)
    return float(ext[0]), float(ext[1]), float(points[:, 2].max())


def paper_tool(dimensions, cfg) -> str:
    """Paper 001's tool for an object of true ``dimensions`` (length, width, height) under the scene
    job's thresholds ``cfg`` (:class:`graspkit.scene.config.ToolConfig`)."""
    _, width, height = dimensions
    return "gripper" if width + cfg.gripper_clearance <= cfg.gripper_opening and height >= cfg.gripper_min_height else "suction"


def target_object(cell: BinCell, segmentation: np.ndarray, labels: np.ndarray, cluster: int) -> int | None:
    """The object most of the cluster's pixels show (``labels``: the scene job's per-pixel labels)."""
    ids = segmentation.reshape(-1)[labels == cluster]
    ids = ids[ids >= 0]
    owner = np.full(cell.model.ngeom, -1)
    for k, geoms in enumerate(cell.geoms_of):
        owner[geoms] = k
    ks = owner[ids]
    ks = ks[ks >= 0]
    if not len(ks):
        return None
    return int(np.bincount(ks).argmax())


# --- the cell ---------------------------------------------------------------------------------------

class BinRun:
    """One run's cell: the model with its objects, the cameras, the planner, the tool changer."""

    def __init__(self, names: list[str], seed: int, run: int, image_size: int = 320, manual_sort: bool = True,
                 station: Callable | None = None) -> None:
        from graspkit.cell.suction import BELLOWS_TRAVEL, SuctionCup
        from graspkit.cell.toolchanger import PREFIX, TOOLS, ToolChanger

        rng = np.random.default_rng([seed, run, 9999])
        self.names = names
        self.manual_sort = manual_sort  # unsure answers go to the manual-sort bin
        self.station = station  # station(pick, picture): every classification picture, as it is taken
        self.cell = build_bin_cell([object_spec(n, rng, material_look=True) for n in names], image_size=image_size)
        self.rig = CameraRig(self.cell.model, self.cell.camera, size=image_size)
        self.classify_rig = CameraRig(self.cell.model, self.cell.classify_camera, size=CLASSIFY_SIZE)
        self.bin_rigs = {m: CameraRig(self.cell.model, cam, size=BIN_CAMERA_SIZE)
                         for m, cam in self.cell.bin_cameras.items()}
        self.emptied: dict[int, str] = {}  # object -> the bin it lay in when that bin was swapped
        self.changer = ToolChanger(self.cell.model)
        self.kin: dict = {t: Kinematics(t) for t in TOOLS}
        self.kin.update({("mount", t): Kinematics(t, PREFIX[t] + "mount") for t in TOOLS})
        self.kin[None] = self.kin[("mount", "gripper")]  # the bare flange
        self.planner = Planner(self.cell, self.kin[None])
        self.cup = SuctionCup(self.cell.model, PREFIX["suction"], self.cell.object_bodies, travel=BELLOWS_TRAVEL)

    def set_tool(self, tool: str | None) -> None:
        """The planner's robot: the arm with ``tool`` (``None``: the bare flange)."""
        from graspkit.cell.toolchanger import set_planner_tool

        set_planner_tool(self.planner, self.changer, tool, self.cell.arm_geoms, self.kin)

    def close(self) -> None:
        self.rig.close()
        self.classify_rig.close()
        for rig in self.bin_rigs.values():
            rig.close()


def drop_pile(br: BinRun, data, rng: np.random.Generator) -> None:
    """Drop the objects one by one on the pick area (random place and yaw, a bottle on its side half
    the time), each from just above what is already there, and let the pile settle."""
    import mujoco

    cell, m = br.cell, br.cell.model
    for k, obj in enumerate(cell.objects):
        x, y = PICK_CENTRE + rng.uniform(-1, 1, 2) * PILE_SPREAD
        yaw = rng.uniform(0, 2 * np.pi)
        q = np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        if obj.name in ("bottle", "006_mustard_bottle", "021_bleach_cleanser") and rng.uniform() < 0.5:
            side = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])  # on its side
            qq = np.zeros(4)
            mujoco.mju_mulQuat(qq, q, side)
            q = qq
        a = cell.object_qpos[k]
        data.qpos[a:a + 3] = [x, y, 0.0]
        data.qpos[a + 3:a + 7] = q
        mujoco.mj_forward(m, data)
        low = min(float(object_points(cell, data, k)[:, 2].min()), 0.0)
        top = max([float(object_points(cell, data, j)[:, 2].max()) for j in range(k)] + [0.0])
        data.qpos[a + 2] = top - low + 0.01
        data.qvel[:] = 0.0
        mujoco.mj_forward(m, data)
        for _ in range(int(0.4 / m.opt.timestep)):
            mujoco.mj_step(m, data)
    for _ in range(int(0.6 / m.opt.timestep)):
        mujoco.mj_step(m, data)


#: the scene job's clustering tolerance here (its default: 25 mm). Chosen on the piles of seed 0,
#: runs 0-7 (48 objects), counting the clusters and the distinct objects they show: 25 mm gave 24
#: clusters showing 24 objects (touching objects merged), 12 mm 41 showing 37, 8 mm 84 showing 43
#: (objects cut in pieces). Figures are reported on other seeds.
CLUSTER_TOLERANCE = 0.012
#: cut a cluster too wide for the gripper where touching objects' top surfaces meet
#: (:func:`graspkit.scene.segmentation.split_touching`)
SPLIT_TOUCHING = False


def scene_config(jaws: bool = False, split: bool | None = None):
    """The scene job's configuration for this cell: the workspace is the table's pick area; the tools
    are this cell's (the 2F-85's measured stroke, the 30 mm cup); clusters split at
    :data:`CLUSTER_TOLERANCE`. ``jaws``: the tool rule on the jaws' span at the goal (the pads' 22 mm;
    off in the cell, kept for the benchmarks that judge it). ``split``: cut clusters too wide for
    the gripper where touching objects' surfaces meet (``None``: :data:`SPLIT_TOUCHING`, off; judged
    on development piles in the thirty-second session, benchmarks/RESULTS.md)."""
    from graspkit.cell.suction import CUP_DIAMETER
    from graspkit.cell.tabletop import PAD_HALF_WIDTH, stroke
    from graspkit.scene.config import ClusterConfig, SceneConfig, ToolConfig, Workspace

    ws = Workspace(x=(PICK_CENTRE[0] - 0.26, PICK_CENTRE[0] + 0.26), y=(PICK_CENTRE[1] - 0.22, PICK_CENTRE[1] + 0.22),
                   z=(-0.05, 0.35), max_range=1.0)
    # the tool rule reads the footprint's width (paper 001). The jaws' span at the goal (jaw_width =
    # the pads' 22 mm) was on from the twenty-fourth session and was judged off on fresh seeds 27-38:
    # right tool 350 / 379 with it, 343 / 368 without (benchmarks/protocols/session25_bin.md);
    # `benchmarks/cell_bench.py --jaws` runs the cell with it
    tool = ToolConfig(gripper_opening=round(stroke(), 4), cup_diameter=CUP_DIAMETER,
                      jaw_width=2 * PAD_HALF_WIDTH if jaws else None)
    split = SPLIT_TOUCHING if split is None else split
    wider = tool.gripper_opening - tool.gripper_clearance if split else None  # what the gripper cannot take
    return SceneConfig(workspace=ws, cluster=ClusterConfig(tolerance=CLUSTER_TOLERANCE, split_wider_than=wider),
                       tool=tool)


def suction_goal(target) -> tuple[np.ndarray, np.ndarray]:
    """Where the cup goes on a planned object, and the approach's normal (up): the scene job's goal
    (the patch's centroid in x and y at its highest point's height, paper 001) moved along the normal
    onto the patch's plane, so that a tilted patch is met where its centroid is."""
    p, n = np.asarray(target.choice.position, float), np.asarray(target.geometry.normal, float)
    plane = np.asarray(target.geometry.plane, float)
    scale = float(np.linalg.norm(plane[:3]))
    if scale > 0:
        p = p - (plane[:3] @ p + plane[3]) / scale * (plane[:3] / scale)
    return p, n / np.linalg.norm(n)


def suction_rotation(normal: np.ndarray) -> np.ndarray:
    """The cup's orientation for a patch with ``normal`` (up): its axis along ``-normal``, turned from
    the top-down pose by the smallest rotation."""
    R0 = top_down_rotation(0.0)
    a, b = R0[:, 2], -np.asarray(normal, float) / np.linalg.norm(normal)
    v, c = np.cross(a, b), float(a @ b)
    if np.linalg.norm(v) < 1e-9:
        return R0
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return (np.eye(3) + vx + vx @ vx / (1 + c)) @ R0


FALLBACK = "fallback: "  #: how a fallback option's reason begins


def tool_options(planned) -> list:
    """The ways to pick one object of the scene job's plan, in order: its tool, then the other tool
    when the scene job names one (:attr:`~graspkit.scene.tools.ToolChoice.alternative`, its reason
    beginning with :data:`FALLBACK`); none for an object without a tool."""
    c = planned.choice
    if c.tool == "none":
        return []
    options = [planned]
    if c.alternative is not None:
        other = dataclasses.replace(c, tool=c.alternative, position=c.alternative_position,
                                    reason=f"{FALLBACK}{c.tool} failed here before; {c.reason}")
        options.append(dataclasses.replace(planned, choice=other))
    return options


def lift_for(geometry) -> float:
    """How far the TCP rises after the grasp: :data:`LIFT`, or enough that the object's bottom clears
    the height it stood to by :data:`LIFT_CLEAR` (the scene job's height above the support: a box
    standing 17.5 cm tall, lifted 12 cm, still stood among its neighbours, and the path to the camera
    started in contact with one)."""
    return max(LIFT, float(geometry.dimensions[2]) + LIFT_CLEAR)


def plan_approach(br: BinRun, target):
    """The pick of one planned object with its tool, without moving: ``(q_pre, R, down, up)`` (the
    pre-grasp configuration, the TCP orientation, the straight descent and lift), or
    :class:`Unreachable`. Checked with that tool on the flange, whichever is on it now."""
    from graspkit.cell.tabletop import _ABOVE_PICK, _check_env, _plan_pick

    planner, g, tool = br.planner, target.geometry, target.choice.tool
    active = br.changer.active
    br.set_tool(tool)
    try:
        if tool == "gripper":
            axis = g.closing_axis
            grasp = {"x": float(target.choice.position[0]), "y": float(target.choice.position[1]),
                     "yaw": float(np.arctan2(axis[1], axis[0])), "top": float(g.top[2]), "width": float(g.grip_width)}
            q_pre, R, _, down, up = _plan_pick(planner, grasp, start=None, lift=lift_for(g))
        else:
            p, n = suction_goal(target)
            R = suction_rotation(n)
            q_pre = planner.kin.inverse(p + n * APPROACH, R, seeds=[HOME, _ABOVE_PICK])
            search = float(np.clip(p[2] - SEARCH_FLOOR, 0.0, SEARCH))
            down = planner.line(q_pre, p - n * search, R, check=False)
            _check_env(planner, down)
            up = None  # from where the guarded descent stops
        hit = planner.collisions(q_pre)
        if hit:
            raise Unreachable(f"the pre-grasp collides ({hit[0][0]} with {hit[0][1]})")
        return q_pre, R, down, up
    finally:
        br.set_tool(active)


def reach_turns(yaw: float) -> list[float]:
    """The tool's turns :func:`reach` tries, in its order: ``yaw``, a half turn, a quarter either way."""
    return [yaw, yaw + np.pi, yaw + np.pi / 2, yaw - np.pi / 2]


def reach(planner: Planner, p, yaw: float, seeds, attached=None) -> np.ndarray:
    """Arm joints with the TCP at ``p`` pointing down, turned ``yaw`` about the vertical or, when that
    collides or has no IK, a quarter or half turn more (what the TCP holds hangs below it, so any
    turn will do), free of collisions with ``attached`` carried; :class:`Unreachable` otherwise."""
    from graspkit.cell.toolchanger import seed_towards

    last = None
    seeds = list(seeds) + [seed_towards(planner.kin, p[:2])]
    for a in reach_turns(yaw):
        # the solution nearest the first seed; when it collides, each seed's own (another elbow or
        # shoulder: over the plastic bin the one nearest the carrying pose put the upper arm into
        # the bin's wall at every turn of the tool, while the one from the base turned towards the
        # bin cleared it)
        for chosen in [seeds] + [[s] for s in seeds]:
            try:
                q = planner.kin.inverse(p, top_down_rotation(a), seeds=chosen)
            except Unreachable as exc:
                last = exc
                continue
            hit = planner.collisions(q, attached)
            if not hit:
                return q
            last = Unreachable(f"the goal configuration collides ({hit[0][0]} with {hit[0][1]})")
    raise last


def _go(ex: Executor, planner: Planner, q_goal, attached=None) -> None:
    planner.snapshot(ex.data)
    path = planner.plan(ex.target, q_goal, attached=attached)
    ex.follow(time_parameterise(path))


def bin_view(cell: BinCell, rig: CameraRig, data, rng: np.random.Generator | None = None,
             held: int | None = None) -> np.ndarray:
    """World points ``(N, 3)`` that ``rig``, a depth camera above a bin, sees of its floor and what
    lies on it, with the stereo sensor model (``rng``; none: perfect depth). Pixels that show the
    robot, its tools or the object ``held`` are left out: the robot's own filter, as a cell masks
    its arm and load by their known shapes and joint angles (the arm may be above a bin when the
    picture is taken)."""
    from graspkit.io.pointcloud import cloud_from_depth

    picture = rig.render(data, rng)
    seg = rig.segmentation(data)
    m = cell.model  # every geom of the robot's bodies (their visual meshes too), and the held object's
    hide = np.flatnonzero(np.isin(m.geom_bodyid, np.unique(m.geom_bodyid[cell.robot_geoms])))
    if held is not None:
        hide = np.concatenate([hide, cell.geoms_of[held]])
    robot = np.isin(seg, hide)
    depth = np.where(robot, 0.0, picture.depth)
    pts = cloud_from_depth(depth, picture.camera).points.reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    T = picture.T_world_camera
    return pts @ T[:3, :3].T + T[:3, 3]


def choose_place(br: BinRun, data, name: str, held: int | None, shapes, sent: int = 0,
                 rng: np.random.Generator | None = None) -> tuple[float, float, float, bool, int]:
    """Where over bin ``name`` the TCP lets go of what it holds (object ``held``), and turned which
    way: ``shapes`` are the held object's shapes about the TCP at each turn the TCP may take over
    the bin, in :func:`reach`'s order (footprints, :func:`~graspkit.cell.bincell.footprint`; or one
    radius, a disc for any turn). Returns ``(x, y, surface, swapped, turn)``: of each shape's lowest
    spot the camera above the bin sees (:func:`bin_view`,
    :func:`~graspkit.cell.bincell.lowest_spot`), the lowest, the first in ``shapes``' order among
    those within :data:`~graspkit.cell.bincell.PLACE_LEVEL` of it (``turn``: its index). When the
    surface there is within :data:`~graspkit.cell.bincell.BIN_HEADROOM` of the rim, the bin is
    swapped for an empty one first (``swapped``; a sorting cell's full-bin signal to its operator:
    the objects taken away are kept in ``br.emptied``) and seen again. When the camera sees nothing
    there (``surface`` infinite), the ``sent``-th fixed spot."""
    (bx, by), inner = ALL_BINS[name]
    rig = br.bin_rigs[name]
    shapes = list(shapes)
    if not shapes:
        raise ValueError("choose_place: no shape of the held object given")

    def best(seen):
        options = [lowest_spot((bx, by), inner, shape, seen, PLACE_PREFER) for shape in shapes]
        low = min(o[2] for o in options)
        k = next(i for i, o in enumerate(options) if o[2] <= low + PLACE_LEVEL)
        return (*options[k], k)

    cx, cy, surface, turn = best(bin_view(br.cell, rig, data, rng, held))
    swapped = bool(np.isfinite(surface) and surface > BIN_WALL - BIN_HEADROOM)
    if swapped:
        br.emptied.update({k: name for k in empty_bin(br.cell, data, name)})
        cx, cy, surface, turn = best(bin_view(br.cell, rig, data, rng, held))
    if not np.isfinite(surface):
        cx, cy = place_spot((bx, by), inner, shape_bounds(shapes[turn]), sent)
    return cx, cy, surface, swapped, turn


def held_footprints(cell, data, points: np.ndarray, yaws) -> list:
    """The held object's footprint about the TCP (:func:`~graspkit.cell.bincell.footprint`) were
    the TCP turned to each of ``yaws`` (top-down, :func:`~graspkit.cell.motion.top_down_rotation`),
    from where its ``points`` (world, :func:`~graspkit.cell.bincell.object_points`) hang now."""
    tcp = data.site_xpos[cell.tcp_site]
    R_now = data.site_xmat[cell.tcp_site].reshape(3, 3)
    rel = np.asarray(points, float) - tcp
    return [footprint((rel @ (top_down_rotation(a) @ R_now.T).T)[:, :2]) for a in yaws]


def pick_once(br: BinRun, data, ex: Executor, scene_cfg, material, run: int, attempt: int,
              rng: np.random.Generator, on_frame: Callable | None = None, previous: list | None = None,
              failed: list | None = None, verify_rng: np.random.Generator | None = None,
              bin_rng: np.random.Generator | None = None) -> Pick | None:
    """One cycle (see the module); ``None`` when the scene job sees no object (the table is clear).
    ``previous``: the run's picks so far (where in its bin an object is let go); ``failed``: the
    goals and tools of the run's missed picks and of those refused without moving (passed over;
    appended to). ``verify_rng``: with it, every pick that moved the arm to its object is judged
    from a second overhead picture taken when the arm is home (:mod:`.pickcheck`; the generator
    draws that picture's sensor noise, apart from the run's). ``bin_rng``: the noise of the
    picture the camera above the destination bin takes to choose where to let go (none: perfect
    depth)."""
    from graspkit.cell.tabletop import _check_env
    from graspkit.cell.toolchanger import change_tool
    from graspkit.io.pointcloud import cloud_from_depth
    from graspkit.scene.pipeline import plan_picks

    previous = previous or []
    failed = [] if failed is None else failed

    cell, planner, changer, cup = br.cell, br.planner, br.changer, br.cup
    wall0, sim0 = time.perf_counter(), data.time
    pick = Pick(run=run, attempt=attempt)
    t0 = time.perf_counter()
    picture = br.rig.render(data, rng)
    pick.render_ms = (time.perf_counter() - t0) * 1e3
    truth_seg = br.rig.segmentation(data)
    t0 = time.perf_counter()
    plan = plan_picks(cloud_from_depth(picture.depth, picture.camera), scene_cfg, picture.T_world_camera)
    pick.perception_ms = (time.perf_counter() - t0) * 1e3
    if not plan.objects:
        return None

    moved = False  # the arm went to the object: from then on the pile may have changed
    scored: list = []  # the index of the object the pick is scored on

    def done(cause: str | None, reason: str = "") -> Pick:
        pick.cause, pick.reason = cause, reason
        if moved and verify_rng is not None:
            _verify(br, data, pick, picture, plan.segmentation.labels == chosen.cluster, scored, verify_rng, on_frame,
                    truth_seg)
        pick.execution_s, pick.wall_s = data.time - sim0, time.perf_counter() - wall0
        return pick

    def describe(target) -> int | None:
        k = target_object(cell, truth_seg, plan.segmentation.labels, target.cluster)
        if k is not None:
            pick.object, pick.material = cell.objects[k].name, cell.objects[k].material
            pick.right_tool = paper_tool(true_dimensions(object_points(cell, data, k)), scene_cfg.tool)
        g = target.geometry
        pick.tool, pick.tool_reason = target.choice.tool, target.choice.reason
        pick.fallback = any(option is target for option in fallbacks)
        pick.grasp = {"position": np.round(target.choice.position, 4).tolist(),
                      "normal": np.round(g.normal, 4).tolist(), "dimensions": np.round(g.dimensions, 4).tolist()}
        return k

    # the scene job's order (highest first): the first object with a tool whose approach IK and the
    # straight moves accept; the ones passed over are kept with why. A tool that failed at that goal
    # before gives way to the scene job's other tool for the object, when it names one
    candidates, fallbacks = [], []
    for o in plan.objects:
        for n, option in enumerate(tool_options(o)):
            if any(t == option.choice.tool and np.linalg.norm(np.asarray(option.choice.position) - p) < RETRY_RADIUS
                   for p, t in failed):
                pick.refused.append({"rank": o.rank, "tool": option.choice.tool, "reason": "failed there before"})
                continue
            candidates.append(option)
            if n > 0:
                fallbacks.append(option)
            break
    if not candidates and any(o.choice.tool != "none" for o in plan.objects):
        describe(next(o for o in plan.objects if o.choice.tool != "none"))
        return done("given_up", "every object with a tool failed there before, with each tool the scene job allows")
    if not candidates:
        describe(plan.objects[0])
        return done("no_tool", f"no tool for any of the {len(plan.objects)} objects seen ({plan.objects[0].choice.reason})")
    t0 = time.perf_counter()
    chosen, motion = None, None
    for target in candidates:
        try:
            motion = plan_approach(br, target)
        except Unreachable as exc:
            pick.refused.append({"rank": target.rank, "tool": target.choice.tool, "reason": exc.reason})
            continue
        chosen = target
        break
    planning = (time.perf_counter() - t0) * 1e3
    k = describe(chosen or candidates[0])
    if on_frame is not None:
        on_frame("camera", _mark(picture.rgb, plan.segmentation.labels, (chosen or candidates[0]).cluster), pick)
    if chosen is None:
        pick.planning_ms = planning
        # nothing moved, so the next picture would give the same answer: these goals count as failed
        failed.extend((np.asarray(o.choice.position, float), o.choice.tool) for o in candidates)
        first = next(r for r in pick.refused if r["reason"] != "failed there before")
        return done("unreachable", f"no approach for any of the {len(candidates)} objects with a tool not "
                                   f"failed before (rank {first['rank']}: {first['reason']})")
    rest = np.array([data.xipos[b][2] for b in cell.object_bodies])
    tool = pick.tool
    q_pre, R, down, up = motion
    if tool == "gripper":
        pick.grasp["yaw"] = round(float(np.arctan2(R[1, 1], R[0, 1])), 4)
    # the tool
    if changer.active != tool:
        s0 = data.time
        try:
            planning += change_tool(ex, planner, changer, tool, cell.arm_geoms, br.kin, _check_env) * 1e3
        except Unreachable as exc:
            pick.planning_ms = planning
            return done("unreachable", "tool change: " + exc.reason)
        pick.tool_change, pick.change_s = True, data.time - s0
    t0 = time.perf_counter()
    try:
        planner.snapshot(data)
        to_pre = planner.plan(ex.target, q_pre)
    except Unreachable as exc:
        pick.planning_ms = planning + (time.perf_counter() - t0) * 1e3
        failed.append((np.asarray(chosen.choice.position, float), tool))
        return done("unreachable", "to the pre-grasp: " + exc.reason)
    planning += (time.perf_counter() - t0) * 1e3
    moved = True
    if k is not None:
        scored.append(k)
    ex.follow(time_parameterise(to_pre))
    if tool == "gripper":
        ex.follow(time_parameterise(down, line=True))
        ex.set_gripper(CLOSED, 0.8)
    else:
        touched = ex.follow(time_parameterise(down, line=True), until=lambda d: cup.compression(d) >= SUCTION_PRESS)
        pick.grasp["pressed_mm"] = round(cup.compression(data) * 1e3, 1)
        cup.vacuum = True
        ex.hold(VACUUM_S)
        pick.grasp["seal"] = round(cup.last.fraction, 3)
        pick.grasp["touched"] = bool(touched)
        t0 = time.perf_counter()
        try:
            p_now, _ = planner.kin.forward(ex.target)
            up = planner.line(ex.target, p_now + [0, 0, lift_for(chosen.geometry)], R, check=False)
        except Unreachable as exc:
            planning += (time.perf_counter() - t0) * 1e3
            cup.vacuum = False
            ex.hold(0.3)
            try:  # back home, so that the next picture (and the verdict's) does not show the arm
                _go(ex, planner, HOME)
            except Unreachable:
                ex.follow(time_parameterise([ex.target, HOME]))
            pick.planning_ms = planning
            return done("unreachable", "the lift: " + exc.reason)
        planning += (time.perf_counter() - t0) * 1e3
    ex.frame("grasp")
    ex.follow(time_parameterise(up, line=True))
    risen = [j for j in range(len(cell.objects)) if data.xipos[cell.object_bodies[j]][2] - rest[j] >= HELD_RISE]
    pick.lifted = [cell.objects[j].name for j in risen]
    tcp_now = data.site_xpos[cell.tcp_site]
    # what is held: the target when it rose, else what rose nearest the TCP (the cell cannot tell,
    # and carries on with whatever it holds)
    held = k if k is not None and k in risen else (
        min(risen, key=lambda j: float(np.linalg.norm(data.xpos[cell.object_bodies[j]] - tcp_now))) if risen else None)
    if held is not None:
        scored[:] = [held]
    if held is not None and held != k:
        pick.other_object = cell.objects[held].name
        pick.object, pick.material = cell.objects[held].name, cell.objects[held].material

    def release() -> None:
        ex.grip = OPEN
        cup.vacuum = False
        ex.hold(0.5)

    def home() -> None:
        try:
            _go(ex, planner, HOME)
        except Unreachable:
            ex.follow(time_parameterise([ex.target, HOME]))

    def abort(cause: str, reason: str, since: float | None = None) -> Pick:
        """Let go, go home, and end the pick (``since``: planning under way since then)."""
        release()
        home()
        pick.planning_ms = planning + (0.0 if since is None else (time.perf_counter() - since) * 1e3)
        return done(cause, reason)

    if held is None:
        failed.append((np.asarray(chosen.choice.position, float), tool))
        return abort("missed", f"seal {pick.grasp['seal']:.2f}" if tool == "suction" else "")
    # show the held object to the classification camera, classify, place in its bin
    t0 = time.perf_counter()
    attached = _attachment(cell, data, held)
    planner.obj = np.zeros(cell.model.ngeom, bool)
    planner.obj[cell.geoms_of[held]] = True
    yaw = float(np.arctan2(R[1, 1], R[0, 1]))
    try:
        planner.snapshot(data)
        q_show = reach(planner, SHOW_TCP, yaw, [ex.target, HOME], attached)
        to_show = planner.plan(ex.target, q_show, attached=attached)
    except Unreachable as exc:
        return abort("unreachable", "to the camera: " + exc.reason, t0)
    planning += (time.perf_counter() - t0) * 1e3
    ex.follow(time_parameterise(to_show))
    ex.hold(0.3)
    moved = _slipped_by(cell, data, held, attached)
    if moved > LOST_SHIFT:  # physics: it fell on the way (a real cell's finger or vacuum sensor)
        return abort("dropped", f"lost on the way to the camera (moved {moved * 100:.0f} cm from where it was held)")
    shown = br.classify_rig.view(data, cell.classify_camera)
    if br.station is not None:
        br.station(pick, shown)
    t0 = time.perf_counter()
    result = material.predict(shown)
    pick.classify_ms = (time.perf_counter() - t0) * 1e3
    pick.predicted, pick.confidence, pick.unsure = result.material, float(result.confidence), result.unsure
    if on_frame is not None:
        on_frame("classify", shown, pick)
    pick.destination = result.material if result.material in BINS else None
    if pick.destination is None:
        return abort("dropped", f"the material job said {result.material!r}, which has no bin")
    if br.manual_sort and result.unsure:
        pick.destination = MANUAL  # not sure enough to sort it: a person will
    t0 = time.perf_counter()
    sent = sum(q.destination == pick.destination for q in previous)
    # the held object's footprint about the TCP at each turn reach() may give the tool over the bin,
    # in its order; the spot and turn chosen together, and reach() asked for that turn first (a
    # disc for any turn, as before the twenty-eighth session, covered most of a bin's floor for a
    # long object: one tall object standing anywhere read the bin as full)
    held_points, tcp = object_points(cell, data, held), data.site_xpos[cell.tcp_site]
    turns = reach_turns(yaw)
    cx, cy, surface, pick.bin_swapped, turn = choose_place(br, data, pick.destination, held,
                                                           held_footprints(cell, data, held_points, turns), sent,
                                                           bin_rng)
    pick.grasp["bin_surface"] = round(surface, 3) if np.isfinite(surface) else None
    hang = float(tcp[2] - data.xpos[cell.object_bodies[held]][2]) + 0.05
    above = np.array([cx, cy, BIN_WALL + max(0.12, hang + 0.08)])
    # lowered into the bin until what it holds is PLACE_HEIGHT above the floor, or it or the tool
    # touches the bin or what lies in it (a cell's force sensing), then let go: dropped from above
    # the walls, a tall object fell over them
    reach_down = float(tcp[2] - held_points[:, 2].min())
    release_z = min(above[2] - 0.06, reach_down + PLACE_HEIGHT)
    try:
        attached = _attachment(cell, data, held)
        planner.snapshot(data)
        q_above = reach(planner, above, turns[turn], [ex.target, HOME], attached)
        to_bin = planner.plan(ex.target, q_above, attached=attached)
        _, R_above = planner.kin.forward(q_above)
        # whether the arm could take the turn the spot was chosen for (reach() falls back to others)
        pick.grasp["place_turn_kept"] = bool(rotation_angle(R_above, top_down_rotation(turns[turn])) < np.radians(5))
        lower = planner.line(q_above, [cx, cy, release_z], R_above, check=False)
    except Unreachable as exc:
        return abort("unreachable", "to the bin: " + exc.reason, t0)
    planning += (time.perf_counter() - t0) * 1e3
    ex.follow(time_parameterise(to_bin))
    stopped = ex.follow(time_parameterise(lower, line=True), until=touch_guard(cell, held))
    pick.grasp["placed_at"] = round(float(data.site_xpos[cell.tcp_site][2]) - reach_down, 3)  # its bottom, m
    pick.grasp["place_touched"] = bool(stopped)
    release()
    try:  # straight back up from where it let go (where the guard stopped it, or the bottom)
        back = planner.line(ex.target, above, R_above, check=False)
    except Unreachable:
        back = [ex.target, q_above]
    ex.follow(time_parameterise(back, line=True))
    home()
    pick.planning_ms = planning
    ex.frame("placed")
    pick.landed = in_bin(cell, data, held)
    pick.final = np.round(data.xpos[cell.object_bodies[held]], 3).tolist()
    pick.success = pick.landed is not None and pick.landed == pick.destination
    pick.right_bin = None if pick.landed in (None, MANUAL) else pick.landed == pick.material
    if not pick.success:
        return done("dropped", "lies in no bin" if pick.landed is None else f"fell into the {pick.landed} bin")
    return done(None)


LEFT_SHARE = 0.1  # truth: an object showing in less than this share of its pixels before the pick has left the view


def _verify(br: BinRun, data, pick: Pick, before, target: np.ndarray, scored: list, rng, on_frame,
            seg_before: np.ndarray) -> None:
    """The camera's verdict on the pick (:func:`graspkit.cell.pickcheck.judge_removal`) from a second
    picture, and the truth it is scored against: the scored object is gone from the overhead view
    when MuJoCo's segmentation shows it in less than :data:`LEFT_SHARE` of the pixels it showed
    before (what the camera is asked; an object that fell back onto the pile is still in view)."""
    from graspkit.cell.pickcheck import difference_picture, judge_removal

    after = br.rig.render(data, rng)
    mask = target.reshape(before.depth.shape)
    verdict = judge_removal(before.depth, after.depth, mask)
    pick.verified, pick.verify = verdict.picked, verdict.to_dict()
    if scored:
        geoms = br.cell.geoms_of[scored[0]]
        shown = int(np.isin(seg_before, geoms).sum())
        pick.left_pile = bool(np.isin(br.rig.segmentation(data), geoms).sum() < LEFT_SHARE * shown) if shown else None
    if on_frame is not None:
        on_frame("verify", difference_picture(before.depth, after.depth, mask), pick)


LOST_SHIFT = 0.03  # m an object may move in the jaws or on the cup before it counts as lost
PLACE_HEIGHT = 0.02  # m above the bin's floor the held object's lowest point is let go


def touch_guard(cell: BinCell, k: int) -> Callable:
    """``touches(data)``: whether object ``k`` or the robot holding it touches anything else (the bin,
    the table, another object): the guard of the lowering into a bin, as a cell's force sensing feels
    it. The geom mask is built once; the guard runs at every physics step of the lowering."""
    ours = np.zeros(cell.model.ngeom, bool)
    ours[cell.geoms_of[k]] = True
    ours[cell.robot_geoms] = True

    def touches(data) -> bool:
        n = data.ncon
        g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
        return bool(np.any((ours[g1] != ours[g2]) & (data.contact.dist[:n] <= 0)))

    return touches


def _slipped_by(cell: BinCell, data, k: int, held: Attachment) -> float:
    """How far (m) object ``k`` now lies from where ``held`` had it in the TCP frame."""
    return float(np.linalg.norm(_attachment(cell, data, k).T_tcp_object[:3, 3] - held.T_tcp_object[:3, 3]))


def _attachment(cell: BinCell, data, k: int) -> Attachment:
    T_tcp, T_obj = np.eye(4), np.eye(4)
    T_tcp[:3, :3], T_tcp[:3, 3] = data.site_xmat[cell.tcp_site].reshape(3, 3), data.site_xpos[cell.tcp_site]
    T_obj[:3, :3], T_obj[:3, 3] = data.xmat[cell.object_bodies[k]].reshape(3, 3), data.xpos[cell.object_bodies[k]]
    return Attachment(np.linalg.inv(T_tcp) @ T_obj, qpos_adr=int(cell.object_qpos[k]))


def _mark(rgb: np.ndarray, labels: np.ndarray, cluster: int) -> np.ndarray:
    """The camera picture with the target cluster's pixels tinted red."""
    img = rgb.copy()
    sel = (labels == cluster).reshape(img.shape[:2])
    img[sel] = (0.5 * img[sel] + 0.5 * np.array([230, 30, 30])).astype(np.uint8)
    return img


def pile_names(rng: np.random.Generator, n: int, pool: tuple[str, ...] = DEFAULT_BIN) -> list[str]:
    """``n`` names from ``pool``, each object's material drawn first, carton or plastic with equal
    odds (paper 001's test set was half carton, half plastic), then one of that material's names."""
    from graspkit.cell.objects import MATERIAL

    by = {m: [name for name in pool if MATERIAL.get(name) == m] for m in ("carton", "plastic")}
    kinds = [m for m in by if by[m]]
    names = []
    for _ in range(n):
        group = by[kinds[int(rng.integers(len(kinds)))]]
        names.append(group[int(rng.integers(len(group)))])
    return names


def run_bin(seed: int, run: int, material, names: list[str] | None = None, n_objects: int = N_OBJECTS,
            image_size: int = 320, on_frame: Callable | None = None, max_failures: int = MAX_FAILURES,
            verify: bool = True, manual_sort: bool = True, station: Callable | None = None) -> Run:
    """One run: a pile of ``names`` (default: ``n_objects`` drawn from :data:`DEFAULT_BIN` by the
    seed) cleared by the cycle above. Run ``run`` with seed ``seed`` depends only on ``(seed, run)``,
    the names and the order of OMPL's plans. ``verify``: judge each pick from the pictures before
    and after it (:mod:`.pickcheck`; its pictures' noise has its own stream, so the run is the same
    either way). ``manual_sort``: an object the material job is unsure of goes to the manual-sort bin
    (:data:`~graspkit.cell.bincell.MANUAL`); ``False``: every object to the bin of its best guess.
    ``station(pick, picture)``: called with every classification picture (RGB uint8) as it is taken."""
    wall0 = time.perf_counter()
    rng = np.random.default_rng([seed, run])
    names = list(names) if names else pile_names(rng, n_objects)
    br = BinRun(names, seed, run, image_size=image_size, manual_sort=manual_sort, station=station)
    try:
        cell = br.cell
        data = cell.new_data()
        br.changer.reset(data)
        br.set_tool(None)
        drop_pile(br, data, rng)
        data.time = 0.0
        ex = Executor(cell, data, on_frame=None)
        ex.before_step.append(br.cup.update)
        ex.target = HOME.copy()
        cfg = scene_config()
        picks: list[Pick] = []
        failed: list = []
        failures, stop = 0, "attempts"
        for attempt in range(2 * len(names) + max_failures):
            frames = None
            if on_frame is not None:
                def frames(d, label, attempt=attempt):
                    on_frame(attempt, label, br.rig.view(d, "overview"), None)
                ex.on_frame = frames
            p = pick_once(br, data, ex, cfg, material, run, attempt, rng,
                          on_frame=None if on_frame is None else (lambda label, img, pk, a=attempt: on_frame(a, label, img, pk)),
                          previous=picks, failed=failed,
                          verify_rng=np.random.default_rng([seed, run, attempt, VERIFY_STREAM]) if verify else None,
                          bin_rng=np.random.default_rng([seed, run, attempt, BIN_STREAM]))
            if p is None:
                stop = "clear"
                break
            if p.cause == "given_up":  # nothing left it has not failed on: not an attempt
                stop = "given_up"
                break
            picks.append(p)
            failures = 0 if p.success else failures + 1
            if failures >= max_failures:
                stop = "failures"
                break
        objects = []
        for k, obj in enumerate(cell.objects):
            objects.append({"name": obj.name, "material": obj.material, "bin": br.emptied.get(k, in_bin(cell, data, k)),
                            "attempts": sum(p.object == obj.name for p in picks)})
        # attempts on an object are counted by name; several objects of one name share theirs
        return Run(run=run, objects=objects, picks=picks, sim_s=float(data.time), wall_s=time.perf_counter() - wall0,
                   stop=stop)
    finally:
        br.close()


def summarise(runs: list[Run]) -> dict:
    """Clearance, attempts per object, right tool and right bin, picks per hour (simulated time),
    perception latency, failures by cause."""
    picks = [p for r in runs for p in r.picks]
    objects = [o for r in runs for o in r.objects]
    n_obj = len(objects)
    placed = [o for o in objects if o["bin"] is not None]  # cleared from the pile, the manual bin included
    sorted_ = [o for o in placed if o["bin"] != MANUAL]
    judged = [p for p in picks if p.tool_ok is not None]
    classified = [p for p in picks if p.predicted is not None and p.material is not None]
    sim = sum(r.sim_s for r in runs)
    ok = sum(p.success for p in picks)

    from graspkit.cell.pickcheck import median_max

    def stats(values):
        return median_max(values, empty={"median": 0.0, "max": 0.0})

    return {
        "scenario": "bin",
        "trials": len(runs),
        "objects": n_obj,
        "picks": len(picks),
        "successes": int(ok),
        "success_rate": round(ok / len(picks), 4) if picks else 0.0,
        "clearance": round(len(placed) / n_obj, 4) if n_obj else 0.0,
        "attempts_per_object": round(len(picks) / n_obj, 3) if n_obj else 0.0,
        "right_tool_rate": round(sum(p.tool_ok for p in judged) / len(judged), 4) if judged else None,
        "right_bin_rate": round(sum(o["bin"] == o["material"] for o in sorted_) / len(sorted_), 4) if sorted_ else None,
        "set_aside": len(placed) - len(sorted_),
        "set_aside_rate": round((len(placed) - len(sorted_)) / len(placed), 4) if placed else 0.0,
        "sorted_right_rate": round(sum(o["bin"] == o["material"] for o in sorted_) / n_obj, 4) if n_obj else 0.0,
        "material_accuracy": round(sum(p.predicted == p.material for p in classified) / len(classified), 4)
        if classified else None,
        "material_sure": material_sure(classified),
        "tools": {t: sum(p.tool == t for p in picks) for t in ("gripper", "suction", "none")},
        "tool_changes": sum(p.tool_change for p in picks),
        "bin_swaps": sum(p.bin_swapped for p in picks),  # full bins emptied (the bins' cameras)
        "fallbacks": {"picks": sum(p.fallback for p in picks), "successes": sum(p.fallback and p.success for p in picks)},
        "failures": {c: sum(p.cause == c for p in picks) for c in CAUSES},
        "stops": {s: sum(r.stop == s for r in runs) for s in STOPS},
        "per_object": _per_object(runs),
        "picks_per_hour_sim": round(ok / sim * 3600, 1) if sim > 0 else 0.0,
        "sim_time_s": round(sim, 2),
        "perception_ms": stats([p.perception_ms for p in picks]),
        "classify_ms": stats([p.classify_ms for p in picks if p.predicted is not None]),
        "render_ms": stats([p.render_ms for p in picks]),
        "planning_ms": stats([p.planning_ms for p in picks if p.planning_ms > 0]),
        "verification": verification(picks),
    }


def material_sure(classified: list[Pick]) -> dict:
    """The material job's answers split by its bundle's "unsure" flag: how many were sure and how
    many of those right, how many unsure and how many of those right (with manual sorting, the unsure
    ones are those set aside)."""
    sure = [p for p in classified if p.unsure is False]
    unsure = [p for p in classified if p.unsure is True]
    return {"sure": len(sure), "sure_right": sum(p.predicted == p.material for p in sure),
            "unsure": len(unsure), "unsure_right": sum(p.predicted == p.material for p in unsure),
            "no_threshold": len(classified) - len(sure) - len(unsure)}


def verification(picks: list[Pick]) -> dict:
    """The camera's verdicts (:mod:`.pickcheck`) on the picks that moved the arm to their object,
    scored against the pick's success (in the bin it was sent to) and against what the camera can
    see (the object left the pile); a failure is the positive class, as in paper 000."""
    from graspkit.cell.pickcheck import failure_confusion

    judged = [p for p in picks if p.verify]
    known = [p for p in judged if p.left_pile is not None]
    return {"picks": len(judged),
            "against_success": failure_confusion([p.verified for p in judged], [p.success for p in judged]),
            "against_left_pile": failure_confusion([p.verified for p in known], [p.left_pile for p in known]),
            "out_of_view_failures": sum(p.left_pile is True and not p.success for p in judged)}


PER_OBJECT_COUNTS = ("objects", "in_a_bin", "right_bin", "set_aside", "picks", "successes")


def _per_object(runs: list[Run]) -> dict:
    per: dict[str, dict] = {}
    for r in runs:
        for o in r.objects:
            e = per.setdefault(o["name"], dict.fromkeys(PER_OBJECT_COUNTS, 0))
            e["objects"] += 1
            e["in_a_bin"] += int(o["bin"] is not None)
            e["set_aside"] += int(o["bin"] == MANUAL)
            e["right_bin"] += int(o["bin"] is not None and o["bin"] == o["material"])
        for p in r.picks:
            if p.object is not None:
                e = per.setdefault(p.object, dict.fromkeys(PER_OBJECT_COUNTS, 0))
                e["picks"] += 1
                e["successes"] += int(p.success)
    for e in per.values():
        e["success_rate"] = round(e["in_a_bin"] / e["objects"], 4) if e["objects"] else 0.0
    return per
