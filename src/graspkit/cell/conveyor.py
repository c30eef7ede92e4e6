"""Scenario ``conveyor``: paper 002's cell in physics (issue 16).

Flat parts of the four known types of the points job (flange, bracket, plate, clip; the footprints
of :func:`graspkit.sim.conveyor.object_shape`, 1 px = 1 mm) ride a moving belt past an overhead RGB
camera; the **points** job (``graspkit.load("points-conveyor")``, its predictor) finds each part's
type and grasp point in every picture; the UR5e with a small suction cup picks each part **on the
fly** (descending, sucking and lifting while moving with the belt) and puts it in the bin of the type
the points job named.

The cell (:func:`build_conveyor_cell`):

- **belt**: a 6 m x 30 cm band (its top at ``z = 0``) on a slide joint along +x whose velocity is
  held at :data:`BELT_SPEED` before every physics step (an ideal drive; parts ride on it by
  friction); its surface shows the points simulator's ``belt`` texture (dark rubber with fine ribs),
  as a real belt's surface would be the one the model was trained on;
- **parts**: extruded footprints, :data:`THICKNESS` thick, of steel, aluminium, brass (metallic
  look) and black plastic, with their masses from area x thickness x density; they collide through
  convex pieces (a disc, two boxes for the L and the T, a rounded plate; holes are not modelled in
  the collision) and render with their holes;
- **camera**: 288 x 288 px RGB looking straight down on the belt upstream of the robot, its field of
  view chosen so that one pixel is 1 mm on the belt (the points job's scale);
- **tool**: the suction tool of :mod:`.suction` (spring-loaded cup, swivelling lip ring, seal and
  leak rule, force limit) with an 8 mm lip ring (:data:`CUP`): the bracket's arm is 16 mm wide, so a
  larger ring would hang over its edges; its force limit is 3.0 N, five times the heaviest part's
  weight;
- four **bins**, one per type, beside the robot.

**Each run** (:func:`run_conveyor`): ``n`` parts drawn by the seed (type, place across the belt,
yaw; spaced along it) ride in. The camera takes a picture every :data:`FRAME_S` simulated seconds
whatever the arm does (a hook before the physics steps); each picture goes to the points job and
every point becomes a world point on the part's top face (the camera's ray through the pixel met
with the plane of the belt top plus the part thickness: a flat belt and a calibrated camera, as
paper 002's monocular camera has). Points near a track's predicted position (the belt's travel
since, from its encoder: the drive's speed) join that track; a track's type is the commonest of its
points'. The arm takes the most downstream track not yet tried that will be inside its window
(:data:`WINDOW`) in time: a planned path to a pose above where the part will be, a wait until it
comes, then one tracking motion: down onto it, :data:`PRESS` into the cup's spring, vacuum,
:data:`DWELL` s, up :data:`LIFT`, all the while moving with the belt; then a planned path to the bin
of the track's type, release, and on.

What the cell knows comes from the camera and the belt's speed; the truth (which part a track
followed, its true grasp point, where it ends) is used only to score:

- **localisation** (paper 002's measure): the distance from each track's last point to the true
  grasp point of the part it follows, and whether the type is right;
- **success**: the part lies in the bin of its true type. Failure causes: ``unseen`` (no track
  followed it), ``passed`` (tracked, but out of the window before the arm was free), ``unreachable``
  (IK or the planner refused), ``missed`` (it did not rise), ``dropped`` (it rose, lies in no bin),
  ``wrong_bin`` (in the bin of another type: the points job named the wrong type).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from graspkit.cell.world import ARM_JOINTS, HOME, _box, add_bin, arm_spec, data_at_home

BELT_Y = 0.45  # m, the belt's centre line
BELT_HALF_WIDTH = 0.15
BELT_HALF_LENGTH = 3.0
BELT_START_X = -1.6  # the belt's centre at t = 0 (it covers -4.6 .. 1.4 m, then moves +x)
BELT_SPEED = 0.05  # m/s
THICKNESS = {"flange": 0.003, "bracket": 0.003, "plate": 0.003, "clip": 0.004}
DENSITY = {"flange": 7850.0, "bracket": 2700.0, "plate": 8500.0, "clip": 1200.0}  # steel, aluminium, brass, plastic
CAMERA_X = -0.40  # m: the camera's centre over the belt, upstream of the robot
CAMERA_HEIGHT = 0.40
IMAGE = 288
FRAME_S = 0.5  # s between pictures
WINDOW = (-0.15, 0.25)  # m along the belt where the arm picks
FIRST_X = -0.62  # m: where the first part lies at t = 0 (just upstream of the camera's view)
SPACING = (0.35, 0.50)  # m between consecutive parts along the belt (7-10 s at BELT_SPEED: a pick cycle takes 6-9 s)
CUP = 0.008  # m, the lip ring's diameter
APPROACH = 0.05  # m above the part where the tracking motion starts
PRESS = 0.004  # m the cup is pushed into its spring on the part
DESCENT_S = 0.5
DWELL = 0.25  # s of vacuum before lifting
LIFT = 0.06
LIFT_S = 0.5
HELD_RISE = 0.03  # m above the belt after the lift: held
#: joint speed (rad/s) and acceleration (rad/s^2) while a part hangs on the cup: the cell's 1.2 / 2.5
#: shook an 8 g clip off the 8 mm cup on the long swing to its bin (seed 0, run 0); 0.4 / 0.8 and 0.5 / 1.0 held it
CARRY = (0.5, 1.0)
TRACK_GATE = 0.02  # m: a point this near a track's prediction joins it
BIN_INNER = 0.06
BIN_WALL = 0.05
#: the bin of each type, beside the robot
BINS = {"flange": (-0.42, 0.16), "bracket": (-0.24, 0.16), "plate": (0.24, 0.16), "clip": (0.42, 0.16)}
CAUSES = ("unseen", "passed", "unreachable", "missed", "dropped", "wrong_bin")
PREFIX = "st_"


# --- the parts ----------------------------------------------------------------------------------

def _pieces(kind: str) -> list[tuple]:
    """The primitives (mm, object frame) the physics collides with: ``("box", cx, cy, hx, hy)`` and
    ``("cylinder", cx, cy, r)``, covering the footprint of :func:`graspkit.sim.conveyor.object_shape`
    without its holes. Primitives, not meshes: MuJoCo's sphere-box and sphere-cylinder contacts are
    analytic, and the suction lip's seal is judged from the distances of its spheres (a thin convex
    mesh gave distances off by a millimetre, and a held clip fell off the cup)."""
    if kind == "flange":
        return [("cylinder", 0, 0, 27)]
    if kind == "bracket":  # the L: two arms
        return [("box", 0, -20, 28, 8), ("box", -20, 5, 8, 17)]
    if kind == "plate":  # a 44 x 24 rectangle buffered by 8: a cross of two boxes and four corner discs
        return [("box", 0, 0, 30, 12), ("box", 0, 0, 22, 20)] + [("cylinder", sx * 22, sy * 12, 8)
                                                                for sx in (-1, 1) for sy in (-1, 1)]
    if kind == "clip":  # the T (bar and stem; their 2 mm rounding kept as 2 mm wider boxes)
        return [("box", 0, -15, 30, 9), ("box", 0, 12, 9, 18)]
    raise ValueError(f"unknown part type {kind!r}")


def _piece_area(piece) -> float:
    return 4 * piece[3] * piece[4] if piece[0] == "box" else np.pi * piece[3] ** 2


def _prism(polygon_mm, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (m) and triangles of ``polygon_mm`` (shapely, may have holes) extruded from z = 0 to
    ``thickness``: top and bottom by constrained Delaunay triangulation, walls along every ring."""
    import shapely
    from shapely.geometry.polygon import orient

    poly = orient(polygon_mm, 1.0)
    verts: list[tuple[float, float, float]] = []
    tris: list[tuple[int, int, int]] = []
    index: dict[tuple[float, float, float], int] = {}

    def vid(x, y, z):
        key = (round(x * 1e-3, 7), round(y * 1e-3, 7), z)
        if key not in index:
            index[key] = len(verts)
            verts.append(key)
        return index[key]

    for t in shapely.constrained_delaunay_triangles(poly).geoms:
        (ax, ay), (bx, by), (cx, cy) = list(t.exterior.coords)[:3]
        if (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) < 0:
            (bx, by), (cx, cy) = (cx, cy), (bx, by)
        tris.append((vid(ax, ay, thickness), vid(bx, by, thickness), vid(cx, cy, thickness)))
        tris.append((vid(ax, ay, 0.0), vid(cx, cy, 0.0), vid(bx, by, 0.0)))
    for ring in [poly.exterior, *poly.interiors]:
        pts = list(ring.coords)[:-1]
        for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]):
            a, b, c, d = vid(x0, y0, 0.0), vid(x1, y1, 0.0), vid(x1, y1, thickness), vid(x0, y0, thickness)
            tris += [(a, b, c), (a, c, d)]
    return np.array(verts, float), np.array(tris, int)


