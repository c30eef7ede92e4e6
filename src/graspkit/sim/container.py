"""Container-unloading simulator: ray-cast laser scans of a parcel wall before and after each pick.

A 20 ft or 40 ft container (interior 5.90 / 12.03 m x 2.35 m x 2.39 m) holds a wall of stacked
parcels of varied sizes (three rows of stacks and the rest of the load behind). A robot picks a
reachable parcel (the top of a stack whose front is exposed) and succeeds or fails in the ways the
paper reports; a scanner like a SICK LMS 200 (yaw 109..30 deg at 1 deg, rows of pitch, mm, 8191 =
no return; as in table 1, the rows keep their pitches from scan to scan within a sequence while
the number of rows, i.e. the nodding extent, varies) scans every state through :class:`graspkit.sim.raycast.MeshScene`.

Outcomes of one pick (``mode``; the label is 0 success, 1 failure, empty not evaluable):

The robot chooses its target from the scan, as the real cell does: only reachable parcels that the
scanner sees (``min_visible_rays`` of a coarse scan) are picked.

* ``success``: the parcel leaves the field of view (nuisance ``shifted_neighbour``: a neighbour
  is nudged by a few centimetres as it goes);
* ``shifted`` (failure, the commonest real one): the gripper slips, the parcel is pulled forward
  3..25 cm and turned a little, and stays in its stack;
* ``pushed`` (failure; off unless ``p_outcome`` gives it a share): the pad's approach pushes the
  parcel back into its stack and tips it back, and the pull does not bring it out. The cell's physics
  showed it (issue 16: two of three physical misses of the verifier were parcels pushed 10-17 cm back
  and tipped 18-24 degrees) and paper 000 names "slightly shifted it and moved back" as 41 % of its
  false negatives. The parcel is turned about its lower rear edge (``Box.tilt``, the top away from
  the scanner), then slid back ``push_m``. It rests on that edge, leaning on what is behind it,
  which it may overlap there; the scanner sees its front face and top, the part that matters.
* ``dropped`` (failure): the parcel falls and lies elsewhere in view (floor in front of the wall,
  or on top of a lower stack);
* ``neighbour_pulled_down`` (failure): the parcel goes, but a neighbour falls onto the floor;
* ``robot_moved`` (not evaluable): the platform advanced, nothing was grasped.

State nuisances: the robot arm in view (``arm_before`` / ``arm_after``) and re-reflection
artefacts from the metal walls (``rereflection``). Sensor model: Gaussian range noise
(sigma ``range_sigma_mm``), random and grazing-angle dropouts, mixed pixels at depth edges
(a beam straddling two surfaces returns a blend), ranges rounded to 1 mm, beyond the range limit
or without a hit -> 8191.

**Fallen parcels are settled by a static-equilibrium drop, not MuJoCo.** A box lands on one of
its three face pairs (chosen with probability proportional to that face's area, as tumbling boxes
do) with a random yaw; it is lowered onto the highest support under its footprint (a height map of
the floor and the top faces of the boxes there), and the pose is accepted only if its centre of
mass lies inside the convex hull of the points that carry it, i.e. the resting pose is statically
stable on horizontal supports. Every support in this world is horizontal (floor, box tops), so a
full physics settle would end in one of exactly these poses; what it could add (boxes leaning
against a wall, bounced far off) is rare and would only change where a parcel lies, not what the
verifier must see. This keeps a state at ~10 ms instead of seconds.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from graspkit.io.container_scans import NO_RETURN_MM, ContainerScan, PickLabel, write_pick_labels, write_state_table
from graspkit.io.atomic import write_json
from graspkit.runtime import track

log = logging.getLogger(__name__)

CONTAINERS = {"20ft": (5.898, 2.352, 2.393), "40ft": (12.032, 2.352, 2.393)}  # interior L, W, H (m)
#: the outcomes in the order of ``SimConfig.p_outcome`` (``pushed`` came last, so that a mix without
#: it draws exactly what it drew before it existed)
OUTCOMES = ("success", "shifted", "dropped", "neighbour_pulled_down", "robot_moved", "pushed")
LABEL_OF = {"success": 0, "shifted": 1, "dropped": 1, "neighbour_pulled_down": 1, "robot_moved": None, "pushed": 1}
#: scanner yaw that looks straight into the container (middle of 30..109 deg)
YAW_FORWARD_DEG = 69.5
SEQ_STRIDE = 1000  # sequence k numbers its states k * SEQ_STRIDE + i


@dataclass(frozen=True)
class ScannerModel:
    """SICK LMS 200-like scan pattern and error model."""

    yaw_max: float = 109.0
    yaw_min: float = 30.0
    yaw_step: float = 1.0
    pitch_start: tuple[float, float] = (-26.0, -24.0)  # first row's pitch, drawn once per sequence
    pitch_step: tuple[float, float] = (0.45, 0.5)  # row spacing, drawn once per sequence
    rows: tuple[int, int] = (130, 160)  # rows per scan: the nodding extent varies from scan to scan
    pitch_jitter_deg: float = 0.005  # scan-to-scan wobble of the first row (table 1: -9.992795, -9.996149)
    max_range_m: float = 8.0
    range_sigma_mm: float = 8.0
    dropout: float = 0.003
    grazing_dropout: float = 0.3  # extra dropout probability at grazing incidence (cos < 0.15)
    mixed_pixel_prob: float = 0.3
    beam_divergence_deg: float = 0.5

    @property
    def yaws(self) -> np.ndarray:
        n = int(round((self.yaw_max - self.yaw_min) / self.yaw_step)) + 1
        return self.yaw_max - self.yaw_step * np.arange(n)


@dataclass(frozen=True)
class SimConfig:
    """Probabilities of pick outcomes and nuisances, parcel sizes, scanner placement."""

    picks: tuple[int, int] = (16, 26)
    containers: tuple[str, ...] = ("20ft", "40ft")
    p_outcome: tuple[float, ...] = (0.60, 0.15, 0.10, 0.07, 0.08, 0.0)  # in OUTCOMES order; shorter: the rest 0
    p_shifted_neighbour: float = 0.15
    p_arm: float = 0.06
    p_rereflection: float = 0.06
    parcel_width: tuple[float, float] = (0.30, 0.70)
    parcel_height: tuple[float, float] = (0.20, 0.55)
    parcel_depth: tuple[float, float] = (0.30, 0.55)
    scanner_gap: tuple[float, float] = (1.5, 2.4)  # scanner to load face (m)
    scanner_height: tuple[float, float] = (0.35, 0.5)
    scanner_lateral: tuple[float, float] = (-0.3, 0.3)  # scanner beside the container's axis (m, sideways)
    shift_m: tuple[float, float] = (0.03, 0.25)  # how far a "shifted" parcel is pulled forward (m)
    push_m: tuple[float, float] = (0.02, 0.15)  # how far a "pushed" parcel slides back (m), after its tilt
    push_tilt_deg: tuple[float, float] = (3.0, 25.0)  # how far it tips back (degrees)
    p_drop_unseen: float = 0.0  # share of "dropped" parcels that fall out of the scanner's view
    interior: tuple[float, float] | None = None  # (width, height) m instead of the ISO interior
    min_visible_rays: int = 6  # a pick target shows in at least this many rays of a coarse scan
    scanner: ScannerModel = field(default_factory=ScannerModel)

    def __post_init__(self) -> None:
        p = tuple(float(x) for x in self.p_outcome)
        if len(p) > len(OUTCOMES) or min(p, default=-1.0) < 0 or sum(p) <= 0:
            raise ValueError(f"p_outcome: expected at most {len(OUTCOMES)} shares >= 0 ({', '.join(OUTCOMES)}) "
                             f"with a positive sum, got {self.p_outcome}")
        object.__setattr__(self, "p_outcome", p + (0.0,) * (len(OUTCOMES) - len(p)))
        for name in ("shift_m", "push_m", "push_tilt_deg"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name}: expected 0 <= low <= high, got {(lo, hi)}")


@dataclass
class Box:
    """A box: ``center`` (3,) m in the container frame, ``size`` (dx, dy, dz) m, ``yaw`` rad about the
    vertical; ``tilt`` rad about its own lateral axis, the top towards +x (a ``pushed`` parcel tipped
    back; 0 for every other box: the footprint and heights below are the upright box's)."""

    center: np.ndarray
    size: np.ndarray
    yaw: float = 0.0
    tilt: float = 0.0
    row: int = 0
    kind: str = "parcel"  # parcel | fallen | bulk

    @property
    def top(self) -> float:
        return float(self.center[2] + self.size[2] / 2)

    @property
    def bottom(self) -> float:
        return float(self.center[2] - self.size[2] / 2)

    def footprint(self) -> np.ndarray:
        """Corners of the top view, ``(4, 2)`` m."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return local @ np.array([[c, s], [-s, c]]) + self.center[:2]

    def contains_xy(self, xy: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = np.asarray(xy) - self.center[:2]
        u = d[..., 0] * c + d[..., 1] * s
        v = -d[..., 0] * s + d[..., 1] * c
        return (np.abs(u) <= self.size[0] / 2 + 1e-9) & (np.abs(v) <= self.size[1] / 2 + 1e-9)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        R = np.array([[math.cos(self.yaw), -math.sin(self.yaw), 0], [math.sin(self.yaw), math.cos(self.yaw), 0],
                      [0, 0, 1]])
        if self.tilt:
            c, s = math.cos(self.tilt), math.sin(self.tilt)
            R = R @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # the box's +z turns towards its +x
        return oriented_box_mesh(self.center, self.size, R)

    def copy(self) -> Box:
        return replace(self, center=self.center.copy(), size=self.size.copy())


_BOX_TRIS = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [2, 3, 7], [2, 7, 6], [1, 2, 6], [1, 6, 5], [0, 4, 7], [0, 7, 3]])


def oriented_box_mesh(center, size, R) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(8, 3)`` and triangles ``(12, 3)`` of a box with rotation ``R`` (3, 3)."""
    h = np.asarray(size, float) / 2
    corners = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                        [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]) * h
    return corners @ np.asarray(R).T + np.asarray(center, float), _BOX_TRIS


