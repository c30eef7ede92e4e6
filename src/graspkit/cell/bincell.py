"""The recycling cell of paper 001 in MuJoCo: a pile of objects on the table, two bins (carton,
plastic) and a manual-sort bin for what the material job is unsure of, the tool rack
(:mod:`.toolchanger`) with the 2F-85 and the suction tool, the overhead RGB-D camera and a
classification camera in front of which the arm holds each picked object (paper 001 shows it to a
webcam).

World frame as the tabletop cell (:mod:`.world`): table top ``z = 0``, the robot's base at the
origin, the pile around :data:`~graspkit.cell.world.PICK_CENTRE`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graspkit.cell.objects import ObjectSpec
from graspkit.cell.world import (ARM_JOINTS, _has_ancestor, add_bin, add_object, add_scenery, arm_spec, data_at_home,
                                 mesh_vertices)

#: the bin of each material, either side of the pick area
BINS = {"carton": (0.47, 0.25), "plastic": (-0.47, 0.25)}
MATERIALS = tuple(BINS)
BIN_INNER = 0.13  # m, half side of each bin's floor (the tabletop's bin)
#: the manual-sort bin, on the table between the carton bin and the camera station (below the
#: classification camera's view and outside the overhead camera's): where an object goes when the
#: material job is unsure of it (its bundle's threshold), for a person to sort, instead of a guess
#: into a material bin (``run_bin(manual_sort=True)``). Placed by trial: behind the robot there is
#: no table (an object let go there fell to the floor), and nearer the base or the rack the tool
#: changer's poses collide with its walls.
MANUAL = "manual"
MANUAL_BIN = (0.47, -0.05)
MANUAL_INNER = 0.09  # m: smaller than the material bins, to leave a gap to the carton bin
#: every bin an object can be placed in, with its centre and floor half side
ALL_BINS = {**{m: (c, BIN_INNER) for m, c in BINS.items()}, MANUAL: (MANUAL_BIN, MANUAL_INNER)}
BIN_WALL = 0.16  # m: deeper than the tabletop's, so that a bottle standing in it stays below the rim
#: where the n-th object sent to a bin is let go, around its centre (so they do not stack)
PLACE_SPOTS = ((-0.06, -0.06), (0.06, 0.06), (-0.06, 0.06), (0.06, -0.06), (0.0, 0.0))
#: m between the spots the camera above a bin chooses among (:func:`lowest_spot`)
SPOT_STEP = 0.02
#: the depth camera above each bin (a sorting cell's fill camera): m above the table, picture side
BIN_CAMERA_HEIGHT = 0.9
BIN_CAMERA_SIZE = 96
#: m: spots whose surfaces are this close in height count as level (:data:`PLACE_PREFER` picks one)
PLACE_LEVEL = 0.01
#: which level spot a bin cell lets go at: ``"middle"``, the nearest the bin's middle, or ``"wall"``,
#: the farthest from it (a bin filled from its corners and walls in). ``"wall"`` cut the bin swaps
#: from 19 to 4 in 113 placements (twenty-eighth session, seeds 43-46), but it let go three times
#: as many bottles early, 17-29 cm up, where the bottle touched a wall on the way down, and in the
#: demo's seed one such bottle fell out of the bin: it stays off until the held object keeps more
#: room from the walls (benchmarks/protocols/session28_bin2.md)
PLACE_PREFER = "middle"
#: m: a bin is full when what lies in it under the held object's footprint reaches within this of
#: its rim: what is let go there would rest with less than this of itself below the rim, and slide off
BIN_HEADROOM = 0.04
#: m the held object's footprint keeps from a bin's walls when it is let go (it swings a little)
PLACE_MARGIN = 0.01
#: the highest points under a footprint that a bin camera's reading sets aside as noise
STRAY_POINTS = 2
#: where the TCP holds a picked object for the classification camera (tool pointing down)
SHOW_TCP = np.array([0.40, -0.22, 0.42])
SHOW_CAMERA_DISTANCE = 0.32  # m from the held object, looking along -y (towards the backdrop)
#: the classification station's backdrop: a light-grey board behind the held object, as a sorting
#: cell's camera station has one (paper 001 shows the object to a webcam; TrashNet's photos are on a
#: white board); without it the camera saw the black void and the carton bin's brown wall
BACKDROP_GAP = 0.23  # m behind the held object (its half side 0.3 m covers the 45-degree view there)
BACKDROP_HALF = 0.30
BACKDROP_RGBA = (0.86, 0.86, 0.84, 1.0)
SHOW_DROP = 0.06  # m below the TCP where a held object's middle is expected (the camera's aim)
#: the station lamp's diffuse intensity: the one at which the 0.86 board renders at its albedo
#: (222 / 255 in the picture's middle; 0.35 gave 212 with the same cone), set from the picture alone,
#: before any material answer was read with it
LAMP = 0.4
LAMP_RISE = 0.15  # m above the classification camera
CLASSIFY_SIZE = 160  # px side of the classification picture (the material network takes 150)
FLOOR_DEPTH = 0.75  # m below the table top
#: the pick tray around the pile (paper 001's objects lie in a box): inner half sides (m), just
#: outside the scene job's workspace so that its walls are never taken for objects, and wall height
TRAY_HALF = (0.275, 0.235)
TRAY_WALL = 0.04
CAMERA_HEIGHT = 0.62  # m: higher than the tabletop's 0.45, so the whole pile is in view (+-0.29 m at the table)


@dataclass
class BinCell:
    """A compiled bin cell and the ids the scenario uses (the attribute names of
    :class:`graspkit.cell.world.Cell` that :class:`~graspkit.cell.execute.Executor` and
    :class:`~graspkit.cell.motion.Planner` read, for all objects together)."""

    model: object
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_ctrl: np.ndarray
    grip_ctrl: int
    tcp_site: int  # the TCP of the tool on the flange (changes with the tool)
    camera: int
    classify_camera: int
    objects: list[ObjectSpec]
    object_bodies: np.ndarray
    object_qpos: np.ndarray  # free joint qpos address of each object
    object_geoms: np.ndarray  # every object's geoms
    geoms_of: list[np.ndarray]  # per object
    arm_geoms: np.ndarray  # the arm's colliding geoms (no tool)
    robot_geoms: np.ndarray  # arm and both tools (the executor's monitor)
    pad_geoms: np.ndarray
    table_geom: int
    bin_geoms: np.ndarray  # the walls of every bin and of the pick tray (what the straight moves may not touch)
    bin_walls: dict[str, np.ndarray] = field(default_factory=dict)
    bin_cameras: dict[str, int] = field(default_factory=dict)  # the depth camera above each bin

    def new_data(self):
        return data_at_home(self)


def build_bin_cell(objects: list[ObjectSpec], image_size: int = 320) -> BinCell:
    """Compile the bin cell with ``objects`` (each a free body ``obj{i}``, parked in a row off the
    table until :func:`drop_pile` places them)."""
    import mujoco

    from graspkit.cell.toolchanger import PREFIX, add_rack

    spec = arm_spec()
    for body in spec.bodies:
        body.gravcomp = 1.0
    add_scenery(spec, image_size, camera_height=CAMERA_HEIGHT)
    colours = {"carton": (0.55, 0.4, 0.2, 1), "plastic": (0.2, 0.35, 0.6, 1), MANUAL: (0.45, 0.45, 0.45, 1)}
    walls = {m: add_bin(spec.worldbody, c, prefix=f"bin_{m}_wall", rgba=colours[m], inner=inner, wall=BIN_WALL)
             for m, (c, inner) in ALL_BINS.items()}
    add_rack(spec)
    _add_tray(spec.worldbody)
    # the floor, 75 cm below the table top: an object that falls off the table lies there (off the table,
    # not in a bin) instead of falling for ever
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], pos=[0, 0, -FLOOR_DEPTH],
                            rgba=[0.3, 0.3, 0.32, 1])
    aim = SHOW_TCP - [0, 0, SHOW_DROP]
    # the camera stands on the pile's side of the held object and looks away from the bins (-y), so the
    # board behind the object lies outside every path between the pile, the camera pose and the bins
    spec.worldbody.add_camera(name="classify", pos=list(aim + [0, SHOW_CAMERA_DISTANCE, 0]),
                              xyaxes=[-1, 0, 0, 0, 0, 1], fovy=45)
    spec.worldbody.add_geom(name="classify_backdrop", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[BACKDROP_HALF, 0.005, BACKDROP_HALF], pos=list(aim - [0, BACKDROP_GAP, 0]),
                            rgba=list(BACKDROP_RGBA))
    # the station's lamp, 15 cm above the camera, aimed at the held object: without it the station was
    # lit by the headlight alone and the 0.86 board came out at 135 / 255 (underexposed; a sorting
    # station's photos, like TrashNet's on a white board, are lit for the camera)
    lamp = aim + [0, SHOW_CAMERA_DISTANCE, LAMP_RISE]
    to_aim = (aim - lamp) / np.linalg.norm(aim - lamp)
    spec.worldbody.add_light(name="classify_lamp", pos=list(lamp), dir=list(to_aim), diffuse=[LAMP] * 3,
                             specular=[0.2] * 3, cutoff=60, exponent=1, castshadow=False)
    for m, (c, inner) in ALL_BINS.items():  # looking straight down, the whole floor in view
        fovy = 2 * np.degrees(np.arctan(1.15 * inner / BIN_CAMERA_HEIGHT))
        spec.worldbody.add_camera(name=f"bin_{m}", pos=[c[0], c[1], BIN_CAMERA_HEIGHT], xyaxes=[1, 0, 0, 0, 1, 0],
                                  fovy=float(fovy))
    for i, obj in enumerate(objects):
        add_object(spec, obj, name=f"obj{i}", pos=[2.0 + 0.3 * i, 2.0, 0.2])
    model = spec.compile()

    def gid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
    acts = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
            for n in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")]
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    arm_bodies = {b for b in range(model.nbody) if _has_ancestor(model, b, base)}
    tool_bodies = {b for b in range(model.nbody) if any(model.body(b).name.startswith(p) for p in PREFIX.values())}
    bodies = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj{i}") for i in range(len(objects))], int)
    geoms_of = [np.flatnonzero(model.geom_bodyid == b) for b in bodies]
    g = PREFIX["gripper"] + "g_"
    return BinCell(
        model=model, arm_qpos=np.array([model.jnt_qposadr[j] for j in jids]),
        arm_dof=np.array([model.jnt_dofadr[j] for j in jids]), arm_ctrl=np.array(acts),
        grip_ctrl=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, g + "fingers_actuator"),
        tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "attachment_site"),
        camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "rgbd"),
        classify_camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "classify"),
        objects=list(objects), object_bodies=bodies,
        object_qpos=np.array([model.jnt_qposadr[model.body_jntadr[b]] for b in bodies], int),
        object_geoms=np.concatenate(geoms_of) if geoms_of else np.zeros(0, int), geoms_of=geoms_of,
        arm_geoms=np.array([k for k in range(model.ngeom) if model.geom_bodyid[k] in arm_bodies and collide[k]]),
        robot_geoms=np.array([k for k in range(model.ngeom)
                              if model.geom_bodyid[k] in arm_bodies | tool_bodies and collide[k]]),
        pad_geoms=np.array([gid(g + n) for n in ("right_pad1", "right_pad2", "left_pad1", "left_pad2")]),
        table_geom=gid("table"),
        bin_geoms=np.array([gid(n) for names in walls.values() for n in names]
                           + [gid(f"tray_wall{i}") for i in range(4)]),
        bin_walls={m: np.array([gid(n) for n in names]) for m, names in walls.items()},
        bin_cameras={m: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, f"bin_{m}") for m in ALL_BINS})


def object_points(cell: BinCell, data, k: int) -> np.ndarray:
    """Points of object ``k``'s collision geometry in the world: box corners, cylinder rims, mesh vertices."""
    import mujoco

    m = cell.model
    pts = []
    for g in cell.geoms_of[k]:
        size, R, p = m.geom_size[g], data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
            a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
            ring = np.stack([size[0] * np.cos(a), size[0] * np.sin(a)], 1)
            local = np.vstack([np.c_[ring, np.full(24, z)] for z in (-size[1], size[1])])
        elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            local = mesh_vertices(m, g)
        else:
            local = np.zeros((1, 3))
        pts.append(local @ R.T + p)
    return np.vstack(pts)