@dataclass
class Part:
    type: str
    x: float  # m, its frame's origin at t = 0 (world)
    y: float
    yaw: float
    grasp: tuple[float, float]  # m, the grasp point in the part's frame (object_shape's, mm / 1000)


def draw_parts(rng: np.random.Generator, n: int) -> list[Part]:
    """``n`` parts: type uniformly among the points job's four, across the belt within 7 cm of its
    centre, any yaw, spaced :data:`SPACING` apart upstream of :data:`FIRST_X`."""
    from graspkit.sim.conveyor import OBJECT_TYPES, object_shape

    parts, x = [], FIRST_X
    for _ in range(n):
        kind = OBJECT_TYPES[int(rng.integers(len(OBJECT_TYPES)))]
        _, (gx, gy) = object_shape(kind)
        parts.append(Part(kind, float(x), float(BELT_Y + rng.uniform(-0.07, 0.07)), float(rng.uniform(-np.pi, np.pi)),
                          (gx * 1e-3, gy * 1e-3)))
        x -= float(rng.uniform(*SPACING))
    return parts


# --- the cell -----------------------------------------------------------------------------------

@dataclass
class ConveyorCell:
    model: object
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_ctrl: np.ndarray
    grip_ctrl: int  # -1: no gripper (the executor commands it only when >= 0)
    tcp_site: int
    camera: int
    belt_dof: int
    part_bodies: np.ndarray
    part_qpos: np.ndarray
    object_geoms: np.ndarray
    geoms_of: list[np.ndarray]
    robot_geoms: np.ndarray
    arm_geoms: np.ndarray
    pad_geoms: np.ndarray
    table_geom: int
    bin_geoms: np.ndarray
    parts: list[Part] = field(default_factory=list)

    def new_data(self):
        return data_at_home(self)


