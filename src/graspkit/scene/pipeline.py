"""Scene perception and pick planning, end to end (paper 001 sections 4.1-4.2).

camera-frame cloud -> world frame (given or estimated pose) -> workspace pass-through -> voxels ->
support plane removed -> clusters -> those on the support's extent (the others reported as outside,
with the reason) -> per object: RANSAC plane, goal, PCA dimensions, tool -> an ordered pick plan.
Each step is timed.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from graspkit.geometry.transforms import check_rigid
from graspkit.io.pointcloud import PointCloud
from graspkit.scene.config import SceneConfig
from graspkit.scene.filters import pass_through, to_world, voxel_downsample
from graspkit.scene.grasp_goal import ObjectGeometry, footprint_dimensions, object_geometry
from graspkit.scene.pose import pose_from_support_plane
from graspkit.scene.segmentation import cluster_objects, find_support_plane, split_wide_clusters
from graspkit.scene.support import Placement, SupportExtent, place, support_extent
from graspkit.scene.tools import ToolChoice, choose_tool

log = logging.getLogger(__name__)

NOT_OBJECT = -1  #: point label of everything that is no object (filtered out, support, noise)
FIRST_OUTSIDE = -2  #: point label of the first cluster outside the support; the j-th has FIRST_OUTSIDE - j
POSE_STRIDE = 8  #: every 8th point is used to estimate the support plane when no pose is given


@dataclass
class OutsideCluster:
    """A cluster that is no object to pick (off the support's extent, hanging over it, too far), kept
    so that a plan says what it left out and why."""

    label: int  # its points' label in Segmentation.labels: FIRST_OUTSIDE - its index
    voxels: np.ndarray  # (V, 3) world frame
    dimensions: np.ndarray  # (3,) length, width, height above the support, as an object's
    placement: Placement

    def to_dict(self, n_points: int) -> dict[str, Any]:
        """JSON-ready record; ``n_points`` = the cloud points labelled with this cluster."""
        return {"label": self.label, "reason": "; ".join(self.placement.reasons),
                "position": _r(self.voxels.mean(axis=0)), "dimensions": _r(self.dimensions),
                "n_points": n_points, "n_voxels": len(self.voxels), **self.placement.to_dict()}


@dataclass
class Segmentation:
    """Per-point labels of the input cloud (flattened grid order) and what produced them."""

    labels: np.ndarray  # (len(cloud),) object index, NOT_OBJECT, or an outside cluster's label (<= FIRST_OUTSIDE)
    T_world_camera: np.ndarray
    pose_source: str  # "given" or "estimated"
    support_plane: np.ndarray  # (4,) world frame, normal up
    objects: list[np.ndarray]  # per object on the support: its voxel centroids (V_k, 3), world frame
    n_points: int  # finite input points
    n_workspace: int  # of those, inside the workspace
    n_voxels: int
    timings_ms: dict[str, float] = field(default_factory=dict)
    outside: list[OutsideCluster] = field(default_factory=list)  # the clusters that are no objects to pick
    extent: SupportExtent | None = None  # None: no points in the workspace
    support_voxels: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (S, 3) the support's inliers

    def extent_record(self) -> dict[str, Any]:
        """The support's hull (world frame) and the outside clusters, for JSON; ``outside`` as
        :meth:`OutsideCluster.to_dict`, counting each one's cloud points."""
        hull = self.extent.to_world(self.extent.hull) if self.extent is not None else np.zeros((0, 3))
        return {"support_hull": _r(hull), "outside": [o.to_dict(int((self.labels == o.label).sum()))
                                                       for o in self.outside]}


@dataclass
class PlannedObject:
    rank: int
    cluster: int  # index into Segmentation.objects / labels
    geometry: ObjectGeometry
    choice: ToolChoice

    def to_dict(self, n_points: int | None = None) -> dict[str, Any]:
        """JSON-ready record; ``n_points`` = the cloud points labelled with this object."""
        g, c = self.geometry, self.choice
        d = {"rank": self.rank, "cluster": self.cluster, "tool": c.tool, "reason": c.reason,
             "position": _r(c.position), "normal": _r(g.normal), "dimensions": _r(g.dimensions),
             "centroid": _r(g.centroid), "top": _r(g.top), "length_axis": _r(g.axes[0]),
             "n_points": n_points, "n_voxels": int(g.n_points),
             "cup_coverage": round(c.cup_coverage, 3), "tilt_deg": round(c.tilt_deg, 1), "alternative": c.alternative}
        if c.tool == "gripper":
            d["closing_axis"] = _r(g.closing_axis)  # across the width, or the jaws' least span
            d["grip_width"] = round(float(g.grip_width), 4)
        return d


@dataclass
class PickPlan:
    objects: list[PlannedObject]
    segmentation: Segmentation
    timings_ms: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        s = self.segmentation
        return {"frame": "world", "pose": s.pose_source, "T_world_camera": _r(s.T_world_camera),
                "support_plane": _r(s.support_plane), "n_points": s.n_points, "n_workspace": s.n_workspace,
                "objects": [o.to_dict(int((s.labels == o.cluster).sum())) for o in self.objects],
                **s.extent_record(), "timings_ms": {k: round(v, 2) for k, v in self.timings_ms.items()}}


def _r(a: np.ndarray, nd: int = 4) -> list:
    return np.round(np.asarray(a, dtype=np.float64), nd).tolist()


class _Timer:
    def __init__(self) -> None:
        self.ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        t = time.perf_counter()
        self.ms[name] = self.ms.get(name, 0.0) + 1000 * (t - self._t)
        self._t = t


def estimate_pose(points_camera: np.ndarray, cfg: SceneConfig, seed: int = 0) -> np.ndarray:
    """``T_world_camera`` from the dominant plane facing the camera (see :mod:`graspkit.scene.pose`)."""
    c = points_camera[::POSE_STRIDE]  # a plane needs far fewer points than a 640x480 cloud holds
    near = c[c[:, 0] ** 2 + c[:, 1] ** 2 + c[:, 2] ** 2 <= cfg.workspace.max_range**2]
    vox, _ = voxel_downsample(near, 2 * cfg.cluster.voxel)
    plane, _ = find_support_plane(vox, cfg.support, up=None, seed=seed)
    return pose_from_support_plane(plane)


def segment_cloud(cloud: PointCloud, cfg: SceneConfig | None = None, T_world_camera: np.ndarray | None = None,
                  seed: int = 0) -> Segmentation:
    """Objects of ``cloud`` (camera frame) as per-point labels plus their world-frame voxels."""
    cfg = cfg or SceneConfig()
    timer = _Timer()
    pts_cam, idx = cloud.flat()
    pts_cam = pts_cam.astype(np.float32)  # millimetre work needs no float64; halves the memory traffic
    if len(pts_cam) < 3:
        raise ValueError(f"{cloud.source or 'cloud'}: only {len(pts_cam)} finite points")
    timer.lap("read_valid")
    source = "given"
    if T_world_camera is None:
        T_world_camera, source = estimate_pose(pts_cam, cfg, seed), "estimated"
        timer.lap("estimate_pose")
    check_rigid(T_world_camera, "T_world_camera")
    pts = to_world(T_world_camera, pts_cam)
    keep = pass_through(pts, pts_cam, cfg.workspace)
    ws_idx, ws_pts = idx[keep], pts[keep]
    timer.lap("pass_through")
    labels = np.full(len(cloud), NOT_OBJECT, np.int64)
    if len(ws_pts) < 3:
        log.warning("no points inside the workspace %s", cfg.workspace)
        return Segmentation(labels, T_world_camera, source, np.array([0, 0, 1.0, 0]), [], len(pts_cam), 0, 0, timer.ms)
    vox, inverse = voxel_downsample(ws_pts, cfg.cluster.voxel)
    timer.lap("voxel")
    support, inliers = find_support_plane(vox, cfg.support, up=np.array([0.0, 0.0, 1.0]), seed=seed)
    height = vox @ support[:3] + support[3]
    above = np.flatnonzero(height > cfg.support.distance)
    timer.lap("support_plane")
    vlab = np.full(len(vox), NOT_OBJECT, np.int64)
    vlab[above] = split_wide_clusters(vox[above], cluster_objects(vox[above], cfg.cluster), support, cfg.cluster)
    timer.lap("cluster")
    extent = support_extent(vox[inliers], np.bincount(inverse, minlength=len(vox))[inliers], support,
                            cfg.on_support.link)
    clusters = [vox[vlab == k] for k in range(int(vlab.max()) + 1)]
    placements = [place(c, extent, T_world_camera[:3, 3], cfg.on_support) for c in clusters]
    on = [k for k, p in enumerate(placements) if p.on_support]
    off = [k for k, p in enumerate(placements) if not p.on_support]
    relabel = np.full(len(clusters) + 1, NOT_OBJECT, np.int64)  # [-1] = NOT_OBJECT stays
    relabel[on] = np.arange(len(on))
    relabel[off] = FIRST_OUTSIDE - np.arange(len(off))
    vlab = relabel[vlab]
    outside = [OutsideCluster(int(relabel[k]), clusters[k], footprint_dimensions(clusters[k], support)[0],
                              placements[k]) for k in off]
    timer.lap("on_support")
    point_height = ws_pts @ support[:3] + support[3]
    plab = vlab[inverse]
    plab[point_height <= cfg.support.distance / 2] = NOT_OBJECT
    labels[ws_idx] = plab
    objects = [clusters[k] for k in on]
    timer.lap("labels")
    return Segmentation(labels, T_world_camera, source, support, objects, len(pts_cam), len(ws_pts), len(vox),
                        timer.ms, outside, extent, vox[inliers])


def plan_picks(cloud: PointCloud, cfg: SceneConfig | None = None, T_world_camera: np.ndarray | None = None,
               seed: int = 0) -> PickPlan:
    """Segment ``cloud`` and plan one pick per object, highest object first (the top of a pile
    first, so a pick disturbs the fewest others)."""
    cfg = cfg or SceneConfig()
    seg = segment_cloud(cloud, cfg, T_world_camera, seed)
    timer = _Timer()
    up = seg.support_plane[:3]
    planned = []
    tc = cfg.tool
    # the open jaws sweep half the opening plus a clearance on either side of their middle; the
    # support must be seen within the clearance beyond the object's ends
    jaws = (None if tc.jaw_width is None else
            (tc.jaw_width, tc.gripper_opening / 2 + tc.gripper_clearance, tc.gripper_clearance))
    if jaws:  # every object's and outside cluster's voxels, each labelled with its cluster
        every = [*seg.objects, *(o.voxels for o in seg.outside)]
        every_pts = np.vstack(every) if every else np.zeros((0, 3))
        owner = np.repeat(np.arange(len(every)), [len(v) for v in every])
    for k, vox in enumerate(seg.objects):
        others = every_pts[owner != k] if jaws else None
        geom = object_geometry(vox, seg.support_plane, cfg.plane, seed, jaws, others, seg.support_voxels)
        planned.append((geom, choose_tool(geom, up, cfg.tool, cfg.cluster.voxel), k))
    planned.sort(key=lambda t: -float(t[0].top @ up))
    objects = [PlannedObject(rank, k, g, c) for rank, (g, c, k) in enumerate(planned)]
    timer.lap("objects")
    timings = {**seg.timings_ms, **timer.ms}
    timings["total"] = sum(timings.values())
    return PickPlan(objects, seg, timings)
