"""Path-traced photos of carton and plastic waste: the ``rendered`` style (issue 20).

The ``photo`` and ``framed`` styles (:mod:`.material_photos`) paint each object in 2-D: a clear
bottle is the background displaced across its axis, shading is a formula of the distance from the
axis, a shadow is a blurred copy of the mask. A network trained on them can learn those formulas
(a domain classifier tells them from real photos at AUC 0.90-0.92, docs/material.md). This style
builds each object as a 3-D mesh at its real size and lets Mitsuba 3 (a physically based renderer)
trace the light:

- **carton**: boxes (closed, or open with their four flaps standing at random angles, the
  board's inside showing), flat or curled sheets and panels folded once; two-sided diffuse board
  (printed board with a glossy coat) whose albedo is :mod:`.material_photos`' board (kraft, white,
  printed; fibre, ribs, print, labels, tape, marker, stains);
- **plastic**: bottles as surfaces of revolution (body, ribs, shoulder, neck, coloured cap; some
  crushed flat), clear ones double-walled dielectric (index 1.49, a faint tint) so that the board
  is refracted through them and their rims reflect; translucent white and coloured ones glossy;
  printed wrap-around labels; cups and tubs, clamshell trays, lids, crumpled bags and film (thin
  dielectric or glossy film);
- **scene**: the object lies on the support (:mod:`.material_photos`' backgrounds: white board,
  floor, conveyor belt, clutter) under a ceiling lamp of random size, place and colour, the
  room's light, and in some pictures a window's; the camera is framed on the object (its longer
  side spans :attr:`RenderOptions.object_extent` of the frame, with close-ups), looks down at a
  random tilt and roll, exposes automatically, and then the photo style's camera applies (white
  balance, vignetting, defocus, sensor noise, the 4:3 squash, JPEG).

Every range is a field of :class:`RenderOptions`; a picture is a pure function of ``(seed, index,
options)`` (Mitsuba's sampler is seeded from the picture's generator, and it traces on one thread:
see :func:`_mi`). One picture costs about 0.8 s on one core (16 samples per pixel, 48 for clear
plastic), 0.4 s a picture with two processes on two cores.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from graspkit.sim.material_images import IMAGE_SIZE, MaterialSample
from graspkit.sim.material_photos import (BACKGROUNDS, DEFAULT_OPTIONS, PhotoOptions, _background, _barcode,
                                          _board_colour, _camera, _carton_surface, _decorate_carton, _Frame, _hsv,
                                          _pick, _plastic_colour, _text_layer, check_weights, defocus_and_noise, jpeg)
from graspkit.sim.material_images import _smooth_noise as _noise

CARTON_KINDS = ("box", "sheet", "folded")
PLASTIC_KINDS = ("bottle", "cup", "tray", "lid", "bag")
PLASTIC_LOOKS = ("clear", "white", "coloured", "amber")
BOARDS = ("kraft", "white", "printed")
TEXTURE_PX = 256  #: side of each generated texture (board, label, support)


@dataclass(frozen=True)
class RenderOptions:
    """The ranges of the ``rendered`` style (every ``(lo, hi)`` is drawn uniformly per picture)."""

    carton_kinds: dict[str, float] = field(default_factory=lambda: {"box": 0.45, "sheet": 0.3, "folded": 0.25})
    boards: dict[str, float] = field(default_factory=lambda: {"kraft": 0.65, "white": 0.12, "printed": 0.23})
    plastic_kinds: dict[str, float] = field(default_factory=lambda: {"bottle": 0.4, "cup": 0.15, "tray": 0.15,
                                                                     "lid": 0.1, "bag": 0.2})
    plastics: dict[str, float] = field(default_factory=lambda: {"clear": 0.45, "white": 0.2, "coloured": 0.3,
                                                                "amber": 0.05})
    backgrounds: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_OPTIONS.backgrounds))
    #: share of the frame the object's longer side spans (as the image's bounding box of its
    #: projected mesh), and a share of close-ups where part of it fills the frame
    object_extent: tuple[float, float] = (0.45, 1.0)
    closeup_p: float = 0.2
    closeup_extent: tuple[float, float] = (1.0, 1.6)
    tilt_deg: tuple[float, float] = (0.0, 35.0)  #: the camera's angle from looking straight down
    fov_deg: tuple[float, float] = (35.0, 60.0)  #: horizontal field of view
    window_p: float = 0.2  #: share of pictures lit also by a bright window to one side
    spp: int = 16  #: samples per pixel (path tracing; the camera's noise is added after)
    #: samples per pixel multiplied by this when the object is clear (light reaches the support
    #: through clear plastic only along traced paths, which a few samples leave speckled)
    clear_spp_factor: int = 3
    denoise: float = 7.0  #: strength of the non-local-means filter on the traced picture (grey levels)
    max_depth: int = 10  #: light bounces traced (clear plastic needs several)
    #: the camera after the lens: white balance, vignetting, glare, defocus, noise, squash, JPEG
    #: (the photo style's ranges)
    camera: PhotoOptions = DEFAULT_OPTIONS

    def __post_init__(self) -> None:
        known = {"carton_kinds": CARTON_KINDS, "boards": BOARDS, "plastic_kinds": PLASTIC_KINDS,
                 "plastics": PLASTIC_LOOKS, "backgrounds": BACKGROUNDS}
        for name, names in known.items():
            check_weights(name, getattr(self, name), names)
        for name, lo_ok, hi_ok in (("object_extent", 0.05, 4), ("closeup_extent", 0.05, 4), ("tilt_deg", 0, 60),
                                   ("fov_deg", 10, 100)):
            lo, hi = getattr(self, name)
            if not lo_ok <= lo <= hi <= hi_ok:
                raise ValueError(f"{name}: expected {lo_ok} <= lo <= hi <= {hi_ok}, got {getattr(self, name)}")
        for name in ("closeup_p", "window_p"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}: expected a share in [0, 1], got {getattr(self, name)}")
        if not 1 <= self.spp <= 4096:
            raise ValueError(f"spp: expected 1-4096 samples per pixel, got {self.spp}")
        if not 1 <= self.clear_spp_factor <= 64:
            raise ValueError(f"clear_spp_factor: expected 1-64, got {self.clear_spp_factor}")
        if not 0 <= self.denoise <= 50:
            raise ValueError(f"denoise: expected 0-50 grey levels, got {self.denoise}")
        if not 1 <= self.max_depth <= 64:
            raise ValueError(f"max_depth: expected 1-64 bounces, got {self.max_depth}")


DEFAULT_RENDER_OPTIONS = RenderOptions()


# ---------------------------------------------------------------------------------------------------
# Mitsuba


def _mi():
    """Mitsuba 3 in its CPU variant (imported on first use: the other styles do not need it)."""
    import drjit as dr
    import mitsuba as mi

    if mi.variant() != "scalar_rgb":
        mi.set_variant("scalar_rgb")  # the JIT variants need a matching LLVM; scalar runs anywhere
    # one tracing thread, whoever chose the variant first (a program that set scalar_rgb itself
    # would otherwise keep Dr.Jit's default pool): with more, image blocks add their filter borders
    # into the film in the order the threads finish, and a picture differs by a grey level now and
    # then; the cores are used by processes instead (`material simulate --workers N`)
    if dr.thread_count() != 1:
        dr.set_thread_count(1)
    return mi, dr


@dataclass
class Part:
    """One mesh of the object: vertices ``(N, 3)`` metres, triangles ``(M, 3)``, texture coordinates
    ``(N, 2)`` or None, and the Mitsuba BSDF dictionary it is made of."""

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    bsdf: dict


def _mesh(mi, dr, name: str, part: Part):
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(part.bsdf)
    m = mi.Mesh(name, len(part.vertices), len(part.faces), props=props, has_vertex_normals=False,
                has_vertex_texcoords=part.uv is not None)
    p = mi.traverse(m)
    p["vertex_positions"] = dr.scalar.ArrayXf(np.ascontiguousarray(part.vertices, np.float32).ravel())
    p["faces"] = dr.scalar.ArrayXu(np.ascontiguousarray(part.faces, np.uint32).ravel())
    if part.uv is not None:
        p["vertex_texcoords"] = dr.scalar.ArrayXf(np.ascontiguousarray(part.uv, np.float32).ravel())
    p.update()
    return m


def _bitmap(image: np.ndarray) -> dict:
    """A texture from an sRGB float image (Mitsuba converts it to linear)."""
    import mitsuba as mi

    img = np.ascontiguousarray(np.clip(image, 0.0, 1.0).astype(np.float32))
    return {"type": "bitmap", "bitmap": mi.Bitmap(img, mi.Bitmap.PixelFormat.RGB), "raw": False,
            "wrap_mode": "mirror", "filter_type": "bilinear"}


def _linear(rgb) -> list[float]:
    """sRGB colour -> linear RGB (for constant reflectances)."""
    c = np.clip(np.asarray(rgb, np.float64), 0, 1)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).tolist()


def _srgb(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0, None)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


# ---------------------------------------------------------------------------------------------------
# geometry


def grid_surface(nu: int, nv: int, point) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A surface sampled on an ``nu x nv`` grid of ``(u, v)`` in [0, 1]: ``point(u, v) -> (..., 3)``.
    Returns vertices, triangles (counter-clockwise seen from where ``du x dv`` points) and uv."""
    u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
    V = np.asarray(point(u, v), np.float64).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    b, c, d = a + nv, a + nv + 1, a + 1
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return V, F, np.stack([u.ravel(), v.ravel()], 1)


