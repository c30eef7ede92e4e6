"""Which clusters are objects on the support: the support's extent, and each cluster's place on it.

A cloud shows more than the workspace it was taken for: clutter beyond a table's edge, a bench or
a windowsill at the table's height behind it, a shelf or a lamp over it. The workspace box keeps
what lies within its limits, and a cloud taken without a mounted camera's known limits (the
default box reaches 2.5 m ahead) keeps them all; clustering then makes each fragment an object.
Here the support itself says where its objects are.

**The support's extent.** The support-plane inliers, in plane coordinates (2-D), fill the cells
of a grid of side ``on_support.link / 2``; its pieces are the groups of cells that touch (at a
side or a corner), so that a gap wider than the link always cuts two pieces apart and one
narrower than half of it never does. The largest piece is the support: a coplanar surface
elsewhere (a bench 1.5 m away, the strip where a wall crosses the plane's height) is a piece of
its own, whereas Kinect holes and shadow bands do not cut the support. Largest in cloud points,
i.e. in the share of the picture it fills, not in area: the camera is pointed at its workspace,
and a simulated bench as large as the table, 0.4 m behind it, covers about as many cells as the
table with its objects and their shadows, but gives under a seventh of its points. The extent is
the convex hull of that piece's cells (at most a cell beyond its points): the support under the
objects and in their shadows is not seen, and the hull fills it in. An object lying across the
whole support cuts it in two; what lies on the other side is then reported as outside.

**An object to pick** is a cluster that

(a) lies on the support's extent: at least ``on_support.min_inside`` of its footprint (its voxels
    projected on the plane) inside the hull;
(b) rests on the support: its lowest point within ``on_support.rest_height`` of the plane, or,
    when it is higher, the support is seen beneath at most ``on_support.max_seen_beneath`` of its
    footprint. A camera from above sees only the top of a tall box near the point straight below
    it (a simulated 15 cm carton showed no point lower than 14 cm), and the box hides the support
    under it; a shelf, a lamp or a hand over the table shows the table beneath it to a camera that
    is not straight above it. What is beneath an object seen straight from above cannot be told
    from the cloud, so such an object counts as standing;
(c) when ``on_support.max_distance`` is set, has its centre no farther from the camera.

The others are not planned but reported, each with its reason and the numbers behind it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from graspkit.scene.config import OnSupportConfig
from graspkit.scene.grasp_goal import plane_basis


@dataclass
class SupportExtent:
    """The support's extent in plane coordinates ``uv = p @ basis.T`` (metres)."""

    plane: np.ndarray  # (4,) the support plane, normal up
    basis: np.ndarray  # (2, 3) plane coordinates
    hull: np.ndarray  # (H, 2) convex hull of the cells of the support's largest piece, counter-clockwise
    seen: np.ndarray  # (I, J) bool: the cells where the plane's inliers (of every piece) are seen
    origin: np.ndarray  # (2,) uv of the corner of cell (0, 0)
    cell: float  # side of the cells
    pieces: int  # pieces of the plane's inliers; the largest is the support

    def to_world(self, uv: np.ndarray) -> np.ndarray:
        """Plane coordinates ``(N, 2)`` -> world points ``(N, 3)`` on the plane."""
        return uv @ self.basis - self.plane[3] * self.plane[:3]

    @cached_property
    def polygon(self):
        """The hull as a shapely geometry (a polygon; a line or a point when the support is degenerate)."""
        return hull_polygon(self.hull)


def support_extent(inliers: np.ndarray, weights: np.ndarray, plane: np.ndarray, link: float) -> SupportExtent:
    """The extent of the support whose plane ``(4,)`` (normal up) has the world-frame inlier voxels
    ``inliers`` ``(N, 3)`` (at least one), each standing for ``weights`` ``(N,)`` cloud points."""
    from scipy import ndimage

    basis = plane_basis(plane[:3])
    uv = inliers @ basis.T
    cell = link / 2
    origin = uv.min(axis=0)
    ij = np.floor((uv - origin) / cell).astype(np.int64)
    seen = np.zeros(ij.max(axis=0) + 1, bool)  # the workspace box bounds it
    seen[ij[:, 0], ij[:, 1]] = True
    grid, n = ndimage.label(seen, structure=np.ones((3, 3)))
    largest = np.argmax(np.bincount(grid[ij[:, 0], ij[:, 1]], weights))
    # the hull of the piece's cells is that of the first and the last cell of each of its rows
    piece = grid == largest
    rows = np.flatnonzero(piece.any(axis=1))
    first = np.argmax(piece[rows], axis=1)
    last = piece.shape[1] - np.argmax(piece[rows, ::-1], axis=1)
    corners = np.concatenate([np.stack([rows + di, j], axis=1) for di in (0, 1) for j in (first, last)])
    return SupportExtent(plane, basis, hull_vertices(origin + corners * cell), seen, origin, cell, int(n))