def _link(a, b, thickness) -> tuple[np.ndarray, np.ndarray]:
    """A box-shaped arm link from point ``a`` to ``b``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    x = b - a
    length = float(np.linalg.norm(x))
    x /= length
    up = np.array([0, 0, 1.0]) if abs(x[2]) < 0.9 else np.array([0, 1.0, 0])
    y = np.cross(up, x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return oriented_box_mesh((a + b) / 2, (length, thickness, thickness), np.stack([x, y, z], axis=1))


@dataclass
class World:
    """Everything a scan sees: container, boxes, scanner pose, arm."""

    length: float
    width: float
    height: float
    boxes: list[Box]
    scanner: np.ndarray  # (3,) scanner position in the container frame (m)
    arm: list[tuple[np.ndarray, np.ndarray]] | None = None
    rereflection: bool = False
    pitch_start: float = -25.0  # the scanner's nodding pattern (degrees), fixed within a sequence
    pitch_step: float = 0.5
    #: more surfaces in view, as (vertices, triangles) meshes: the parcels of a physics engine's state
    #: (graspkit.cell's container scene), whatever their pose
    meshes: list[tuple[np.ndarray, np.ndarray]] | None = None


# ----------------------------------------------------------------------------- building the wall

def build_wall(rng: np.random.Generator, cfg: SimConfig, length: float, width: float, height: float,
               x_face: float) -> list[Box]:
    """Three rows of stacks at the load face and the rest of the load behind them."""
    boxes: list[Box] = []
    for row in range(3):
        x_row = x_face + 0.6 * row
        y = -width / 2 + rng.uniform(0.0, 0.02)
        target = height * (rng.uniform(0.25, 1.0) if row == 0 else rng.uniform(0.6, 1.0))
        while y < width / 2 - 0.25:
            w = min(rng.uniform(*cfg.parcel_width), width / 2 - y - 0.01)
            stack_h = target * rng.uniform(0.7, 1.0) if row == 0 else target
            z = 0.0
            while True:
                h = rng.uniform(*cfg.parcel_height)
                if z + h > min(stack_h, height - 0.05) and z > 0:
                    break
                if z + h > height - 0.05:
                    break
                d = rng.uniform(*cfg.parcel_depth)
                bw = w - rng.uniform(0.0, 0.04)
                front = x_row + rng.uniform(0.0, 0.04)
                boxes.append(Box(np.array([front + d / 2, y + w / 2, z + h / 2]), np.array([d, bw, h]),
                                 yaw=rng.uniform(-0.02, 0.02), row=row))
                z += h
            y += w + rng.uniform(0.0, 0.02)
    x0 = x_face + 1.8
    if x0 < length - 0.05:
        boxes.append(Box(np.array([(x0 + length) / 2, 0.0, (height - 0.15) / 2]),
                         np.array([length - x0, width - 0.02, height - 0.15]), row=3, kind="bulk"))
    return boxes


def _overlap(a0, a1, b0, b1) -> float:
    return min(a1, b1) - max(a0, b0)


def _y_range(b: Box) -> tuple[float, float]:
    fp = b.footprint()
    return float(fp[:, 1].min()), float(fp[:, 1].max())


def reachable(boxes: list[Box]) -> list[int]:
    """Indices of parcels the robot can take: nothing on top, nothing in front of them."""
    out = []
    parcels = [i for i, b in enumerate(boxes) if b.kind == "parcel"]
    for i in parcels:
        b = boxes[i]
        y0, y1 = _y_range(b)
        blocked = False
        for j in parcels:
            if j == i:
                continue
            o = boxes[j]
            oy0, oy1 = _y_range(o)
            if _overlap(y0, y1, oy0, oy1) <= 0.02:
                continue
            if o.row == b.row and o.bottom >= b.top - 0.02:  # something on top
                blocked = True
                break
            if o.row < b.row and _overlap(b.bottom, b.top, o.bottom, o.top) > 0.02:  # something in front
                blocked = True
                break
        if not blocked:
            out.append(i)
    return out


def neighbours(boxes: list[Box], i: int) -> list[int]:
    """Parcels in the same row touching parcel ``i`` sideways or below/above it."""
    b = boxes[i]
    y0, y1 = _y_range(b)
    out = []
    for j, o in enumerate(boxes):
        if j == i or o.kind != "parcel" or o.row != b.row:
            continue
        oy0, oy1 = _y_range(o)
        side = -0.05 < _overlap(y0, y1, oy0, oy1) < 0.03 and _overlap(b.bottom, b.top, o.bottom, o.top) > 0.05
        if side:
            out.append(j)
    return out


def support_height(boxes: list[Box], footprint_pts: np.ndarray, ignore: set[int] = frozenset()) -> np.ndarray:
    """Height (m) of the highest surface under each point ``(N, 2)`` (floor = 0)."""
    z = np.zeros(len(footprint_pts))
    for j, o in enumerate(boxes):
        if j in ignore:
            continue
        inside = o.contains_xy(footprint_pts)
        z = np.where(inside, np.maximum(z, o.top), z)
    return z


def settle_box(rng: np.random.Generator, boxes: list[Box], size: np.ndarray, xy: np.ndarray,
               height_limit: float, tries: int = 12) -> Box | None:
    """Drop a box of ``size`` near ``xy`` into a statically stable resting pose (see module doc)."""
    from shapely.geometry import MultiPoint, Point

    dims = np.asarray(size, float)
    areas = np.array([dims[1] * dims[2], dims[0] * dims[2], dims[0] * dims[1]])  # face normal to x, y, z
    for _ in range(tries):
        up = rng.choice(3, p=areas / areas.sum())
        horiz = [k for k in range(3) if k != up]
        s = np.array([dims[horiz[0]], dims[horiz[1]], dims[up]])
        yaw = rng.uniform(-math.pi / 2, math.pi / 2)
        cand = Box(np.array([xy[0], xy[1], 0.0]), s, yaw=yaw, kind="fallen")
        u, v = np.meshgrid(np.linspace(-0.48, 0.48, 7), np.linspace(-0.48, 0.48, 7))
        c, sn = math.cos(yaw), math.sin(yaw)
        lu, lv = u.ravel() * s[0], v.ravel() * s[1]
        pts = np.column_stack([lu * c - lv * sn, lu * sn + lv * c]) + xy
        zs = support_height(boxes, pts)
        z_rest = float(zs.max())
        carrying = pts[zs > z_rest - 0.01]
        if z_rest + s[2] > height_limit:
            continue
        hull = MultiPoint([tuple(p) for p in carrying]).convex_hull
        if hull.geom_type != "Polygon" or not hull.buffer(1e-6).contains(Point(xy[0], xy[1])):
            continue  # the centre of mass overhangs: it would tip further, try another pose
        cand.center[2] = z_rest + s[2] / 2
        return cand
    return None


# ----------------------------------------------------------------------------- scanning

def scanner_rotation() -> np.ndarray:
    """``R_container_scanner``: scanner yaw ``YAW_FORWARD_DEG`` looks along the container's +x."""
    a = -math.radians(YAW_FORWARD_DEG)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def scan_world(world: World, rng: np.random.Generator, scanner: ScannerModel, seq_num: int) -> ContainerScan:
    """Ray-cast one LMS 200-like scan of ``world`` (distances in mm, 8191 = no return)."""
    from graspkit.sim.raycast import MeshScene

    scene = MeshScene()
    L, W, H = world.length, world.width, world.height
    metal: list[int] = []
    for c, s in (((L / 2, 0, -0.05), (L + 4, W + 0.2, 0.1)),       # floor (extends out of the door)
                 ((L / 2, 0, H + 0.05), (L + 4, W + 0.2, 0.1)),     # roof
                 ((L / 2, W / 2 + 0.05, H / 2), (L + 4, 0.1, H)),   # left wall
                 ((L / 2, -W / 2 - 0.05, H / 2), (L + 4, 0.1, H)),  # right wall
                 ((L + 0.05, 0, H / 2), (0.1, W, H))):              # front wall (far end)
        metal.append(scene.add(*oriented_box_mesh(c, s, np.eye(3))))
    for b in world.boxes:
        scene.add(*b.mesh())
    for v, f in [*(world.arm or []), *(world.meshes or [])]:
        scene.add(v, f)

    yaws = scanner.yaws
    n_rows = int(rng.integers(scanner.rows[0], scanner.rows[1] + 1))
    p0 = world.pitch_start + rng.uniform(-scanner.pitch_jitter_deg, scanner.pitch_jitter_deg)
    pitches = np.round(p0 + world.pitch_step * np.arange(n_rows), 6)
    R = scanner_rotation()

    def directions(dyaw: float) -> np.ndarray:
        yy, pp = np.meshgrid(np.deg2rad(yaws + dyaw), np.deg2rad(pitches))
        d = np.stack([np.cos(pp) * np.cos(yy), np.cos(pp) * np.sin(yy), np.sin(pp)], axis=-1)
        return d @ R.T

    origin = world.scanner
    d0 = directions(0.0)
    hit = scene.cast(np.broadcast_to(origin, d0.shape), d0)
    t = hit.t.copy()
    half = scanner.beam_divergence_deg / 2
    for dy in (-half, half):  # a beam straddling a depth edge returns a blend of both surfaces
        side = scene.cast(np.broadcast_to(origin, d0.shape), directions(dy)).t
        edge = np.isfinite(side) & np.isfinite(t) & (np.abs(side - t) > 0.15)
        mix = edge & (rng.random(t.shape) < scanner.mixed_pixel_prob / 2)
        w = rng.uniform(0.2, 0.8, t.shape)
        t = np.where(mix, w * t + (1 - w) * side, t)
    r_mm = t * 1000.0 + rng.normal(0.0, scanner.range_sigma_mm, t.shape)
    cos_inc = np.abs(np.sum(hit.normals * d0, axis=-1))
    drop = rng.random(t.shape) < scanner.dropout + scanner.grazing_dropout * (cos_inc < 0.15)
    if world.rereflection:  # multipath off the metal walls: blobs of too-long ranges
        on_metal = np.isin(hit.ids, metal)
        rows, cols = np.nonzero(on_metal)
        for _ in range(int(rng.integers(1, 4))):
            if rows.size == 0:
                break
            k = int(rng.integers(rows.size))
            rr, cc = np.mgrid[0:t.shape[0], 0:t.shape[1]]
            rad_r, rad_c = rng.uniform(3, 10), rng.uniform(2, 6)
            blob = (((rr - rows[k]) / rad_r) ** 2 + ((cc - cols[k]) / rad_c) ** 2 < 1) & (rng.random(t.shape) < 0.7)
            r_mm = np.where(blob, r_mm + rng.uniform(300, 2500, t.shape), r_mm)
    r_mm = np.round(r_mm)
    bad = ~np.isfinite(t) | drop | (r_mm >= scanner.max_range_m * 1000) | (r_mm <= 0)
    r_mm = np.where(bad, NO_RETURN_MM, np.minimum(r_mm, NO_RETURN_MM))
    return ContainerScan(seq_num=seq_num, distances=r_mm, yaws=yaws.astype(float), pitches=pitches)