def revolve(radius: np.ndarray, height: np.ndarray, n: int = 48, squash: float = 1.0,
            shape_exp: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A surface of revolution about z through the profile ``(radius[k], height[k])``, bottom to top,
    with normals pointing away from the axis; ``squash`` scales y (a crushed bottle), ``shape_exp``
    > 2 turns the circle into a rounded rectangle (a superellipse: trays)."""
    radius, height = np.asarray(radius, float), np.asarray(height, float)
    k = len(radius)

    def point(u, v):
        a = 2 * np.pi * u
        c, s = np.cos(a), np.sin(a)
        e = 2.0 / shape_exp
        cx, sy = np.sign(c) * np.abs(c) ** e, np.sign(s) * np.abs(s) ** e
        idx = v * (k - 1)
        r = np.interp(idx, np.arange(k), radius)
        z = np.interp(idx, np.arange(k), height)
        return np.stack([r * cx, r * sy * squash, z], -1)

    V, F, UV = grid_surface(n + 1, k, point)
    return V, F, UV


def flip(faces: np.ndarray) -> np.ndarray:
    """The same triangles facing the other way."""
    return faces[:, ::-1].copy()


def _rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    cz, sz, cy, sy, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def turned(parts: list[Part], R: np.ndarray, offset=0.0) -> list[Part]:
    """The parts rotated by ``R`` (3 x 3) about the origin, then moved by ``offset``."""
    return [Part(p.vertices @ R.T + offset, p.faces, p.uv, p.bsdf) for p in parts]


def rest_on_support(parts: list[Part], yaw: float) -> list[Part]:
    """Turn the object by ``yaw`` about z and lift it so that its lowest point touches z = 0 with its
    footprint centred on the origin."""
    R = _rotation(yaw)
    allv = np.concatenate([p.vertices for p in parts]) @ R.T
    lo, hi = allv.min(0), allv.max(0)
    off = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return turned(parts, R, off)


# ---------------------------------------------------------------------------------------------------
# materials


def _board_texture(rng: np.random.Generator, board: str, metres: float, parts: list[str]) -> tuple[np.ndarray, float]:
    """(albedo image, metres it spans) of a board: :mod:`.material_photos`' surface and decorations."""
    shape = (TEXTURE_PX, TEXTURE_PX)
    px_per_m = TEXTURE_PX / metres
    frame = _Frame(shape, np.array([TEXTURE_PX / 2, TEXTURE_PX / 2]), rng.uniform(0, np.pi))
    img = _carton_surface(rng, shape, frame, board, _board_colour(rng, board), px_per_m)
    img = _decorate_carton(rng, img, np.ones(shape, np.float32), frame, px_per_m, board, parts)
    return np.clip(img, 0, 1), metres


def _board_bsdf(rng: np.random.Generator, board: str, texture: np.ndarray, inside: np.ndarray | None = None) -> dict:
    """Two-sided board: the printed side glossy-coated; the other side (the inside of a box) plain."""
    outer = _bitmap(texture)
    if board == "printed" and rng.random() < 0.7:
        front = {"type": "roughplastic", "diffuse_reflectance": outer, "alpha": float(rng.uniform(0.08, 0.3)),
                 "int_ior": 1.5}
    else:
        front = {"type": "diffuse", "reflectance": outer}
    back_colour = inside if inside is not None else _board_colour(rng, "kraft") * rng.uniform(0.75, 0.95)
    return {"type": "twosided", "front": front,
            "back": {"type": "diffuse", "reflectance": {"type": "rgb", "value": _linear(back_colour)}}}


def _plastic_bsdf(rng: np.random.Generator, look: str, thin: bool) -> dict:
    """Clear plastic: dielectric (``thin``: a film, no offset); the rest glossy plastic of its colour."""
    colour = _plastic_colour(rng, look)
    if look == "clear":
        tint = np.clip(colour, 0, 1)
        bsdf: dict = {"type": "thindielectric" if thin else "dielectric", "int_ior": 1.49, "ext_ior": 1.0,
                      "specular_transmittance": {"type": "rgb", "value": _linear(tint)}}
        if not thin and rng.random() < 0.25:  # frosted
            bsdf = {"type": "roughdielectric", "int_ior": 1.49, "ext_ior": 1.0, "alpha": float(rng.uniform(0.05, 0.2)),
                    "specular_transmittance": {"type": "rgb", "value": _linear(tint)}}
        return bsdf
    bsdf = {"type": "roughplastic", "diffuse_reflectance": {"type": "rgb", "value": _linear(colour)},
            "alpha": float(rng.uniform(0.03, 0.25)), "int_ior": 1.49}
    return {"type": "twosided", "front": bsdf, "back": bsdf} if thin else bsdf


def _label_texture(rng: np.random.Generator) -> np.ndarray:
    """A printed label: a base colour, blocks of colour, dark or light text, sometimes a barcode."""
    shape = (TEXTURE_PX, TEXTURE_PX)
    base = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 1.0), rng.uniform(0.3, 1.0))
    img = np.ones(shape + (3,), np.float32) * base
    ys, xs = np.mgrid[0:TEXTURE_PX, 0:TEXTURE_PX]
    for _ in range(int(rng.integers(1, 5))):
        c, r = rng.uniform(0, TEXTURE_PX, 2), rng.uniform(20, 110)
        m = ((xs - c[0]) ** 2 + (ys - c[1]) ** 2 < r * r) if rng.random() < 0.5 else \
            ((np.abs(xs - c[0]) < r) & (np.abs(ys - c[1]) < r / 3))
        img[m] = _hsv(rng.uniform(0, 1), rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0))
    ink = _hsv(0, 0, rng.uniform(0.0, 0.2)) if rng.random() < 0.6 else _hsv(0, 0, 0.95)
    text = _text_layer(rng, shape, np.ones(shape, np.float32), rng.uniform(10, 30), int(rng.integers(2, 6)))
    img = img * (1 - text[..., None]) + ink * text[..., None]
    if rng.random() < 0.4:
        frame = _Frame(shape, np.array([TEXTURE_PX / 2, TEXTURE_PX / 2]), 0.0)
        label, bars = _barcode(rng, shape, frame, (rng.uniform(-60, 60), rng.uniform(-60, 60)), (80, 50))
        img = img * (1 - label[..., None]) + label[..., None] * 0.95
        img = img * (1 - bars[..., None] * 0.9)
    return np.clip(img, 0, 1)


