"""Pass-through and voxel filters on world-frame points (paper 001 section 4.1, step b), and the
rigid transform into the world frame. Written column-wise: on the (N, 3) arrays of a 640x480 cloud
that is several times faster than numpy's row reductions."""

from __future__ import annotations

import numpy as np

from graspkit.scene.config import Workspace

DENSE_GRID_CELLS = 4_000_000  #: voxel grids up to this size use a lookup table (32 MB) instead of a sort


def pass_through(points_world: np.ndarray, points_camera: np.ndarray, ws: Workspace) -> np.ndarray:
    """Boolean mask ``(N,)`` of points inside the workspace box and the sensor's range."""
    p = points_world
    c = points_camera
    keep = (p[:, 0] >= ws.x[0]) & (p[:, 0] <= ws.x[1]) & (p[:, 1] >= ws.y[0]) & (p[:, 1] <= ws.y[1])
    keep &= (p[:, 2] >= ws.z[0]) & (p[:, 2] <= ws.z[1])
    keep &= c[:, 0] ** 2 + c[:, 1] ** 2 + c[:, 2] ** 2 <= ws.max_range**2
    return keep


def voxel_downsample(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroids ``(V, 3)`` of the occupied voxels and each point's voxel index ``(N,)``.

    The inverse map lets a label computed on the voxels go back to every original point.
    """
    if len(points) == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    if voxel <= 0:
        raise ValueError(f"voxel size must be > 0, got {voxel}")
    q = [np.floor((points[:, k] - points[:, k].min()) / voxel).astype(np.int64) for k in range(3)]
    dims = [int(c.max()) + 1 for c in q]
    key = (q[0] * dims[1] + q[1]) * dims[2] + q[2]
    cells = dims[0] * dims[1] * dims[2]
    if cells <= min(DENSE_GRID_CELLS, 8 * len(points)):  # a dense lookup table beats sorting
        occupied = np.zeros(dims[0] * dims[1] * dims[2], np.int64)
        occupied[key] = 1
        ids = np.cumsum(occupied) - 1
        inverse = ids[key]
        counts = np.bincount(inverse)
    else:
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    sums = np.stack([np.bincount(inverse, points[:, k], len(counts)) for k in range(3)], axis=1)
    return sums / counts[:, None], inverse


def to_world(T_world_camera: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Camera-frame points ``(N, 3)`` -> world frame, in the points' dtype (float32 halves the memory
    traffic of a 640x480 cloud; same result as ``apply_transform`` to float precision)."""
    R = T_world_camera[:3, :3].T.astype(points.dtype)
    return points @ R + T_world_camera[:3, 3].astype(points.dtype)
