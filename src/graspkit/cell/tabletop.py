"""Scenario ``tabletop``: paper 004's protocol in the simulated cell.

One object at a time lies at a random pose (position within :data:`POSITION_SPREAD` of the pick
centre, any yaw) on the table. The camera takes one RGB-D picture (with the stereo sensor model),
the grasp job's default model (``graspkit.load("grasp-default")``, its public predictor) gives its
best :data:`TOP_K` grasps, sorted by quality (then, when none of them does, the peaks of a finer
extraction, :func:`candidates`), each moved to the middle of the object across its closing line
where the move is known and still fits (:func:`centred_grasp`; when none fits, the first ones
slid along their closing lines, :func:`slide_along`), and the best one the gripper can execute is
executed
(:func:`choose_grasp`): the first whose required opening (:func:`required_opening`: the gap the
object needs around the TCP along the closing line, robot frame, from the depth, where the open
jaws would come down: :func:`graspkit.cell.execute.open_jaws`) plus
:data:`OPENING_MARGIN` fits the 2F-85's stroke (:func:`stroke`, measured in the physics) and whose pre-grasp, path, descent and lift
IK and the planner accept. The trial records the rank taken and why each better one was refused
(``too wide``, ``unreachable``, ``no depth``, ``empty``); when none is left the trial fails without moving:
``no_fitting_grasp`` when every grasp with depth under it was too wide, ``unreachable`` when one
fitted but could not be reached, ``missed`` when none had depth or anything between its jaws. Each grasp is taken as:

1. the image grasp becomes a robot-frame grasp (:func:`graspkit.geometry.robot.image_to_robot_grasps`
   with the camera's intrinsics and pose): its centre and closing direction; the gripper comes
   from straight above (the camera looks straight down) and closes :data:`GRASP_DEPTH` below the
   highest point seen between the jaws, but high enough that the pad tips, which the 2F-85's
   linkage swings forward as it closes (:func:`graspkit.cell.execute.tip_profile`), stop
   :data:`TIP_CLEARANCE` above the table when the pads meet an object as wide as the one seen
   between the jaws;
2. motion: IK for the pre-grasp (:data:`APPROACH` above) and a collision-free path to it, a
   straight descent, closing, a straight lift of :data:`LIFT`, a 3 s hold, a planned transport
   with the object attached, a descent into the bin, release and retreat; a grasp whose approach
   IK or the planner refuses passes the choice to the next grasp; a refused transport ends the
   trial as ``unreachable`` with the reason;
3. verdict: the object is **held** when it is at least 10 cm above where it lay at both the start
   and the end of a 3 s hold (simulated time); the trial **succeeds** when it is held and then lies
   in the bin. Failure causes: ``no_fitting_grasp``, ``unreachable``, ``collided`` (before closing the gripper pushed
   the object more than :data:`PUSH_LIMIT` or pressed on the table), ``missed`` (it never rose
   :data:`MISSED_RISE`), ``slipped`` (it rose, but was not held for the 3 s), ``dropped in
   transport`` (held, but not in the bin after placing), ``not released`` (the open gripper carried
   it up again as it backed off from the release: :data:`NOT_RELEASED_RISE`).

Each trial's times: perception (the network and the grasp's conversion; wall clock; the
picture's rendering is timed apart as ``render_ms``), planning (IK and paths;
wall clock) and execution (simulated seconds of the whole cycle). Trial ``t`` of object ``k`` with
seed ``s`` depends only on ``(s, k, t)`` and the object list (and the order of OMPL's plans, see
:mod:`graspkit.cell.motion`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from graspkit.cell.camera import CameraRig
from graspkit.cell.execute import CLOSED, OPEN, Executor, open_jaws, tip_profile
from graspkit.cell.motion import (POSITION_TOL, Attachment, Planner, Unreachable, time_parameterise,
                                  top_down_rotation)
from graspkit.cell.objects import object_spec
from graspkit.cell.world import BIN_CENTRE, BIN_INNER, BIN_WALL, HOME, PICK_CENTRE, Cell, build_cell, place_object
from graspkit.geometry.grasp import Grasps, angle_difference

POSITION_SPREAD = 0.05  # m, half side of the square the object's centre is drawn in
APPROACH = 0.12  # m above the grasp height: the pre-grasp
#: m below the local top where the TCP closes (the pad tips reach tip_profile()'s drop farther,
#: 0.4-1.6 cm, and the 19 mm pads rise from the tips)
GRASP_DEPTH = 0.03
TIP_CLEARANCE = 0.004  # m between the pad tips and the table once the pads meet the object
LIFT = 0.12  # m the TCP rises after closing (the object must rise HELD_RISE)
HELD_RISE = 0.10
HOLD_S = 3.0
MISSED_RISE = 0.02
OBJECT_ABOVE = 0.005  # m: depth points higher than this above the table belong to the object
#: m below the pad tips' lowest reach that a seen surface may lie and still be passed over: the
#: camera looks down, so the column above a seen point is free; a surface this far below the pads
#: (a mug's or cup's inside floor, the table beside a tall object) cannot touch them (depth noise
#: and the rays' slant near the image's edge are a few mm)
PAD_FLOOR_MARGIN = 0.005
JAW_MARGIN = 0.003  #: m added to the open jaws' measured reach (the TCP's 1 mm, depth noise)
PUSH_LIMIT = 0.02  # m the object may move while the gripper comes down, before closing
TABLE_FORCE_LIMIT = 20.0  # N of a robot-table contact that counts as a collision
TOP_K = 5  # grasps asked of the predictor (its extraction's default), best quality first
#: when none of those fits, more peaks of the same quality maps: the extraction keeps peaks 20 px
#: apart (a mug, 60-80 px across, gets one or two, often both across its body), so the cell also
#: reads up to FALLBACK_TOP_K peaks FALLBACK_PEAK_DISTANCE px apart with the bundle's other settings
#: (its plateau centre then looks that far around a peak) and tries those not already among the
#: first (FALLBACK_SAME_PX and FALLBACK_SAME_ANGLE) after them, best quality first
FALLBACK_PEAK_DISTANCE = 6
FALLBACK_TOP_K = 15
FALLBACK_SAME_PX = 2.0
FALLBACK_SAME_ANGLE = np.deg2rad(10.0)
#: each grasp moves across its closing line to the middle of the object between the open jaws when
#: that object ends within CENTRE_REACH (m) of the centre on both sides (CENTRE_EDGE of it: beyond,
#: the object may go on out of the band) and the move is at least CENTRE_MIN_SHIFT (m)
CENTRE_REACH = 0.08
CENTRE_EDGE = 0.95
CENTRE_MIN_SHIFT = 0.002
#: when no candidate fits, the first SLIDE_RANKS are slid along their closing lines, SLIDE_STEP (m)
#: at a time out to SLIDE_SPAN either way, nearest first, until the open jaws fit: one pad then comes
#: down beside the object and the other into a hollow the camera sees (a mug's or cup's wall)
SLIDE_RANKS = 3
SLIDE_STEP = 0.004
SLIDE_SPAN = 0.06
#: m the open gap must exceed the required opening: the IK puts the TCP within POSITION_TOL (1 mm)
#: of its target, so along the closing line one pad may come down 1 mm nearer its side of the
#: object; both pads stay outside it only if the gap is the required opening plus twice that
OPENING_MARGIN = 2 * POSITION_TOL
PAD_HALF_WIDTH = 0.011  # m: the 2F-85 pad boxes' half-size across the closing line (Menagerie's 11 x 4 x 9.4 mm)
#: m the object may rise with the gripper as it backs up after the release and still count as
#: let go; more, and it went up hooked on a finger (``not released``)
NOT_RELEASED_RISE = 0.02
CAUSES = ("no_fitting_grasp", "unreachable", "collided", "missed", "slipped", "dropped in transport", "not released")


@dataclass
class Trial:
    object: str
    trial: int
    success: bool
    cause: str | None
    held: bool
    grasp: dict = field(default_factory=dict)  # image grasp + robot grasp
    rank: int | None = None  # the executed grasp's place in the candidates' list (0: the predictor's best)
    first_candidates: int = 0  # how many of the candidates are the predictor's (the rest: the finer extraction's)
    centred_mm: float = 0.0  # how far the executed grasp was moved across its closing line (centred)
    slid_mm: float = 0.0  # how far it was slid along its closing line (slide_along; 0: not slid)
    refused: list = field(default_factory=list)  # the better grasps passed over: rank, required opening, why
    reason: str = ""  # the planner's reason for an unreachable target
    render_ms: float = 0.0  # the simulated camera's picture (software OpenGL; not perception)
    perception_ms: float = 0.0  # the grasp model on the picture and the grasp's conversion
    planning_ms: float = 0.0
    execution_s: float = 0.0  # simulated
    wall_s: float = 0.0
    rise_m: float = 0.0
    tool: str = "gripper"
    # issue 16 item 5 (graspkit.cell.rectcheck): the rectangle metric and the geometric
    # holds-check on the executed grasp (None when none was executed), and on each candidate
    rectangle_ok: bool | None = None
    holds_ok: bool | None = None
    rect: dict = field(default_factory=dict)  # labels, rectangle / holds per candidate (rank order), judge_ms

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("render_ms", "perception_ms", "planning_ms"):
            d[k] = round(d[k], 2)
        d["execution_s"], d["wall_s"], d["rise_m"] = round(self.execution_s, 3), round(self.wall_s, 3), round(self.rise_m, 4)
        return d


class TabletopCell:
    """One object's cell (built once, reset per trial), its camera and planner."""

    def __init__(self, name: str, index: int, seed: int, image_size: int = 320) -> None:
        self.name = name
        rng = np.random.default_rng([seed, index, 9999])  # the object's own draw (a carton's size)
        self.cell: Cell = build_cell(object_spec(name, rng), image_size=image_size)
        self.rig = CameraRig(self.cell.model, self.cell.camera, size=image_size)
        self.planner = Planner(self.cell)

    def close(self) -> None:
        self.rig.close()


