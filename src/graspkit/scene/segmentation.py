"""Support-plane removal and clustering into objects (paper 001 section 4.1, steps c-d).

Both run on the voxel centroids of the workspace (uniform density, a few thousand points), and
their labels go back to every original point through the voxel index.
"""

from __future__ import annotations

import logging

import numpy as np

from graspkit._deps import open3d
from graspkit.scene.config import ClusterConfig, SupportConfig

log = logging.getLogger(__name__)


def _o3d_cloud(points: np.ndarray):
    o3d = open3d()
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points, dtype=np.float64)))


RANSAC_SAMPLE = 2000  #: RANSAC hypotheses are scored on at most this many points (seeded sample)
ENGINES = ("numpy", "open3d")


def _ransac_numpy(points: np.ndarray, distance: float, iterations: int,
                  rng: np.random.Generator) -> np.ndarray:
    """Best plane ``(a, b, c, d)`` of ``iterations`` seeded 3-point hypotheses, refitted (least squares)
    to its inliers. All hypotheses are scored at once: ``(N, K)`` distances."""
    pick = rng.integers(0, len(points), (iterations, 3))
    a, b, c = points[pick[:, 0]], points[pick[:, 1]], points[pick[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-12
    if not good.any():
        raise ValueError("degenerate points: every 3-point sample is collinear")
    n = n[good] / norm[good, None]
    d = -(n * a[good]).sum(axis=1)
    p32 = points.astype(np.float32)  # scoring only; the refit below is in float64
    counts = (np.abs(p32 @ n.T.astype(np.float32) + d.astype(np.float32)) <= distance).sum(axis=0)
    best = int(np.argmax(counts))
    plane = np.array([*n[best], d[best]])
    inl = np.abs(points @ plane[:3] + plane[3]) <= distance
    if inl.sum() >= 3:  # refit: the normal is the direction of least spread of the inliers
        q = points[inl]
        centre = q.mean(axis=0)
        normal = np.linalg.svd(q - centre, full_matrices=False)[2][-1]
        plane = np.array([*normal, -normal @ centre])
    return plane


def ransac_plane(points: np.ndarray, distance: float, iterations: int, seed: int = 0,
                 engine: str = "numpy") -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane ``(a, b, c, d)`` (unit normal) and its inlier indices, for ``(N, 3)`` points.

    ``engine="numpy"`` (default) is repeatable from ``seed``; ``"open3d"`` calls Open3D's
    ``segment_plane``, which on this machine does not always return the same plane for the same seed
    (its iterations run in parallel). Large inputs are fitted on a seeded sample of
    :data:`RANSAC_SAMPLE` points; the inliers are then every point within ``distance`` of the plane.
    """
    if len(points) < 3:
        raise ValueError(f"a plane needs at least 3 points, got {len(points)}")
    if engine not in ENGINES:
        raise ValueError(f"RANSAC engine must be one of {ENGINES}, got {engine!r}")
    pts = np.asarray(points, dtype=np.float64)
    rng = np.random.default_rng(seed)
    sample = pts[rng.choice(len(pts), RANSAC_SAMPLE, replace=False)] if len(pts) > RANSAC_SAMPLE else pts
    if engine == "open3d":
        o3d = open3d()
        o3d.utility.random.seed(int(seed))
        model, _ = _o3d_cloud(sample).segment_plane(distance, 3, int(iterations))
        plane = np.asarray(model, dtype=np.float64)
    else:
        plane = _ransac_numpy(sample, distance, int(iterations), rng)
    plane /= np.linalg.norm(plane[:3])
    dist = np.abs(pts[:, 0] * plane[0] + pts[:, 1] * plane[1] + pts[:, 2] * plane[2] + plane[3])
    return plane, np.flatnonzero(dist <= distance)


def planes_facing(points: np.ndarray, up: np.ndarray, max_tilt_deg: float, attempts: int, distance: float,
                  iterations: int, seed: int = 0, engine: str = "numpy", min_inliers: int = 3):
    """RANSAC planes fitted in turn, each on the points the ones before left (up to ``attempts``),
    normals oriented along ``up``: ``(facing, first)``, where ``facing`` is the first plane within
    ``max_tilt_deg`` of ``up`` with at least ``min_inliers`` inliers and ``first`` the first plane
    fitted, each a ``(plane (4,), inlier indices)`` pair or ``None``."""
    remaining = np.arange(len(points))
    first = None
    for attempt in range(attempts):
        if len(remaining) < max(3, min_inliers):
            break
        plane, inl = ransac_plane(points[remaining], distance, iterations, seed + attempt, engine)
        if plane[:3] @ up < 0:
            plane = -plane
        found = (plane, remaining[inl])
        first = first or found
        if plane[:3] @ up >= np.cos(np.deg2rad(max_tilt_deg)) and len(inl) >= min_inliers:
            return found, first
        log.debug("plane %s is tilted from the up direction; retrying without its %d points", plane, len(inl))
        remaining = np.delete(remaining, inl)
    return None, first


def find_support_plane(points: np.ndarray, cfg: SupportConfig, up: np.ndarray | None = None,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The support plane (normal oriented along ``up``, or towards the origin = camera) and its inliers.

    With ``up`` (a known world z), planes tilted more than ``max_tilt_deg`` from it (a bin wall, a
    big box's side) are skipped and RANSAC is retried on the remaining points.
    """
    if up is None:
        if len(points) < 3:
            raise ValueError("no support plane found (no large near-horizontal plane in the workspace)")
        plane, inl = ransac_plane(points, cfg.distance, cfg.iterations, seed, cfg.engine)
        return (-plane if plane[3] < 0 else plane), inl  # oriented towards the camera at the origin
    facing, _ = planes_facing(points, up, cfg.max_tilt_deg, cfg.attempts, cfg.distance, cfg.iterations, seed,
                              cfg.engine)
    if facing is None:
        raise ValueError("no support plane found (no large near-horizontal plane in the workspace)")
    return facing


def euclidean_clusters(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Connected components of the graph "closer than ``tolerance``" (PCL's Euclidean clustering)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64)


def dbscan_clusters(points: np.ndarray, eps: float, min_points: int) -> np.ndarray:
    """Open3D DBSCAN labels (``-1`` = noise)."""
    if len(points) == 0:
        return np.zeros(0, np.int64)
    return np.asarray(_o3d_cloud(points).cluster_dbscan(eps, int(min_points)), dtype=np.int64)


def split_wide_clusters(points: np.ndarray, labels: np.ndarray, support: np.ndarray,
                        cfg: ClusterConfig) -> np.ndarray:
    """``labels`` (:func:`cluster_objects`) with every cluster whose footprint is wider than
    ``cfg.split_wider_than`` cut by :func:`split_touching`: its first piece keeps the cluster's
    label, the others take new ones after the last; unchanged when the option is off (``None``)."""
    from graspkit.scene.grasp_goal import footprint_dimensions

    if cfg.split_wider_than is None or len(labels) == 0 or labels.max() < 0:
        return labels
    out = labels.copy()
    nxt = int(labels.max()) + 1
    for k in range(int(labels.max()) + 1):
        idx = np.flatnonzero(labels == k)
        if len(idx) < 2 * cfg.min_points or footprint_dimensions(points[idx], support)[0][1] <= cfg.split_wider_than:
            continue
        pieces = split_touching(points[idx], support, cfg.voxel, cfg.split_max_slope, cfg.split_min_area,
                                cfg.split_min_step)
        for j in range(1, int(pieces.max()) + 1):
            out[idx[pieces == j]] = nxt
            nxt += 1
    return out


def cluster_objects(points: np.ndarray, cfg: ClusterConfig) -> np.ndarray:
    """Labels ``(N,)``: ``0..K-1`` for clusters of ``min_points..max_points`` points, ordered by size
    (largest first), ``-1`` for the rest.

    The neighbourhood graph is built on ``cfg.link_voxel`` voxels of the points (coarser than the
    working voxels: at 1 cm a 25 mm neighbourhood holds ~20 voxels instead of ~80), and the labels
    go back to every point; cluster sizes are counted in the input points.
    """
    from graspkit.scene.filters import voxel_downsample

    coarse, inverse = (voxel_downsample(points, cfg.link_voxel) if cfg.link_voxel > cfg.voxel
                       else (points, np.arange(len(points))))
    raw = (euclidean_clusters(coarse, cfg.tolerance) if cfg.method == "euclidean"
           else dbscan_clusters(coarse, cfg.tolerance, cfg.dbscan_min_points))[inverse]
    out = np.full(len(points), -1, np.int64)
    if len(raw) == 0:
        return out
    ids, counts = np.unique(raw[raw >= 0], return_counts=True)
    keep = (counts >= cfg.min_points) & (counts <= cfg.max_points)
    for new, k in enumerate(ids[keep][np.argsort(-counts[keep], kind="stable")]):
        out[raw == k] = new
    return out


def split_touching(points: np.ndarray, support: np.ndarray, cell: float, max_slope: float,
                   min_area: float, min_step: float, smooth: int = 3) -> np.ndarray:
    """Labels ``(N,)`` (``0..K-1``) cutting one cluster of touching objects at the steps between
    their top surfaces, as an overhead camera sees them.

    The points (world frame, ``support`` the plane ``(4,)`` with its normal up) become a height map
    of ``cell``-sized cells above the support (each cell's highest point, empty cells inside the
    footprint filled from the nearest seen one, through a ``smooth``-cell median filter, which takes
    out the sensor's speckle and keeps the steps). Where its slope is at most ``max_slope`` (rise
    over run) lie the top surfaces; each connected piece of them of at least ``min_area`` (m^2) is
    a surface's marker, and a watershed on the slope grows the
    markers over the rest of the footprint (scikit-image), so the steep walls between surfaces are
    where they meet. Each surface is the plane fitted to its marker; neighbouring surfaces whose
    planes lie less than ``min_step`` apart where they meet (the median over the cells there) are
    one object's or cannot be told apart: they stay together. A point more than ``min_step`` above
    its surface's plane is on a higher neighbour's side wall and goes to that neighbour. One surface
    or none: a single label (nothing to cut).
    """
    from scipy import ndimage
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from skimage.segmentation import watershed

    from graspkit.scene.grasp_goal import plane_basis

    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    up = support[:3] / np.linalg.norm(support[:3])
    uv = points @ plane_basis(up).T
    h = points @ up + support[3] / np.linalg.norm(support[:3])
    ij = np.floor((uv - uv.min(axis=0)) / cell).astype(np.int64) + 1  # a border of one empty cell
    shape = tuple(ij.max(axis=0) + 2)
    flat = np.ravel_multi_index((ij[:, 0], ij[:, 1]), shape)
    top = np.full(int(np.prod(shape)), -np.inf)
    np.maximum.at(top, flat, h)
    top = top.reshape(shape)
    seen = np.isfinite(top)
    mask = ndimage.binary_fill_holes(ndimage.binary_closing(seen, iterations=1)) | seen
    nearest = ndimage.distance_transform_edt(~seen, return_distances=False, return_indices=True)
    filled = top[tuple(nearest)]
    if smooth > 1:
        filled = ndimage.median_filter(filled, size=smooth)
    filled = np.where(mask, filled, 0.0)
    gy, gx = np.gradient(filled, cell)
    slope = np.hypot(gx, gy)
    flat_top = mask & ndimage.binary_erosion(mask, iterations=1) & (slope <= max_slope)
    markers, count = ndimage.label(flat_top)
    if count < 2:
        return np.zeros(n, np.int64)
    areas = np.bincount(markers.ravel(), minlength=count + 1) * cell * cell
    big = np.flatnonzero(areas >= min_area)
    big = big[big > 0]
    if len(big) < 2:
        return np.zeros(n, np.int64)
    relabel = np.zeros(count + 1, np.int64)
    relabel[big] = np.arange(1, len(big) + 1)
    markers = relabel[markers]
    regions = watershed(slope, markers, mask=mask)
    if (mask & (regions == 0)).any():  # a part of the footprint no marker reached: its nearest region's
        nearest = ndimage.distance_transform_edt(regions == 0, return_distances=False, return_indices=True)
        regions = np.where(mask, regions[tuple(nearest)], 0)
    k = len(big)
    # each surface as the plane through its marker's seen cells (least squares, h = a i + b j + c)
    planes = np.zeros((k, 3))
    heights = np.where(seen, top, filled)  # seen cells as seen; the filled ones only if a marker has no more
    for m in range(1, k + 1):
        ci, cj = np.nonzero((markers == m) & seen)
        if len(ci) < 3:
            ci, cj = np.nonzero(markers == m)
        design = np.column_stack([ci, cj, np.ones(len(ci))])
        planes[m - 1] = np.linalg.lstsq(design, heights[ci, cj], rcond=None)[0]
    # neighbouring surfaces, and how far apart their planes are along the cells where they meet
    gaps: dict = {}
    for a_, b_, ia, ja in ((regions[:-1, :], regions[1:, :], *np.mgrid[0:shape[0] - 1, 0:shape[1]]),
                           (regions[:, :-1], regions[:, 1:], *np.mgrid[0:shape[0], 0:shape[1] - 1])):
        touch = (a_ > 0) & (b_ > 0) & (a_ != b_)
        for ra, rb, i_, j_ in zip(a_[touch] - 1, b_[touch] - 1, ia[touch], ja[touch]):
            key = (min(ra, rb), max(ra, rb))
            gaps.setdefault(key, []).append(abs((planes[ra] - planes[rb]) @ (i_, j_, 1.0)))
    same = [key for key, g in gaps.items() if np.median(g) < min_step]
    if same:
        i, j = np.array(same).T
        _, group = connected_components(coo_matrix((np.ones(len(i)), (i, j)), shape=(k, k)), directed=False)
    else:
        group = np.arange(k)
    point_region = regions.ravel()[flat] - 1  # 0..k-1
    # the watershed meets halfway up the wall between two surfaces: a point standing clearly above
    # its surface's plane is on a higher neighbour's side wall, and goes to the neighbour whose plane
    # is nearest its height there among those not below it
    at = np.column_stack([ij, np.ones(n)])
    surface = np.einsum("nk,nk->n", at, planes[point_region])
    off = np.flatnonzero(h > surface + min_step)
    if len(off):
        near = {r: set() for r in range(k)}
        for ra, rb in gaps:
            near[ra].add(rb)
            near[rb].add(ra)
        for p in off:
            heights = {r: float(at[p] @ planes[r]) for r in near[point_region[p]]}
            options = [r for r, z in heights.items() if z >= h[p] - min_step]
            if options:
                point_region[p] = min(options, key=lambda r: abs(heights[r] - h[p]))
    _, group = np.unique(group, return_inverse=True)
    return group[point_region].astype(np.int64)
