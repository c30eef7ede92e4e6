"""Pinhole cameras: intrinsics, depth images to point clouds, pixels to rays and back.

Camera frame: +x right along image columns, +y down along rows, +z forward along the optical axis
(OpenCV's convention), metres. Depth images hold z-depth in metres; ``0`` or non-finite = no data.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from graspkit.geometry._check import as_array, check_last_dims, check_shape


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of an undistorted pinhole camera (pixels) and its image size.

    >>> cam = PinholeCamera(fx=500, fy=500, cx=320, cy=240, width=640, height=480)
    >>> cam.deproject([320.0], [240.0], [1.0]).tolist()
    [[0.0, 0.0, 1.0]]
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ValueError(f"camera {name} must be finite, got {v}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"camera focal lengths must be > 0, got fx={self.fx}, fy={self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera image size must be positive, got {self.width}x{self.height}")

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @classmethod
    def from_matrix(cls, K, width: int, height: int) -> "PinholeCamera":
        K = as_array(K, "K")
        check_shape(K, (3, 3), "K")
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), int(width), int(height))

    @classmethod
    def from_fov(cls, fov_y_deg: float, width: int, height: int) -> "PinholeCamera":
        """Square pixels, principal point at the image centre, vertical field of view in degrees."""
        f = (height / 2) / np.tan(np.deg2rad(fov_y_deg) / 2)
        return cls(f, f, (width - 1) / 2, (height - 1) / 2, width, height)

    def to_dict(self) -> dict:
        return asdict(self)

    def scaled(self, sx: float, sy: float | None = None) -> "PinholeCamera":
        """The same camera after resizing its images by ``sx`` (and ``sy``)."""
        sy = sx if sy is None else sy
        return PinholeCamera(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                             (self.cy + 0.5) * sy - 0.5, round(self.width * sx), round(self.height * sy))

    def deproject(self, x, y, z) -> np.ndarray:
        """Pixels ``x`` (column), ``y`` (row) at z-depth ``z`` (metres), each ``(N,)`` -> points ``(N, 3)``."""
        x, y, z = (np.atleast_1d(as_array(v, n)) for v, n in ((x, "x"), (y, "y"), (z, "z")))
        x, y, z = np.broadcast_arrays(x, y, z)
        return np.stack([(x - self.cx) / self.fx * z, (y - self.cy) / self.fy * z, z], axis=-1)

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points ``(..., 3)`` -> pixel coordinates ``(x, y)``, each ``(...)``."""
        p = as_array(points, "points")
        check_last_dims(p, (3,), "points")
        z = p[..., 2]
        if np.any(z <= 0):
            raise ValueError("points: cannot project points at or behind the camera (z <= 0)")
        return self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy

    def depth_to_points(self, depth, organised: bool = False) -> np.ndarray:
        """Depth image ``(H, W)`` in metres -> points.

        ``organised=False`` returns the valid points ``(N, 3)`` in row-major pixel order;
        ``organised=True`` returns ``(H, W, 3)`` with NaN where the depth is missing (0 or non-finite).
        """
        d = as_array(depth, "depth")
        check_shape(d, (self.height, self.width), "depth")
        ys, xs = np.mgrid[0:self.height, 0:self.width]
        pts = self.deproject(xs.ravel(), ys.ravel(), d.ravel()).reshape(self.height, self.width, 3)
        valid = np.isfinite(d) & (d > 0)
        if organised:
            pts[~valid] = np.nan
            return pts
        return pts[valid]
