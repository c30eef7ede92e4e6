"""Per-object plane, grasp goal and PCA dimensions (paper 001 sections 4.1 e and 4.2).

For each object a RANSAC plane is fitted to its points (the largest; when that one leans more than
``PlaneConfig.max_tilt_deg`` from the support's up, the next plane fitted on the rest that faces up
and holds ``min_share`` of the points: the top of a tall box standing up, whose side face the
camera sees larger, is what a tool reaches from above); the goal is the plane's centroid in x and y
with the height of the plane's highest point (so the tool touches the top instead of pressing into
the object), the approach follows the plane's normal. The object's dimensions come from PCA of its
points in the support plane (length, width) and its height above the support: the camera sees the
top and a little of the sides, so a 3-D PCA would understate the height.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.scene.config import PlaneConfig
from graspkit.scene.segmentation import planes_facing

_ROBUST = (0.5, 99.5)  #: percentiles taken as extremes, so one stray point does not set a size


@dataclass
class ObjectGeometry:
    """World-frame geometry of one object (metres)."""

    position: np.ndarray  # (3,) paper 001's goal (the suction's): plane centroid x, y; highest point of the plane z
    normal: np.ndarray  # (3,) unit plane normal, pointing up
    centroid: np.ndarray  # (3,) of all the object's points
    top: np.ndarray  # (3,) the object's highest point
    dimensions: np.ndarray  # (3,) length, width, height (length >= width)
    axes: np.ndarray  # (2, 3) world directions of length and width (in the support plane)
    plane: np.ndarray  # (4,) a, b, c, d of the object's plane
    plane_points: np.ndarray  # (P, 3) the plane's inliers (voxel centroids)
    n_points: int
    #: (3,) the gripper's goal: ``position`` moved along the width axis to the middle of the
    #: footprint's width, so that the jaws close centred on the object. On a box's top face the two
    #: agree; on a lying cylinder the plane is a band along one side of the curve (a lying bottle
    #: of 65 mm in the bin cell had its plane centroid 10 mm off its axis, a third of the 2F-85's
    #: spare opening on either side)
    grip_position: np.ndarray
    #: (3,) the direction the jaws close along (in the support plane): ``axes[1]``, or with a jaw
    #: width the turn of :func:`jaw_span` that needs the least opening
    closing_axis: np.ndarray
    #: m the jaws must span at ``grip_position`` along ``closing_axis``: the width, or :func:`jaw_span`
    grip_width: float


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors ``(2, 3)`` spanning the plane orthogonal to ``normal``."""
    n = normal / np.linalg.norm(normal)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(n, u)])


