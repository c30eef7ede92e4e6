"""Laser-scanner (spherical) coordinates of container scans.

The scanner sits at the origin; yaw (azimuth) and pitch (elevation) are in degrees, ranges in
millimetres: ``x = r cos(pitch) cos(yaw)``, ``y = r cos(pitch) sin(yaw)``, ``z = r sin(pitch)``.
"""

from __future__ import annotations

import numpy as np

from graspkit.geometry._check import as_array, check_last_dims


def spherical_to_cartesian(r, yaw_deg, pitch_deg) -> np.ndarray:
    """Ranges (mm) at yaw/pitch (degrees), broadcastable -> points ``(..., 3)`` in mm."""
    r, yaw, pitch = np.broadcast_arrays(as_array(r, "r"), np.deg2rad(as_array(yaw_deg, "yaw")),
                                        np.deg2rad(as_array(pitch_deg, "pitch")))
    cp = np.cos(pitch)
    return np.stack([r * cp * np.cos(yaw), r * cp * np.sin(yaw), r * np.sin(pitch)], axis=-1)


def cartesian_to_spherical(points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``(..., 3)`` in mm -> ``(r mm, yaw deg, pitch deg)``, each ``(...)``."""
    p = as_array(points, "points")
    check_last_dims(p, (3,), "points")
    r = np.linalg.norm(p, axis=-1)
    yaw = np.rad2deg(np.arctan2(p[..., 1], p[..., 0]))
    with np.errstate(invalid="ignore", divide="ignore"):
        pitch = np.rad2deg(np.arcsin(np.where(r > 0, p[..., 2] / np.where(r > 0, r, 1), 0.0)))
    return r, yaw, pitch