def build_conveyor_cell(parts: list[Part]) -> ConveyorCell:
    import mujoco

    from graspkit.cell.suction import suction_tool_spec
    from graspkit.cell.world import _has_ancestor
    from graspkit.sim.conveyor import _MATERIAL, object_shape, surface_texture

    spec = arm_spec()
    spec.site("attachment_site").attach_body(suction_tool_spec(diameter=CUP).worldbody.first_body(), PREFIX, "")
    for body in spec.bodies:
        body.gravcomp = 1.0
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 640, 480
    spec.light("spotlight").castshadow = False
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    w = spec.worldbody
    w.add_light(name="top", pos=[-0.2, 0.45, 1.4], dir=[0, 0, -1], diffuse=[0.5, 0.5, 0.5], castshadow=True)
    # the frame the belt runs on, and a stand for the robot and the bins
    _box(w, "table", (0.7, 0.16, 0.025), (0.0, 0.14, -0.025), (0.5, 0.5, 0.52, 1))
    _box(w, "frame", (2.0, BELT_HALF_WIDTH + 0.02, 0.04), (0.0, BELT_Y, -0.05), (0.3, 0.3, 0.32, 1),
         contype=0, conaffinity=0)
    tex = spec.add_texture(name="belt", type=mujoco.mjtTexture.mjTEXTURE_2D, width=IMAGE, height=IMAGE, nchannel=3)
    tex.data = (surface_texture("belt", np.random.default_rng(0)) * 255).astype(np.uint8).tobytes()
    mat = spec.add_material(name="belt", texuniform=True, texrepeat=[1 / (IMAGE * 1e-3), 1 / (IMAGE * 1e-3)])
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "belt"
    belt = w.add_body(name="belt", pos=[BELT_START_X, BELT_Y, -0.005])
    belt.add_joint(name="belt_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], damping=0.0)
    belt.add_geom(name="belt", type=mujoco.mjtGeom.mjGEOM_BOX, size=[BELT_HALF_LENGTH, BELT_HALF_WIDTH, 0.005],
                  mass=30.0, material="belt", friction=[0.6, 0.005, 0.0001])
    bin_names = []
    for kind, c in BINS.items():
        bin_names += add_bin(w, c, prefix=f"bin_{kind}_wall", rgba=(0.35, 0.4, 0.5, 1), inner=BIN_INNER, wall=BIN_WALL)
    fov = float(np.degrees(2 * np.arctan(IMAGE * 1e-3 / 2 / CAMERA_HEIGHT)))
    w.add_camera(name="belt_cam", pos=[CAMERA_X, BELT_Y, CAMERA_HEIGHT], quat=[1, 0, 0, 0], fovy=fov)
    w.add_camera(name="overview", pos=[0.9, 1.4, 0.8], xyaxes=[-0.84, 0.54, 0, -0.25, -0.4, 0.88], fovy=50)
    for i, part in enumerate(parts):
        colour, metallic = _MATERIAL[part.type]
        h = THICKNESS[part.type]
        shape, _ = object_shape(part.type)
        # metal with a specular lobe, the black plastic matt (a specular plastic top seen straight from above
        # under the overhead light rendered mid-grey, like the belt)
        spec.add_material(name=f"part{i}_look", rgba=list(colour) + [1.0], specular=0.5 if metallic else 0.0,
                          shininess=0.6 if metallic else 0.0, reflectance=0.0)
        body = w.add_body(name=f"part{i}", pos=[part.x, part.y, 0.0005],
                          quat=[np.cos(part.yaw / 2), 0, 0, np.sin(part.yaw / 2)])
        body.add_freejoint(name=f"part{i}_free")
        v, t = _prism(shape, h)
        spec.add_mesh(name=f"part{i}_visual", uservert=v.ravel().tolist(), userface=t.ravel().tolist())
        body.add_geom(name=f"part{i}_look", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"part{i}_visual",
                      material=f"part{i}_look", contype=0, conaffinity=0, mass=0.0)
        pieces = _pieces(part.type)
        mass = DENSITY[part.type] * h * shape.area * 1e-6  # the true footprint, holes out
        total = sum(_piece_area(p) for p in pieces)
        for j, piece in enumerate(pieces):
            kw = dict(name=f"part{i}_geom{j}", mass=mass * _piece_area(piece) / total, group=3, rgba=[0, 0, 0, 0],
                      friction=[0.6, 0.01, 0.0001], condim=4)
            if piece[0] == "box":
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[piece[3] * 1e-3, piece[4] * 1e-3, h / 2],
                              pos=[piece[1] * 1e-3, piece[2] * 1e-3, h / 2], **kw)
            else:
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[piece[3] * 1e-3, h / 2, 0],
                              pos=[piece[1] * 1e-3, piece[2] * 1e-3, h / 2], **kw)
    model = spec.compile()

    def idn(kind, name):
        return mujoco.mj_name2id(model, kind, name)

    jids = [idn(mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
    acts = [idn(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1",
                                                            "wrist_2", "wrist_3")]
    base = idn(mujoco.mjtObj.mjOBJ_BODY, "base")
    collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    robot_bodies = {b for b in range(model.nbody) if _has_ancestor(model, b, base)}
    bodies = np.array([idn(mujoco.mjtObj.mjOBJ_BODY, f"part{i}") for i in range(len(parts))], int)
    geoms_of = [np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] == b and collide[g]]) for b in bodies]
    robot = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies and collide[g]])
    return ConveyorCell(
        model=model, arm_qpos=np.array([model.jnt_qposadr[j] for j in jids]),
        arm_dof=np.array([model.jnt_dofadr[j] for j in jids]), arm_ctrl=np.array(acts), grip_ctrl=-1,
        tcp_site=idn(mujoco.mjtObj.mjOBJ_SITE, PREFIX + "tcp"), camera=idn(mujoco.mjtObj.mjOBJ_CAMERA, "belt_cam"),
        belt_dof=int(model.jnt_dofadr[idn(mujoco.mjtObj.mjOBJ_JOINT, "belt_slide")]),
        part_bodies=bodies, part_qpos=np.array([model.jnt_qposadr[model.body_jntadr[b]] for b in bodies], int),
        object_geoms=np.concatenate(geoms_of) if len(geoms_of) else np.zeros(0, int), geoms_of=geoms_of,
        robot_geoms=robot, arm_geoms=robot, pad_geoms=np.zeros(0, int),
        table_geom=idn(mujoco.mjtObj.mjOBJ_GEOM, "belt"),
        bin_geoms=np.array([idn(mujoco.mjtObj.mjOBJ_GEOM, n) for n in bin_names] + [idn(mujoco.mjtObj.mjOBJ_GEOM, "table")]),
        parts=list(parts))