@dataclass(frozen=True)
class PictureCloud:
    """One picture's depth as world points, computed once for all its grasps: ``world`` ``(H, W, 3)``
    (NaN where the camera saw nothing) and ``smooth``, the same with heights 3 x 3 median-filtered
    (the stereo model leaves isolated pixels a few mm above the table far from the object, seen:
    7-10 per picture, which the fit's farthest-point reach would take for the object; a median keeps
    anything 2 px, 2.6 mm at the table, or larger)."""

    world: np.ndarray
    smooth: np.ndarray
    px_per_m: float  # pixels per metre across the view at the nearest depth seen (focal length / depth)
    depth_ratio: float  # the farthest depth seen over the nearest
    principal: tuple[float, float]  # the camera's principal point (px)

    def window(self, x: float, y: float, radius_m: float) -> tuple[slice, slice]:
        """Rows and columns of every pixel that can show a point within ``radius_m`` (m, across the
        view) of the one seen at pixel ``(x, y)``. A point at depth ``Z`` and lateral offset ``X``
        is seen at ``f X / Z``; for two points ``|f X1/Z1 - f X2/Z2| <= f |X1 - X2| / Z_min + |p2 -
        c| (Z_max / Z_min - 1)``, with ``p2`` the second one's pixel and ``c`` the principal point:
        the size term and the perspective of depths between the nearest and the farthest seen. The
        cell's camera looks straight down, so "across the view" is the table's plane."""
        off = float(np.hypot(x - self.principal[0], y - self.principal[1]))
        r = int(np.ceil(radius_m * self.px_per_m + off * (self.depth_ratio - 1.0))) + 2
        H, W = self.world.shape[:2]
        c, row = int(round(x)), int(round(y))
        return slice(max(row - r, 0), min(row + r + 1, H)), slice(max(c - r, 0), min(c + r + 1, W))