# ---------------------------------------------------------------------------------------------------
# carton


def _box(rng: np.random.Generator, opts: RenderOptions, board: str, parts: list[str]) -> list[Part]:
    L = rng.uniform(0.1, 0.45)
    W = L * rng.uniform(0.5, 1.0)
    H = rng.uniform(0.05, 0.35)
    tex, span = _board_texture(rng, board, max(L, W, H) * rng.uniform(1.0, 1.5), parts)
    bsdf = _board_bsdf(rng, board, tex)
    x0, x1, y0, y1 = -L / 2, L / 2, -W / 2, W / 2
    open_top = rng.random() < 0.5
    # the faces (normal outwards): quads of corners, each with uv in metres / span
    quads = [((x0, y0, 0), (x1, y0, 0), (x1, y0, H), (x0, y0, H)),  # -y side
             ((x1, y1, 0), (x0, y1, 0), (x0, y1, H), (x1, y1, H)),  # +y
             ((x0, y1, 0), (x0, y0, 0), (x0, y0, H), (x0, y1, H)),  # -x
             ((x1, y0, 0), (x1, y1, 0), (x1, y1, H), (x1, y0, H))]  # +x
    if not open_top:
        quads.append(((x0, y0, H), (x1, y0, H), (x1, y1, H), (x0, y1, H)))
    else:  # four flaps hinged at the top edges, standing out at random angles; the inside's floor
        parts.append("open")
        quads.append(((x0, y0, 0.001), (x1, y0, 0.001), (x1, y1, 0.001), (x0, y1, 0.001)))
        edges = [((x0, y0), (x1, y0), np.array([0, -1.0])), ((x1, y1), (x0, y1), np.array([0, 1.0])),
                 ((x0, y1), (x0, y0), np.array([-1.0, 0])), ((x1, y0), (x1, y1), np.array([1.0, 0]))]
        for a, b, out in edges:
            depth = (W if out[1] != 0 else L) / 2 * rng.uniform(0.6, 1.0)
            ang = rng.uniform(0.2, 2.2)  # from upright (0) outwards; beyond pi/2 they hang
            d = np.array([out[0] * np.sin(ang), out[1] * np.sin(ang), np.cos(ang)]) * depth
            pa, pb = np.array([*a, H]), np.array([*b, H])
            quads.append((tuple(pa), tuple(pb), tuple(pb + d), tuple(pa + d)))
    V, F, UV = [], [], []
    for q in quads:
        q = np.array(q)
        base = len(V)
        e1, e2 = q[1] - q[0], q[3] - q[0]
        w1, w2 = np.linalg.norm(e1), np.linalg.norm(e2)
        off = rng.uniform(0, 1, 2)
        V.extend(q)
        UV.extend([off, off + [w1 / span, 0], off + [w1 / span, w2 / span], off + [0, w2 / span]])
        F.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]])
    return [Part(np.array(V), np.array(F), np.array(UV), bsdf)]