def true_grasp_point(cell: ConveyorCell, data, k: int) -> np.ndarray:
    """Truth: part ``k``'s grasp point in the world (m; on its top face)."""
    b = cell.part_bodies[k]
    R = data.xmat[b].reshape(3, 3)
    g = cell.parts[k].grasp
    return data.xpos[b] + R @ np.array([g[0], g[1], THICKNESS[cell.parts[k].type]])


def in_bin(cell: ConveyorCell, data, k: int) -> str | None:
    p = data.xpos[cell.part_bodies[k]]
    for kind, c in BINS.items():
        if np.all(np.abs(p[:2] - np.asarray(c)) < BIN_INNER) and p[2] < BIN_WALL:
            return kind
    return None


# --- perception: pictures, points, tracks -------------------------------------------------------

@dataclass
class Track:
    """One part as the cell follows it: its points (world m, on the part's top face) with times."""

    id: int
    points: list = field(default_factory=list)  # (t, x, y, type, score)
    tried: bool = False
    truth: list = field(default_factory=list)  # per point: (nearest part, distance m) -- scoring only

    @property
    def type(self) -> str:
        return Counter(p[3] for p in self.points).most_common(1)[0][0]

    def at(self, t: float, speed: float) -> np.ndarray:
        """Where its grasp point is at time ``t`` (the belt carries it along +x at ``speed``)."""
        t0, x, y = self.points[-1][:3]
        return np.array([x + speed * (t - t0), y])


