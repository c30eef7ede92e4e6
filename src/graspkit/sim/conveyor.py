"""Conveyor scenes of paper 002: four object types of similar size (three metallic, one black
plastic) on five visibly different surfaces (plus a sixth kept for unseen-surface tests), under
varied light, several objects per image, each with its labelled grasp point.

Images are RGB ``(288, 288, 3)`` uint8 seen from above (about 1 mm per pixel), rendered with
OpenCV (anti-aliased polygons, blurred shadows, a specular lobe on metal). Everything is drawn from
one ``numpy`` generator, so a seed gives the same images on every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from shapely import affinity
from shapely.geometry import Point, box
from shapely.ops import unary_union

from graspkit.io.point_labels import LabelledPoint

IMAGE_SIZE = 288
#: object types in channel order (paper 002's Obj1..Obj4)
OBJECT_TYPES = ["flange", "bracket", "plate", "clip"]
#: surfaces used for training; "cork" is kept back as the unseen one
SURFACES = ["wood", "belt", "fabric", "granite", "mat"]
UNSEEN_SURFACES = ["cork"]
ALL_SURFACES = SURFACES + UNSEEN_SURFACES
GRASP_RADIUS = 12.0  # input pixels: the radius of every gradient circle of this scenario

# base colours (RGB, 0..1): steel, aluminium, brass (metallic) and black plastic
_MATERIAL = {"flange": ((0.62, 0.64, 0.68), True), "bracket": ((0.82, 0.83, 0.85), True),
             "plate": ((0.78, 0.62, 0.30), True), "clip": ((0.07, 0.07, 0.08), False)}


@dataclass(frozen=True)
class PlacedObject:
    """One object on the belt: type, pose (centre px, rotation rad) and grasp point (px)."""

    type: str
    cx: float
    cy: float
    angle: float
    grasp_x: float
    grasp_y: float


def object_shape(kind: str):
    """Footprint (shapely, object frame, pixels, centred near the origin) and grasp point there.

    The grasp points are unique despite each shape's symmetry: flange and plate at their centre,
    the L-bracket at the middle of its long arm, the T-clip at the junction of its bar and stem.
    """
    if kind == "flange":
        disc = Point(0, 0).buffer(27, quad_segs=16)
        holes = unary_union([Point(18 * math.cos(a), 18 * math.sin(a)).buffer(3.5, quad_segs=8)
                             for a in np.arange(4) * math.pi / 2 + math.pi / 4])
        return disc.difference(holes), (0.0, 0.0)
    if kind == "bracket":
        arm = box(-28, -28, 28, -12).union(box(-28, -28, -12, 22))
        holes = unary_union([Point(14, -20).buffer(3.5, quad_segs=8), Point(-20, 10).buffer(3.5, quad_segs=8)])
        return arm.difference(holes), (0.0, -20.0)
    if kind == "plate":
        plate = box(-22, -12, 22, 12).buffer(8, quad_segs=8)
        holes = unary_union([Point(-20, 0).buffer(5, quad_segs=8), Point(20, 0).buffer(5, quad_segs=8)])
        return plate.difference(holes), (0.0, 0.0)
    if kind == "clip":
        t = box(-28, -22, 28, -8).union(box(-7, -8, 7, 28)).buffer(2, quad_segs=4)
        return t, (0.0, -15.0)
    raise ValueError(f"unknown object type {kind!r}; expected one of {OBJECT_TYPES}")


def surface_texture(name: str, rng: np.random.Generator, size: int = IMAGE_SIZE) -> np.ndarray:
    """A ``(size, size, 3)`` float image in [0, 1] of one of :data:`ALL_SURFACES`."""
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    noise = rng.standard_normal((size, size)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 6.0)
    smooth /= smooth.std() + 1e-6
    if name == "wood":  # warm brown with wavy grain
        phase = rng.uniform(0, 2 * np.pi)
        grain = np.sin(yy * 0.35 + 3.0 * smooth + phase) * 0.5 + 0.5
        base = np.array([0.55, 0.38, 0.22], np.float32)
        img = base * (0.75 + 0.3 * grain[..., None]) + 0.03 * noise[..., None]
    elif name == "belt":  # dark rubber conveyor belt with fine ribs
        ribs = (np.sin(yy * 2 * np.pi / 6.0 + rng.uniform(0, 6)) > 0.6).astype(np.float32)
        g = 0.20 + 0.05 * ribs + 0.015 * noise + 0.02 * smooth
        img = np.stack([g, g, g * 1.05], -1)
    elif name == "fabric":  # blue woven cloth
        weave = 0.5 + 0.25 * np.sin(xx * 1.6) * np.sin(yy * 1.6)
        base = np.array([0.20, 0.32, 0.62], np.float32)
        img = base * (0.8 + 0.4 * weave[..., None]) + 0.03 * noise[..., None]
    elif name == "granite":  # light speckled stone
        speck = (rng.random((size, size)) > 0.93).astype(np.float32)
        g = 0.62 + 0.06 * smooth + 0.05 * noise - 0.35 * speck
        img = np.stack([g, g * 0.98, g * 0.95], -1)
    elif name == "mat":  # green cutting mat with a grid
        grid = ((xx % 24 < 1.2) | (yy % 24 < 1.2)).astype(np.float32)
        base = np.array([0.15, 0.45, 0.25], np.float32)
        img = base * (1 + 0.05 * smooth[..., None]) + 0.45 * grid[..., None] + 0.02 * noise[..., None]
    elif name == "cork":  # unseen: tan cork with dark grains
        grains = cv2.GaussianBlur((rng.random((size, size)) > 0.8).astype(np.float32), (0, 0), 1.0)
        base = np.array([0.72, 0.55, 0.36], np.float32)
        img = base * (1 - 0.6 * grains[..., None]) + 0.04 * smooth[..., None] + 0.03 * noise[..., None]
    else:
        raise ValueError(f"unknown surface {name!r}; expected one of {ALL_SURFACES}")
    return np.clip(img, 0.0, 1.0).astype(np.float32)


def _pose_shape(kind: str, cx: float, cy: float, angle: float):
    shape, (gx, gy) = object_shape(kind)
    deg = math.degrees(angle)
    placed = affinity.translate(affinity.rotate(shape, deg, origin=(0, 0)), cx, cy)
    c, s = math.cos(angle), math.sin(angle)
    return placed, (cx + c * gx - s * gy, cy + s * gx + c * gy)


def rasterise(shape, size: int, supersample: int = 4) -> np.ndarray:
    """Anti-aliased coverage ``(size, size)`` float32 in [0, 1] of a shapely (multi)polygon."""
    shift = 4  # fixed-point bits of cv2.fillPoly
    scale = 2 ** shift * supersample
    big = np.zeros((size * supersample, size * supersample), np.uint8)
    polys = getattr(shape, "geoms", [shape])
    for poly in polys:
        ext = np.round((np.asarray(poly.exterior.coords) + 0.5) * scale - 2 ** shift / 2).astype(np.int32)
        cv2.fillPoly(big, [ext], 255, lineType=cv2.LINE_8, shift=shift)
        for ring in poly.interiors:
            hole = np.round((np.asarray(ring.coords) + 0.5) * scale - 2 ** shift / 2).astype(np.int32)
            cv2.fillPoly(big, [hole], 0, lineType=cv2.LINE_8, shift=shift)
    return cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0


def _shade(kind: str, cover: np.ndarray, light_xy: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Object colour image ``(H, W, 3)``: base colour, brushed texture, bevel and a specular lobe."""
    base, metallic = _MATERIAL[kind]
    h, w = cover.shape
    inside = (cover > 0.5).astype(np.uint8)
    dist = cv2.distanceTransform(inside, cv2.DIST_L2, 3)
    bevel = np.clip(dist / 3.0, 0, 1)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    colour = np.array(base, np.float32) * rng.uniform(0.9, 1.1)
    if metallic:
        brushed = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), sigmaX=6, sigmaY=0.5)
        spec = np.exp(-((xx - light_xy[0]) ** 2 + (yy - light_xy[1]) ** 2) / (2 * 40.0 ** 2))
        img = colour * (0.7 + 0.08 * brushed[..., None] + 0.25 * bevel[..., None]) + 0.45 * spec[..., None]
    else:
        img = colour * (0.8 + 0.4 * bevel[..., None]) + 0.05 * (1 - bevel[..., None])
    return np.clip(img, 0, 1)