def picture_cloud(picture) -> PictureCloud:
    """:class:`PictureCloud` of ``picture`` (its camera, depth and camera pose)."""
    from scipy.ndimage import median_filter

    pts = picture.camera.depth_to_points(picture.depth, organised=True)
    world = pts @ picture.T_world_camera[:3, :3].T + picture.T_world_camera[:3, 3]
    smooth = world.copy()
    smooth[..., 2] = median_filter(np.nan_to_num(world[..., 2], nan=0.0), size=3)
    smooth[~np.isfinite(world[..., 2])] = np.nan
    cam = picture.camera
    seen = picture.depth[np.isfinite(picture.depth) & (picture.depth > 0)]
    nearest, farthest = (float(seen.min()), float(seen.max())) if len(seen) else (1.0, 1.0)
    return PictureCloud(world, smooth, max(cam.fx, cam.fy) / nearest, farthest / nearest, (cam.cx, cam.cy))


#: m around a grasp's centre that its conversion reads: the open jaws' links reach 74.1 mm along the
#: closing line and the pads' strip is 11 mm either side (execute.open_jaws; 78 mm), the centring
#: band half the stroke along and 80 mm across (91 mm)
WINDOW_M = 0.12


def grasp_in_world(prediction, picture, k: int = 0, cloud: PictureCloud | None = None) -> dict:
    """The ``k``-th image grasp as a top-down robot grasp: centre ``(x, y)``, yaw, opening, and the
    highest table-frame point seen between the jaws (``top``), the object's width between the jaws
    (``width``, for the height rule) and the opening it needs around the TCP (``required``, for the fit);
    ``{}`` when unusable. ``cloud``: the picture's :func:`picture_cloud`, when already made."""
    from graspkit.geometry.robot import image_to_robot_grasps

    g = prediction.grasps[k:k + 1]
    cam, depth = picture.camera, picture.depth
    cloud = cloud if cloud is not None else picture_cloud(picture)
    # the pixels that can show a point within WINDOW_M of the centre (and the grasp's rectangle)
    rows, cols = cloud.window(g.x[0], g.y[0], max(WINDOW_M, np.hypot(g.opening[0], g.jaw[0]) / 2 / cloud.px_per_m))
    world, smooth = cloud.world[rows, cols], cloud.smooth[rows, cols]
    # the highest point between the jaws (the grasp's rectangle), from the noisy depth
    ys, xs = np.mgrid[rows, cols]
    u = np.array([np.cos(g.angle[0]), -np.sin(g.angle[0])])  # closing direction on screen (y down)
    rel = np.stack([xs - g.x[0], ys - g.y[0]], axis=-1)
    along, across = rel @ u, rel @ np.array([-u[1], u[0]])
    inside = (np.abs(along) <= g.opening[0] / 2) & (np.abs(across) <= max(g.jaw[0], 4.0) / 2)
    seen = world[inside]
    seen = seen[np.isfinite(seen[:, 2])]
    if len(seen) == 0:
        return {}
    top = float(np.percentile(seen[:, 2], 98))
    # the centre: lifted with the median depth around it when the centre pixel itself has no depth
    d = depth.copy()
    r, c = int(round(g.y[0])), int(round(g.x[0]))
    if not (0 <= r < cam.height and 0 <= c < cam.width):
        return {}
    if not d[r, c] > 0:
        win = depth[max(r - 6, 0):r + 7, max(c - 6, 0):c + 7]
        if not np.any(win > 0):
            return {}
        d[r, c] = float(np.median(win[win > 0]))
    rg = image_to_robot_grasps(g, d, cam, picture.T_world_camera)
    # the object's width along the closing line: the extent of what stands above the table there
    above = seen[seen[:, 2] > OBJECT_ABOVE]
    width = float(np.ptp(np.percentile(above[:, :2] @ rg.closing[0, :2], [2, 98]))) if len(above) else 0.0
    # the jaws close level (top-down grasp): the closing line is the closing direction on the table
    level = rg.closing[0, :2] / np.linalg.norm(rg.closing[0, :2])
    # for the fit, the median-filtered heights (PictureCloud)
    return {"x": float(rg.position[0, 0]), "y": float(rg.position[0, 1]), "z": float(rg.position[0, 2]),
            "yaw": float(rg.yaw[0]), "opening": float(rg.opening[0]), "top": top, "width": width,
            "required": required_opening(smooth, rg.position[0, :2], level, closing_height(top, width)),
            "quality": float(g.quality[0]),
            "image": {"x": float(g.x[0]), "y": float(g.y[0]), "angle": float(g.angle[0]),
                      "opening_px": float(g.opening[0]), "jaw_px": float(g.jaw[0])}}