def _sheet(rng: np.random.Generator, opts: RenderOptions, board: str, parts: list[str], folded: bool) -> list[Part]:
    L = rng.uniform(0.12, 0.6)
    W = L * rng.uniform(0.4, 1.0)
    tex, span = _board_texture(rng, board, max(L, W) * rng.uniform(1.0, 1.3), parts)
    bsdf = _board_bsdf(rng, board, tex)
    curl = rng.uniform(-0.25, 0.25) / L if rng.random() < 0.5 else 0.0  # a gentle curve across
    fold_at, fold_ang = rng.uniform(0.3, 0.7), rng.uniform(0.3, 1.6)  # a panel folded up along a crease

    def point(u, v):
        x, y = (u - 0.5) * L, (v - 0.5) * W
        z = curl * (y ** 2) + 0.002
        if folded:
            xf = (fold_at - 0.5) * L
            beyond = np.maximum(x - xf, 0)
            x = np.where(x > xf, xf + beyond * np.cos(fold_ang), x)
            z = z + beyond * np.sin(fold_ang)
        return np.stack([x, y, z], -1)

    V, F, UV = grid_surface(24, 16, point)
    parts.append("crease" if folded else ("curled" if curl else "flat"))
    UV = UV * np.array([L, W]) / span
    return [Part(V, F, UV, bsdf)]


