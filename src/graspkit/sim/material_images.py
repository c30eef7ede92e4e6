"""Images of picked carton and plastic objects held in front of the classification camera (paper 001).

Paper 001 photographs each picked object with a webcam and classifies it as carton or plastic; its
failures came from white and light-blue cartons (taken for plastic), a plastic bag (taken for
carton) and sunlight glare. This simulator draws 150x150 RGB images of both materials so that colour
is no shortcut: both classes draw their base colour from overlapping palettes (brown, white, light
blue, saturated print colours), and what separates them is what separates the real materials:

- carton: straight-edged boxes, gable-top cartons and flat sheets with flat per-face shading,
  fibre and corrugation texture, printing (text rows, logos, blocks) and glossy packing tape;
- plastic: bottles (cylindrical shading, specular streaks, caps, ribs, paper labels), bags
  (irregular outlines, wrinkles with highlights) and trays, clear (the background shows through,
  refracted) or coloured.

Both classes share the background, the lighting (gain, colour temperature, gradients), sunlight
glare, blur and sensor noise. Every image is a pure function of ``(seed, index)``.
"""

from __future__ import annotations

import colorsys
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from graspkit.io.atomic import atomic_path, write_json, write_text

log = logging.getLogger(__name__)

IMAGE_SIZE = 150  #: pixels (square), the classifier's input size in paper 001
MATERIALS = ("carton", "plastic")


@dataclass(frozen=True)
class MaterialSample:
    image: np.ndarray  # (H, W, 3) uint8 RGB
    material: str  # class name
    kind: str  # what was drawn, e.g. "box/kraft/tape" or "bottle/clear"


# ---------------------------------------------------------------------------------------------------
# small drawing helpers (float images in [0, 1], masks in [0, 1])


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1))))


