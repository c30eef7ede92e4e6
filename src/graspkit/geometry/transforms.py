"""Rigid transforms as 4x4 homogeneous matrices, metres, right-handed.

Names follow ``T_<to>_<from>``: ``T_robot_camera`` maps camera-frame points into the robot frame,
so ``p_robot = apply_transform(T_robot_camera, p_camera)`` and
``T_robot_object = compose(T_robot_camera, T_camera_object)``. Rotations go through
:mod:`scipy.spatial.transform` rather than hand-written formulas.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from graspkit.geometry._check import as_array, check_finite, check_last_dims, check_shape

_ORTHO_TOL = 1e-6


def make_transform(rotation=None, translation=None) -> np.ndarray:
    """A 4x4 transform from a 3x3 rotation matrix (default identity) and a translation (3,), metres."""
    T = np.eye(4)
    if rotation is not None:
        R = as_array(rotation, "rotation")
        check_shape(R, (3, 3), "rotation")
        T[:3, :3] = R
    if translation is not None:
        t = as_array(translation, "translation")
        check_shape(t, (3,), "translation")
        T[:3, 3] = t
    check_rigid(T)
    return T


def transform_from_euler(seq: str, angles, translation=None, degrees: bool = False) -> np.ndarray:
    """Transform from Euler angles (scipy's ``seq``, e.g. ``"xyz"`` extrinsic) and a translation."""
    R = Rotation.from_euler(seq, angles, degrees=degrees).as_matrix()
    return make_transform(R, translation)


def check_rigid(T, name: str = "transform") -> np.ndarray:
    """Raise unless ``T`` is ``(4, 4)`` with an orthonormal, right-handed rotation and ``[0,0,0,1]`` last row."""
    T = as_array(T, name)
    check_shape(T, (4, 4), name)
    check_finite(T, name)
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=_ORTHO_TOL):
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: the 3x3 block is not a rotation (R R^T != I or det(R) = {np.linalg.det(R):.4f})")
    return T


def invert_transform(T) -> np.ndarray:
    """Inverse of a rigid transform, computed as ``[R^T, -R^T t]`` (exact for rigid motions)."""
    T = check_rigid(T)
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def compose(*transforms) -> np.ndarray:
    """Product ``T_1 @ T_2 @ ... @ T_k``; ``compose(T_a_b, T_b_c)`` gives ``T_a_c``."""
    if not transforms:
        raise ValueError("compose needs at least one transform")
    out = np.eye(4)
    for i, T in enumerate(transforms):
        out = out @ check_rigid(T, f"transform {i}")
    return out


def apply_transform(T, points) -> np.ndarray:
    """Apply ``T`` (4x4) to points of shape ``(..., 3)``; returns the same shape."""
    T = check_rigid(T)
    p = as_array(points, "points")
    check_last_dims(p, (3,), "points")
    return p @ T[:3, :3].T + T[:3, 3]


def rotate_vectors(T, vectors) -> np.ndarray:
    """Rotate direction vectors ``(..., 3)`` by the rotation part of ``T`` (no translation)."""
    T = check_rigid(T)
    v = as_array(vectors, "vectors")
    check_last_dims(v, (3,), "vectors")
    return v @ T[:3, :3].T