def centre_across(prediction, picture, k: int, grasp: dict, cloud: PictureCloud):
    """Rank ``k``'s image grasp moved across its closing line to the middle of the object between
    the open jaws, or ``None`` when it stays: the object's points (more than :data:`OBJECT_ABOVE`
    above the table) within half the stroke of the grasp centre along the closing line are taken,
    and their extent across the line (1st to 99th percentile); when it ends within
    :data:`CENTRE_REACH` on both sides the centre moves to its middle. ``grasp``: rank ``k``'s
    :func:`grasp_in_world`. A round object (a cup) grasped off its axis is squeezed out sideways:
    the contact normals lean from the closing line by more than the friction cone; through its
    axis they do not."""
    u = np.array([np.cos(grasp["yaw"]), np.sin(grasp["yaw"])])
    w = np.array([-u[1], u[0]])
    g = prediction.grasps[k:k + 1]
    rows, cols = cloud.window(g.x[0], g.y[0], WINDOW_M)
    pts = cloud.smooth[rows, cols].reshape(-1, 3)
    pts = pts[np.isfinite(pts[:, 2]) & (pts[:, 2] > OBJECT_ABOVE)]
    rel = pts[:, :2] - [grasp["x"], grasp["y"]]
    along, across = rel @ u, rel @ w
    band = across[(np.abs(along) <= stroke() / 2) & (np.abs(across) <= CENTRE_REACH)]
    if len(band) < 10:
        return None
    lo, hi = np.percentile(band, [1, 99])
    if hi >= CENTRE_EDGE * CENTRE_REACH or lo <= -CENTRE_EDGE * CENTRE_REACH:
        return None  # the object goes on beyond the reach: its middle is not known here
    shift = 0.5 * float(lo + hi)
    if abs(shift) < CENTRE_MIN_SHIFT:
        return None
    one = _image_grasp_at(picture, g, [grasp["x"] + shift * w[0], grasp["y"] + shift * w[1], grasp["z"]])
    return None if one is None else (one, shift)


def _image_grasp_at(picture, g, target):
    """Image grasp ``g`` (one) moved to where the camera sees the world point ``target``; ``None``
    when that lies outside the picture."""
    T = np.linalg.inv(picture.T_world_camera)
    cx, cy = picture.camera.project((T[:3, :3] @ np.asarray(target, float) + T[:3, 3])[None])
    if not (0 <= cx[0] < picture.camera.width and 0 <= cy[0] < picture.camera.height):
        return None
    return Grasps.from_arrays(cx, cy, g.angle, g.opening, g.jaw, g.quality)


def centred_grasp(prediction, picture, k: int, cloud: PictureCloud) -> tuple[dict, object, float]:
    """Rank ``k``'s :func:`grasp_in_world`, moved by :func:`centre_across` where the moved grasp
    still fits the stroke (a wall grasp of a mug, moved onto the mug's axis, would not, and stays).
    Returns ``(grasp, image_grasp, shift)``: the robot grasp, the moved image grasp (``None`` when it
    stays) and the move across the closing line (m, 0 when it stays)."""
    here = grasp_in_world(prediction, picture, k, cloud)
    moved = centre_across(prediction, picture, k, here, cloud) if here else None
    if moved is None:
        return here, None, 0.0
    one, shift = moved
    there = grasp_in_world(replace(prediction, grasps=one), picture, 0, cloud)
    if there and there["required"] > 0 and fits(there["required"]):
        return there, one, shift
    return here, None, 0.0


def slide_along(prediction, picture, k: int, cloud: PictureCloud,
                start: tuple[dict | None, object] | None = None) -> tuple[dict, object, float]:
    """Rank ``k``'s grasp slid along its closing line to the nearest offset (:data:`SLIDE_STEP`
    apart, out to :data:`SLIDE_SPAN` either way) where the open jaws fit with something between
    them. On a solid object too wide for the stroke no offset fits (a pad would come down on it); on
    a hollow one the pad on the inside comes down below the pads' floor, and a grasp of the wall
    fits. The slide starts from ``start`` = ``(robot grasp, moved image grasp or None)`` when given
    (the rank as the choice already converted it), else from :func:`centred_grasp`. Returns
    ``(grasp, image_grasp, offset)``: the slid robot grasp, its image grasp and the offset (m); the
    unslid grasp, ``None`` and 0 when no offset fits."""
    here, moved = start if start is not None else centred_grasp(prediction, picture, k, cloud)[:2]
    if not here:
        return here, None, 0.0
    g = moved if moved is not None else prediction.grasps[k:k + 1]
    u = np.array([np.cos(here["yaw"]), np.sin(here["yaw"])])
    steps = int(round(SLIDE_SPAN / SLIDE_STEP))
    for t in (SLIDE_STEP * i * sign for i in range(1, steps + 1) for sign in (-1, 1)):
        one = _image_grasp_at(picture, g, [here["x"] + t * u[0], here["y"] + t * u[1], here["z"]])
        if one is None:
            continue
        there = grasp_in_world(replace(prediction, grasps=one), picture, 0, cloud)
        if there and there["required"] > 0 and fits(there["required"]):
            return there, one, float(t)
    return here, None, 0.0


def candidates(predictor, prediction, fallback: bool = True):
    """The image grasps the cell tries, in order: the predictor's own (``prediction.grasps``, best
    quality first), then, with ``fallback``, the peaks of a finer extraction of the same maps
    (:data:`FALLBACK_PEAK_DISTANCE`, :data:`FALLBACK_TOP_K`) that are not already listed, best first.
    Returns ``(grasps, n_first)``: the :class:`graspkit.geometry.Grasps` and how many are the predictor's."""
    from graspkit.grasp.extract import extract_grasps

    first = prediction.grasps
    if not fallback:
        return first, len(first)
    settings = replace(predictor.extraction, min_distance=FALLBACK_PEAK_DISTANCE, top_k=FALLBACK_TOP_K)
    more = prediction.frame.inverse().map_grasps(extract_grasps(
        prediction.maps, predictor.transform.width_scale, predictor.transform.jaw_ratio, settings,
        prediction.workspace))
    if len(first) and len(more):
        near = np.hypot(more.x[:, None] - first.x[None], more.y[:, None] - first.y[None]) <= FALLBACK_SAME_PX
        same = near & (angle_difference(more.angle[:, None], first.angle[None]) <= FALLBACK_SAME_ANGLE)
        more = more[np.flatnonzero(~same.any(axis=1))]
    if not len(more):
        return first, len(first)
    both = Grasps(*(np.concatenate([getattr(first, f), getattr(more, f)]) for f in
                    ("x", "y", "angle", "opening", "jaw", "quality")))
    return both, len(first)