def pixel_on_plane(camera, T_world_camera: np.ndarray, u: float, v: float, z: float) -> np.ndarray:
    """The world point (m) where the ray through pixel ``(u, v)`` (column, row; pixel centres at
    integers) of ``camera`` (a :class:`graspkit.geometry.PinholeCamera`, OpenCV frame posed by
    ``T_world_camera``) meets the horizontal plane at height ``z``."""
    ray = T_world_camera[:3, :3] @ np.array([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0])
    if abs(ray[2]) < 1e-9:
        raise ValueError("the pixel's ray is parallel to the plane")
    return T_world_camera[:3, 3] + (z - T_world_camera[2, 3]) / ray[2] * ray


class Eyes:
    """The camera and the points job, run every :data:`FRAME_S` of simulated time (a hook before the
    physics steps) whatever the arm is doing; points become tracks."""

    def __init__(self, cell: ConveyorCell, predictor, on_picture: Callable | None = None) -> None:
        from graspkit.cell.camera import CameraRig

        self.cell, self.predictor = cell, predictor
        self.rig = CameraRig(cell.model, cell.camera, size=IMAGE)
        self.tracks: list[Track] = []
        self.next_shot = 0.0
        self.points_ms: list[float] = []
        self.pictures = 0
        self.on_picture = on_picture

    def speed(self, data) -> float:
        return float(data.qvel[self.cell.belt_dof])  # the belt's encoder

    def __call__(self, data) -> None:
        data.qvel[self.cell.belt_dof] = BELT_SPEED  # the drive
        if data.time + 1e-9 < self.next_shot:
            return
        self.next_shot += FRAME_S
        import mujoco

        mujoco.mj_forward(self.cell.model, data)  # poses of this instant for the camera and the truth
        rgb = self.rig.view(data, self.cell.camera)
        t0 = time.perf_counter()
        found = self.predictor.predict(rgb).points
        self.points_ms.append((time.perf_counter() - t0) * 1e3)
        self.pictures += 1
        T = self.rig.pose(data)
        truth = np.array([true_grasp_point(self.cell, data, k)[:2] for k in range(len(self.cell.parts))])
        for p in found:
            xy = pixel_on_plane(self.rig.intrinsics, T, p.x, p.y, THICKNESS.get(p.type, 0.003))[:2]
            d = np.linalg.norm(truth - xy, axis=1) if len(truth) else np.zeros(0)
            near = (int(np.argmin(d)), float(d.min())) if len(d) else (-1, np.inf)
            track = self._match(xy, data.time, self.speed(data))
            track.points.append((float(data.time), float(xy[0]), float(xy[1]), p.type, float(p.score)))
            track.truth.append(near)
        if self.on_picture is not None:
            self.on_picture(data.time, rgb, found)

    def _match(self, xy: np.ndarray, t: float, speed: float) -> Track:
        best, gap = None, TRACK_GATE
        for tr in self.tracks:
            if tr.points[-1][0] >= t:  # one point per picture and track
                continue
            e = float(np.linalg.norm(tr.at(t, speed) - xy))
            if e < gap:
                best, gap = tr, e
        if best is None:
            best = Track(id=len(self.tracks))
            self.tracks.append(best)
        return best

    def close(self) -> None:
        self.rig.close()


# --- motion on the fly ----------------------------------------------------------------------------

@dataclass
class TimedPath:
    """Joint positions at given times, linear in between (the tracking motion: the TCP follows the
    belt, so its timing is the belt's, not a minimum-jerk profile). The interface of
    :class:`graspkit.cell.motion.Trajectory` that :meth:`graspkit.cell.execute.Executor.follow` uses."""

    times: np.ndarray
    qs: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def end(self) -> np.ndarray:
        return self.qs[-1]

    def sample(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.times, self.qs[:, j]) for j in range(self.qs.shape[1])])


def tracking_path(kin, q0: np.ndarray, start: float, where: Callable, heights: Callable, duration: float,
                  R: np.ndarray, blend: float, step: float = 0.02) -> TimedPath:
    """IK every ``step`` s for ``duration`` s: the TCP at ``where(t)`` (x, y) and ``heights(t)`` (z)
    for absolute times ``start + t``; the offset between the TCP's start and ``where(start)`` is
    taken out over the first ``blend`` seconds (a minimum-jerk blend), so a late or early arm
    catches the part during the descent."""
    from graspkit.cell.motion import Unreachable

    p0, _ = kin.forward(q0)
    offset = p0[:2] - np.asarray(where(start))
    ts = np.arange(0.0, duration + 1e-9, step)
    qs = [np.asarray(q0, float)]
    for t in ts[1:]:
        u = min(1.0, t / blend) if blend > 0 else 1.0
        s = 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5
        xy = np.asarray(where(start + t)) + offset * (1 - s)
        q = kin.inverse([xy[0], xy[1], heights(t)], R, seeds=[qs[-1]])
        if np.abs(q - qs[-1]).max() > 0.3:
            raise Unreachable("the tracking motion passes a wrist singularity (a joint would turn > 0.3 rad in 20 ms)")
        qs.append(q)
    return TimedPath(ts, np.array(qs))


