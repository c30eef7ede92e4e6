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


def object_geometry(points: np.ndarray, support: np.ndarray, cfg: PlaneConfig, seed: int = 0) -> ObjectGeometry:
    """Geometry of one object from its world-frame points ``(N, 3)`` and the support plane ``(4,)``
    (normal pointing up)."""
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
    across = points @ axes[1]
    lo, hi = np.percentile(across, _ROBUST)
    grip = position + ((lo + hi) / 2 - position @ axes[1]) * axes[1]
    return ObjectGeometry(position=position, normal=plane[:3], centroid=points.mean(axis=0), top=top,
                          dimensions=dimensions, axes=axes, plane=plane, plane_points=patch, n_points=len(points),
                          grip_position=grip)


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
