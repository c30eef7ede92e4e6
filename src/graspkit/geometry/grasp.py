"""Antipodal image grasps and their rectangles.

Conventions (written down here once, used everywhere in graspkit):

- image coordinates: ``x`` = column, ``y`` = row, in pixels, origin at the top-left corner;
- a grasp is ``(x, y, angle, opening, jaw, quality)``: the centre, the angle of the closing
  direction in radians in ``(-pi/2, pi/2]`` measured from +x towards -y (counter-clockwise as seen
  on screen), ``opening`` = distance between the jaws, ``jaw`` = size of one jaw, both in pixels;
- a grasp rectangle is 4 corners ``p0..p3`` (shape ``(4, 2)``, ``(x, y)`` each); the first edge
  ``p0 -> p1`` spans the opening, ``p1 -> p2`` spans the jaw (Cornell's convention).

Cornell files store rectangles as 4 ``x y`` lines; Jacquard stores ``x;y;theta;w;h`` with ``theta``
in degrees measured with image y pointing down, so its sign flips relative to ``angle``; ``w`` is
the opening and ``h`` the jaw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from graspkit.geometry._check import as_array, check_finite, check_last_dims, check_shape

#: the standard rectangle metric (Jiang et al.; GR-ConvNet): IoU above this and ...
IOU_THRESHOLD = 0.25
#: ... an angle difference below this (radians) modulo pi.
ANGLE_THRESHOLD = np.deg2rad(30.0)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap grasp angles (radians) into ``(-pi/2, pi/2]``: a parallel gripper is symmetric."""
    a = np.asarray(angle, dtype=np.float64)
    wrapped = np.pi / 2 - np.mod(np.pi / 2 - a, np.pi)
    return wrapped


def angle_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Absolute difference of grasp angles modulo pi, in ``[0, pi/2]`` (broadcasts)."""
    d = np.mod(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), np.pi)
    return np.minimum(d, np.pi - d)


@dataclass(frozen=True)
class Grasps:
    """``N`` antipodal image grasps; every field has shape ``(N,)``.

    >>> g = Grasps.from_arrays(x=[100.0], y=[50.0], angle=[0.0], opening=[40.0], jaw=[20.0])
    >>> g.corners()[0].tolist()
    [[80.0, 40.0], [120.0, 40.0], [120.0, 60.0], [80.0, 60.0]]
    """

    x: np.ndarray
    y: np.ndarray
    angle: np.ndarray
    opening: np.ndarray
    jaw: np.ndarray
    quality: np.ndarray

    @classmethod
    def from_arrays(cls, x, y, angle, opening, jaw, quality=None) -> "Grasps":
        fields = {n: as_array(v, n) for n, v in
                  dict(x=x, y=y, angle=angle, opening=opening, jaw=jaw).items()}
        fields = {n: np.atleast_1d(v) for n, v in fields.items()}
        n = fields["x"].shape[0]
        fields["quality"] = (np.ones(n) if quality is None
                             else np.atleast_1d(as_array(quality, "quality")))
        for name, v in fields.items():
            check_shape(v, (n,), name)
            check_finite(v, name)
        if np.any(fields["opening"] <= 0) or np.any(fields["jaw"] <= 0):
            raise ValueError("opening and jaw must be > 0 pixels "
                             f"(got opening {fields['opening'].min():g}, jaw {fields['jaw'].min():g})")
        fields["angle"] = wrap_angle(fields["angle"])
        return cls(**fields)

    @classmethod
    def empty(cls) -> "Grasps":
        z = np.zeros(0)
        return cls(z, z, z, z, z, z)

    @classmethod
    def from_corners(cls, corners, quality=None) -> "Grasps":
        """Grasps from rectangles, shape ``(N, 4, 2)``; the edge ``p0 -> p1`` spans the opening."""
        c = as_array(corners, "corners")
        if c.ndim == 2:
            c = c[None]
        check_last_dims(c, (4, 2), "corners")
        check_shape(c, (None, 4, 2), "corners")
        check_finite(c, "corners")
        centre = c.mean(axis=1)
        e_open = c[:, 1] - c[:, 0]
        e_jaw = c[:, 2] - c[:, 1]
        opening = np.linalg.norm(e_open, axis=1)
        jaw = np.linalg.norm(e_jaw, axis=1)
        if np.any(opening <= 1e-9) or np.any(jaw <= 1e-9):
            i = int(np.argmin(np.minimum(opening, jaw)))
            raise ValueError(f"corners: rectangle {i} has zero size (opening {opening[i]:g}, jaw {jaw[i]:g})")
        return cls.from_arrays(centre[:, 0], centre[:, 1], np.arctan2(-e_open[:, 1], e_open[:, 0]),
                               opening, jaw, quality)

    @classmethod
    def from_jacquard(cls, rows) -> "Grasps":
        """From Jacquard rows ``(N, 5)`` of ``x, y, theta_deg, w, h`` (``w`` opening, ``h`` jaw)."""
        r = as_array(rows, "jacquard rows")
        if r.ndim == 1:
            r = r[None]
        check_shape(r, (None, 5), "jacquard rows")
        return cls.from_arrays(r[:, 0], r[:, 1], -np.deg2rad(r[:, 2]), r[:, 3], r[:, 4])

    def to_jacquard(self) -> np.ndarray:
        """Rows ``(N, 5)`` of ``x, y, theta_deg, w, h`` as Jacquard writes them."""
        theta = -np.rad2deg(self.angle)
        theta = np.where(theta == -90.0, 90.0, theta)  # keep one representative of +-90
        return np.stack([self.x, self.y, theta, self.opening, self.jaw], axis=1)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def __getitem__(self, index) -> "Grasps":
        idx = np.atleast_1d(np.arange(len(self))[index])
        return Grasps(*(getattr(self, f)[idx] for f in
                        ("x", "y", "angle", "opening", "jaw", "quality")))

    def corners(self) -> np.ndarray:
        """Rectangle corners, shape ``(N, 4, 2)``; ``p0 -> p1`` spans the opening."""
        d = np.stack([np.cos(self.angle), -np.sin(self.angle)], axis=1)  # closing direction
        n = np.stack([np.sin(self.angle), np.cos(self.angle)], axis=1)  # along the jaws
        c = np.stack([self.x, self.y], axis=1)
        ho = (self.opening / 2)[:, None] * d
        hj = (self.jaw / 2)[:, None] * n
        return np.stack([c - ho - hj, c + ho - hj, c + ho + hj, c - ho + hj], axis=1)

    def jaw_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The two jaw centres, each ``(N, 2)``: where the fingers touch the object."""
        d = np.stack([np.cos(self.angle), -np.sin(self.angle)], axis=1)
        c = np.stack([self.x, self.y], axis=1)
        h = (self.opening / 2)[:, None] * d
        return c - h, c + h

    def sorted_by_quality(self) -> "Grasps":
        return self[np.argsort(-self.quality, kind="stable")]


