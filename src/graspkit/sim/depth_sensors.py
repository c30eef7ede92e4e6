"""Real depth sensors and real colour cameras for the tabletop simulator (issue 19).

The first simulator's ``stereo`` depth (:func:`graspkit.sim.tabletop.stereo_noise`) adds noise,
1 mm steps and holes at edges and in random blobs. Real RGB-D images (Cornell's and Jacquard's
Kinect-class cameras) differ in ways it does not have; :func:`structured_light_depth` renders them
from the scene's geometry:

- **projector shadows**: the pattern comes from a projector ``baseline_m`` beside the IR camera,
  so surfaces the camera sees but the projector does not (the far side of every edge, on the
  baseline's side) get no depth: a band whose width grows with the height of the edge;
- **holes on dark, shiny and see-through surfaces**: dark albedo returns too little of the
  pattern; a shiny object loses depth where it mirrors the projector into the camera; a
  see-through object shows the depth of what lies behind it, with holes on its outline; surfaces
  seen at a grazing angle return nothing;
- **disparity noise and quantisation**: depth is measured as disparity ``f b / z`` in steps of
  ``subpixel`` pixels with block-correlated noise (speckle), so the depth step grows with ``z²``
  (about 1.4 mm at 0.7 m and 5.6 mm at 1.4 m for the Kinect's 580 px and 7.5 cm);
- **edge fattening**: block matching gives the foreground's depth to a pixel or two of background
  beside it, and loses some edge pixels altogether;
- **range limits**: nothing nearer than ``min_range_m``;
- **Cornell's post-processing**: its depth images were made from the point clouds as distance from
  the camera (not z) and their holes inpainted (OpenCV's Navier-Stokes inpainting); each is drawn
  per image (``range_probability``, ``inpaint_probability``).

:class:`RGBVariation` draws what a real colour camera adds: printed textures on objects,
coloured light, a second soft light, vignetting, shot and read noise.

Every range is an option with its default documented here and in docs/grasp.md; the draws come
from their own random stream, so a scene's objects and grasps are those of the other sensors.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

SENSORS = ("stereo", "structured-light")
RGB_STYLES = ("plain", "varied")


def _check_range(name: str, value, low: float, high: float) -> None:
    lo, hi = value
    if not (low <= lo <= hi <= high):
        raise ValueError(f"{name}: expected a range low <= high within [{low}, {high}], got {list(value)}")


@dataclass(frozen=True)
class StructuredLight:
    """A Kinect-v1-class structured-light depth camera. Ranges are drawn per image."""

    baseline_m: tuple[float, float] = (0.07, 0.08)  # projector beside the IR camera (Kinect v1: 7.5 cm)
    focal_px: float = 580.0  # IR focal length at 640 px width: the unit of disparity
    subpixel: float = 0.125  # disparity step, pixels (the Kinect's 1/8)
    speckle_px: tuple[float, float] = (0.03, 0.12)  # disparity noise sigma, pixels
    block_px: int = 9  # speckle correlation block at 640 px width
    min_range_m: float = 0.45  # nearer: no depth
    dark_luminance: tuple[float, float] = (18.0, 45.0)  # albedo below it (0-255) returns too little
    dark_hole_share: float = 0.85  # of the dark pixels
    shiny_probability: float = 0.25  # objects with a mirror-like surface
    specular_cos: tuple[float, float] = (0.96, 0.99)  # normal within acos(this) of the half vector: lost
    transparent_probability: float = 0.08  # see-through objects (clear bottles, cups)
    grazing_cos: float = 0.12  # |cos| between normal and view below it: lost (about 83 degrees)
    edge_hole_share: float = 0.35  # of the pixels on a depth edge
    fattening_px: tuple[int, int] = (0, 2)  # background pixels beside an edge given the foreground depth
    inpaint_probability: float = 0.5  # images whose holes are inpainted (Cornell's were)
    range_probability: float = 0.5  # images storing distance from the camera instead of z (Cornell)

    def __post_init__(self) -> None:
        _check_range("baseline_m", self.baseline_m, 0.0, 0.5)
        _check_range("speckle_px", self.speckle_px, 0.0, 5.0)
        _check_range("dark_luminance", self.dark_luminance, 0.0, 255.0)
        _check_range("specular_cos", self.specular_cos, 0.0, 1.0)
        _check_range("fattening_px", self.fattening_px, 0, 10)
        for name in ("dark_hole_share", "shiny_probability", "transparent_probability", "grazing_cos",
                     "edge_hole_share", "inpaint_probability", "range_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name}: expected a share in [0, 1], got {getattr(self, name)}")
        if self.focal_px <= 0 or self.subpixel < 0 or self.block_px < 1 or self.min_range_m < 0:
            raise ValueError("focal_px and block_px must be positive, subpixel and min_range_m not negative")

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "StructuredLight":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"structured light: unknown options {unknown}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


@dataclass(frozen=True)
class RGBVariation:
    """What a real colour camera and room add to the rendered RGB. Ranges are drawn per image."""

    texture_probability: float = 0.5  # objects printed with stripes, checks, labels or speckle
    light_tint: float = 0.12  # per-channel light colour, x(1 +- this)
    second_light: tuple[float, float] = (0.0, 0.35)  # strength of a soft light from another side
    vignetting: tuple[float, float] = (0.0, 0.35)  # darkening at the corners
    shot_noise: tuple[float, float] = (0.0, 1.2)  # sigma = this * sqrt(intensity)
    read_noise: tuple[float, float] = (0.5, 4.0)  # sigma, 0-255 units

    def __post_init__(self) -> None:
        if not 0.0 <= self.texture_probability <= 1.0 or not 0.0 <= self.light_tint < 1.0:
            raise ValueError("texture_probability must be in [0, 1] and light_tint in [0, 1)")
        _check_range("second_light", self.second_light, 0.0, 1.0)
        _check_range("vignetting", self.vignetting, 0.0, 1.0)
        _check_range("shot_noise", self.shot_noise, 0.0, 10.0)
        _check_range("read_noise", self.read_noise, 0.0, 50.0)


def _block_noise(shape: tuple[int, int], block: int, rng: np.random.Generator) -> np.ndarray:
    """Unit-variance noise constant over ``block``-pixel squares (bilinear between them)."""
    import cv2

    h, w = max(2, shape[0] // block + 1), max(2, shape[1] // block + 1)
    small = rng.normal(size=(h, w)).astype(np.float32)
    big = cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR).astype(np.float64)
    return big / max(float(big.std()), 1e-9)  # interpolation between the blocks lowers the variance


def projector_shadow(scene, points: np.ndarray, valid: np.ndarray, projector: np.ndarray,
                     tolerance: float = 0.003) -> np.ndarray:
    """Bool ``(H, W)``: valid pixels whose surface point ``points`` (world) the projector at
    ``projector`` (world) does not see: the ray from it hits something else first."""
    to = points - projector
    dist = np.linalg.norm(to, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.where(valid[..., None], to / np.maximum(dist, 1e-9)[..., None], [0.0, 0.0, 1.0])
    hits = scene.cast(np.broadcast_to(projector, d.shape), d)
    return valid & (hits.t < dist - tolerance)


def depth_behind(scene, camera, T_world_camera: np.ndarray, mask: np.ndarray, object_index: int) -> np.ndarray:
    """z-depth ``(H, W)`` of what lies behind object ``object_index`` on its pixels ``mask`` (0
    elsewhere, and where nothing lies behind): the scene rendered without the object."""
    behind = scene.without(object_index).render_pinhole(camera, T_world_camera).depth
    return np.where(mask, behind, 0.0)


def inpaint_depth(depth: np.ndarray) -> np.ndarray:
    """Fill the holes (0) of a depth image with OpenCV's Navier-Stokes inpainting, as Cornell's
    depth images were made from their point clouds (scaled to [0, 1] for it, with a 1-pixel border)."""
    import cv2

    hole = ~(depth > 0)
    if not hole.any() or hole.all():
        return depth.astype(np.float32)
    scale = float(depth[~hole].max())
    d = cv2.copyMakeBorder((np.where(hole, 0.0, depth) / scale).astype(np.float32), 1, 1, 1, 1,
                           cv2.BORDER_DEFAULT)
    m = cv2.copyMakeBorder(hole.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    out = cv2.inpaint(d, m, 1, cv2.INPAINT_NS)[1:-1, 1:-1] * scale
    return out.astype(np.float32)


def structured_light_depth(cfg: StructuredLight, scene, render, camera, T_world_camera: np.ndarray,
                           albedo: np.ndarray, object_mask: np.ndarray, rng: np.random.Generator,
                           see_through: int | None = None) -> tuple[np.ndarray, dict]:
    """Structured-light depth ``(H, W)`` float32 metres (0 = no data) of a rendered scene, and what
    was drawn for it (``{"baseline_m", "shiny", "transparent", "inpainted", "range", ...}``).

    ``render``: the scene's :class:`graspkit.sim.raycast.DepthRender` (z-depth, ids, normals);
    ``albedo`` ``(H, W, 3)`` the surface colours before shading; ``object_mask`` the object's pixels;
    ``see_through``: the object's index in ``scene``; when the object is drawn see-through, what
    lies behind it is rendered (:func:`depth_behind`; None: it is never see-through)."""
    import cv2

    H, W = render.depth.shape
    z = render.depth.astype(np.float64)
    valid = np.isfinite(z) & (z > 0)
    ys, xs = np.mgrid[0:H, 0:W]
    rays = np.stack([(xs - camera.cx) / camera.fx, (ys - camera.cy) / camera.fy, np.ones((H, W))], axis=-1)
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    points = t + (rays * z[..., None]) @ R.T
    view = rays / np.linalg.norm(rays, axis=-1, keepdims=True) @ R.T  # camera -> surface, world
    n = render.normals
    cos_view = np.abs(np.sum(n * view, axis=-1))

    baseline = float(rng.uniform(*cfg.baseline_m)) * (1.0 if rng.random() < 0.5 else -1.0)
    projector = t + R[:, 0] * baseline
    shiny = bool(rng.random() < cfg.shiny_probability)
    transparent = see_through is not None and bool(rng.random() < cfg.transparent_probability)
    drawn = {"baseline_m": baseline, "shiny": shiny, "transparent": transparent}

    holes = ~valid | projector_shadow(scene, points, valid, projector)
    holes |= valid & (cos_view < cfg.grazing_cos)
    holes |= valid & (z < cfg.min_range_m)
    lum = albedo @ np.array([0.3, 0.59, 0.11])
    dark = lum < rng.uniform(*cfg.dark_luminance)
    holes |= dark & (rng.random((H, W)) < cfg.dark_hole_share)
    if shiny:  # mirror reflection of the projector into the camera: normal along the half vector
        to_proj = projector - points
        to_proj /= np.maximum(np.linalg.norm(to_proj, axis=-1, keepdims=True), 1e-9)
        half = to_proj - view
        half /= np.maximum(np.linalg.norm(half, axis=-1, keepdims=True), 1e-9)
        glint = object_mask & (np.abs(np.sum(n * half, axis=-1)) > rng.uniform(*cfg.specular_cos))
        holes |= cv2.dilate(glint.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & object_mask
    if transparent:  # the pattern passes through: the depth behind, the outline lost
        see_through_depth = depth_behind(scene, camera, T_world_camera, object_mask, see_through)
        z = np.where(object_mask, see_through_depth, z)
        outline = cv2.morphologyEx(object_mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        holes |= outline.astype(bool) | (object_mask & ~(see_through_depth > 0))
        holes |= object_mask & (rng.random((H, W)) < 0.15)

    # edges: the foreground's depth spreads onto the background beside it, some edge pixels are lost
    zf = np.where(valid, z, 0.0)
    fat = int(rng.integers(cfg.fattening_px[0], cfg.fattening_px[1] + 1))
    if fat > 0:
        near = cv2.erode(np.where(valid, zf, 1e3).astype(np.float32), np.ones((2 * fat + 1,) * 2, np.uint8))
        jump = valid & (zf - near > 0.01) & (rng.random((H, W)) < 0.6)
        z = np.where(jump, near, z)
    gy, gx = np.gradient(zf)
    edge = cv2.dilate((np.hypot(gx, gy) > 0.006).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    holes |= edge & (rng.random((H, W)) < cfg.edge_hole_share)

    # disparity with block-correlated speckle, quantised
    fb = cfg.focal_px * abs(baseline)
    block = max(1, int(round(cfg.block_px * W / 640)))
    sigma = rng.uniform(*cfg.speckle_px)
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = fb / np.where(z > 0, z, np.inf)
    disparity = disparity + sigma * (0.8 * _block_noise((H, W), block, rng) + 0.6 * rng.normal(size=(H, W)))
    if cfg.subpixel > 0:
        disparity = np.round(disparity / cfg.subpixel) * cfg.subpixel
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(~holes & (disparity > 0), fb / disparity, 0.0)
    out[~np.isfinite(out)] = 0.0
    drawn["hole_share"] = float((out <= 0).mean())
    drawn["range"] = bool(rng.random() < cfg.range_probability)
    if drawn["range"]:  # distance from the camera, as Cornell's depth images hold
        out = out * np.linalg.norm(rays, axis=-1)
    drawn["inpainted"] = bool(rng.random() < cfg.inpaint_probability)
    if drawn["inpainted"]:
        out = inpaint_depth(out)
    return out.astype(np.float32), drawn


def _pattern(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A printed pattern in [0, 1]: stripes, checks, label blocks or speckle."""
    H, W = shape
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
    kind = rng.integers(4)
    a = rng.uniform(0, np.pi)
    u = xs * np.cos(a) + ys * np.sin(a)
    v = -xs * np.sin(a) + ys * np.cos(a)
    period = rng.uniform(4, 24)
    if kind == 0:
        return (np.sin(2 * np.pi * u / period) > 0).astype(np.float64)
    if kind == 1:
        return ((np.floor(u / period) + np.floor(v / period)) % 2).astype(np.float64)
    if kind == 2:  # labels: a few bright or dark blocks
        out = np.zeros(shape)
        for _ in range(int(rng.integers(1, 4))):
            cy, cx = rng.uniform(0, H), rng.uniform(0, W)
            hh, ww = rng.uniform(4, H / 4), rng.uniform(4, W / 4)
            out[(np.abs(ys - cy) < hh) & (np.abs(xs - cx) < ww)] = 1.0
        return out
    return (rng.random(shape) < 0.3).astype(np.float64)