def closing_height(top: float, width: float) -> float:
    """The TCP's height (table frame, m) when the jaws close: :data:`GRASP_DEPTH` below the local
    ``top``, but high enough that the pad tips, which the linkage swings forward as they close,
    stop :data:`TIP_CLEARANCE` above the table on an object ``width`` wide."""
    gaps, drops = tip_profile()
    return max(top - GRASP_DEPTH, TIP_CLEARANCE + float(np.interp(width, gaps, drops)))


def pads_floor(z_tcp: float) -> float:
    """The lowest height (m) of a seen surface that can touch the pads of jaws closing with the TCP
    at ``z_tcp``: the tips' deepest reach (closed) less :data:`PAD_FLOOR_MARGIN`, never below
    :data:`OBJECT_ABOVE` (what stands above the table)."""
    _, drops = tip_profile()
    return max(OBJECT_ABOVE, z_tcp - float(drops.max()) - PAD_FLOOR_MARGIN)


def required_opening(world: np.ndarray, centre, closing, z_tcp: float | None = None) -> float:
    """The gap the open jaws need around the TCP at ``centre`` (m): the jaws open symmetrically
    about it along the unit ``closing`` direction (table plane), so twice the farthest reach, on
    either side, of the points the open jaws would come down on in the strip the pads sweep
    (:data:`PAD_HALF_WIDTH` either side of the closing line). For a grasp centred on the object it
    is the object's width there; off centre, wider. The reach is the farthest point itself (percentiles
    cut a round object's ends: the 86 mm tuna can read 80 mm at the 1st / 99th). 0 when nothing
    stands there.

    Which points count: without ``z_tcp`` (the TCP's height when the jaws close), every point
    standing above the table out to :func:`stroke` either side. With it, the open gripper's shape
    (:func:`graspkit.cell.execute.open_jaws`, measured in the physics): points lower than
    :func:`pads_floor` cannot touch the pads (a cup's inside floor); up to the fingers' links (2 mm
    above the TCP) only the pads come down, so a point counts out to their outer faces; higher
    points count out to the links' reach. :data:`JAW_MARGIN` is added to both reaches. Both stay
    beyond half the stroke, so an object too wide is never cut down to fit."""
    closing = np.asarray(closing, float)[:2]
    if not np.isclose(np.linalg.norm(closing), 1.0, atol=1e-6):
        raise ValueError(f"required_opening: closing must be a unit vector, got {closing.tolist()}")
    pts = np.asarray(world, float).reshape(-1, 3)
    if z_tcp is None:
        floor, reach = OBJECT_ABOVE, np.full(len(pts), stroke())
    else:
        jaws = open_jaws()
        floor = pads_floor(z_tcp)
        reach = np.where(pts[:, 2] <= z_tcp + jaws.links_above, jaws.pad_outer, jaws.links_outer) + JAW_MARGIN
    keep = np.isfinite(pts).all(axis=1) & (pts[:, 2] > floor)
    pts, reach = pts[keep], reach[keep]
    rel = pts[:, :2] - np.asarray(centre, float)[:2]
    along, across = rel @ closing, rel @ np.array([-closing[1], closing[0]])
    along = along[(np.abs(across) <= PAD_HALF_WIDTH) & (np.abs(along) <= reach)]
    if not len(along):
        return 0.0
    return float(2 * max(-along.min(), along.max(), 0.0))


