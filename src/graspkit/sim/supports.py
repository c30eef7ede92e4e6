"""Triangular construction supports of paper 003 seen by a monochrome camera from above.

A support is a right isosceles triangle with rounded corners, a central triangular cut-out with
rounded corners and three mounting holes, in three sizes. Its centre of gravity comes from the
composite-area formula of paper 003 (eqs. 1, 2): outer rounded triangle minus inner rounded
triangle minus holes. Its grasp points (for a suction cup) are the points on the centre line of
each of the three bars nearest to the centre of gravity: the material closest to the centre of
gravity, where lifting loads the manipulator least.

Images are ``(288, 288)`` uint8 (about 1 mm per pixel), one or several supports in arbitrary
pose on a conveyor-like background; :func:`replace_background` is paper 003's augmentation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from shapely import affinity
from shapely.geometry import Point, Polygon

from graspkit.io.point_labels import LabelledPoint
from graspkit.sim.conveyor import rasterise

IMAGE_SIZE = 288
#: size classes (channel order) and their leg lengths in pixels (= mm at 1 mm / px)
SIZES = {"small": 70.0, "medium": 92.0, "large": 114.0}
SIZE_NAMES = list(SIZES)
#: background levels of paper 003's background replacement (grey values in [0, 1])
BACKGROUNDS = {"light": 0.93, "dark": 0.35, "black": 0.04}


@dataclass(frozen=True)
class SupportGeometry:
    """Design parameters of one support (object frame, pixels; right angle at the origin, legs
    along +x and +y)."""

    leg: float
    bar: float          # width of the bars between outer edge and cut-out
    outer_radius: float  # corner rounding of the outer triangle
    inner_radius: float  # corner rounding of the cut-out
    hole_radius: float

    @classmethod
    def of_size(cls, name: str) -> "SupportGeometry":
        if name not in SIZES:
            raise ValueError(f"unknown support size {name!r}; expected one of {SIZE_NAMES}")
        leg = SIZES[name]
        return cls(leg=leg, bar=0.19 * leg, outer_radius=0.07 * leg, inner_radius=0.04 * leg,
                   hole_radius=0.045 * leg)

    @property
    def triangle(self) -> np.ndarray:
        """Vertices ``(3, 2)`` of the sharp outer triangle."""
        return np.array([[0.0, 0.0], [self.leg, 0.0], [0.0, self.leg]])

    def core(self, inset: float) -> np.ndarray:
        """The triangle shrunk by ``inset`` towards its incentre (parallel edges moved in)."""
        return inset_triangle(self.triangle, inset)

    def hole_centres(self) -> np.ndarray:
        """``(3, 2)``: one hole in each corner region, on the bars' centre lines."""
        mid = self.core(self.bar / 2)
        inc, _ = incircle(self.triangle)
        # pull each centre-line corner a little towards the incentre so the hole sits in solid material
        return mid + 0.12 * (inc - mid)

    def shape(self) -> Polygon:
        """Shapely polygon of the support (outer minus cut-out minus holes)."""
        outer = Polygon(self.core(self.outer_radius)).buffer(self.outer_radius, quad_segs=32)
        inner = Polygon(self.core(self.bar + self.inner_radius)).buffer(self.inner_radius, quad_segs=32)
        shape = outer.difference(inner)
        for c in self.hole_centres():
            shape = shape.difference(Point(*c).buffer(self.hole_radius, quad_segs=32))
        return shape


def _cross(u: np.ndarray, v: np.ndarray) -> float:
    """z-component of the 2-D cross product."""
    return float(u[0] * v[1] - u[1] * v[0])


def incircle(tri: np.ndarray) -> tuple[np.ndarray, float]:
    """Incentre ``(2,)`` and inradius of a triangle ``(3, 2)``."""
    a = np.linalg.norm(tri[1] - tri[2])
    b = np.linalg.norm(tri[2] - tri[0])
    c = np.linalg.norm(tri[0] - tri[1])
    centre = (a * tri[0] + b * tri[1] + c * tri[2]) / (a + b + c)
    area = 0.5 * abs(_cross(tri[1] - tri[0], tri[2] - tri[0]))
    return centre, 2 * area / (a + b + c)


def inset_triangle(tri: np.ndarray, d: float) -> np.ndarray:
    centre, rho = incircle(tri)
    if d >= rho:
        raise ValueError(f"inset {d} exceeds the inradius {rho}")
    return centre + (tri - centre) * (rho - d) / rho