def rectangle_2d(coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directions ``(2, 2)`` (rows, the longer side first) of the minimum-area rectangle around
    ``(N, 2)`` points (OpenCV's rotating calipers), and the points' robust extents ``(2,)`` along them.

    Not a PCA: the points a camera sees of an object do not cover its footprint evenly (a side face
    in view, holes along the far edges), and a PCA's axes follow the points' density. On a flat
    89 x 73 mm gelatin box in the bin cell they turned 8.4 degrees away from its sides and the
    width along them read 78 mm, too wide for the 2F-85 with its clearance; along the rectangle's
    sides it reads 70.6 mm (truth 73)."""
    import cv2

    centred = coords - coords.mean(axis=0)
    if len(coords) < 3:
        dirs = np.eye(2)
    else:
        a = np.radians(cv2.minAreaRect(centred.astype(np.float32))[2])
        dirs = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])  # the rectangle's two sides
    proj = centred @ dirs.T
    lo, hi = np.percentile(proj, _ROBUST, axis=0)
    extents = hi - lo
    if extents[1] > extents[0]:  # the longer side (by the robust extents) first
        dirs, extents = dirs[::-1], extents[::-1]
    return dirs, extents


JAW_TURNS = 36  #: closing directions tried by :func:`jaw_span` (5 degrees apart), besides the width axis


def jaw_span(points: np.ndarray, centre: np.ndarray, width_axis: np.ndarray, up: np.ndarray, jaw_width: float,
             reach: float, margin: float, others: np.ndarray, floor: np.ndarray) -> tuple[float, np.ndarray, float] | None:
    """What parallel jaws ``jaw_width`` wide, closing through ``centre``, must span of an object's
    ``points`` ``(N, 3)``: for each closing direction in the plane orthogonal to ``up`` (``width_axis``
    first, then :data:`JAW_TURNS` turns), the robust extent along it of the points within
    ``jaw_width / 2`` of the closing line. A direction is taken only where the object is seen to end
    and the open jaws come down on free space: in that strip, points of ``floor`` (the support seen
    around the objects) within ``margin`` (m) beyond both ends of the extent (a hole in the depth
    is no end: the object may go on there, unseen), and no point of ``others`` (the other objects')
    within ``reach`` (m) of the extent's middle (a neighbour in the fingers' way, or over the part
    of the object it hides). Returns the least span as ``(span, direction (3,), middle)``,
    ``middle`` = the extent's middle as an offset from ``centre`` along the direction, or ``None``
    when no direction qualifies.
    """
    basis = plane_basis(up)
    rel = (points - centre) @ basis.T
    half = jaw_width / 2
    # every extent's ends lie within ``radius`` of the centre, so no point farther than these
    # bounds (the test's reach along the line, half the strip beside it) can count
    radius = float(np.hypot(rel[:, 0], rel[:, 1]).max())

    def around(q: np.ndarray, r: float) -> np.ndarray:
        q = (q - centre) @ basis.T if len(q) else np.zeros((0, 2))
        return q[np.hypot(q[:, 0], q[:, 1]) <= r]

    near, ground = around(others, radius + reach + half), around(floor, radius + margin + half)
    w = width_axis @ basis.T
    turns = np.linspace(0, np.pi, JAW_TURNS, endpoint=False)
    dirs = np.vstack([w / np.linalg.norm(w), np.stack([np.cos(turns), np.sin(turns)], axis=1)])  # (D, 2)
    sides = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    # every direction at once: (points, D) coordinates along and beside each closing line
    along = np.where(np.abs(rel @ sides.T) <= half, rel @ dirs.T, np.nan)
    counts = np.isfinite(along).sum(axis=0)
    ok = counts >= 3
    if not ok.any():
        return None
    lo, hi = _column_percentiles(along, counts, _ROBUST)
    middle = (lo + hi) / 2
    g = np.where(np.abs(ground @ sides.T) <= half, ground @ dirs.T, np.nan)  # (G, D)
    with np.errstate(invalid="ignore"):
        ends = (((g > hi) & (g <= hi + margin)).any(axis=0) & ((g < lo) & (g >= lo - margin)).any(axis=0))
        o = np.where(np.abs(near @ sides.T) <= half, near @ dirs.T, np.nan)  # (O, D)
        blocked = (np.abs(o - middle) <= reach).any(axis=0)
    ok &= ends & ~blocked
    if not ok.any():
        return None
    k = int(np.flatnonzero(ok)[np.argmin((hi - lo)[ok])])  # the first of equal spans, as in order
    return float(hi[k] - lo[k]), dirs[k] @ basis, float(middle[k])


def _column_percentiles(values: np.ndarray, counts: np.ndarray, q: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """NumPy's linear percentiles ``q`` of each column of ``values`` ``(N, D)`` over its ``counts``
    finite entries (NaN elsewhere; NaN for a column without any): ``np.nanpercentile`` gives the
    same, column by column in Python (14 ms for 37 columns of 1,000 points against 0.3 ms)."""
    ordered = np.sort(values, axis=0)  # NaN last
    out = []
    cols = np.arange(values.shape[1])
    for p in q:
        pos = p / 100 * np.maximum(counts - 1, 0)
        i = np.floor(pos).astype(int)
        j = np.minimum(i + 1, np.maximum(counts - 1, 0))
        a, b, t = ordered[i, cols], ordered[j, cols], pos - i
        out.append(np.where(counts > 0, np.where(t >= 0.5, b - (b - a) * (1 - t), a + (b - a) * t), np.nan))
    return out[0], out[1]


def object_geometry(points: np.ndarray, support: np.ndarray, cfg: PlaneConfig, seed: int = 0,
                    jaws: tuple[float, float, float] | None = None, others: np.ndarray | None = None,
                    floor: np.ndarray | None = None) -> ObjectGeometry:
    """Geometry of one object from its world-frame points ``(N, 3)`` and the support plane ``(4,)``
    (normal pointing up). With ``jaws`` = (width, reach, margin) (m), the jaws' closing line and span
    come from :func:`jaw_span` through the plane's goal (``others``: the other objects' points,
    ``floor``: the support's), where it needs less than the footprint's width; else they are the
    footprint's width axis and width."""
    up = support[:3] / np.linalg.norm(support[:3])
    facing, first = planes_facing(points, up, cfg.max_tilt_deg, cfg.attempts, cfg.distance, cfg.iterations, seed,
                                  cfg.engine, min_inliers=int(np.ceil(cfg.min_share * len(points))))
    plane, inl = facing or first or (np.array([*up, -(points @ up).mean()]), np.arange(len(points)))
    patch = points[inl]
    dimensions, axes = footprint_dimensions(points, support)
    top = points[np.argmax(points @ up)]
    patch_top = patch[np.argmax(patch @ up)]
    c = patch.mean(axis=0)
    # goal: the patch centroid, lifted along 'up' to the patch's highest point
    position = c + ((patch_top - c) @ up) * up
    empty = np.zeros((0, 3))
    free = None if jaws is None else jaw_span(points, position, axes[1], up, *jaws,
                                              empty if others is None else others, empty if floor is None else floor)
    if free is None or free[0] >= dimensions[1]:  # the footprint's width unless the jaws need less
        closing, span = axes[1], float(dimensions[1])
        lo, hi = np.percentile(points @ closing, _ROBUST)
        grip = position + ((lo + hi) / 2 - position @ closing) * closing
    else:
        span, closing, middle = free
        grip = position + middle * closing
    return ObjectGeometry(position=position, normal=plane[:3], centroid=points.mean(axis=0), top=top,
                          dimensions=dimensions, axes=axes, plane=plane, plane_points=patch, n_points=len(points),
                          grip_position=grip, closing_axis=closing, grip_width=span)


def footprint_dimensions(points: np.ndarray, support: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Length, width (robust extents along the sides of the minimum-area rectangle in the support
    plane, :func:`rectangle_2d`) and height above the support
    (of the robust top) of world-frame points ``(N, 3)``, and the world directions ``(2, 3)`` of length
    and width. ``support`` = the plane ``(4,)``, normal pointing up."""
    up = support[:3] / np.linalg.norm(support[:3])
    basis = plane_basis(up)
    dirs2, extents = rectangle_2d(points @ basis.T)
    height = float(np.percentile(points @ up + support[3], _ROBUST[1]))
    return np.array([extents[0], extents[1], height]), dirs2 @ basis