def place_spot(centre, inner: float, footprint, sent: int = 0) -> tuple[float, float]:
    """Where the TCP lets go over a bin of floor half side ``inner`` around ``centre`` ``(x, y)``:
    the first of :data:`PLACE_SPOTS` (scaled to the bin; from the ``sent``-th on, so that objects do
    not stack) at which the held object's ``footprint`` (``(lo, hi)``: its points' smallest and
    largest ``(x, y)`` offsets from the TCP) lies :data:`PLACE_MARGIN` inside the walls; when none
    does, the spot that centres the footprint over the floor (an object wider than the floor is
    still let go in the middle)."""
    c = np.asarray(centre, float)[:2]
    lo, hi = (np.asarray(v, float)[:2] for v in footprint)
    room = inner - PLACE_MARGIN
    for k in range(len(PLACE_SPOTS)):
        spot = c + np.asarray(PLACE_SPOTS[(sent + k) % len(PLACE_SPOTS)]) * (inner / BIN_INNER)
        if np.all(spot + lo >= c - room) and np.all(spot + hi <= c + room):
            return float(spot[0]), float(spot[1])
    mid = c - (lo + hi) / 2
    return float(mid[0]), float(mid[1])


def footprint(offsets: np.ndarray, margin: float = PLACE_MARGIN):
    """The held object's footprint about the TCP: the convex hull of its points' ``(x, y)`` offsets
    ``(N, 2)`` from the TCP, grown by ``margin`` (it swings a little as it is lowered); a shapely
    polygon."""
    import shapely

    pts = np.asarray(offsets, float).reshape(-1, 2)
    if not len(pts) or not np.isfinite(pts).all():
        raise ValueError(f"footprint: expected finite (x, y) offsets, got {len(pts)} points")
    return shapely.MultiPoint(pts).convex_hull.buffer(margin)