def rounded_triangle_area_centroid(core: np.ndarray, r: float) -> tuple[float, np.ndarray]:
    """Area and centroid of a triangle ``core`` grown by ``r`` (a triangle with rounded corners).

    Composite of the core triangle, one ``edge x r`` rectangle outside each edge and one circular
    sector of angle ``pi - interior angle`` at each vertex (centroid ``4 r sin(t/2) / (3 t)`` from
    the vertex along the outward bisector).
    """
    incentre, _ = incircle(core)
    area = 0.5 * abs(_cross(core[1] - core[0], core[2] - core[0]))
    parts = [(area, core.mean(axis=0))]
    for i in range(3):
        p, q = core[i], core[(i + 1) % 3]
        length = float(np.linalg.norm(q - p))
        normal = np.array([q[1] - p[1], p[0] - q[0]]) / length
        mid = (p + q) / 2
        if np.dot(normal, mid - incentre) < 0:
            normal = -normal
        parts.append((length * r, mid + normal * r / 2))
    for i in range(3):
        v, a, b = core[i], core[(i + 1) % 3], core[(i + 2) % 3]
        u1, u2 = (a - v) / np.linalg.norm(a - v), (b - v) / np.linalg.norm(b - v)
        theta = math.pi - math.acos(float(np.clip(np.dot(u1, u2), -1, 1)))
        bis = (v - incentre) / np.linalg.norm(v - incentre)
        parts.append((theta * r * r / 2, v + bis * 4 * r * math.sin(theta / 2) / (3 * theta)))
    total = sum(a for a, _ in parts)
    return total, sum(a * c for a, c in parts) / total


def analytic_centre_of_gravity(geom: SupportGeometry) -> tuple[np.ndarray, float]:
    """Paper 003 eqs. (1), (2): centre of gravity ``(2,)`` (object frame) and material area."""
    a_otr, c_otr = rounded_triangle_area_centroid(geom.core(geom.outer_radius), geom.outer_radius)
    a_itr, c_itr = rounded_triangle_area_centroid(geom.core(geom.bar + geom.inner_radius), geom.inner_radius)
    holes = geom.hole_centres()
    a_h = math.pi * geom.hole_radius ** 2
    area = a_otr - a_itr - len(holes) * a_h
    moment = c_otr * a_otr - c_itr * a_itr - holes.sum(axis=0) * a_h
    return moment / area, area


def grasp_points_local(geom: SupportGeometry, cog: np.ndarray) -> np.ndarray:
    """``(3, 2)``: on each bar's centre line, the point nearest to the centre of gravity."""
    mid = geom.core(geom.bar / 2)
    out = []
    for i in range(3):
        p, q = mid[(i + 1) % 3], mid[(i + 2) % 3]
        t = float(np.clip(np.dot(cog - p, q - p) / np.dot(q - p, q - p), 0.0, 1.0))
        out.append(p + t * (q - p))
    return np.array(out)


@dataclass(frozen=True)
class PlacedSupport:
    """A support in the image: size class, pose, and its labels in image pixels."""

    size: str
    angle: float           # rotation, radians
    offset: tuple[float, float]  # image position of the object-frame origin
    cog: tuple[float, float]
    grasp_points: tuple[tuple[float, float], ...]
    area: float

    @property
    def geometry(self) -> SupportGeometry:
        return SupportGeometry.of_size(self.size)


def cog_radius(area: float) -> float:
    """Radius (input px) of a centre-of-gravity circle, from the object's area (paper 003)."""
    return 0.25 * math.sqrt(area)


def grasp_radius(size: str) -> float:
    """Radius (input px) of a grasp-point circle: about half a bar width."""
    return 0.55 * SupportGeometry.of_size(size).bar