def visible_counts(boxes: list[Box], scanner_pos: np.ndarray, scanner: ScannerModel) -> np.ndarray:
    """Rays of a coarse scan (2 deg yaw x 1 deg pitch) that hit each box first, ``(len(boxes),)``."""
    from graspkit.sim.raycast import MeshScene

    scene = MeshScene()
    for b in boxes:
        scene.add(*b.mesh())
    yy, pp = np.meshgrid(np.deg2rad(scanner.yaws[::2]), np.deg2rad(np.arange(scanner.pitch_start[0], 45.0, 1.0)))
    d = np.stack([np.cos(pp) * np.cos(yy), np.cos(pp) * np.sin(yy), np.sin(pp)], axis=-1) @ scanner_rotation().T
    ids = scene.cast(np.broadcast_to(scanner_pos, d.shape), d).ids
    return np.bincount(ids[ids >= 0], minlength=len(boxes))[:len(boxes)]


def visible_hits(world: World, box: Box, scanner: ScannerModel) -> int:
    """How many rays of a coarse scan hit ``box`` first (is it in view?)."""
    return int(visible_counts([*world.boxes, box], world.scanner, scanner)[-1])


def arm_meshes(rng: np.random.Generator, world: World, target: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """A two-link arm from the platform (beside and below the scanner) to a gripper near ``target``."""
    base = world.scanner + np.array([0.3, rng.uniform(-0.9, -0.5), -0.3])
    base[2] = max(base[2], 0.05)
    wrist = target - np.array([0.25, 0, 0])
    elbow = (base + wrist) / 2 + np.array([0.0, 0.0, rng.uniform(0.3, 0.7)])
    parts = [_link(base, elbow, 0.16), _link(elbow, wrist, 0.13)]
    parts.append(oriented_box_mesh(wrist + np.array([0.1, 0, 0]), (0.12, rng.uniform(0.35, 0.6), rng.uniform(0.3, 0.5)),
                                   np.eye(3)))
    return parts


# ----------------------------------------------------------------------------- sequences

@dataclass
class Transition:
    outcome: str
    nuisances: list[str]

    @property
    def label(self) -> int | None:
        return LABEL_OF[self.outcome]

    @property
    def mode(self) -> str:
        return "+".join([self.outcome, *self.nuisances])


def simulate_sequence(index: int, seed: int, cfg: SimConfig = SimConfig()) -> tuple[list[ContainerScan], list[PickLabel]]:
    """One unloading sequence: its states (``seq_num = index * 1000 + i``) and the pick labels."""
    rng = np.random.default_rng([seed, index])
    kind = cfg.containers[int(rng.integers(len(cfg.containers)))]
    L, W, H = CONTAINERS[kind]
    if cfg.interior is not None:
        W, H = cfg.interior
    x_face = rng.uniform(2.0, L - 3.0)
    boxes = build_wall(rng, cfg, L, W, H, x_face)
    scanner = np.array([x_face - rng.uniform(*cfg.scanner_gap), rng.uniform(*cfg.scanner_lateral),
                        rng.uniform(*cfg.scanner_height)])
    n_picks = int(rng.integers(cfg.picks[0], cfg.picks[1] + 1))
    base = index * SEQ_STRIDE
    if n_picks + 1 > SEQ_STRIDE:
        raise ValueError(f"at most {SEQ_STRIDE - 1} picks per sequence")
    states: list[World] = []
    trans: list[Transition] = []

    pitch_start = float(rng.uniform(*cfg.scanner.pitch_start))
    pitch_step = float(rng.uniform(*cfg.scanner.pitch_step))

    def snapshot(arm=None, rerefl=False) -> World:
        return World(L, W, H, [b.copy() for b in boxes], scanner.copy(), arm, rerefl, pitch_start, pitch_step)

    states.append(snapshot())
    for _ in range(n_picks):
        seen = visible_counts(boxes, scanner, cfg.scanner)
        can = [i for i in reachable(boxes) if seen[i] >= cfg.min_visible_rays]  # the robot picks what it sees
        if not can:
            break
        tops = np.array([boxes[i].top for i in can])
        w = np.exp((tops - tops.max()) / 0.4)
        pick = can[int(rng.choice(len(can), p=w / w.sum()))]
        outcome = OUTCOMES[int(rng.choice(len(OUTCOMES), p=np.asarray(cfg.p_outcome) / sum(cfg.p_outcome)))]
        nuis: list[str] = []
        P = boxes[pick]
        if outcome == "robot_moved":  # the platform advances (never closer than 1.2 m to the face,
            # nor than 0.8 m to a parcel lying on the floor in front of it)
            fallen_x = [float(b.footprint()[:, 0].min()) for b in boxes if b.kind == "fallen"]
            step = min(rng.uniform(0.1, 0.4), x_face - 1.2 - scanner[0], *(x - 0.8 - scanner[0] for x in fallen_x))
            scanner = scanner + np.array([max(step, 0.0), rng.uniform(-0.05, 0.05), 0.0])
        elif outcome == "shifted":
            s = rng.uniform(cfg.shift_m[0], min(cfg.shift_m[1], 0.45 * P.size[0]))
            P.center[0] -= s
            P.center[1] += rng.uniform(-0.015, 0.015)
            P.yaw += rng.uniform(-0.14, 0.14)
        elif outcome == "pushed":
            push_back(P, math.radians(rng.uniform(*cfg.push_tilt_deg)), rng.uniform(*cfg.push_m),
                      rng.uniform(-0.08, 0.08))
        elif outcome == "dropped" and cfg.p_drop_unseen > 0 and rng.random() < cfg.p_drop_unseen:
            del boxes[pick]  # it fell where the scanner cannot see it: the scans show a clean removal
            nuis.append("out_of_view")
        elif outcome == "dropped":
            fallen = _drop_in_view(rng, boxes, pick, scanner, x_face, L, W, H, cfg)
            if fallen is None:
                outcome = "shifted"
                P.center[0] -= rng.uniform(0.03, 0.2 * P.size[0])
            else:
                boxes[pick] = fallen
        elif outcome == "neighbour_pulled_down":
            nb = [j for j in neighbours(boxes, pick) if j in reachable(boxes)]
            fallen = None
            if nb:
                j = nb[int(rng.integers(len(nb)))]
                N = boxes[j]
                xy = np.array([N.center[0] - N.size[0] / 2 - rng.uniform(0.2, 0.6), N.center[1] + rng.uniform(-0.2, 0.2)])
                xy[0] = max(xy[0], scanner[0] + 1.0)
                others = [b for k, b in enumerate(boxes) if k not in (j, pick)]
                fallen = settle_box(rng, others, N.size, xy, H)
            if fallen is None:
                outcome = "dropped"
                fallen = _drop_in_view(rng, boxes, pick, scanner, x_face, L, W, H, cfg)
                if fallen is None:
                    outcome = "success"
                    del boxes[pick]
                else:
                    boxes[pick] = fallen
            else:
                boxes[j] = fallen
                del boxes[pick]
        if outcome == "success" and boxes and pick < len(boxes) and boxes[pick] is P:
            nb = neighbours(boxes, pick)
            if nb and rng.random() < cfg.p_shifted_neighbour:
                N = boxes[nb[int(rng.integers(len(nb)))]]
                N.center[0] -= rng.uniform(0.01, 0.06)
                N.yaw += rng.uniform(-0.05, 0.05)
                nuis.append("shifted_neighbour")
            del boxes[pick]
        trans.append(Transition(outcome, nuis))
        states.append(snapshot())

    # state nuisances: arm in view, re-reflections (each state scanned once, shared by two pairs)
    arm_state = [False] * len(states)
    for k, world in enumerate(states):
        if rng.random() < cfg.p_arm:
            target = np.array([world.scanner[0] + rng.uniform(0.8, 1.4), rng.uniform(-0.8, 0.8), rng.uniform(0.5, 1.8)])
            world.arm = arm_meshes(rng, world, target)
            arm_state[k] = True
        world.rereflection = bool(rng.random() < cfg.p_rereflection)
    scans = [scan_world(world, rng, cfg.scanner, base + k) for k, world in enumerate(states)]
    labels = []
    for k, tr in enumerate(trans):
        extra = [*tr.nuisances]
        if arm_state[k]:
            extra.append("arm_before")
        if arm_state[k + 1]:
            extra.append("arm_after")
        if states[k].rereflection or states[k + 1].rereflection:
            extra.append("rereflection")
        labels.append(PickLabel(base + k, base + k + 1, tr.label, "+".join([tr.outcome, *extra])))
    return scans, labels


def push_back(box: Box, tilt: float, slide: float, turn: float = 0.0) -> None:
    """Tip ``box`` back by ``tilt`` rad about its lower rear edge (the edge farther from the scanner,
    +x), then slide it ``slide`` m farther along +x and turn it ``turn`` rad about the vertical."""
    hx, hz = box.size[0] / 2, box.size[2] / 2
    c, s = math.cos(tilt), math.sin(tilt)
    # the centre relative to the edge is (-hx, hz) in the box's x-z plane; turned by the tilt
    forward = hx - hx * c + hz * s  # along the box's +x
    up = hx * s + hz * c - hz
    cy, sy = math.cos(box.yaw), math.sin(box.yaw)
    box.center[0] += (forward + slide) * cy
    box.center[1] += (forward + slide) * sy
    box.center[2] += up
    box.tilt += tilt
    box.yaw += turn


def _drop_in_view(rng, boxes, pick, scanner, x_face, L, W, H, cfg) -> Box | None:
    """Settle the picked parcel somewhere in view: the floor before the wall or a lower stack."""
    P = boxes[pick]
    others = [b for k, b in enumerate(boxes) if k != pick]
    world = World(L, W, H, others, scanner)
    for _ in range(8):
        if rng.random() < 0.6 and x_face - scanner[0] > 1.1:
            xy = np.array([rng.uniform(scanner[0] + 1.0, x_face), rng.uniform(-W / 2 + 0.3, W / 2 - 0.3)])
        else:
            xy = np.array([x_face + rng.uniform(0.1, 0.5), rng.uniform(-W / 2 + 0.3, W / 2 - 0.3)])
        fallen = settle_box(rng, others, P.size, xy, H)
        if fallen is None:
            continue
        fp = fallen.footprint()
        if fp[:, 1].min() < -W / 2 or fp[:, 1].max() > W / 2 or fp[:, 0].min() < scanner[0] + 0.5:
            continue
        if visible_hits(world, fallen, cfg.scanner) >= 8:
            return fallen
    return None


def simulate_dataset(out: str | Path, n_sequences: int, seed: int = 0, cfg: SimConfig = SimConfig(),
                     first_index: int = 0, cells=None) -> dict:
    """Write ``n_sequences`` sequences as ``out/sequences/seq_XXXXX.tsv`` plus ``out/labels.csv``.

    Sequence ``k`` draws from ``default_rng([seed, k])``, so any sequence can be regenerated alone.
    ``cells`` (a :class:`graspkit.sim.container_cells.CellRanges`) draws a new cell from ``cfg`` for
    every sequence (:func:`~graspkit.sim.container_cells.cell_of_sequence`); the manifest keeps the
    ranges and what each sequence drew.
    """
    out = Path(out)
    all_labels: list[PickLabel] = []
    drawn: list[dict] = []
    if cells is not None:
        from graspkit.sim.container_cells import cell_of_sequence, cell_summary
    for k in track(range(first_index, first_index + n_sequences), "simulating sequences", total=n_sequences):
        seq_cfg = cfg
        if cells is not None:
            seq_cfg = cell_of_sequence(k, seed, cells, cfg)
            drawn.append({"sequence": k, **cell_summary(seq_cfg)})
        scans, labels = simulate_sequence(k, seed, seq_cfg)
        write_state_table(out / "sequences" / f"seq_{k:05d}.tsv", scans)
        all_labels.extend(labels)
    write_pick_labels(out / "labels.csv", all_labels)
    counts: dict[str, int] = {}
    for lab in all_labels:
        counts[lab.mode.split("+")[0]] = counts.get(lab.mode.split("+")[0], 0) + 1
    manifest = {"generator": "graspkit.sim.container", "seed": seed, "sequences": n_sequences,
                "first_index": first_index, "pairs": len(all_labels), "outcomes": counts,
                "config": _jsonable(asdict(cfg))}
    if cells is not None:
        manifest["cells"] = {"ranges": _jsonable(asdict(cells)), "drawn": drawn}
    write_json(out / "manifest.json", manifest)
    log.info("simulated %d sequences, %d pairs into %s", n_sequences, len(all_labels), out)
    return manifest


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


__all__ = ["Box", "CONTAINERS", "LABEL_OF", "OUTCOMES", "ScannerModel", "SimConfig", "World", "build_wall",
           "reachable", "scan_world", "settle_box", "simulate_dataset", "simulate_sequence"]