def rectangle_iou(a, b) -> np.ndarray:
    """Exact IoU of every rectangle in ``a`` (``(N, 4, 2)``) with every one in ``b`` (``(M, 4, 2)``).

    Returns ``(N, M)``. Computed with shapely polygons, so any convex quadrilateral works.
    """
    pa, pb = (_polygons(v, name) for v, name in ((a, "a"), (b, "b")))
    if pa.size == 0 or pb.size == 0:
        return np.zeros((pa.size, pb.size))
    inter = shapely.area(shapely.intersection(pa[:, None], pb[None, :]))
    union = shapely.area(pa)[:, None] + shapely.area(pb)[None, :] - inter
    return inter / union


def _polygons(corners, name: str) -> np.ndarray:
    c = as_array(corners, name)
    if c.ndim == 2:
        c = c[None]
    check_shape(c, (None, 4, 2), name)
    check_finite(c, name)
    polys = shapely.polygons(c)
    areas = shapely.area(polys)
    if np.any(areas <= 0):
        raise ValueError(f"{name}: rectangle {int(np.argmin(areas))} has zero area")
    return polys


def grasp_matches(pred: Grasps, truth: Grasps, iou_threshold: float = IOU_THRESHOLD,
                  angle_threshold: float = ANGLE_THRESHOLD) -> np.ndarray:
    """For each predicted grasp, whether it is correct by the rectangle metric, shape ``(N,)``.

    Correct = some ground-truth rectangle has IoU > ``iou_threshold`` and an angle difference
    (modulo pi) < ``angle_threshold``.
    """
    if len(pred) == 0:
        return np.zeros(0, dtype=bool)
    if len(truth) == 0:
        return np.zeros(len(pred), dtype=bool)
    iou = rectangle_iou(pred.corners(), truth.corners())
    close = angle_difference(pred.angle[:, None], truth.angle[None, :]) < angle_threshold
    return np.any((iou > iou_threshold) & close, axis=1)


def top_grasp_correct(pred: Grasps, truth: Grasps, **kwargs) -> bool:
    """The image-level rectangle metric: is the highest-quality prediction correct?"""
    if len(pred) == 0:
        return False
    return bool(grasp_matches(pred.sorted_by_quality()[0], truth, **kwargs)[0])