def render_scene(rng: np.random.Generator, surface: str, n_objects: int | None = None,
                 size: int = IMAGE_SIZE) -> tuple[np.ndarray, list[PlacedObject]]:
    """One conveyor image ``(size, size, 3)`` uint8 and its objects (non-overlapping, fully inside)."""
    n = int(rng.integers(2, 5)) if n_objects is None else n_objects
    img = surface_texture(surface, rng, size)
    placed: list[tuple[PlacedObject, object]] = []
    footprints = []
    margin = 6
    for _ in range(n):
        kind = OBJECT_TYPES[int(rng.integers(len(OBJECT_TYPES)))]
        for _attempt in range(60):
            cx, cy = rng.uniform(36, size - 36, 2)
            angle = rng.uniform(-math.pi, math.pi)
            shape, (gx, gy) = _pose_shape(kind, cx, cy, angle)
            minx, miny, maxx, maxy = shape.bounds
            if minx < margin or miny < margin or maxx > size - 1 - margin or maxy > size - 1 - margin:
                continue
            pad = shape.buffer(8)
            if any(pad.intersects(f) for f in footprints):
                continue
            footprints.append(shape)
            placed.append((PlacedObject(kind, float(cx), float(cy), float(angle), float(gx), float(gy)), shape))
            break
    # light: overall gain, colour tint, a linear gradient across the image, a light position
    gain = rng.uniform(0.65, 1.25)
    tint = rng.uniform(0.9, 1.1, 3).astype(np.float32)
    gdir = rng.uniform(-math.pi, math.pi)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    ramp = 1.0 + rng.uniform(0.0, 0.35) * ((xx - size / 2) * math.cos(gdir) + (yy - size / 2) * math.sin(gdir)) / size
    light_xy = rng.uniform(0, size, 2)
    shadow_off = rng.uniform(-6, 6, 2)
    for obj, shape in placed:
        cover = rasterise(shape, size)
        m = np.float32([[1, 0, shadow_off[0]], [0, 1, shadow_off[1]]])
        shadow = cv2.GaussianBlur(cv2.warpAffine(cover, m, (size, size)), (0, 0), 4.0)
        img = img * (1 - 0.45 * shadow[..., None])
        colour = _shade(obj.type, cover, light_xy, rng)
        img = img * (1 - cover[..., None]) + colour * cover[..., None]
    img = img * gain * tint * ramp[..., None]
    img = img + rng.normal(0, 0.012, img.shape).astype(np.float32)
    out = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    return out, [o for o, _ in placed]


def grasp_labels(objects: list[PlacedObject]) -> list[LabelledPoint]:
    return [LabelledPoint(o.grasp_x, o.grasp_y, o.type, GRASP_RADIUS) for o in objects]