def _to_image(pts: np.ndarray, angle: float, offset: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return pts @ rot.T + offset


def place_support(size: str, angle: float, centre: tuple[float, float]) -> tuple[PlacedSupport, Polygon]:
    """Put a support's centre of gravity at ``centre`` (image px), rotated by ``angle``."""
    geom = SupportGeometry.of_size(size)
    cog, area = analytic_centre_of_gravity(geom)
    offset = np.asarray(centre, dtype=np.float64) - _to_image(cog[None], angle, np.zeros(2))[0]
    shape = affinity.translate(affinity.rotate(geom.shape(), math.degrees(angle), origin=(0, 0)), *offset)
    gp = _to_image(grasp_points_local(geom, cog), angle, offset)
    img_cog = _to_image(cog[None], angle, offset)[0]
    placed = PlacedSupport(size, float(angle), (float(offset[0]), float(offset[1])),
                           (float(img_cog[0]), float(img_cog[1])), tuple((float(x), float(y)) for x, y in gp),
                           float(area))
    return placed, shape


def background_texture(rng: np.random.Generator, size: int = IMAGE_SIZE) -> np.ndarray:
    """A dark grey conveyor background ``(size, size)`` float in [0, 1]."""
    noise = rng.standard_normal((size, size)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 8.0)
    smooth /= smooth.std() + 1e-6
    yy = np.mgrid[0:size, 0:size][0].astype(np.float32)
    ribs = (np.sin(yy * 2 * np.pi / rng.uniform(5, 9) + rng.uniform(0, 6)) > 0.7).astype(np.float32)
    return np.clip(rng.uniform(0.18, 0.32) + 0.03 * smooth + 0.03 * ribs + 0.02 * noise, 0, 1)


def render_supports(rng: np.random.Generator, n_supports: int | None = None, size: int = IMAGE_SIZE,
                    sizes: list[str] | None = None) -> tuple[np.ndarray, list[PlacedSupport], np.ndarray]:
    """One monochrome image ``(size, size)`` uint8, its supports and their coverage mask ``(size, size)``
    float in [0, 1]. ``n_supports`` None draws one (60 %) or two to three."""
    if n_supports is None:
        n_supports = 1 if rng.random() < 0.6 else int(rng.integers(2, 4))
    choices = sizes or SIZE_NAMES
    img = background_texture(rng, size)
    placed: list[tuple[PlacedSupport, Polygon]] = []
    for _ in range(n_supports):
        name = choices[int(rng.integers(len(choices)))]
        for _attempt in range(80):
            centre = rng.uniform(40, size - 40, 2)
            support, shape = place_support(name, rng.uniform(-math.pi, math.pi), tuple(centre))
            minx, miny, maxx, maxy = shape.bounds
            if minx < 4 or miny < 4 or maxx > size - 5 or maxy > size - 5:
                continue
            if any(shape.buffer(6).intersects(s) for _, s in placed):
                continue
            placed.append((support, shape))
            break
    cover_all = np.zeros((size, size), np.float32)
    light_xy = rng.uniform(0, size, 2)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    for support, shape in placed:
        cover = rasterise(shape, size)
        shadow = cv2.GaussianBlur(np.roll(cover, (2, 2), axis=(0, 1)), (0, 0), 3.0)
        img = img * (1 - 0.35 * shadow)
        brushed = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), sigmaX=5, sigmaY=0.6)
        spec = np.exp(-((xx - light_xy[0]) ** 2 + (yy - light_xy[1]) ** 2) / (2 * 60.0 ** 2))
        tone = rng.uniform(0.55, 0.66) + 0.03 * brushed + 0.1 * spec
        img = img * (1 - cover) + tone * cover
        cover_all = np.maximum(cover_all, cover)
    img = img * rng.uniform(0.85, 1.15) + rng.normal(0, 0.01, img.shape).astype(np.float32)
    return np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8), [s for s, _ in placed], cover_all


def replace_background(image: np.ndarray, mask: np.ndarray, level: float, rng: np.random.Generator) -> np.ndarray:
    """Paper 003's augmentation: keep the object pixels (``mask`` in [0, 1]), paint the rest a flat
    grey ``level`` in [0, 1] with a little sensor noise. ``image`` ``(H, W)`` uint8 -> uint8."""
    bg = level + rng.normal(0, 0.01, image.shape)
    out = image.astype(np.float32) / 255.0 * mask + bg * (1 - mask)
    return np.clip(out * 255 + 0.5, 0, 255).astype(np.uint8)


def support_labels(supports: list[PlacedSupport]) -> tuple[list[LabelledPoint], list[LabelledPoint]]:
    """(grasp points, centres of gravity) as labelled points typed by size class."""
    points = [LabelledPoint(x, y, s.size, grasp_radius(s.size)) for s in supports for x, y in s.grasp_points]
    centres = [LabelledPoint(s.cog[0], s.cog[1], s.size, cog_radius(s.area)) for s in supports]
    return points, centres