def run_trial(tc: TabletopCell, predictor, seed: int, index: int, trial: int,
              on_frame: Callable | None = None, rect: bool = True, rect_gripper=None,
              fallback: bool = True, centre: bool = True, slide: bool = True) -> Trial:
    """One pick of ``tc``'s object at a random pose (see the module's protocol). ``rect``: also
    judge the model's candidates by the rectangle metric and the holds-check
    (:func:`graspkit.cell.rectcheck.judge`; its own generator, so the trial is the same without);
    ``rect_gripper``: the judges' :class:`graspkit.sim.tabletop.Gripper` (default: the simulator's);
    ``fallback``: after the predictor's grasps, try a finer extraction's (:func:`candidates`);
    ``centre``: move each grasp to the middle of the object across its closing line
    (:func:`centred_grasp`); ``slide``: when none fits, slide the first ones along their closing
    lines (:func:`slide_along`)."""
    wall0 = time.perf_counter()
    cell = tc.cell
    rng = np.random.default_rng([seed, index, trial])
    data = cell.new_data()
    x, y = PICK_CENTRE + rng.uniform(-POSITION_SPREAD, POSITION_SPREAD, 2)
    place_object(cell, data, float(x), float(y), float(rng.uniform(0, 2 * np.pi)), settle_s=0.5)
    data.time = 0.0
    rest = data.xipos[cell.object_body].copy()
    result = Trial(object=tc.name, trial=trial, success=False, cause=None, held=False)

    t0 = time.perf_counter()
    picture = tc.rig.render(data, rng)
    result.render_ms = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    prediction = predictor.predict((picture.rgb, picture.depth), top_k=TOP_K)
    grasps, result.first_candidates = candidates(predictor, prediction, fallback)
    prediction = replace(prediction, grasps=grasps)
    cloud = picture_cloud(picture)
    result.perception_ms = (time.perf_counter() - t0) * 1e3
    planner = tc.planner
    planner.snapshot(data)
    timers = {"perception": 0.0, "planning": 0.0}
    # the image grasps as tried: after the n candidates come their first SLIDE_RANKS again, slid
    # along their closing lines; a grasp the choice reached and moved has its centre replaced
    n = len(grasps)
    slides = min(SLIDE_RANKS, n) if slide else 0
    order = np.r_[np.arange(n), np.arange(slides)]
    tried_x, tried_y = grasps.x[order], grasps.y[order]
    shifts, offsets = np.zeros(n + slides), np.zeros(n + slides)

    converted: dict[int, tuple[dict | None, object]] = {}  # rank -> (robot grasp, moved image grasp)

    def first_form(k: int) -> tuple[dict | None, object]:
        if k not in converted:
            if centre:
                g, moved, shifts[k] = centred_grasp(prediction, picture, k, cloud)
                converted[k] = (g, moved)
            else:
                converted[k] = (grasp_in_world(prediction, picture, k, cloud), None)
        return converted[k]

    def convert(k: int) -> dict:
        t = time.perf_counter()
        try:
            if k >= n:  # a slide starts from the rank as tried first (centred or not, as chosen)
                g, moved, offsets[k] = slide_along(prediction, picture, k - n, cloud, start=first_form(k - n))
            else:
                g, moved = first_form(k)
            if moved is not None:
                tried_x[k], tried_y[k] = moved.x[0], moved.y[0]
            return g
        finally:
            timers["perception"] += (time.perf_counter() - t) * 1e3

    def plan(g: dict):
        t = time.perf_counter()
        try:
            return _plan_pick(planner, g)
        finally:
            timers["planning"] += (time.perf_counter() - t) * 1e3

    rank, grasp, motion, refused = choose_grasp(n + slides, convert, plan)
    result.perception_ms += timers["perception"]
    result.planning_ms = timers["planning"]
    result.refused = refused
    prediction = replace(prediction, grasps=replace(grasps[order], x=tried_x, y=tried_y))
    if rect:  # the candidates as tried (the world has not moved since the picture)
        from graspkit.cell.rectcheck import judge

        t0 = time.perf_counter()
        result.rect = judge(cell, data, picture, np.isin(tc.rig.segmentation(data), cell.object_geoms),
                            prediction.grasps,
                            np.random.default_rng([seed, index, trial, 16]), rect_gripper)
        result.rect["judge_ms"] = round((time.perf_counter() - t0) * 1e3, 1)
    if on_frame is not None:
        shown = prediction.grasps[rank:rank + 1] if rank is not None else prediction.grasps[:1]
        on_frame("camera", picture.rgb, shown if len(prediction.grasps) else None)
    if rank is None:
        result.cause, result.reason = no_grasp_verdict(refused)
        result.wall_s = time.perf_counter() - wall0
        return result
    result.rank, result.grasp = rank, grasp
    result.centred_mm = round(float(shifts[rank]) * 1e3, 1)
    result.slid_mm = round(float(offsets[rank]) * 1e3, 1)
    if result.rect.get("rectangle"):
        result.rectangle_ok, result.holds_ok = result.rect["rectangle"][rank], result.rect["holds"][rank]
    q_pre, R, to_pre, down, up = motion

    frames = (lambda d, label: on_frame(label, tc.rig.view(d, "overview"), None)) if on_frame else None
    ex = Executor(cell, data, on_frame=frames)

    ex.follow(time_parameterise(to_pre))
    ex.follow(time_parameterise(down, line=True))
    pushed = float(np.linalg.norm(data.xipos[cell.object_body][:2] - rest[:2]))
    ex.set_gripper(CLOSED, 0.8)
    ex.frame("grasp")
    ex.follow(time_parameterise(up, line=True))
    rise0 = float(data.xipos[cell.object_body][2] - rest[2])
    ex.hold(HOLD_S)
    rise1 = float(data.xipos[cell.object_body][2] - rest[2])
    ex.frame("held")
    result.rise_m = rise1
    result.held = rise0 >= HELD_RISE and rise1 >= HELD_RISE
    if not result.held:
        collided = pushed > PUSH_LIMIT or ex.monitor.table_force > TABLE_FORCE_LIMIT
        result.cause = "collided" if collided else "missed" if max(rise0, rise1) < MISSED_RISE else "slipped"
        if collided:
            result.reason = f"pushed {pushed * 1e3:.0f} mm, table contact {ex.monitor.table_force:.0f} N"
        _retreat(ex, planner, R)
        result.execution_s = ex.time
        result.wall_s = time.perf_counter() - wall0
        return result

    t0 = time.perf_counter()
    try:
        placed, released = _transport(ex, planner, R)
    except Unreachable as exc:
        result.planning_ms += (time.perf_counter() - t0) * 1e3
        result.cause, result.reason = "unreachable", "transport: " + exc.reason
        result.execution_s = ex.time
        result.wall_s = time.perf_counter() - wall0
        return result
    result.planning_ms += ex.planning_ms
    ex.frame("placed")
    result.success = placed
    result.cause = None if placed else "dropped in transport" if released else "not released"
    result.execution_s = ex.time
    result.wall_s = time.perf_counter() - wall0
    return result


def stroke() -> float:
    """The 2F-85's open gap between the pads' inner faces (m), from :func:`tip_profile` (measured
    in the physics: 85.4 mm, the datasheet's 85 mm)."""
    gaps, _ = tip_profile()
    return float(gaps.max())