def shape_bounds(shape) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` ``(x, y)`` offsets about the TCP of a disc radius or a footprint polygon."""
    if isinstance(shape, (int, float, np.floating)):
        r = float(shape)
        return np.array([-r, -r]), np.array([r, r])
    b = shape.bounds
    return np.array(b[:2]), np.array(b[2:])


def surface_under(points: np.ndarray, centre, shape) -> float:
    """Height of what lies under ``shape`` put at ``centre`` ``(x, y)`` among a bin camera's world
    ``points`` ``(N, 3)`` (the floor among them): ``shape`` is a radius (a disc) or a footprint
    polygon about the TCP (:func:`footprint`). The highest once the :data:`STRAY_POINTS` highest are
    set aside (a stray noisy pixel does not count; a percentile would, over a long object's
    footprint, also set aside the edge of a real object: 2 % of a 22 x 8 cm footprint is a 1 cm deep
    slice of a bottle's side); infinite when fewer than 3 points are there (hidden, or no depth: not
    known to be free)."""
    rel = points[:, :2] - np.asarray(centre, float)[:2]
    if isinstance(shape, (int, float, np.floating)):
        near = np.linalg.norm(rel, axis=1) <= float(shape)
    else:
        import shapely

        lo, hi = shape_bounds(shape)
        near = np.all((rel >= lo) & (rel <= hi), axis=1)  # the polygon's box first: most points lie outside
        near[near] = shapely.contains_xy(shape, rel[near, 0], rel[near, 1])
    if near.sum() < 3:
        return float("inf")
    z = points[near, 2]
    return float(np.partition(z, len(z) - 1 - STRAY_POINTS)[len(z) - 1 - STRAY_POINTS])


def lowest_spot(centre, inner: float, shape, seen: np.ndarray, prefer: str = "middle") -> tuple[float, float, float]:
    """Where the TCP lets go over a bin of floor half side ``inner`` around ``centre``, given what
    the bin's camera ``seen`` (world points ``(N, 3)`` of its floor and contents) and the held
    object's ``shape`` about the TCP: a radius (a disc, when the tool may turn any way over the bin)
    or its footprint at the yaw it will be let go at (:func:`footprint`). Returns ``(x, y,
    surface)``: the spot of a :data:`SPOT_STEP` grid, with the shape's bounds :data:`PLACE_MARGIN`
    inside the walls, whose surface under the shape (:func:`surface_under`) is lowest; spots within
    :data:`PLACE_LEVEL` of it count as level, and the one nearest the bin's middle is taken
    (``prefer="middle"``) or the one farthest from it (``"wall"``; the first in the grid's order
    among equals). Without
    the camera a bin was filled at fixed spots in turn, whatever lay there: a box was let go on two
    others, above the rim, while the bin's far side was lower. A shape wider than the floor is let go
    centred over the middle (along that axis)."""
    if prefer not in ("middle", "wall"):
        raise ValueError(f"lowest_spot: prefer must be 'middle' or 'wall', got {prefer!r}")
    c = np.asarray(centre, float)[:2]
    lo, hi = shape_bounds(shape)
    room = inner - PLACE_MARGIN
    axes = []
    for k in range(2):  # the TCP's offsets from the middle that keep the shape inside, per axis
        a, b = -room - lo[k], room - hi[k]
        if a > b:
            axes.append(np.array([-(lo[k] + hi[k]) / 2]))
            continue
        n = int(np.floor((b - a) / SPOT_STEP + 1e-9))
        steps = a + SPOT_STEP * np.arange(n + 1)
        axes.append(steps + (b - steps.max()) / 2)  # centred in the free range
    spots = [c + (dx, dy) for dx in axes[0] for dy in axes[1]]
    heights = np.array([surface_under(seen, s, shape) for s in spots])
    level = np.flatnonzero(heights <= heights.min() + PLACE_LEVEL)
    off = np.array([float(np.linalg.norm(spots[i] - c)) for i in level])
    # the farthest: rounded to a micrometre, so that the grid's symmetric corners tie and the first wins
    best = level[int(np.argmin(off) if prefer == "middle" else np.argmax(np.round(off, 6)))]
    return float(spots[best][0]), float(spots[best][1]), float(heights[best])


def empty_bin(cell: BinCell, data, name: str) -> list[int]:
    """Take bin ``name``'s contents away (an operator swaps a full bin for an empty one): the
    objects that lie in it are parked on the floor far off the cell, and returned (their
    indices), so that the run can count them as sorted into it."""
    import mujoco

    taken = [k for k in range(len(cell.objects)) if in_bin(cell, data, k) == name]
    for k in taken:
        a, d = cell.object_qpos[k], cell.model.jnt_dofadr[cell.model.body_jntadr[cell.object_bodies[k]]]
        row, col = divmod(k, 12)  # 40 cm apart, on the 6 m floor, 2 m and more from the robot
        data.qpos[a:a + 7] = [-2.5 + 0.4 * col, -2.5 + 0.4 * row, -FLOOR_DEPTH + 0.15, 1, 0, 0, 0]
        data.qvel[d:d + 6] = 0.0
    mujoco.mj_forward(cell.model, data)
    return taken


def _add_tray(w) -> list[str]:
    """Four low walls around the pick area, so that a bottle rolling off the pile stays in reach."""
    from graspkit.cell.world import PICK_CENTRE, _box

    (hx, hy), t, names = TRAY_HALF, 0.006, []
    for i, (dx, dy, sx, sy) in enumerate([(hx + t, 0, t, hy + 2 * t), (-hx - t, 0, t, hy + 2 * t),
                                          (0, hy + t, hx, t), (0, -hy - t, hx, t)]):
        names.append(f"tray_wall{i}")
        _box(w, names[-1], (sx, sy, TRAY_WALL / 2), (PICK_CENTRE[0] + dx, PICK_CENTRE[1] + dy, TRAY_WALL / 2),
             (0.5, 0.5, 0.52, 1))
    return names


def in_bin(cell: BinCell, data, k: int) -> str | None:
    """The bin object ``k`` lies in (a material's, or :data:`MANUAL`), or ``None``: its centre inside
    the walls and its lowest point below their top (an object lying on the rim, or on others above
    it, is not in)."""
    p = data.xpos[cell.object_bodies[k]]
    low = float(object_points(cell, data, k)[:, 2].min())
    for name, (c, inner) in ALL_BINS.items():  # the bins' floor is the table top (z = 0): not on the floor below
        if np.all(np.abs(p[:2] - np.asarray(c)) < inner) and -0.02 < low < BIN_WALL:
            return name
    return None