# --- one run ------------------------------------------------------------------------------------

@dataclass
class Attempt:
    track: int
    type: str  # the points job's (the track's)
    part: int | None  # truth: the part it followed
    part_type: str | None
    intercept: list = field(default_factory=list)  # m, where the arm met it
    error_mm: float | None = None  # truth: its last point to the part's true grasp point
    seal: float | None = None
    lifted: bool = False
    bin: str | None = None  # where the part lies afterwards
    final: list = field(default_factory=list)  # m, truth: where it lies after the release
    cause: str | None = None
    reason: str = ""
    planning_ms: float = 0.0
    execution_s: float = 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["planning_ms"] = round(d["planning_ms"], 1)
        d["execution_s"] = round(d["execution_s"], 3)
        return d


@dataclass
class ConveyorRun:
    run: int
    parts: list[dict]  # type, where it ended, success, cause, localisation
    attempts: list[Attempt]
    tracks: int
    pictures: int
    points_ms: list[float]
    sim_s: float
    wall_s: float


def _wait_pose(kin) -> tuple[np.ndarray, np.ndarray]:
    from graspkit.cell.motion import top_down_rotation

    R = top_down_rotation(0.0)
    return kin.inverse([WINDOW[0], BELT_Y, 0.15], R, seeds=[HOME]), R


def run_conveyor(seed: int, run: int, predictor, n_parts: int = 6, on_frame: Callable | None = None) -> ConveyorRun:
    """One run of ``n_parts`` parts (see the module). Run ``run`` with seed ``seed`` depends only on
    ``(seed, run)`` and OMPL's plan order. ``on_frame(label, image, info)``: key frames (the first
    pictures with their points, the overview at each pick's grasp and place)."""
    from graspkit.cell.execute import Executor
    from graspkit.cell.motion import Kinematics, Planner, Unreachable, time_parameterise
    from graspkit.cell.suction import SuctionCup

    wall0 = time.perf_counter()
    rng = np.random.default_rng([seed, run, 2002])
    parts = draw_parts(rng, n_parts)
    cell = build_conveyor_cell(parts)
    kin = Kinematics("suction")
    planner = Planner(cell, kin)
    data = cell.new_data()
    shots = [0]

    def on_picture(t, rgb, found):
        if on_frame is not None and shots[0] < 3 and found:
            shots[0] += 1
            on_frame("camera", _mark_points(rgb, found), {"t": round(t, 2), "points": len(found)})

    eyes = Eyes(cell, predictor, on_picture)
    cup = SuctionCup(cell.model, PREFIX, cell.part_bodies, diameter=CUP)
    ex = Executor(cell, data)
    ex.before_step += [eyes, cup.update]
    overview = eyes.rig
    try:
        q_wait, R = _wait_pose(kin)
        data.qpos[cell.arm_qpos] = q_wait
        ex.target = q_wait.copy()
        ex.hold(0.2)
        last = parts[-1]
        t_end = (WINDOW[1] - last.x) / BELT_SPEED + 1.0
        attempts: list[Attempt] = []
        placed: dict[str, int] = Counter()
        while data.time < t_end:
            speed = eyes.speed(data)
            ready = [tr for tr in eyes.tracks if not tr.tried and len(tr.points) >= 2
                     and tr.at(data.time + 1.0, speed)[0] < WINDOW[1] - 0.02]
            if not ready:
                ex.hold(0.1)
                continue
            tr = max(ready, key=lambda t: t.at(data.time, speed)[0])
            tr.tried = True
            a = _attempt(cell, data, ex, planner, kin, cup, tr, speed, R, q_wait, placed, on_frame, overview)
            attempts.append(a)
            try:  # back to the waiting pose
                planner.snapshot(data)
                ex.follow(time_parameterise(planner.plan(ex.target, q_wait)))
            except Unreachable:
                ex.follow(time_parameterise([ex.target, q_wait]))
        ex.hold(0.5)
        return ConveyorRun(run=run, parts=_outcomes(cell, data, eyes.tracks, attempts), attempts=attempts,
                           tracks=len(eyes.tracks), pictures=eyes.pictures, points_ms=eyes.points_ms,
                           sim_s=float(data.time), wall_s=time.perf_counter() - wall0)
    finally:
        eyes.close()