def fits(required: float) -> bool:
    """Whether an opening of ``required`` m plus :data:`OPENING_MARGIN` fits the stroke."""
    return required + OPENING_MARGIN <= stroke()


def choose_grasp(n: int, convert: Callable[[int], dict], plan: Callable[[dict], object]):
    """The best grasp of ``n`` (ranks ``0..n-1``, best quality first) the cell can execute.

    ``convert(k)`` gives rank ``k``'s robot grasp (:func:`grasp_in_world`; ``{}`` when it has no depth
    under it); ``plan(grasp)`` its motion, raising :class:`Unreachable` when IK or the planner refuse.
    A grasp fits when its ``required`` opening (:func:`required_opening`, from the depth) plus
    :data:`OPENING_MARGIN` is within the stroke. The model's predicted ``opening`` is not the test:
    the jaws open fully before every grasp, and the model's rectangles are about 1.5 times as wide
    as the object between them (in the last run before this rule, 28 of the 43 grasps whose
    predicted opening exceeded the stroke lifted their object).
    Returns ``(rank, grasp, motion, refused)``: ``rank`` ``None`` (and ``grasp``, ``motion`` ``None``)
    when no grasp is left; ``refused`` lists, for each grasp passed over, ``rank``, ``quality``,
    ``required`` (m, ``None`` without depth), ``why`` (``too wide``, ``unreachable``, ``no depth``,
    ``empty``: nothing stands in the pads' strip),
    ``reason`` and the ``grasp`` itself."""
    if n < 0:
        raise ValueError(f"choose_grasp: expected a number of grasps >= 0, got {n}")
    refused = []
    for k in range(n):
        g = convert(k)
        if not g:
            refused.append({"rank": k, "quality": None, "required": None, "why": "no depth",
                            "reason": "no depth under the grasp", "grasp": {}})
            continue
        if g["required"] <= 0.0:
            refused.append({"rank": k, "quality": g["quality"], "required": 0.0, "why": "empty",
                            "reason": "nothing stands between the jaws", "grasp": g})
            continue
        if not fits(g["required"]):
            refused.append({"rank": k, "quality": g["quality"], "required": g["required"], "why": "too wide",
                            "reason": f"needs {g['required'] * 1e3:.1f} mm + {OPENING_MARGIN * 1e3:.0f} mm margin "
                                      f"> the {stroke() * 1e3:.1f} mm stroke", "grasp": g})
            continue
        try:
            motion = plan(g)
        except Unreachable as exc:
            refused.append({"rank": k, "quality": g["quality"], "required": g["required"], "why": "unreachable",
                            "reason": exc.reason, "grasp": g})
            continue
        return k, g, motion, refused
    return None, None, None, refused


def no_grasp_verdict(refused: list[dict]) -> tuple[str, str]:
    """The cause and reason of a trial whose every grasp was refused (see :func:`choose_grasp`)."""
    whys = [r["why"] for r in refused]
    if not refused:
        return "missed", "the model gave no grasp"
    if "unreachable" in whys:
        first = next(r for r in refused if r["why"] == "unreachable")
        return "unreachable", f"no fitting grasp could be reached (rank {first['rank']}: {first['reason']})"
    if "too wide" in whys:
        narrowest = min(r["required"] for r in refused if r["why"] == "too wide")
        return "no_fitting_grasp", (f"all {whys.count('too wide')} grasps with depth need more than the stroke "
                                    f"(narrowest {narrowest * 1e3:.1f} mm + {OPENING_MARGIN * 1e3:.0f} mm margin "
                                    f"> {stroke() * 1e3:.1f} mm)")
    return "missed", "the model gave no grasp on the object (no depth under it, or nothing between the jaws)"


def _plan_pick(planner: Planner, grasp: dict, start: np.ndarray | None = HOME, lift: float = LIFT):
    """The approach to ``grasp``: pre-grasp IK, path from ``start`` (HOME; ``None``: no path), straight descent and
    ``lift``, checked against the table and bin; returns ``(q_pre, R, to_pre, down, up)`` or raises
    Unreachable."""
    z = closing_height(grasp["top"], grasp["width"])
    p_grasp = np.array([grasp["x"], grasp["y"], z])
    q_pre, R = _pre_grasp(planner, p_grasp + [0, 0, APPROACH], grasp["yaw"])
    to_pre = planner.plan(start, q_pre) if start is not None else None
    down = planner.line(q_pre, p_grasp, R, check=False)
    _check_env(planner, down)
    up = planner.line(down[-1], p_grasp + [0, 0, lift], R, check=False)
    _check_env(planner, up)
    return q_pre, R, to_pre, down, up


def _pre_grasp(planner: Planner, p, yaw: float):
    """IK for the pre-grasp: the jaws' two symmetric yaws (yaw, yaw + pi) tried, the solution with
    the shorter joint travel from HOME kept."""
    best, last = None, None
    for a in (yaw, yaw + np.pi):
        R = top_down_rotation(a)
        try:
            q = planner.kin.inverse(p, R, seeds=[HOME, _ABOVE_PICK])
        except Unreachable as exc:
            last = exc
            continue
        cost = float(np.abs(q - HOME).sum())
        if best is None or cost < best[0]:
            best = (cost, q, R)
    if best is None:
        raise last
    return best[1], best[2]


#: a seed for IK over the pick area (elbow up, wrist down)
_ABOVE_PICK = np.array([-1.57, -1.4, 1.9, -2.07, -1.57, 0.0])


def _check_env(planner: Planner, path) -> None:
    """The straight moves near the object may touch it (the physics decides), never the table or bin."""
    env = {planner.model.geom(planner.cell.table_geom).name, *(planner.model.geom(g).name for g in planner.cell.bin_geoms)}
    for q in path:
        for a, b in planner.collisions(q):
            if a in env or b in env:
                raise Unreachable(f"the grasp pose collides ({a} with {b})")