def _poly_mask(points: np.ndarray, size: int) -> np.ndarray:
    """Anti-aliased filled polygon ``(K, 2)`` (x, y pixels) as a float mask ``(size, size)``."""
    m = np.zeros((size * 4, size * 4), np.uint8)  # 4x supersampling for smooth edges
    cv2.fillPoly(m, [np.round(points * 4).astype(np.int32)], 255, lineType=cv2.LINE_AA)
    return cv2.resize(m, (size, size), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0


def _smooth_noise(rng: np.random.Generator, size: int | tuple[int, int],
                  sigma: float | tuple[float, float]) -> np.ndarray:
    """Zero-mean, unit-std Gaussian-filtered noise ``(size, size)`` (or of the shape ``size``)."""
    n = rng.standard_normal((size, size) if np.isscalar(size) else tuple(size)).astype(np.float32)
    sx, sy = (sigma, sigma) if np.isscalar(sigma) else sigma
    n = cv2.GaussianBlur(n, (0, 0), sigmaX=float(sx), sigmaY=float(sy), borderType=cv2.BORDER_REFLECT)
    return n / (n.std() + 1e-6)


def _rotated_coords(size: int, centre: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates in a frame rotated by ``angle`` (radians) about ``centre``: (along, across)."""
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float32)
    dx, dy = xs - centre[0], ys - centre[1]
    c, s = np.cos(angle), np.sin(angle)
    return dx * c + dy * s, -dx * s + dy * c


def _rect(centre, w: float, h: float, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    return corners @ np.array([[c, s], [-s, c]]) + np.asarray(centre)


def _composite(img: np.ndarray, colour: np.ndarray | float, mask: np.ndarray) -> np.ndarray:
    m = mask[..., None]
    return img * (1 - m) + colour * m


# ---------------------------------------------------------------------------------------------------
# colours shared by both materials (so that colour alone cannot separate them)


def _shared_colour(rng: np.random.Generator, weights: dict[str, float]) -> tuple[str, np.ndarray]:
    names = list(weights)
    p = np.array([weights[n] for n in names])
    name = names[rng.choice(len(names), p=p / p.sum())]
    if name == "brown":
        return name, _hsv(rng.uniform(0.06, 0.11), rng.uniform(0.35, 0.65), rng.uniform(0.45, 0.8))
    if name == "white":
        return name, _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.08), rng.uniform(0.8, 0.97))
    if name == "lightblue":
        return name, _hsv(rng.uniform(0.52, 0.6), rng.uniform(0.15, 0.4), rng.uniform(0.75, 0.95))
    if name == "dark":
        return name, _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.5), rng.uniform(0.1, 0.3))
    return name, _hsv(rng.uniform(0, 1), rng.uniform(0.5, 0.95), rng.uniform(0.4, 0.95))  # "print"


def _background(rng: np.random.Generator, size: int) -> np.ndarray:
    """The wall behind the classification station: a tinted, shaded, slightly textured surface."""
    base = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.25), rng.uniform(0.25, 0.75))
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float32) / size
    g = 1 + rng.uniform(-0.25, 0.25) * (xs - 0.5) + rng.uniform(-0.25, 0.25) * (ys - 0.5)
    tex = 1 + rng.uniform(0.0, 0.05) * _smooth_noise(rng, size, rng.uniform(1, 6))
    return (base[None, None, :] * (g * tex)[..., None]).astype(np.float32)


# ---------------------------------------------------------------------------------------------------
# carton


def _carton_texture(rng: np.random.Generator, size: int, colour_name: str, angle: float) -> np.ndarray:
    """Multiplicative fibre + corrugation texture ``(size, size)`` around 1."""
    along, _ = _rotated_coords(size, np.array([size / 2, size / 2]), angle)
    fibre = _smooth_noise(rng, size, (rng.uniform(0.4, 0.8), rng.uniform(1.5, 3.5)))
    tex = 1 + rng.uniform(0.06, 0.12) * fibre
    if colour_name == "brown" or rng.random() < 0.7:  # corrugated board (of any colour) shows its flutes
        period = rng.uniform(3.0, 6.0)
        tex *= 1 + rng.uniform(0.04, 0.08) * np.sin(2 * np.pi * along / period)
    return tex.astype(np.float32)


def _draw_print(rng: np.random.Generator, canvas: np.ndarray, face: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Printing on a carton face: text rows, a logo, colour blocks (``face`` = its 4 corners)."""
    size = canvas.shape[0]
    layer = np.zeros((size, size), np.uint8)
    ink = np.zeros((size, size, 3), np.float32)
    o, u, v = face[0], face[1] - face[0], face[3] - face[0]
    for _ in range(rng.integers(1, 4)):  # colour blocks / stripes
        a0, b0 = rng.uniform(0, 0.7, 2)
        da, db = rng.uniform(0.1, 0.5, 2)
        q = np.array([o + u * a + v * b for a, b in ((a0, b0), (a0 + da, b0), (a0 + da, b0 + db), (a0, b0 + db))])
        col = _hsv(rng.uniform(0, 1), rng.uniform(0.3, 1), rng.uniform(0.2, 0.95))
        m = _poly_mask(q, size) * mask
        ink = _composite(ink, col, m)
        layer = np.maximum(layer, (m * 255).astype(np.uint8))
    rows = rng.integers(0, 6)
    dark = _hsv(rng.uniform(0, 1), rng.uniform(0, 0.6), rng.uniform(0.0, 0.3))
    for r in range(rows):  # "text": rows of short dashes
        b = 0.15 + 0.7 * r / max(rows, 1)
        a = rng.uniform(0.05, 0.2)
        while a < 0.9:
            wlen = rng.uniform(0.03, 0.12)
            p0, p1 = o + u * a + v * b, o + u * min(a + wlen, 0.95) + v * b
            m = np.zeros((size, size), np.uint8)
            cv2.line(m, tuple(np.round(p0).astype(int)), tuple(np.round(p1).astype(int)), 255,
                     int(rng.integers(1, 3)), lineType=cv2.LINE_AA)
            mf = m.astype(np.float32) / 255 * mask
            ink = _composite(ink, dark, mf)
            layer = np.maximum(layer, m)
            a += wlen + rng.uniform(0.02, 0.06)
    if rng.random() < 0.5:  # a logo
        c = o + u * rng.uniform(0.25, 0.75) + v * rng.uniform(0.25, 0.75)
        rad = rng.uniform(0.08, 0.2) * np.linalg.norm(u)
        m = np.zeros((size, size), np.uint8)
        cv2.circle(m, tuple(np.round(c).astype(int)), int(max(rad, 2)), 255, -1, lineType=cv2.LINE_AA)
        mf = m.astype(np.float32) / 255 * mask
        ink = _composite(ink, _hsv(rng.uniform(0, 1), rng.uniform(0.5, 1), rng.uniform(0.3, 0.9)), mf)
        layer = np.maximum(layer, m)
    a = layer.astype(np.float32)[..., None] / 255
    return canvas * (1 - a) + ink * a


def _draw_tape(rng: np.random.Generator, img: np.ndarray, face: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Packing tape along a face: translucent (tan or clear), glossy with a specular line."""
    size = img.shape[0]
    o, u, v = face[0], face[1] - face[0], face[3] - face[0]
    if rng.random() < 0.5:
        u, v, o = v, u, o
    b = rng.uniform(0.3, 0.7)
    half = rng.uniform(0.06, 0.12)
    q = np.array([o + v * (b - half) - u * 0.05, o + u * 1.05 + v * (b - half),
                  o + u * 1.05 + v * (b + half), o + v * (b + half) - u * 0.05])
    m = _poly_mask(q, size) * mask
    tan = rng.random() < 0.5
    colour = _hsv(rng.uniform(0.07, 0.11), rng.uniform(0.3, 0.6), rng.uniform(0.6, 0.9)) if tan else np.ones(3)
    alpha = rng.uniform(0.3, 0.6) if tan else rng.uniform(0.1, 0.25)
    img = _composite(img, colour, m * alpha)
    line = np.array([o + v * (b + half * 0.3), o + u + v * (b + half * 0.3)])
    sm = np.zeros((size, size), np.uint8)
    cv2.line(sm, tuple(np.round(line[0]).astype(int)), tuple(np.round(line[1]).astype(int)), 255, 1, cv2.LINE_AA)
    spec = cv2.GaussianBlur(sm.astype(np.float32) / 255, (0, 0), 1.0) * mask * rng.uniform(0.2, 0.6)
    return img + spec[..., None]


def _carton(rng: np.random.Generator, size: int, bg: np.ndarray) -> tuple[np.ndarray, str]:
    colour_name, colour = _shared_colour(rng, {"brown": 0.4, "white": 0.2, "lightblue": 0.2, "print": 0.16,
                                               "dark": 0.04})
    kind = rng.choice(["box", "gable", "flat"], p=[0.5, 0.2, 0.3])
    centre = np.array([size / 2, size / 2]) + rng.uniform(-15, 15, 2)
    angle = rng.uniform(-0.5, 0.5) + (np.pi / 2 if rng.random() < 0.3 else 0.0)
    w, h = rng.uniform(50, 105), rng.uniform(45, 110)
    front = _rect(centre, w, h, angle)
    faces = [front]
    shades = [rng.uniform(0.85, 1.05)]
    if kind == "box":  # two more visible faces, offset by a depth vector
        d = rng.uniform(10, 30) * np.array([rng.choice([-1, 1]), -1.0]) * np.array([1, rng.uniform(0.4, 1)])
        top = np.array([front[0], front[1], front[1] + d, front[0] + d])
        side_idx = (1, 2) if d[0] > 0 else (3, 0)
        a, b = front[side_idx[0]], front[side_idx[1]]
        side = np.array([a, b, b + d, a + d])
        faces += [top, side]
        shades += [rng.uniform(1.0, 1.25), rng.uniform(0.55, 0.8)]
    elif kind == "gable":  # milk/juice carton: roof and fin above the front face
        apex = (front[0] + front[1]) / 2 + (front[0] - front[3]) / np.linalg.norm(front[0] - front[3]) * w * 0.35
        faces.append(np.array([front[0], front[1], apex + (front[1] - front[0]) * 0.02, apex - (front[1] - front[0]) * 0.02]))
        shades.append(rng.uniform(1.0, 1.2))
    img = bg.copy()
    tex = _carton_texture(rng, size, colour_name, angle)
    for i, (face, shade) in enumerate(zip(faces, shades)):
        m = _poly_mask(face, size)
        face_img = np.broadcast_to(colour * shade, (size, size, 3)).astype(np.float32)
        if i == 0 and rng.random() < (0.8 if colour_name in ("white", "lightblue") else 0.5):
            face_img = _draw_print(rng, face_img, face, m)
        # fibre and flutes change the paper's brightness, visibly on dark and white board alike
        face_img = face_img * tex[..., None] + 0.35 * (tex[..., None] - 1)
        img = _composite(img, face_img, m)
        if i == 0 and rng.random() < 0.4:
            img = _draw_tape(rng, img, face, m)
    edge = np.zeros((size, size), np.uint8)  # creases and cut edges: thin darker lines
    for face in faces:
        cv2.polylines(edge, [np.round(face).astype(np.int32)], True, 255, 1, cv2.LINE_AA)
    img = img * (1 - rng.uniform(0.1, 0.3) * edge[..., None].astype(np.float32) / 255)
    return img, f"{kind}/{colour_name}"


# ---------------------------------------------------------------------------------------------------
# plastic


def _plastic_colour(rng: np.random.Generator) -> tuple[str, np.ndarray, float]:
    """(palette name, colour, opacity): clear plastics let the background through."""
    if rng.random() < 0.3:
        return "clear", _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.25), rng.uniform(0.7, 1.0)), rng.uniform(0.1, 0.35)
    name, colour = _shared_colour(rng, {"brown": 0.12, "white": 0.22, "lightblue": 0.2, "print": 0.36, "dark": 0.1})
    return name, colour, rng.uniform(0.8, 1.0)


def _bottle(rng, size, centre, angle) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mask, across-axis coordinate in [-1, 1], cap mask and label mask of a bottle."""
    length, radius = rng.uniform(70, 125), rng.uniform(15, 28)
    along, across = _rotated_coords(size, centre, angle)
    neck_r = radius * rng.uniform(0.3, 0.45)
    shoulder = length * rng.uniform(0.15, 0.3)
    body_end = length / 2 - shoulder
    # radius profile along the axis: round base, straight body, tapered shoulder, neck
    t = np.clip((along - body_end) / shoulder, 0, 1)
    prof = np.where(along < body_end, radius, radius + (neck_r - radius) * (0.5 - 0.5 * np.cos(np.pi * t)))
    base = -length / 2
    prof = np.where(along < base + radius * 0.4,
                    radius * np.sqrt(np.clip(1 - ((base + radius * 0.4 - along) / (radius * 0.4)) ** 2, 0, 1)), prof)
    neck_len = rng.uniform(6, 14)
    inside = (along > base) & (along < length / 2 + neck_len) & (np.abs(across) < prof)
    mask = cv2.GaussianBlur(inside.astype(np.float32), (0, 0), 0.6)
    u = np.clip(across / np.maximum(prof, 1e-3), -1, 1)
    cap = ((along > length / 2 + neck_len * 0.3) & (along < length / 2 + neck_len) & (np.abs(across) < neck_r * 1.25))
    label = np.zeros_like(mask)
    if rng.random() < 0.5:
        a0 = rng.uniform(-0.35, 0.0) * length
        label = ((along > a0) & (along < a0 + rng.uniform(0.2, 0.4) * length) & inside).astype(np.float32)
    return mask, u.astype(np.float32), cap.astype(np.float32), label


def _bag(rng, size, centre, angle) -> tuple[np.ndarray, np.ndarray]:
    """Mask and a smooth wrinkle field of a crumpled bag with an irregular outline."""
    theta = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    r = rng.uniform(35, 62) * (1 + sum(rng.uniform(0, 0.12) * np.sin(k * theta + rng.uniform(0, 6.3))
                                       for k in range(2, 7)))
    pts = centre + np.stack([r * np.cos(theta + angle) * rng.uniform(0.8, 1.2), r * np.sin(theta + angle)], 1)
    if rng.random() < 0.6:  # handles / knotted top
        tip = centre + np.array([np.cos(angle - np.pi / 2), np.sin(angle - np.pi / 2)]) * r.max() * 1.05
        k = int(np.argmin(np.linalg.norm(pts - tip, axis=1)))
        pts = np.insert(pts, k, tip, axis=0)
    mask = _poly_mask(pts, size)
    along, across = _rotated_coords(size, centre, angle + rng.uniform(-0.6, 0.6))
    wrinkles = np.sin(across / rng.uniform(3, 7) + 2.5 * _smooth_noise(rng, size, rng.uniform(4, 9)))
    wrinkles = 0.6 * wrinkles + 0.4 * _smooth_noise(rng, size, rng.uniform(2, 4))
    return mask, wrinkles.astype(np.float32)


def _tray(rng, size, centre, angle) -> tuple[np.ndarray, np.ndarray]:
    """Mask and rim mask of a rounded clamshell/tray."""
    w, h, rad = rng.uniform(60, 110), rng.uniform(45, 90), rng.uniform(10, 22)
    along, across = _rotated_coords(size, centre, angle)
    qx, qy = np.abs(along) - (w / 2 - rad), np.abs(across) - (h / 2 - rad)
    sdf = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0) - rad
    mask = np.clip(0.5 - sdf, 0, 1).astype(np.float32)
    inset = rng.uniform(5, 10)
    rim = np.exp(-((sdf + inset) ** 2) / 2.0) + np.exp(-(sdf + 1.5) ** 2 / 1.5)
    return mask, (rim * mask).astype(np.float32)


def _specular(rng: np.random.Generator, shape_field: np.ndarray, width: float) -> np.ndarray:
    return np.exp(-((shape_field - rng.uniform(-0.7, 0.7)) ** 2) / (2 * width**2)).astype(np.float32)


def _plastic(rng: np.random.Generator, size: int, bg: np.ndarray) -> tuple[np.ndarray, str]:
    kind = rng.choice(["bottle", "bag", "tray"], p=[0.45, 0.35, 0.2])
    colour_name, colour, opacity = _plastic_colour(rng)
    centre = np.array([size / 2, size / 2]) + rng.uniform(-15, 15, 2)
    angle = rng.uniform(-np.pi, np.pi)
    img = bg.copy()
    light = rng.uniform(0.6, 1.0)
    if kind == "bottle":
        mask, u, cap, label = _bottle(rng, size, centre, angle)
        shade = 0.45 + 0.55 * np.sqrt(np.clip(1 - u**2, 0, 1))  # cylinder seen side-on
        if rng.random() < 0.4:  # moulded ribs
            along, _ = _rotated_coords(size, centre, angle)
            shade *= 1 + 0.12 * np.sin(2 * np.pi * along / rng.uniform(5, 10))
        spec = _specular(rng, u, rng.uniform(0.05, 0.12)) * light
        if rng.random() < 0.6:
            spec += 0.5 * _specular(rng, u, rng.uniform(0.03, 0.07)) * light
        refr = u * rng.uniform(2, 6)  # clear bottles bend the background across their width
    elif kind == "bag":
        mask, wrinkles = _bag(rng, size, centre, angle)
        shade = 0.75 + 0.25 * wrinkles
        spec = np.clip(wrinkles - rng.uniform(0.5, 0.9), 0, None) * rng.uniform(1.0, 2.5) * light
        cap = label = np.zeros_like(mask)
        refr = wrinkles * rng.uniform(1, 3)
    else:
        mask, rim = _tray(rng, size, centre, angle)
        shade = 0.85 + 0.1 * _smooth_noise(rng, size, 8) - 0.25 * rim
        along, across = _rotated_coords(size, centre, angle)
        spec = rim * light * rng.uniform(0.4, 1.0)
        spec += _specular(rng, (along + across) / size * 3, rng.uniform(0.04, 0.1)) * light * 0.6 * mask
        cap = label = np.zeros_like(mask)
        refr = rim * 3
    body = colour[None, None, :] * shade[..., None]
    if colour_name == "clear":  # refracted background, tinted, seen through the plastic
        ys, xs = np.mgrid[0:size, 0:size].astype(np.float32)
        seen = cv2.remap(bg, xs + refr, ys + refr * 0.5, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        body = seen * (1 - opacity) * colour + body * opacity
        edge = cv2.morphologyEx((mask > 0.5).astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        body = body * (1 - 0.35 * edge[..., None])
    img = _composite(img, body.astype(np.float32), mask)
    if label.any():  # a printed paper label around a bottle
        lab = _shared_colour(rng, {"white": 0.4, "print": 0.6})[1] * (0.6 + 0.4 * shade[..., None])
        img = _composite(img, lab.astype(np.float32), label * mask)
        spec = spec * (1 - 0.7 * label)
    if cap.any():
        img = _composite(img, _hsv(rng.uniform(0, 1), rng.uniform(0.3, 1), rng.uniform(0.2, 0.9)) * 0.9, cap)
    img = img + (spec * mask)[..., None] * rng.uniform(0.6, 1.0)
    return img, f"{kind}/{colour_name}"


# ---------------------------------------------------------------------------------------------------
# shared camera effects


def _camera(rng: np.random.Generator, img: np.ndarray) -> np.ndarray:
    """Lighting (gain, colour temperature, gradient), sunlight glare, blur and sensor noise."""
    size = img.shape[0]
    gain = rng.uniform(0.65, 1.3)
    tint = 1 + rng.uniform(-0.08, 0.08, 3)
    ys, xs = np.mgrid[0:size, 0:size].astype(np.float32) / size
    grad = 1 + rng.uniform(-0.3, 0.3) * (xs - 0.5) + rng.uniform(-0.3, 0.3) * (ys - 0.5)
    img = img * (gain * grad)[..., None] * tint
    if rng.random() < 0.3:  # sunlight glare: a large, soft, saturating bright patch
        c = rng.uniform(0, size, 2)
        sigma = rng.uniform(15, 45)
        blob = np.exp(-((xs * size - c[0]) ** 2 + (ys * size - c[1]) ** 2) / (2 * sigma**2))
        img = img + (rng.uniform(0.5, 1.4) * blob)[..., None] * _hsv(rng.uniform(0.1, 0.16), rng.uniform(0, 0.2), 1)
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), rng.uniform(0.3, 0.7))
    img = img + rng.normal(0, rng.uniform(0.005, 0.025), img.shape)
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


RENDERERS: dict[str, Callable[[np.random.Generator, int, np.ndarray], tuple[np.ndarray, str]]] = {
    "carton": _carton,
    "plastic": _plastic,
}


def render_material_image(material: str, rng: np.random.Generator, size: int = IMAGE_SIZE) -> MaterialSample:
    """One image ``(size, size, 3)`` uint8 RGB of an object of ``material`` (a key of :data:`RENDERERS`)."""
    if material not in RENDERERS:
        raise ValueError(f"no image simulator for material {material!r}; simulated: {sorted(RENDERERS)}")
    scale = size / IMAGE_SIZE
    img, kind = RENDERERS[material](rng, IMAGE_SIZE, _background(rng, IMAGE_SIZE))
    out = _camera(rng, img)
    if scale != 1:
        out = cv2.resize(out, (size, size), interpolation=cv2.INTER_AREA)
    return MaterialSample(image=out, material=material, kind=kind)


#: ``studio``: this module's first simulator; ``photo``: :mod:`.material_photos` as a camera above a
#: platform sees them; ``framed``: the same, each picture framed on its object; ``rendered``:
#: :mod:`.material_render`'s 3-D objects path-traced by Mitsuba 3
STYLES = ("studio", "photo", "framed", "rendered")


def _renderer(style: str) -> Callable[[str, np.random.Generator, int], MaterialSample]:
    if style == "studio":
        return render_material_image
    if style == "photo":
        from graspkit.sim.material_photos import render_photo

        return render_photo
    if style == "framed":
        from graspkit.sim.material_photos import render_framed_photo

        return render_framed_photo
    if style == "rendered":
        from graspkit.sim.material_render import render_scene

        return render_scene
    raise ValueError(f"style: expected one of {', '.join(STYLES)}, got {style!r}")


def _draw_one(job: tuple[int, int, tuple[str, ...], int, str]) -> MaterialSample:
    """Picture ``i`` of ``(seed, style)``: the one place a picture is drawn from its index."""
    i, seed, materials, size, style = job
    return _renderer(style)(materials[i % len(materials)], np.random.default_rng([seed, i]), size)


def _in_processes(fn: Callable, jobs: Iterator, workers: int) -> Iterator:
    """``map(fn, jobs)`` in ``workers`` forked processes (they inherit the imported simulator instead
    of importing it again), results in the jobs' order."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        yield from pool.map(fn, jobs, chunksize=16)


def material_samples(n: int, seed: int, materials: tuple[str, ...] = MATERIALS,
                     size: int = IMAGE_SIZE, style: str = "studio", workers: int = 1) -> Iterator[MaterialSample]:
    """``n`` images, classes in turn (balanced); image ``i`` depends only on ``(seed, i)`` (and the style),
    so ``workers`` > 1 processes give the same images in the same order."""
    _renderer(style)  # an unknown style fails here, before any process starts
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    jobs = ((i, seed, tuple(materials), size, style) for i in range(n))
    yield from (map(_draw_one, jobs) if workers == 1 else _in_processes(_draw_one, jobs, workers))


def _write_one(job: tuple[Path, int, int, tuple[str, ...], str]) -> list[str]:
    """Draw picture ``i`` and write it (atomically); its ``index.csv`` row. A pure function of the job,
    so that any number of processes write the same files."""
    out, i, seed, materials, style = job
    s = _draw_one((i, seed, materials, IMAGE_SIZE, style))
    rel = Path(s.material) / f"{s.material}_{i:05d}.png"
    with atomic_path(out / rel) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(s.image, cv2.COLOR_RGB2BGR)):
            raise OSError(f"cannot write {out / rel}")
    return [rel.as_posix(), s.material, s.kind]


def write_material_dataset(out_dir: str | Path, n: int, seed: int, materials: tuple[str, ...] = MATERIALS,
                           progress: Callable[[Iterator], Iterator] | None = None, style: str = "studio",
                           workers: int = 1) -> Path:
    """Write ``n`` images as ``out_dir/<material>/<material>_<i>.png`` plus ``index.csv`` (file, class,
    kind) and ``dataset.json`` (simulator, style, n, seed).

    ``workers`` > 1 draws in that many processes; the files are the same whatever their number
    (picture ``i`` depends only on ``(seed, i)``). The folder-per-class layout is what
    :func:`graspkit.material.data.load_image_folder` reads.
    """
    out = Path(out_dir)
    _renderer(style)  # an unknown style fails here, before any process starts
    if workers < 1:
        raise ValueError(f"workers: expected at least 1, got {workers}")
    jobs = ((out, i, seed, tuple(materials), style) for i in range(n))
    if workers == 1:
        rows_it: Iterator[list[str]] = map(_write_one, jobs)
        rows = list(progress(rows_it) if progress else rows_it)
    else:
        rows_it = _in_processes(_write_one, jobs, workers)
        rows = list(progress(rows_it) if progress else rows_it)
    lines = ["file,class,kind"] + [",".join(r) for r in rows]
    write_text(out / "index.csv", "\n".join(lines) + "\n")
    write_json(out / "dataset.json", {"simulator": "graspkit.sim.material_images", "style": style, "n": n, "seed": seed,
                                      "classes": list(materials), "size": IMAGE_SIZE})
    log.info("wrote %d material images to %s", n, out)
    return out


__all__ = ["IMAGE_SIZE", "MATERIALS", "MaterialSample", "RENDERERS", "STYLES", "material_samples", "render_material_image",
           "write_material_dataset"]
