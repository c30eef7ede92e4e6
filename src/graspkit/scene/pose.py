"""The camera pose ``T_world_camera``: read from JSON, or estimated from the support plane.

Paper 001 expresses every grasp goal in the world frame through the camera's known mounting. When
no pose is given (a Kinect cloud off the shelf), the world frame is built from the dominant plane
facing the camera, which is the floor or table the camera looks down at: ``z`` = the plane's normal
(up, towards the camera), origin = the camera's foot on the plane, ``x`` = the camera's viewing
direction projected on the plane, ``y = z x x``. Heights above the support are then plain ``z``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graspkit.geometry.transforms import check_rigid
from graspkit.io.errors import DataFormatError
from graspkit.io.jsonfile import read_json_file


def load_pose(path: str | Path) -> np.ndarray:
    """Read ``{"T_world_camera": 4x4}`` (as ``graspkit scene simulate`` writes it in scene.json)."""
    path = Path(path)
    data = read_json_file(path, "camera pose file")
    if not isinstance(data, dict) or "T_world_camera" not in data:
        raise DataFormatError("expected an object with a 4x4 'T_world_camera'", path=path, field="T_world_camera")
    try:
        T = np.asarray(data["T_world_camera"], dtype=np.float64)
        return check_rigid(T, "T_world_camera")
    except (ValueError, TypeError) as exc:
        raise DataFormatError(str(exc), path=path, field="T_world_camera") from None


def pose_from_support_plane(plane: np.ndarray) -> np.ndarray:
    """``T_world_camera`` from a camera-frame plane ``(a, b, c, d)`` (``n . p + d = 0``)."""
    n = np.asarray(plane[:3], dtype=np.float64)
    d = float(plane[3])
    scale = np.linalg.norm(n)
    if scale < 1e-9:
        raise ValueError(f"plane normal is zero: {plane}")
    n, d = n / scale, d / scale
    if d < 0:  # make the normal point towards the camera (the camera, at the origin, is above the plane)
        n, d = -n, -d
    foot = -d * n  # the camera's foot on the plane
    view = np.array([0.0, 0.0, 1.0]) - np.array([0.0, 1.0, 0.0])  # optical axis + image up (stable when looking down)
    x = view - (view @ n) * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    R = np.stack([x, y, n])  # rows: world axes in camera coordinates
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R @ foot
    return check_rigid(T, "T_world_camera")