def _attempt(cell, data, ex, planner, kin, cup, tr: Track, speed: float, R, q_wait, placed, on_frame, rig) -> Attempt:
    from graspkit.cell.motion import Attachment, Unreachable, time_parameterise

    sim0 = data.time
    part = Counter(k for k, _ in tr.truth).most_common(1)[0][0] if tr.truth else None
    a = Attempt(track=tr.id, type=tr.type, part=part, part_type=None if part is None else cell.parts[part].type)
    if part is not None:
        a.error_mm = round(float(tr.truth[-1][1]) * 1e3, 2)
    z_top = THICKNESS.get(tr.type, 0.003)
    t0 = time.perf_counter()
    try:
        # where to meet it: downstream of where it will be when the arm can be there
        lead = 1.5
        for _ in range(3):
            x_int = float(np.clip(tr.at(data.time + lead, speed)[0], WINDOW[0], WINDOW[1]))
            y = float(tr.points[-1][2])
            q_pre = kin.inverse([x_int, y, z_top + APPROACH], R, seeds=[ex.target, q_wait])
            planner.snapshot(data)
            path = planner.plan(ex.target, q_pre)
            move = time_parameterise(path)
            t_meet = tr.points[-1][0] + (x_int - tr.points[-1][1]) / speed
            if t_meet >= data.time + move.duration + 0.15:  # the arm is there before the part
                break
            lead = move.duration + 0.6
        else:
            raise Unreachable("the part would pass the window before the arm reaches it")
        if x_int >= WINDOW[1] and t_meet < data.time + move.duration + 0.15:
            raise Unreachable("the part leaves the window before the arm can meet it")
    except Unreachable as exc:
        a.planning_ms = (time.perf_counter() - t0) * 1e3
        a.cause, a.reason = "unreachable", exc.reason
        a.execution_s = data.time - sim0
        return a
    a.intercept = [round(x_int, 4), round(y, 4)]
    ex.follow(move, settle=0.0)
    wait = t_meet - data.time - 0.5 * DESCENT_S
    if wait > 0:
        ex.hold(wait)
    z_touch = z_top - PRESS

    def where(t):
        return tr.at(t, speed)

    try:
        t1 = time.perf_counter()
        start = data.time
        down = tracking_path(kin, ex.target, start, where,
                             lambda t: z_top + APPROACH + (z_touch - z_top - APPROACH) * _mj(t / DESCENT_S),
                             DESCENT_S, R, blend=DESCENT_S)
        up = tracking_path(kin, down.end, start + DESCENT_S, where,
                           lambda t: z_touch + LIFT * _mj(max(0.0, t - DWELL) / LIFT_S), DWELL + LIFT_S, R, blend=0.0)
        a.planning_ms = (t1 - t0) * 1e3 + (time.perf_counter() - t1) * 1e3
    except Unreachable as exc:
        a.planning_ms = (time.perf_counter() - t0) * 1e3
        a.cause, a.reason = "unreachable", exc.reason
        a.execution_s = data.time - sim0
        return a
    ex.follow(down, settle=0.0)
    cup.vacuum = True
    ex.follow(up, settle=0.0)
    a.seal = round(float(cup.last.fraction), 3)
    held = int(cup.last.body) if cup.last.sealed else -1
    k = int(np.flatnonzero(cell.part_bodies == held)[0]) if held in set(cell.part_bodies.tolist()) else None
    if on_frame is not None:
        on_frame("grasp", rig.view(data, "overview"), {"track": tr.id})
    if k is None or data.xpos[cell.part_bodies[k]][2] < HELD_RISE:
        cup.vacuum = False
        a.cause = "missed"
        a.reason = f"seal {a.seal:.2f}"
        a.execution_s = data.time - sim0
        return a
    a.lifted = True
    if k != part:
        a.part, a.part_type = k, cell.parts[k].type
    # the bin of the type the points job names now (the track kept gathering points while the arm came)
    a.type = tr.type
    cx, cy = BINS[a.type]
    n = placed[a.type]
    placed[a.type] += 1
    spot = np.array([cx + 0.02 * ((n % 2) * 2 - 1), cy + 0.02 * ((n // 2 % 2) * 2 - 1)])
    try:
        T_tcp, T_obj = np.eye(4), np.eye(4)
        T_tcp[:3, :3], T_tcp[:3, 3] = data.site_xmat[cell.tcp_site].reshape(3, 3), data.site_xpos[cell.tcp_site]
        b = cell.part_bodies[k]
        T_obj[:3, :3], T_obj[:3, 3] = data.xmat[b].reshape(3, 3), data.xpos[b]
        attached = Attachment(np.linalg.inv(T_tcp) @ T_obj, qpos_adr=int(cell.part_qpos[k]))
        planner.obj = np.zeros(cell.model.ngeom, bool)
        planner.obj[cell.geoms_of[k]] = True
        q_above = kin.inverse([spot[0], spot[1], BIN_WALL + 0.08], R, seeds=[ex.target, q_wait])
        planner.snapshot(data)
        to_bin = planner.plan(ex.target, q_above, attached=attached)
    except Unreachable as exc:
        cup.vacuum = False
        ex.hold(0.3)
        a.cause, a.reason = "unreachable", "to the bin: " + exc.reason
        a.execution_s = data.time - sim0
        return a
    ex.follow(time_parameterise(to_bin, max_velocity=CARRY[0], max_acceleration=CARRY[1]))
    try:  # down into the bin before letting go, so that a light part does not bounce out
        lower = planner.line(q_above, [spot[0], spot[1], BIN_WALL - 0.01], R, check=False)
    except Unreachable:
        lower = [q_above]
    ex.follow(time_parameterise(lower, line=True))
    cup.vacuum = False
    ex.hold(0.5)
    a.final = np.round(data.xpos[cell.part_bodies[k]], 3).tolist()
    if on_frame is not None:
        on_frame("placed", rig.view(data, "overview"), {"track": tr.id})
    a.bin = in_bin(cell, data, k)
    a.execution_s = data.time - sim0
    if a.bin is None:
        a.cause = "dropped"
    elif a.bin != cell.parts[k].type:
        a.cause, a.reason = "wrong_bin", f"the points job named it {a.type}"
    return a


def _mj(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5


def _outcomes(cell, data, tracks: list[Track], attempts: list[Attempt]) -> list[dict]:
    out = []
    for k, part in enumerate(cell.parts):
        followed = [tr for tr in tracks if tr.truth and Counter(n for n, _ in tr.truth).most_common(1)[0][0] == k]
        mine = [a for a in attempts if a.part == k]
        where = in_bin(cell, data, k)
        if where == part.type:
            cause = None
        elif where is not None:
            cause = "wrong_bin"
        elif not followed:
            cause = "unseen"
        elif mine:
            cause = mine[-1].cause or "dropped"
        else:
            cause = "passed"
        errs = [float(d) * 1e3 for tr in followed for n, d in tr.truth if n == k]
        types = [p[3] for tr in followed for p in tr.points]
        out.append({"part": k, "type": part.type, "bin": where, "success": where == part.type, "cause": cause,
                    "attempts": len(mine), "points": len(errs),
                    "error_mm_median": round(float(np.median(errs)), 2) if errs else None,
                    "type_right": (Counter(types).most_common(1)[0][0] == part.type) if types else None})
    return out


def _mark_points(rgb: np.ndarray, points) -> np.ndarray:
    import cv2

    img = np.ascontiguousarray(rgb.copy())
    for p in points:
        cv2.circle(img, (int(round(p.x)), int(round(p.y))), 6, (230, 40, 40), 2)
        cv2.putText(img, p.type, (int(p.x) + 8, int(p.y) - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (240, 220, 40), 1)
    return img


def summarise(runs: list[ConveyorRun]) -> dict:
    from graspkit.cell.pickcheck import median_max

    parts = [p for r in runs for p in r.parts]
    attempts = [a for r in runs for a in r.attempts]
    ms = [m for r in runs for m in r.points_ms]
    sim = sum(r.sim_s for r in runs)
    ok = sum(p["success"] for p in parts)
    errs = [p["error_mm_median"] for p in parts if p["error_mm_median"] is not None]
    typed = [p["type_right"] for p in parts if p["type_right"] is not None]
    per: dict[str, dict] = {}
    for p in parts:
        e = per.setdefault(p["type"], {"parts": 0, "successes": 0})
        e["parts"] += 1
        e["successes"] += int(p["success"])
    for e in per.values():
        e["success_rate"] = round(e["successes"] / e["parts"], 4)
    return {
        "scenario": "conveyor",
        "trials": len(runs),
        "parts": len(parts),
        "successes": int(ok),
        "success_rate": round(ok / len(parts), 4) if parts else 0.0,
        "attempts": len(attempts),
        "failures": {c: sum(p["cause"] == c for p in parts) for c in CAUSES},
        "per_object": per,
        "seen_rate": round(sum(p["points"] > 0 for p in parts) / len(parts), 4) if parts else 0.0,
        "localisation_mm": median_max(errs, digits=2),
        "type_accuracy": round(sum(typed) / len(typed), 4) if typed else None,
        "belt_speed_m_s": BELT_SPEED,
        "picks_per_hour_sim": round(ok / sim * 3600, 1) if sim > 0 else 0.0,
        "sim_time_s": round(sim, 2),
        "pictures": sum(r.pictures for r in runs),
        "perception_ms": median_max(ms, empty={"median": 0.0, "max": 0.0}),
    }