def _transport(ex: Executor, planner: Planner, R) -> tuple[bool, bool]:
    """Carry the held object over the bin, lower it, release, retreat home. Returns ``(placed,
    released)``: whether it then lies inside the bin, and whether it stayed behind when the open
    gripper backed up (it rose less than :data:`NOT_RELEASED_RISE`; a mug held by its wall can stay
    hanging on a finger's pad and coupler). Planning time is kept on ``ex.planning_ms``."""
    cell, data = ex.cell, ex.data
    t0 = time.perf_counter()
    p_tcp, R_tcp = ex.tcp()
    T_tcp = np.eye(4)
    T_tcp[:3, :3], T_tcp[:3, 3] = R_tcp, p_tcp
    T_obj = np.eye(4)
    T_obj[:3, :3] = data.xmat[cell.object_body].reshape(3, 3)
    T_obj[:3, 3] = data.xpos[cell.object_body]
    held = Attachment(np.linalg.inv(T_tcp) @ T_obj)
    planner.snapshot(data)
    q_now = ex.target
    above = np.array([BIN_CENTRE[0], BIN_CENTRE[1], BIN_WALL + max(0.12, p_tcp[2] - data.xpos[cell.object_body][2] + 0.1)])
    q_above = planner.kin.inverse(above, R, seeds=[q_now, HOME])
    path = planner.plan(q_now, q_above, attached=held)
    lower = planner.line(q_above, above - [0, 0, 0.06], R, check=False)
    ex.planning_ms = (time.perf_counter() - t0) * 1e3
    ex.follow(time_parameterise(path))
    ex.follow(time_parameterise(lower, line=True))
    ex.set_gripper(OPEN, 0.6)
    ex.hold(0.5)
    t1 = time.perf_counter()
    back = planner.line(lower[-1], above, R, check=False)
    ex.planning_ms += (time.perf_counter() - t1) * 1e3
    let_go = float(data.xpos[cell.object_body][2])
    ex.follow(time_parameterise(back, line=True))
    released = bool(data.xpos[cell.object_body][2] - let_go < NOT_RELEASED_RISE)
    ex.follow(time_parameterise([back[-1], HOME]))
    p = data.xpos[cell.object_body]
    return bool(np.all(np.abs(p[:2] - BIN_CENTRE) < BIN_INNER) and p[2] < BIN_WALL), released


def _retreat(ex: Executor, planner: Planner, R) -> None:
    """After a failed grasp: open, rise, go home (not part of the verdict)."""
    ex.set_gripper(OPEN, 0.4)
    ex.follow(time_parameterise([ex.target, HOME]))


# --- runs and summaries --------------------------------------------------------------------------

def summarise(trials: list[Trial], sim_time_s: float | None = None, rect_gripper=None) -> dict:
    """Success rate per object and overall, failures by cause, picks per hour (simulated time) and
    perception / planning latency; with the judges run (``Trial.rect``), ``rect_vs_physics``
    (:func:`graspkit.cell.rectcheck.summary_block`)."""
    from graspkit.cell.rectcheck import summary_block

    n = len(trials)
    per = {}
    for t in trials:
        e = per.setdefault(t.object, {"trials": 0, "successes": 0, "held": 0})
        e["trials"] += 1
        e["successes"] += int(t.success)
        e["held"] += int(t.held)
    for e in per.values():
        e["success_rate"] = round(e["successes"] / e["trials"], 4)
    sim = sum(t.execution_s for t in trials) if sim_time_s is None else sim_time_s
    ok = sum(t.success for t in trials)
    perc = np.array([t.perception_ms for t in trials]) if trials else np.zeros(1)
    plan = np.array([t.planning_ms for t in trials if t.planning_ms > 0]) if trials else np.zeros(1)
    return {
        "scenario": "tabletop",
        "trials": n,
        "successes": int(ok),
        "success_rate": round(ok / n, 4) if n else 0.0,
        "held_rate": round(sum(t.held for t in trials) / n, 4) if n else 0.0,
        "failures": {c: sum(t.cause == c for t in trials) for c in CAUSES},
        # the rank of the grasp executed (0: the model's best), and trials where none was executed
        "ranks": {**{str(r): sum(t.rank == r for t in trials) for r in sorted({t.rank for t in trials if t.rank is not None})},
                  "none": sum(t.rank is None for t in trials)},
        # trials whose executed grasp came from the finer extraction (none of the predictor's was
        # taken), and those whose grasp was slid along its closing line (none of the list fitted)
        "fallback": {"executed": sum(t.rank is not None and t.rank >= t.first_candidates and not t.slid_mm
                                     for t in trials),
                     "successes": sum(t.success and t.rank >= t.first_candidates and not t.slid_mm for t in trials)},
        "slid": {"executed": sum(t.rank is not None and bool(t.slid_mm) for t in trials),
                 "successes": sum(t.success and bool(t.slid_mm) for t in trials)},
        "per_object": per,
        "picks_per_hour_sim": round(ok / sim * 3600, 1) if sim > 0 else 0.0,
        "sim_time_s": round(sim, 2),
        "perception_ms": {"median": round(float(np.median(perc)), 1), "max": round(float(perc.max()), 1)},
        "planning_ms": {"median": round(float(np.median(plan)), 1) if len(plan) else 0.0,
                        "max": round(float(plan.max()), 1) if len(plan) else 0.0},
        **({"rect_vs_physics": summary_block(trials, rect_gripper)} if any(t.rect for t in trials) else {}),
    }
