"""Ground-truth maps the network learns: quality, cos 2θ, sin 2θ and width, per pixel.

Each ground-truth grasp paints the centre third of its rectangle (along the opening, full jaw
size) as GG-CNN and GR-ConvNet do: quality 1 there, the grasp's angle and scaled width. Where
grasps overlap, the one with the smallest opening wins (grasps are painted widest first): a pixel
then carries the angle and width of one grasp, instead of a box's short-side angle with a width
averaged over its long-side and diagonal grasps, which made the trained net open too wide.

Jacquard lists a grasp once per jaw size that worked; those rectangles share centre, angle and
opening and nest inside the one with the largest jaw, so only that one is painted: a fifth of the
work, and the same maps but for about 1 % of boundary pixels, where the shared edges rasterise a
pixel apart.
"""

from __future__ import annotations

import numpy as np

from graspkit.geometry import Grasps

MAP_NAMES = ("quality", "cos", "sin", "width")


QUALITY_PROFILES = ("flat", "gaussian")


def grasp_maps(grasps: Grasps, size: int, width_scale: float, jaw_fraction: float = 1.0,
               profile: str = "flat") -> np.ndarray:
    """Maps ``(4, size, size)`` float32 (quality, cos 2θ, sin 2θ, width/width_scale clipped to [0, 1]).

    ``jaw_fraction`` of each grasp's jaw size is painted across the closing direction (1: the whole
    jaw, as GG-CNN and GR-ConvNet paint). ``profile`` shapes the quality inside the painted strip:
    ``flat`` (1 everywhere, GR-ConvNet) or ``gaussian`` (1 at the grasp centre, falling to
    ``exp(-2)`` at the strip's edges; where strips overlap the larger value is kept), so that the
    quality peaks where true centres are, not anywhere in their strips."""
    if not 0.0 < jaw_fraction <= 1.0:
        raise ValueError(f"jaw_fraction must be in (0, 1], got {jaw_fraction}")
    if profile not in QUALITY_PROFILES:
        raise ValueError(f"profile must be one of {QUALITY_PROFILES}, got {profile!r}")
    import cv2

    maps = np.zeros((4, size, size), dtype=np.float32)
    if len(grasps) == 0:
        return maps
    grasps = largest_jaw_only(grasps)
    compact = Grasps.from_arrays(grasps.x, grasps.y, grasps.angle, grasps.opening / 3, grasps.jaw * jaw_fraction)
    corners = compact.corners()
    inside = ((corners[..., 0] > -size) & (corners[..., 0] < 2 * size)
              & (corners[..., 1] > -size) & (corners[..., 1] < 2 * size)).all(axis=1)
    cos2, sin2 = np.cos(2 * grasps.angle), np.sin(2 * grasps.angle)
    width = np.clip(grasps.opening / width_scale, 0.0, 1.0)
    lo_all = np.clip(np.floor(corners.min(axis=1)).astype(int), 0, size)
    hi_all = np.clip(np.ceil(corners.max(axis=1)).astype(int) + 1, 0, size)
    local = np.round((corners - lo_all[:, None, :]) * 16).astype(np.int32)
    drawable = inside & np.all(hi_all > lo_all, axis=1)
    order = np.argsort(-grasps.opening, kind="stable")
    todo = [int(i) for i in order if drawable[i]]
    for i in todo:
        # draw into the rectangle's bounding box only (Jacquard views carry 100+ grasps)
        (x0, y0), (x1, y1) = lo_all[i].tolist(), hi_all[i].tolist()
        mask = np.zeros((y1 - y0, x1 - x0), dtype=np.uint8)
        cv2.fillConvexPoly(mask, local[i], 1, lineType=cv2.LINE_8, shift=4)
        m = mask.view(bool)
        for k, v in enumerate((cos2[i], sin2[i], width[i]), start=1):
            maps[k, y0:y1, x0:x1][m] = v
        if profile == "flat":
            maps[0, y0:y1, x0:x1][m] = 1.0
            continue
        # Gaussian across the strip: sigma = a quarter of its length along and across the closing line
        rows, cols = np.nonzero(m)
        dx, dy = cols + x0 - grasps.x[i], rows + y0 - grasps.y[i]
        ca, sa = np.cos(grasps.angle[i]), -np.sin(grasps.angle[i])  # closing direction in the image
        u, v = dx * ca + dy * sa, -dx * sa + dy * ca
        su, sv = max(compact.opening[i] / 4, 0.5), max(compact.jaw[i] / 4, 0.5)
        q = np.exp(-0.5 * ((u / su) ** 2 + (v / sv) ** 2)).astype(np.float32)
        region = maps[0, y0:y1, x0:x1]
        region[rows, cols] = np.maximum(region[rows, cols], q)
    return maps


def largest_jaw_only(grasps: Grasps) -> Grasps:
    """One grasp per (centre, angle, opening), with the largest jaw listed for it, in input order."""
    key = np.round(np.stack([grasps.x, grasps.y, grasps.angle, grasps.opening], axis=1), 4)
    _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
    group = group.ravel()
    if len(first) == len(grasps):
        return grasps
    jaw = np.zeros(len(first))
    np.maximum.at(jaw, group, grasps.jaw)
    keep = np.sort(first)
    return Grasps(grasps.x[keep], grasps.y[keep], grasps.angle[keep], grasps.opening[keep], jaw[group[keep]],
                  grasps.quality[keep])