def _carton(rng: np.random.Generator, opts: RenderOptions, parts: list[str]) -> list[Part]:
    kind, board = _pick(rng, opts.carton_kinds), _pick(rng, opts.boards)
    parts += [kind, board]
    if kind == "box":
        return _box(rng, opts, board, parts)
    return _sheet(rng, opts, board, parts, folded=kind == "folded")


# ---------------------------------------------------------------------------------------------------
# plastic


def _bottle(rng: np.random.Generator, opts: RenderOptions, look: str, parts: list[str]) -> list[Part]:
    R = rng.uniform(0.025, 0.055)
    body = rng.uniform(0.1, 0.24)
    shoulder = rng.uniform(0.02, 0.06)
    neck_r = rng.uniform(0.011, 0.017)
    neck = rng.uniform(0.015, 0.03)
    z = np.concatenate([np.linspace(0, 0.006, 3), np.linspace(0.01, body, 20),
                        body + shoulder * np.linspace(0.1, 1, 8), body + shoulder + np.linspace(0.003, neck, 3)])
    r = np.concatenate([R * np.array([0.0, 0.85, 0.97]), np.full(20, R),
                        neck_r + (R - neck_r) * np.cos(np.linspace(0.1, 1, 8) * np.pi / 2), np.full(3, neck_r)])
    if rng.random() < 0.6:  # moulded rings along the body
        parts.append("ribs")
        inb = (z > 0.02) & (z < body - 0.01)
        r = r - inb * R * rng.uniform(0.03, 0.08) * (0.5 + 0.5 * np.cos(2 * np.pi * z / rng.uniform(0.012, 0.03)))
    squash = 1.0
    if rng.random() < 0.25:  # crushed
        squash = rng.uniform(0.35, 0.8)
        parts.append("crushed")
    thin = False
    bsdf = _plastic_bsdf(rng, look, thin)
    V, F, UV = revolve(r, z, 48, squash)
    out = [Part(V, F, UV, bsdf)]
    if bsdf["type"] in ("dielectric", "roughdielectric"):  # the wall's inside: air within plastic
        t = rng.uniform(0.0004, 0.001)
        Vi, Fi, _ = revolve(np.maximum(r - t, 0.0), np.clip(z, t, None), 48, squash)
        out.append(Part(Vi, flip(Fi), None, bsdf))
    cap_h = rng.uniform(0.012, 0.022)
    top = z[-1]
    cz = np.array([top - 0.004, top - 0.004, top + cap_h, top + cap_h])
    cr = np.array([0.0, neck_r * 1.2, neck_r * 1.2, 0.0])
    Vc, Fc, _ = revolve(cr, cz, 32, squash if squash > 0.7 else 1.0)
    cap = {"type": "roughplastic", "diffuse_reflectance": {"type": "rgb", "value": _linear(_plastic_colour(rng, "coloured"))},
           "alpha": 0.15}
    out.append(Part(Vc, Fc, None, cap))
    if rng.random() < 0.65:  # a printed label round the body
        parts.append("label")
        z0 = rng.uniform(0.15, 0.4) * body
        z1 = min(body - 0.005, z0 + rng.uniform(0.25, 0.6) * body)
        lz = np.linspace(z0, z1, 6)
        lr = np.interp(lz, z, r) + 0.0006
        Vl, Fl, UVl = revolve(lr, lz, 48, squash)
        out.append(Part(Vl, Fl, UVl * np.array([rng.uniform(1, 2.5), 1]),
                        {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": _bitmap(_label_texture(rng))}}))
    lying = rng.random() < 0.85
    if lying:
        out = turned(out, _rotation(0.0, np.pi / 2))
    parts.append("lying" if lying else "standing")
    return out


def _cup(rng: np.random.Generator, opts: RenderOptions, look: str, parts: list[str]) -> list[Part]:
    r0 = rng.uniform(0.02, 0.05)
    r1 = r0 * rng.uniform(1.1, 1.5)
    h = rng.uniform(0.04, 0.14)
    z = np.concatenate([[0.0, 0.0], np.linspace(0.0, h, 10)])
    r = np.concatenate([[0.0, r0 * 0.95], np.linspace(r0, r1, 10)])
    bsdf = _plastic_bsdf(rng, look, thin=True)
    V, F, UV = revolve(r, z, 48)
    out = [Part(V, F, UV, bsdf)]
    rim = revolve(np.array([r1, r1 + 0.003, r1 + 0.003]), np.array([h, h, h - 0.004]), 48)
    out.append(Part(rim[0], rim[1], None, bsdf))
    if rng.random() < 0.4:
        out = turned(out, _rotation(0.0, np.pi / 2 + rng.uniform(-0.3, 0.3)))  # on its side
        parts.append("on its side")
    return out


def _tray(rng: np.random.Generator, opts: RenderOptions, look: str, parts: list[str]) -> list[Part]:
    a = rng.uniform(0.05, 0.12)
    h = rng.uniform(0.015, 0.06)
    r = np.array([0.0, a * 0.85, a * 0.87, a, a * 1.12, a * 1.12])
    z = np.array([0.0, 0.0, 0.002, h, h, h - 0.003])
    bsdf = _plastic_bsdf(rng, look, thin=True)
    V, F, UV = revolve(r, z, 64, squash=rng.uniform(0.55, 1.0), shape_exp=rng.uniform(3, 8))
    out = [Part(V, F, UV, bsdf)]
    if rng.random() < 0.5:  # a price sticker on its floor
        parts.append("price sticker")
        s = rng.uniform(0.025, 0.045)
        q = np.array([[-s, -s * 0.6, 0.0], [s, -s * 0.6, 0.0], [s, s * 0.6, 0.0], [-s, s * 0.6, 0.0]]) + [0, 0, 0.0015]
        out.append(Part(q, np.array([[0, 1, 2], [0, 2, 3]]), np.array([[0, 0], [1, 0], [1, 1], [0, 1]]) * 0.5,
                        {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": _bitmap(_label_texture(rng))}}))
    if rng.random() < 0.5:  # upside down
        out = turned(out, _rotation(0.0, np.pi))
    return out


def _lid(rng: np.random.Generator, opts: RenderOptions, look: str, parts: list[str]) -> list[Part]:
    R = rng.uniform(0.03, 0.08)
    h = rng.uniform(0.006, 0.02)
    ridges = int(rng.integers(0, 4))
    rr = np.linspace(0, R * 0.9, 12)
    zz = h + 0.002 * np.sin(rr / R * np.pi * 2 * ridges) if ridges else np.full(12, h)
    r = np.concatenate([rr, [R, R]])
    z = np.concatenate([zz, [h, 0.0]])
    bsdf = _plastic_bsdf(rng, look, thin=True)
    V, F, UV = revolve(r, z, 64)
    return [Part(V, flip(F), UV, bsdf)]  # the profile runs over the top outwards: flip to face up


def _bag(rng: np.random.Generator, opts: RenderOptions, look: str, parts: list[str]) -> list[Part]:
    size = rng.uniform(0.12, 0.4)
    amp = size * rng.uniform(0.04, 0.15)
    n = 28
    wr = np.random.default_rng(int(rng.integers(2**31)))
    bumps = _noise(wr, (n, n), rng.uniform(2.0, 5.0)) + 0.5 * _noise(wr, (n, n), rng.uniform(0.8, 1.5))
    edge = _noise(wr, (1, 64), 4.0).ravel()
    bsdf = _plastic_bsdf(rng, look, thin=True)
    aspect = rng.uniform(0.5, 1.0)

    def point(u, v):
        x, y = (u - 0.5) * size, (v - 0.5) * size * aspect
        ang = np.arctan2(y, x)
        k = ((ang + np.pi) / (2 * np.pi) * 63).astype(int)
        shrink = 1 - 0.25 * np.clip(np.abs(edge[k]), 0, 1) * (np.hypot(u - 0.5, v - 0.5) * 2) ** 2
        iu, iv = (u * (n - 1)).astype(int), (v * (n - 1)).astype(int)
        z = amp * (1.2 + bumps[iu, iv] * 0.8) * (1 - (2 * np.abs(u - 0.5)) ** 3) * (1 - (2 * np.abs(v - 0.5)) ** 3)
        return np.stack([x * shrink, y * shrink, np.maximum(z, 0.001)], -1)

    V, F, UV = grid_surface(n, n, point)
    return [Part(V, F, UV, bsdf)]


_PLASTIC = {"bottle": _bottle, "cup": _cup, "tray": _tray, "lid": _lid, "bag": _bag}


def _plastic(rng: np.random.Generator, opts: RenderOptions, parts: list[str]) -> list[Part]:
    kind, look = _pick(rng, opts.plastic_kinds), _pick(rng, opts.plastics)
    parts += [kind, look]
    return _PLASTIC[kind](rng, opts, look, parts)


BUILDERS = {"carton": _carton, "plastic": _plastic}


# ---------------------------------------------------------------------------------------------------
# camera and scene


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-to-world rotation (columns: right, up, forward) of a camera at ``eye`` looking at ``target``."""
    f = target - eye
    f = f / np.linalg.norm(f)
    r = np.cross(up, f)
    r = r / np.linalg.norm(r)
    return np.stack([r, np.cross(f, r), f], 1)


def project(points: np.ndarray, eye: np.ndarray, R: np.ndarray, fov_deg: float, aspect: float) -> np.ndarray:
    """Pinhole projection of world ``points`` to normalised image coordinates: x in [-1, 1] across
    the width, y in [-1/aspect, 1/aspect]; points behind the camera come out as nan."""
    c = (points - eye) @ R
    f = 1.0 / np.tan(np.radians(fov_deg) / 2)
    z = np.where(c[:, 2] > 1e-6, c[:, 2], np.nan)
    return np.stack([f * c[:, 0] / z, f * c[:, 1] / z], 1)


def frame_extent(points: np.ndarray, eye: np.ndarray, R: np.ndarray, fov_deg: float, aspect: float) -> float:
    """The longer side of the image box round ``points`` as a share of the frame's side along it."""
    p = project(points, eye, R, fov_deg, aspect)
    span = np.nanmax(p, 0) - np.nanmin(p, 0)
    return float(max(span[0] / 2, span[1] * aspect / 2))


def place_camera(rng: np.random.Generator, points: np.ndarray, extent: float, opts: RenderOptions,
                 aspect: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(eye, target, up, fov) of a camera framed so that ``points`` span ``extent`` of the frame."""
    fov = rng.uniform(*opts.fov_deg)
    tilt, az, roll = np.radians(rng.uniform(*opts.tilt_deg)), rng.uniform(0, 2 * np.pi), rng.uniform(0, 2 * np.pi)
    size = float(np.max(points.max(0) - points.min(0)))
    target = np.array([0.0, 0.0, 0.3 * float(points[:, 2].max())])
    target[:2] += rng.normal(0, 0.08, 2) * size / max(extent, 0.3)
    direction = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
    up = np.array([np.cos(roll), np.sin(roll), 0.0])
    dist = size / (extent * 2 * np.tan(np.radians(fov) / 2)) + float(points[:, 2].max())
    for _ in range(3):  # the seen extent shrinks about as 1 / distance
        eye = target + dist * direction
        R = look_at(eye, target, up)
        seen = frame_extent(points, eye, R, fov, aspect)
        if not np.isfinite(seen) or seen <= 0:
            break
        clearance = float(points[:, 2].max()) + 0.02
        dist = max(clearance + 0.03, (dist - clearance) * seen / extent + clearance)
    return target + dist * direction, target, up, float(fov)


def _scene_dict(rng: np.random.Generator, parts: list[Part], opts: RenderOptions, bg_kind: str, width: int,
                height: int, mi, dr) -> dict:
    pts = np.concatenate([p.vertices for p in parts])
    extent = rng.uniform(*(opts.closeup_extent if rng.random() < opts.closeup_p else opts.object_extent))
    eye, target, up, fov = place_camera(rng, pts, extent, opts, width / height)
    T = mi.ScalarTransform4f
    dist = float(np.linalg.norm(eye - target))
    seen_w = 2 * dist * np.tan(np.radians(fov) / 2)  # the frame's width at the object
    support = _background(rng, (TEXTURE_PX, TEXTURE_PX), bg_kind)
    half = 1.6 * seen_w
    scene: dict = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": opts.max_depth},
        "sensor": {"type": "perspective", "fov": fov, "fov_axis": "x",
                   "to_world": T().look_at(origin=eye.tolist(), target=target.tolist(), up=up.tolist()),
                   "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "gaussian"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": opts.spp}},
        "support": {"type": "rectangle", "to_world": T().translate([float(target[0]), float(target[1]), 0.0]).scale([half, half, 1.0]),
                    "bsdf": {"type": "diffuse", "reflectance": _bitmap(support)}},
        "beyond": {"type": "rectangle", "to_world": T().translate([0.0, 0.0, -0.002]).scale([20.0, 20.0, 1.0]),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": _linear(
                       _hsv(rng.uniform(0, 1), rng.uniform(0, 0.2), rng.uniform(0.2, 0.7)))}}},
    }
    # a ceiling lamp: warm or cool, large (a panel) or small (a bulb), anywhere overhead
    warm = rng.uniform(-0.25, 0.2)
    lamp_rgb = np.array([1 + warm, 1.0, 1 - warm]) * rng.uniform(0.8, 1.2)
    lamp_h = max(rng.uniform(1.2, 2.5), float(eye[2]) + 0.3)  # above the camera: never between it and the object
    lamp_size = rng.uniform(0.8, 2.0)  # ceiling panels: large sources (small bright ones leave clear plastic speckled)
    lamp_at = np.array([*rng.uniform(-1.2, 1.2, 2), lamp_h])
    power = rng.uniform(1.0, 4.0) * (lamp_h / lamp_size) ** 2  # about the same light at the object, whatever its size
    scene["lamp"] = {"type": "rectangle", "to_world": T().translate(lamp_at.tolist()).rotate([1, 0, 0], 180).scale(
        [lamp_size / 2, lamp_size / 2, 1.0]), "emitter": {"type": "area", "radiance": {"type": "rgb", "value": (lamp_rgb * power).tolist()}}}
    room = rng.uniform(0.5, 1.5)  # the room's light, all round: it also lights what clear plastic shadows
    tint = rng.uniform(-0.1, 0.1)
    scene["room"] = {"type": "constant", "radiance": {"type": "rgb", "value": [room * (1 + tint), room, room * (1 - tint)]}}
    if rng.random() < opts.window_p:  # daylight from a window to one side: bright, bluish, low
        a = rng.uniform(0, 2 * np.pi)
        at = np.array([3.0 * np.cos(a), 3.0 * np.sin(a), rng.uniform(0.8, 2.0)])
        # a rectangle emits along its +z: look_at turns +z towards the object
        scene["window"] = {"type": "rectangle", "to_world": T().look_at(origin=at.tolist(), target=[0.0, 0.0, 0.0],
                                                                      up=[0.0, 0.0, 1.0]) @ T().scale([1.2, 1.6, 1.0]),
                           "emitter": {"type": "area", "radiance": {"type": "rgb", "value": (
                               np.array([0.9, 0.97, 1.1]) * rng.uniform(4, 12)).tolist()}}}
    for k, part in enumerate(parts):
        scene[f"part{k}"] = _mesh(mi, dr, f"part{k}", part)
    return scene


def despeckle(linear: np.ndarray, ratio: float = 3.0) -> np.ndarray:
    """Fireflies out: a pixel brighter than ``ratio`` times its 3 x 3 neighbourhood's median (plus a
    floor) is a path that found the lamp by chance, not an image feature; it takes the median."""
    med = cv2.medianBlur(linear.astype(np.float32), 3).astype(np.float64)
    lum, mlum = linear.sum(-1), med.sum(-1)
    bad = lum > ratio * mlum + 0.05 * float(np.median(lum))
    out = linear.copy()
    out[bad] = med[bad]
    return out


def _expose(linear: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Automatic exposure: the 95th percentile of luminance to 0.65-0.95 of white, then sRGB (the
    camera's gain, glare and vignetting follow, as in the photo style)."""
    lum = linear @ np.array([0.2126, 0.7152, 0.0722])
    ref = float(np.percentile(lum, 95))
    if not ref > 1e-5:  # no light reached the camera: a scene the simulator got wrong, not a picture
        raise RuntimeError("rendered picture is black (no light reached the camera)")
    return _srgb(linear * (rng.uniform(0.65, 0.95) / max(ref, 1e-6)))


def render_scene(material: str, rng: np.random.Generator, size: int = IMAGE_SIZE,
                 options: RenderOptions = DEFAULT_RENDER_OPTIONS) -> MaterialSample:
    """One ``(size, size, 3)`` uint8 RGB path-traced photo of a ``material`` object."""
    if material not in BUILDERS:
        raise ValueError(f"no rendered simulator for material {material!r}; simulated: {sorted(BUILDERS)}")
    mi, dr = _mi()
    cam = options.camera
    squash = rng.random() < cam.squash_p
    height = size
    width = int(round(size * 4 / 3)) if squash else size
    parts_desc: list[str] = []
    parts = rest_on_support(BUILDERS[material](rng, options, parts_desc), rng.uniform(0, 2 * np.pi))
    bg_kind = _pick(rng, options.backgrounds)
    scene = mi.load_dict(_scene_dict(rng, parts, options, bg_kind, width, height, mi, dr))
    clear = any("dielectric" in p.bsdf["type"] for p in parts)
    spp = options.spp * (options.clear_spp_factor if clear else 1)
    linear = np.array(mi.render(scene, seed=int(rng.integers(2**31)), spp=spp), np.float64)[..., :3]
    img = _expose(despeckle(np.nan_to_num(linear, nan=0.0, posinf=0.0)), rng)
    # the path tracer's own noise (a few samples per pixel) is not a camera's: filtered out before the
    # camera's noise is added (non-local means keeps edges and print)
    img = cv2.fastNlMeansDenoisingColored((np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8), None,
                                          options.denoise, options.denoise, 3, 9).astype(np.float32) / 255.0
    img = _camera(rng, img, cam)
    img = defocus_and_noise(rng, img, cam)
    out = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
    if squash:
        out = cv2.resize(out, (size, size), interpolation=cv2.INTER_AREA)
    out = jpeg(rng, out, cam)
    return MaterialSample(image=np.ascontiguousarray(out), material=material, kind="/".join(parts_desc + [bg_kind]))


__all__ = ["BUILDERS", "DEFAULT_RENDER_OPTIONS", "Part", "RenderOptions", "despeckle", "frame_extent", "grid_surface", "look_at",
           "place_camera", "project", "render_scene", "rest_on_support", "revolve", "turned"]