def texture_albedo(albedo: np.ndarray, mask: np.ndarray, cfg: RGBVariation, rng: np.random.Generator) -> np.ndarray:
    """Albedo with a printed pattern in a second colour on the object (``mask``), drawn with
    ``texture_probability``."""
    if rng.random() >= cfg.texture_probability or not mask.any():
        return albedo
    p = _pattern(mask.shape, rng)[..., None]
    ink = rng.uniform(10, 245, 3)
    return np.where(mask[..., None], albedo * (1 - p) + ink * p, albedo)


def vary_rgb(rgb: np.ndarray, lambert_second: np.ndarray, cfg: RGBVariation, rng: np.random.Generator) -> np.ndarray:
    """A rendered RGB ``(H, W, 3)`` float (0-255) as a real camera in a real room gives it:
    ``lambert_second`` ``(H, W)`` in [0, 1] is the cosine term of a second light."""
    H, W = rgb.shape[:2]
    out = rgb * (1 + rng.uniform(-cfg.light_tint, cfg.light_tint, 3))
    out = out * (1 + rng.uniform(*cfg.second_light) * lambert_second[..., None])
    ys, xs = np.mgrid[0:H, 0:W]
    r2 = ((xs - W / 2) ** 2 + (ys - H / 2) ** 2) / ((W / 2) ** 2 + (H / 2) ** 2)
    out = out * (1 - rng.uniform(*cfg.vignetting) * r2)[..., None]
    shot = rng.uniform(*cfg.shot_noise)
    out = out + rng.normal(size=out.shape) * (shot * np.sqrt(np.clip(out, 0, None)) + rng.uniform(*cfg.read_noise))
    return out


__all__ = ["RGB_STYLES", "RGBVariation", "SENSORS", "StructuredLight", "depth_behind", "inpaint_depth", "projector_shadow",
           "structured_light_depth", "texture_albedo", "vary_rgb"]