def hull_vertices(uv: np.ndarray) -> np.ndarray:
    """Vertices ``(H, 2)`` of the convex hull of ``(N, 2)`` points, counter-clockwise; the points
    themselves when they span no area (fewer than 3, or all on a line)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return uv[ConvexHull(uv).vertices]
    except (QhullError, ValueError):
        return uv


def hull_polygon(vertices: np.ndarray):
    """A shapely geometry of hull vertices ``(H, 2)``: a polygon, or a line or a point without area.
    (Qhull first: shapely makes one geometry per point, 60 ms for a large cluster's voxels.)"""
    import shapely

    return shapely.convex_hull(shapely.multipoints(vertices))


@dataclass(frozen=True)
class Placement:
    """Where one cluster lies with respect to the support (metres; shares in [0, 1])."""

    inside: float  # share of its footprint inside the support's hull
    distance_from_support: float  # of its footprint's centre from the hull (0 inside it)
    lowest: float  # height of its lowest point above the support
    seen_beneath: float | None  # share of its footprint (less a cell-wide rim) under which the support is
    # seen; None: not looked at, its lowest point being within rest_height
    distance_from_camera: float  # of its centroid
    reasons: tuple[str, ...]  # why it is no object to pick; empty: it is one

    @property
    def on_support(self) -> bool:
        return not self.reasons

    def to_dict(self) -> dict:
        return {"inside": round(self.inside, 3), "distance_from_support": round(self.distance_from_support, 4),
                "lowest": round(self.lowest, 4),
                "seen_beneath": None if self.seen_beneath is None else round(self.seen_beneath, 3),
                "distance_from_camera": round(self.distance_from_camera, 4)}


def seen_beneath(footprint: np.ndarray, extent: SupportExtent):
    """Share of the footprint ``(N, 2)`` (a cluster's voxels in plane coordinates) whose cells show the
    support. A cell-wide rim is left out: the support beside an object is seen up to its edge."""
    import shapely

    inner = hull_polygon(hull_vertices(footprint)).buffer(-extent.cell)
    if inner.is_empty:
        return 0.0
    lo, hi = np.floor((np.reshape(inner.bounds, (2, 2)) - extent.origin) / extent.cell).astype(np.int64)
    ii, jj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    ij = np.stack([ii.ravel(), jj.ravel()], axis=1)
    centres = extent.origin + (ij + 0.5) * extent.cell
    ij = ij[shapely.contains_xy(inner, centres[:, 0], centres[:, 1])]
    if not len(ij):
        return 0.0
    on_grid = ((ij >= 0) & (ij < extent.seen.shape)).all(axis=1)  # off the grid: no support seen
    return float(extent.seen[ij[on_grid, 0], ij[on_grid, 1]].sum() / len(ij))


def place(points: np.ndarray, extent: SupportExtent, camera: np.ndarray, cfg: OnSupportConfig) -> Placement:
    """Where the cluster of world-frame voxels ``points`` ``(N, 3)`` lies, seen from ``camera`` ``(3,)``
    (world frame), and whether it is an object to pick (see the module)."""
    import shapely

    plane = extent.plane
    uv = points @ extent.basis.T
    hull = extent.polygon
    inside = float(shapely.intersects_xy(hull, uv[:, 0], uv[:, 1]).mean())
    centre = uv.mean(axis=0)
    distance = float(shapely.distance(hull, shapely.points(centre)))
    lowest = float((points @ plane[:3] + plane[3]).min())
    beneath = seen_beneath(uv, extent) if lowest > cfg.rest_height else None
    range_ = float(np.linalg.norm(points.mean(axis=0) - camera))
    reasons = []
    if inside < cfg.min_inside:
        reasons.append(f"beyond the support's edge: {100 * inside:.0f} % of its footprint on the support "
                       f"(needs {100 * cfg.min_inside:.0f} %), its centre {distance:.2f} m from the support's hull")
    if beneath is not None and beneath > cfg.max_seen_beneath:
        reasons.append(f"not resting on the support: lowest point {lowest:.2f} m above it (more than "
                       f"{cfg.rest_height:.2f} m), and the support is seen beneath {100 * beneath:.0f} % of it")
    if cfg.max_distance is not None and range_ > cfg.max_distance:
        reasons.append(f"too far: its centre {range_:.2f} m from the camera (at most {cfg.max_distance:.2f} m)")
    return Placement(inside, distance, lowest, beneath, range_, tuple(reasons))
