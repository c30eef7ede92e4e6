"""Photos of carton and plastic waste as a camera above a sorting platform takes them (issue 20).

The first material simulator (:mod:`graspkit.sim.material_images`, style ``studio``) drew both
classes from one palette on dark tinted walls so that colour could be no shortcut; on real photos a
model trained on it is at chance, because what separates the real classes is just what it hid
(``benchmarks/material_gap.py``, docs/material.md): real cardboard is mostly kraft brown,
corrugated, printed with dark ink and taped, and often fills the frame; real plastic is clear,
white or brightly coloured, smaller than the frame, with labels, caps and specular highlights,
and both lie on a bright board under indoor light. This style draws those materials physically,
at their real sizes under a camera whose field of view is :attr:`PhotoOptions.field_of_view_m`
wide, so that framing follows from the objects' sizes rather than from the class:

- **carton**: flat sheets and panels (close-ups that fill the frame), boxes with two or three faces
  and open flaps, torn pieces; kraft (most), white-lined and printed (cereal / yogurt) board;
  fibre texture and corrugation ribs, flute layers at cut edges, folds, packing tape (tan or clear,
  glossy), dark printed text and numbers, barcodes, labels, handwriting, stains;
- **plastic**: bottles (clear with the background refracted through them, white HDPE, coloured,
  amber), with caps, ribs and printed labels; lids; clear clamshell trays; cups and tubs; crumpled
  bags and film; specular highlights, Fresnel rims, price stickers;
- **scene and camera**: a white board, floor, conveyor belt or clutter behind (both classes share
  the backgrounds), cast shadows, indoor lighting (gain, gradient, colour temperature, vignetting,
  rarely glare), white balance, defocus, sensor noise, an optional 4:3 -> square squash (as public
  copies of photo sets are resized) and JPEG compression.

With ``framing="object"`` (the ``framed`` style, :data:`FRAMED_OPTIONS`) each object is measured
first and drawn so that its longer side spans a drawn share of the frame, whatever its size and
class, as a person photographing it or a robot holding it before a camera frames it: the
platform camera makes plastics cover a median 10 % of the frame and cartons 48 %, a scale cue
this framing removes (``benchmarks/material_framing.py``).

Every range is a field of :class:`PhotoOptions`; an image is a pure function of
``(seed, index, options)``. Drawing happens at twice the output size and is reduced by area
averaging, so edges are anti-aliased.
"""

from __future__ import annotations

import colorsys
import string
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from graspkit.sim.material_images import IMAGE_SIZE, MaterialSample
from graspkit.sim.material_images import _composite as _over, _smooth_noise as _noise  # the same drawing helpers

BACKGROUNDS = ("white", "floor", "conveyor", "clutter")
FRAMINGS = ("platform", "object")
#: the width (metres) of the view in which an object is first drawn to measure it for ``object``
#: framing: wide enough that the largest panel (0.9 m, turned) lies inside it
PROBE_VIEW_M = 1.5


def check_weights(name: str, weights: dict[str, float], known: tuple[str, ...]) -> None:
    """A weight table of an options class: only ``known`` keys, non-negative weights, a positive sum."""
    bad = [k for k in weights if k not in known]
    if bad:
        raise ValueError(f"{name}: unknown {bad[0]!r}; expected some of {', '.join(known)}")
    if not weights or any(not (v >= 0) for v in weights.values()) or sum(weights.values()) <= 0:
        raise ValueError(f"{name}: expected non-negative weights with a positive sum, got {weights}")


@dataclass(frozen=True)
class PhotoOptions:
    """The ranges of the ``photo`` style (every ``(lo, hi)`` is drawn uniformly per image)."""

    #: background weights (white board, floor, conveyor belt, clutter around the object)
    backgrounds: dict[str, float] = field(default_factory=lambda: {"white": 0.55, "floor": 0.15, "conveyor": 0.15,
                                                                   "clutter": 0.15})
    field_of_view_m: tuple[float, float] = (0.25, 0.6)  #: width the camera sees at the platform, metres
    carton_kinds: dict[str, float] = field(default_factory=lambda: {"sheet": 0.4, "box": 0.35, "torn": 0.25})
    #: board kinds: kraft (brown), white-lined (white outer ply), printed (consumer packaging)
    boards: dict[str, float] = field(default_factory=lambda: {"kraft": 0.65, "white": 0.12, "printed": 0.23})
    plastic_kinds: dict[str, float] = field(default_factory=lambda: {"bottle": 0.38, "lid": 0.12, "tray": 0.16,
                                                                     "cup": 0.14, "bag": 0.2})
    #: plastic looks: clear (the background refracted through it), translucent white, coloured, amber
    plastics: dict[str, float] = field(default_factory=lambda: {"clear": 0.45, "white": 0.2, "coloured": 0.3,
                                                                "amber": 0.05})
    gain: tuple[float, float] = (0.65, 1.2)  #: overall exposure
    colour_temperature: tuple[float, float] = (-0.12, 0.12)  #: red up / blue down (warm) or the reverse
    green_tint: tuple[float, float] = (-0.04, 0.04)
    vignetting: tuple[float, float] = (0.0, 0.35)  #: corner darkening
    glare_p: float = 0.08  #: share of pictures with a sunlight glare patch
    shadow_p: float = 0.85  #: share of pictures where the object casts a shadow
    blur_px: tuple[float, float] = (0.2, 1.2)  #: Gaussian defocus sigma at the output size
    noise: tuple[float, float] = (0.004, 0.03)  #: sensor noise std (of 1)
    squash_p: float = 0.5  #: share drawn 4:3 and resized to a square (public photo sets were)
    jpeg_p: float = 0.85  #: share of pictures JPEG-compressed
    jpeg_quality: tuple[int, int] = (45, 95)
    #: the least share of the frame the object covers: a classification camera is framed on the
    #: object (paper 001 holds it in front of the webcam), so a smaller one is drawn again, zoomed in
    min_object_share: float = 0.05
    #: how the picture is framed: ``platform``: a fixed camera seeing :attr:`field_of_view_m`, so a
    #: small object covers little of the frame; ``object``: the camera (or the person holding it)
    #: frames the object, whatever its size, so that its longer side spans
    #: :attr:`object_extent` of the frame, or :attr:`closeup_extent` (part of it fills the frame) in a
    #: share :attr:`closeup_p` of the pictures, the same for every class
    framing: str = "platform"
    object_extent: tuple[float, float] = (0.45, 1.0)
    closeup_p: float = 0.2
    closeup_extent: tuple[float, float] = (1.0, 1.8)

    def __post_init__(self) -> None:
        known = {"backgrounds": BACKGROUNDS, "carton_kinds": ("sheet", "box", "torn"),
                 "boards": ("kraft", "white", "printed"), "plastic_kinds": ("bottle", "lid", "tray", "cup", "bag"),
                 "plastics": ("clear", "white", "coloured", "amber")}
        for name, names in known.items():
            check_weights(name, getattr(self, name), names)
        if self.framing not in FRAMINGS:
            raise ValueError(f"framing: expected one of {', '.join(FRAMINGS)}, got {self.framing!r}")
        for name in ("object_extent", "closeup_extent"):
            lo, hi = getattr(self, name)
            if not 0.05 <= lo <= hi <= 4:
                raise ValueError(f"{name}: expected 0.05 <= lo <= hi <= 4 (frames), got {getattr(self, name)}")
        for name in ("glare_p", "shadow_p", "squash_p", "jpeg_p", "min_object_share", "closeup_p"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name}: expected a share in [0, 1], got {getattr(self, name)}")
        lo, hi = self.jpeg_quality
        if not 1 <= lo <= hi <= 100:
            raise ValueError(f"jpeg_quality: expected 1 <= lo <= hi <= 100, got {self.jpeg_quality}")

    def only(self, **weights: dict[str, float]) -> "PhotoOptions":
        """A copy with some weight tables replaced (``opts.only(backgrounds={"white": 1})``)."""
        return replace(self, **weights)


DEFAULT_OPTIONS = PhotoOptions()
#: the ``framed`` style: the photo style with every picture framed on its object (docs/material.md)
FRAMED_OPTIONS = PhotoOptions(framing="object")


# ---------------------------------------------------------------------------------------------------
# drawing helpers: float RGB images in [0, 1] (H, W, 3), masks (H, W) in [0, 1]


def _pick(rng: np.random.Generator, weights: dict[str, float]) -> str:
    names = list(weights)
    p = np.array([weights[n] for n in names], float)
    return names[rng.choice(len(names), p=p / p.sum())]


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1))), np.float32)


def _poly(points: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.round(points * 4).astype(np.int32)], 255, lineType=cv2.LINE_AA, shift=2)
    return m.astype(np.float32) / 255.0


class _Frame:
    """Pixel coordinates of the canvas in an object's frame: ``u`` along its axis, ``v`` across."""

    def __init__(self, shape: tuple[int, int], centre: np.ndarray, angle: float) -> None:
        ys, xs = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float32)
        dx, dy = xs - centre[0], ys - centre[1]
        c, s = np.cos(angle), np.sin(angle)
        self.u, self.v = dx * c + dy * s, -dx * s + dy * c
        self.centre, self.angle, self.c, self.s = np.asarray(centre, np.float32), angle, c, s

    def to_canvas(self, uv: np.ndarray) -> np.ndarray:
        """``(K, 2)`` object-frame points -> canvas ``(x, y)``."""
        uv = np.asarray(uv, np.float32)
        return np.stack([uv[:, 0] * self.c - uv[:, 1] * self.s, uv[:, 0] * self.s + uv[:, 1] * self.c], 1) + self.centre


_WORDS = ["THIS SIDE UP", "FRAGILE", "HANDLE WITH CARE", "KEEP DRY", "MADE IN", "NET WT", "RECYCLABLE", "LOT",
          "BOX", "PF-014/1", "DSP-KY-113", "CORRUGATED", "BEST BEFORE", "ORGANIC", "FRESH", "PREMIUM", "NO."]


def _random_text(rng: np.random.Generator) -> str:
    r = rng.random()
    if r < 0.35:
        return str(rng.choice(_WORDS))
    if r < 0.65:  # dimensions and codes, as printed on shipping boxes
        a, b = rng.integers(4, 30, 2)
        return f"{a} {rng.integers(1, 8)}/8 x {b} {rng.integers(1, 8)}/8" if rng.random() < 0.5 else \
            "".join(rng.choice(list(string.ascii_uppercase + string.digits), int(rng.integers(4, 10))))
    n = int(rng.integers(3, 12))
    return "".join(rng.choice(list(string.ascii_uppercase + "  "), n)).strip() or "A"


def _text_layer(rng: np.random.Generator, shape: tuple[int, int], region: np.ndarray, scale_px: float,
                lines: int) -> np.ndarray:
    """A mask of ``lines`` rows of printed text placed over ``region`` (a mask), rotated like it."""
    h, w = shape
    layer = np.zeros((h, w), np.uint8)
    ys, xs = np.nonzero(region > 0.5)
    if len(xs) == 0:
        return layer.astype(np.float32)
    fonts = [cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_TRIPLEX, cv2.FONT_HERSHEY_PLAIN,
             cv2.FONT_HERSHEY_COMPLEX]
    for _ in range(lines):
        k = int(rng.integers(len(xs)))
        font = fonts[int(rng.integers(len(fonts)))]
        size = scale_px * rng.uniform(0.6, 2.2) / 22.0
        thick = max(1, int(round(size * rng.uniform(1.2, 3.0))))
        cv2.putText(layer, _random_text(rng), (int(xs[k]) - int(rng.integers(0, 60)), int(ys[k])), font, size, 255,
                    thick, cv2.LINE_AA)
    angle = rng.choice([0.0, 90.0, -90.0]) + rng.uniform(-12, 12)
    M = cv2.getRotationMatrix2D((w / 2, h / 2), angle, 1.0)
    layer = cv2.warpAffine(layer, M, (w, h))
    return layer.astype(np.float32) / 255.0 * region


def _barcode(rng: np.random.Generator, shape: tuple[int, int], frame: _Frame, at: tuple[float, float],
             size: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(white label mask, black bars mask) of a barcode label at ``at`` in the object's frame."""
    u0, v0 = at
    bw, bh = size
    label = ((np.abs(frame.u - u0) < bw / 2) & (np.abs(frame.v - v0) < bh / 2)).astype(np.float32)
    widths = rng.choice([1, 1, 2, 3], 60) * (bw / 160)
    edges = np.cumsum(widths)
    rel = (frame.u - u0 + bw * 0.42)
    idx = np.searchsorted(edges, rel)
    bars = (((idx % 2) == 0) & (rel > 0) & (rel < bw * 0.84) & (np.abs(frame.v - v0) < bh * 0.3)).astype(np.float32)
    return cv2.GaussianBlur(label, (0, 0), 0.6), bars * label


# ---------------------------------------------------------------------------------------------------
# backgrounds (shared by both classes)


def _background(rng: np.random.Generator, shape: tuple[int, int], kind: str) -> np.ndarray:
    h, w = shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xs, ys = xs / w - 0.5, ys / h - 0.5
    grad = 1 + rng.uniform(-0.25, 0.25) * xs + rng.uniform(-0.25, 0.25) * ys
    if kind in ("white", "clutter"):
        base = _hsv(rng.uniform(0.05, 0.65), rng.uniform(0.0, 0.08), rng.uniform(0.72, 0.97))
        img = base * (grad * (1 + 0.015 * _noise(rng, shape, rng.uniform(2, 20))))[..., None]
        if rng.random() < 0.25:  # the board's edge, a wall or the floor beyond it
            side = rng.uniform(-0.5, 0.5)
            ang = rng.uniform(0, np.pi)
            beyond = (np.cos(ang) * xs + np.sin(ang) * ys) > 0.35 + 0.1 * side
            other = _hsv(rng.uniform(0, 1), rng.uniform(0, 0.3), rng.uniform(0.3, 0.8))
            img = _over(img, other, cv2.GaussianBlur(beyond.astype(np.float32), (0, 0), 1.5))
        if kind == "clutter":  # other things at the edges of the view
            for _ in range(int(rng.integers(2, 6))):
                c = np.array([rng.choice([rng.uniform(-0.1, 0.1), rng.uniform(0.9, 1.1)]) * w, rng.uniform(0, h)])
                if rng.random() < 0.5:
                    c = c[::-1] * np.array([w / h, h / w])
                r = rng.uniform(0.08, 0.25) * w
                pts = c + r * np.stack([np.cos(a := np.sort(rng.uniform(0, 2 * np.pi, 7))), np.sin(a)], 1) * \
                    rng.uniform(0.5, 1.0, (7, 1))
                img = _over(img, _hsv(rng.uniform(0, 1), rng.uniform(0, 0.9), rng.uniform(0.1, 0.95)),
                            _poly(pts, shape) * rng.uniform(0.7, 1.0))
        return img.astype(np.float32)
    if kind == "floor":
        if rng.random() < 0.4:  # wood
            base = _hsv(rng.uniform(0.05, 0.1), rng.uniform(0.3, 0.6), rng.uniform(0.35, 0.7))
            grain = _noise(rng, shape, (rng.uniform(20, 60), 0.8))
            tex = 1 + 0.08 * grain
        else:  # concrete, tiles, linoleum
            base = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.15), rng.uniform(0.35, 0.75))
            tex = 1 + 0.05 * _noise(rng, shape, rng.uniform(0.8, 3)) + 0.03 * _noise(rng, shape, 15)
        return (base * (grad * tex)[..., None]).astype(np.float32)
    # conveyor belt: dark rubber with a lengthwise texture
    base = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 0.2), rng.uniform(0.12, 0.38))
    ang = rng.choice([0.0, np.pi / 2]) + rng.uniform(-0.1, 0.1)
    tex = 1 + 0.06 * _noise(rng, shape, (40, 0.7) if ang < 0.8 else (0.7, 40)) + 0.04 * _noise(rng, shape, 1)
    return (base * (grad * tex)[..., None]).astype(np.float32)


# ---------------------------------------------------------------------------------------------------
# carton


def _board_colour(rng: np.random.Generator, board: str) -> np.ndarray:
    if board == "kraft":
        return _hsv(rng.uniform(0.065, 0.105), rng.uniform(0.3, 0.6), rng.uniform(0.5, 0.85))
    if board == "white":
        return _hsv(rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.1), rng.uniform(0.8, 0.95))
    return _hsv(rng.uniform(0, 1), rng.uniform(0.3, 0.95), rng.uniform(0.35, 0.95))  # printed: a strong base colour


def _carton_surface(rng: np.random.Generator, shape: tuple[int, int], frame: _Frame, board: str,
                    colour: np.ndarray, px_per_m: float) -> np.ndarray:
    """The albedo of a board: fibre, corrugation ribs showing through, mottling, print."""
    fibre = 1 + rng.uniform(0.02, 0.06) * _noise(rng, shape, rng.uniform(0.5, 1.2))
    mottle = 1 + rng.uniform(0.02, 0.07) * _noise(rng, shape, rng.uniform(8, 30))
    period = rng.uniform(0.007, 0.009) * px_per_m  # C-flute pitch ~8 mm seen through the liner
    ribs = 1 + rng.uniform(0.0, 0.04) * np.sin(2 * np.pi * frame.v / max(period, 2.0))
    img = colour * (fibre * mottle * ribs)[..., None]
    if board == "printed":  # consumer packaging: blocks and discs of other colours, gloss
        for _ in range(int(rng.integers(2, 7))):
            c = np.array([rng.uniform(0, shape[1]), rng.uniform(0, shape[0])])
            r = rng.uniform(0.05, 0.35) * shape[1]
            if rng.random() < 0.5:
                m = (((frame.u - (c[0] - frame.centre[0])) ** 2 + (frame.v - (c[1] - frame.centre[1])) ** 2) < r * r)
            else:
                m = (np.abs(frame.u - (c[0] - frame.centre[0])) < r) & (np.abs(frame.v - (c[1] - frame.centre[1])) < r / 2)
            img = _over(img, _hsv(rng.uniform(0, 1), rng.uniform(0.2, 1), rng.uniform(0.3, 1)), m.astype(np.float32))
    return img.astype(np.float32)


def _decorate_carton(rng: np.random.Generator, img: np.ndarray, mask: np.ndarray, frame: _Frame,
                     px_per_m: float, board: str, parts: list[str]) -> np.ndarray:
    shape = mask.shape
    ink = _hsv(rng.uniform(0, 1), rng.uniform(0, 0.4), rng.uniform(0.05, 0.25)) if rng.random() < 0.8 else \
        _hsv(rng.uniform(0, 1), rng.uniform(0.6, 1), rng.uniform(0.3, 0.8))
    if rng.random() < (0.75 if board != "printed" else 0.9):  # printed text, numbers
        t = _text_layer(rng, shape, mask, rng.uniform(0.012, 0.05) * px_per_m, int(rng.integers(1, 5)))
        img = _over(img, ink, t * rng.uniform(0.7, 1.0))
        parts.append("print")
    if rng.random() < 0.3:  # a shipping label or barcode
        at = (rng.uniform(-0.3, 0.3) * shape[1], rng.uniform(-0.3, 0.3) * shape[0])
        size = (rng.uniform(0.05, 0.12) * px_per_m, rng.uniform(0.03, 0.07) * px_per_m)
        label, bars = _barcode(rng, shape, frame, at, size)
        label, bars = label * mask, bars * mask
        img = _over(img, _hsv(rng.uniform(0, 1), rng.uniform(0, 0.6 if rng.random() < 0.3 else 0.05), rng.uniform(0.85, 1)), label)
        img = _over(img, 0.08, bars)
        parts.append("label")
    if rng.random() < 0.45:  # packing tape across a seam: glossy, tan or clear
        width = rng.uniform(0.04, 0.06) * px_per_m
        off = rng.uniform(-0.3, 0.3) * shape[0]
        ang = rng.choice([0.0, np.pi / 2]) + rng.uniform(-0.1, 0.1)
        d = -np.sin(ang) * frame.u + np.cos(ang) * frame.v - off
        tape = (np.abs(d) < width / 2).astype(np.float32) * mask
        clear = rng.random() < 0.5
        tint = _hsv(rng.uniform(0.08, 0.12), rng.uniform(0.3, 0.6), rng.uniform(0.6, 0.85))
        img = img * (1 - tape[..., None] * (0.08 if clear else 0.55)) + tape[..., None] * tint * (0.0 if clear else 0.55)
        sheen = np.exp(-((d - rng.uniform(-0.3, 0.3) * width) ** 2) / (2 * (0.15 * width) ** 2)) * tape
        img = img + sheen[..., None] * rng.uniform(0.1, 0.45)
        edges = (np.abs(np.abs(d) - width / 2) < 1.0).astype(np.float32) * mask
        img = img * (1 - 0.15 * edges[..., None])
        parts.append("tape")
    if rng.random() < 0.2:  # handwriting with a marker
        pts = []
        p = np.array([rng.uniform(0.2, 0.8) * shape[1], rng.uniform(0.2, 0.8) * shape[0]])
        for _ in range(int(rng.integers(4, 12))):
            p = p + rng.normal(0, 0.03 * shape[1], 2)
            pts.append(p.copy())
        hand = np.zeros(shape, np.uint8)
        cv2.polylines(hand, [np.round(np.array(pts) * 4).astype(np.int32)], False, 255, int(rng.integers(2, 5)), cv2.LINE_AA, shift=2)
        img = _over(img, ink, hand.astype(np.float32) / 255 * mask)
        parts.append("marker")
    if rng.random() < 0.2:  # stains, water marks
        stain = np.clip(_noise(rng, shape, rng.uniform(6, 18)) - rng.uniform(1.0, 2.0), 0, 1) * mask
        img = img * (1 - rng.uniform(0.2, 0.5) * stain[..., None])
        parts.append("stain")
    return img


def _flute_edge(rng: np.random.Generator, img: np.ndarray, mask: np.ndarray, px_per_m: float) -> np.ndarray:
    """Where the board is cut, the corrugated layer shows: a band of light and dark flutes."""
    inner = cv2.erode((mask > 0.5).astype(np.uint8), np.ones((3, 3), np.uint8), iterations=max(1, int(0.003 * px_per_m)))
    band = np.clip(mask - inner.astype(np.float32), 0, 1)
    period = max(2.5, 0.008 * px_per_m)
    ys, xs = np.mgrid[0:mask.shape[0], 0:mask.shape[1]].astype(np.float32)
    flutes = 0.5 + 0.5 * np.sin(2 * np.pi * (xs + ys) / period)
    return img * (1 - band[..., None] * (0.15 + 0.35 * flutes[..., None]))


def _carton(rng: np.random.Generator, shape: tuple[int, int], px_per_m: float, opts: PhotoOptions,
            bg: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    h, w = shape
    kind, board = _pick(rng, opts.carton_kinds), _pick(rng, opts.boards)
    colour = _board_colour(rng, board)
    parts = [kind, board]
    centre = np.array([w / 2, h / 2]) + rng.normal(0, 0.12, 2) * np.array([w, h])
    frame = _Frame(shape, centre, rng.uniform(0, np.pi))
    light = rng.normal(0, 1, 3)
    light[2] = abs(light[2]) + 1.0
    light /= np.linalg.norm(light)
    if kind == "box":  # a box: two or three faces in view, sometimes with open flaps
        a, b, c = (rng.uniform(0.15, 0.5, 3) * px_per_m)
        c = c * rng.uniform(0.3, 0.8)
        e1 = np.array([np.cos(t := rng.uniform(-0.6, 0.6)), np.sin(t)]) * a
        e2 = np.array([np.cos(t2 := t + rng.uniform(1.2, 1.9)), np.sin(t2)]) * b * rng.uniform(0.4, 0.8)
        e3 = np.array([rng.uniform(-0.15, 0.15), -1.0]) * c
        o = centre - (e1 + e2 + e3) / 2
        faces = {"top": [o + e3, o + e3 + e1, o + e3 + e1 + e2, o + e3 + e2],
                 "front": [o, o + e1, o + e1 + e3, o + e3],
                 "side": [o + e1, o + e1 + e2, o + e1 + e2 + e3, o + e1 + e3]}
        shades = {"top": 1.0, "front": rng.uniform(0.55, 0.85), "side": rng.uniform(0.4, 0.75)}
        mask = np.zeros(shape, np.float32)
        img = np.zeros((h, w, 3), np.float32)
        surface = _carton_surface(rng, shape, frame, board, colour, px_per_m)
        for name in ("front", "side", "top"):
            m = _poly(np.array(faces[name]), shape)
            img = _over(img, surface * shades[name], m)
            mask = np.maximum(mask, m)
        if rng.random() < 0.5:  # open flaps and the darker inside
            parts.append("flaps")
            top = np.array(faces["top"])
            inside = _poly(top[[0, 1, 2, 3]] * 0.9 + top.mean(0) * 0.1, shape)
            img = _over(img, colour * rng.uniform(0.25, 0.5), inside)
            for i in range(4):
                p, q = top[i], top[(i + 1) % 4]
                out = (p + q) / 2 - top.mean(0)
                out = out / (np.linalg.norm(out) + 1e-6) * rng.uniform(0.3, 0.8) * np.linalg.norm(q - p) * 0.5
                flap = _poly(np.array([p, q, q + out, p + out]), shape)
                img = _over(img, surface * rng.uniform(0.6, 1.05), flap)
                mask = np.maximum(mask, flap)
        edges = cv2.Canny((mask * 255).astype(np.uint8), 50, 150).astype(np.float32) / 255
        img = img * (1 - 0.3 * cv2.GaussianBlur(edges, (0, 0), 0.7)[..., None])
    else:
        if kind == "sheet":  # a flat panel; close-ups fill the frame
            L, W = rng.uniform(0.2, 0.9) * px_per_m, rng.uniform(0.15, 0.6) * px_per_m
            corners = np.array([[-L, -W], [L, -W], [L, W], [-L, W]]) / 2
            corners = corners * (1 + rng.normal(0, 0.04, (4, 2)))  # a little perspective
        else:  # torn piece: a jagged outline
            r0 = rng.uniform(0.05, 0.2) * px_per_m
            n = int(rng.integers(9, 18))
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            rad = r0 * rng.uniform(0.55, 1.0, n)
            corners = np.stack([np.cos(ang) * rad, np.sin(ang) * rad * rng.uniform(0.5, 1.0)], 1)
        mask = _poly(frame.to_canvas(corners), shape)
        surface = _carton_surface(rng, shape, frame, board, colour, px_per_m)
        shade = np.ones(shape, np.float32) * rng.uniform(0.8, 1.05)
        if rng.random() < 0.55:  # a fold or crease: the two sides catch the light differently
            parts.append("fold")
            off = rng.uniform(-0.3, 0.3) * min(h, w)
            ang = rng.uniform(0, np.pi)
            d = np.cos(ang) * frame.u + np.sin(ang) * frame.v - off
            shade = np.where(d > 0, shade, shade * rng.uniform(0.6, 0.95))
            shade = shade * (1 - 0.25 * np.exp(-d * d / 4.0))
        img = surface * shade[..., None]
        img = _flute_edge(rng, img, mask, px_per_m)
    img = _decorate_carton(rng, img, mask, frame, px_per_m, board, parts)
    return img, mask, "/".join(parts)


# ---------------------------------------------------------------------------------------------------
# plastic


def _plastic_colour(rng: np.random.Generator, look: str) -> np.ndarray:
    if look == "white":
        return _hsv(rng.uniform(0.05, 0.6), rng.uniform(0.0, 0.08), rng.uniform(0.8, 0.97))
    if look == "amber":
        return _hsv(rng.uniform(0.06, 0.1), rng.uniform(0.7, 0.95), rng.uniform(0.3, 0.6))
    if look == "clear":
        return _hsv(rng.uniform(0.45, 0.65), rng.uniform(0.0, 0.15), 1.0)  # a faint blue / green tint
    return _hsv(rng.uniform(0, 1), rng.uniform(0.5, 1.0), rng.uniform(0.45, 1.0))


def _refract(bg: np.ndarray, frame: _Frame, across: np.ndarray, strength: float, tint: np.ndarray) -> np.ndarray:
    """The background as seen through a clear body: displaced across the axis by ``strength * across``
    (a cylinder lens), tinted, a little blurred."""
    dx = -frame.s * across * strength
    dy = frame.c * across * strength
    h, w = bg.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    seen = cv2.remap(bg, xs + dx.astype(np.float32), ys + dy.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)
    return cv2.GaussianBlur(seen, (0, 0), 0.8) * tint


def _plastic_body(rng: np.random.Generator, bg: np.ndarray, frame: _Frame, inside: np.ndarray, across: np.ndarray,
                  look: str, colour: np.ndarray) -> np.ndarray:
    """Shade a curved plastic body: ``across`` in [-1, 1] from one rim to the other."""
    n = np.clip(np.abs(across), 0, 1)
    fresnel = n ** 4
    if look == "clear":
        img = _refract(bg, frame, across, rng.uniform(4, 14), colour * rng.uniform(0.8, 0.97))
        img = img * (1 - 0.45 * fresnel[..., None]) + 0.08 * fresnel[..., None]
    else:
        diffuse = 0.55 + 0.45 * np.sqrt(np.clip(1 - (across - rng.uniform(-0.4, 0.4)) ** 2, 0, 1))
        if look == "white":  # translucent HDPE: soft, low-contrast shading, a glow at the rims
            diffuse = 0.8 + 0.2 * diffuse
        img = colour * diffuse[..., None]
    for _ in range(int(rng.integers(1, 4))):  # specular streaks along the body
        at = rng.uniform(-0.7, 0.7)
        width = rng.uniform(0.03, 0.12)
        img = img + (np.exp(-((across - at) ** 2) / (2 * width**2)) * rng.uniform(0.3, 0.9))[..., None]
    return img * inside[..., None]


def _bottle(rng, shape, frame: _Frame, px_per_m, look, colour, bg, parts):
    length = rng.uniform(0.15, 0.32) * px_per_m
    radius = rng.uniform(0.025, 0.055) * px_per_m
    neck = radius * rng.uniform(0.3, 0.45)
    u = frame.u / length + 0.5  # 0 at the bottom, 1 at the cap
    shoulder = rng.uniform(0.6, 0.8)
    prof = np.where(u < shoulder, radius, radius - (radius - neck) * np.clip((u - shoulder) / (0.92 - shoulder), 0, 1))
    prof = prof * np.where(u < 0.05, 0.9 + 2 * u, 1.0)
    inside = ((u > 0) & (u < 0.92) & (np.abs(frame.v) < prof)).astype(np.float32)
    across = np.clip(frame.v / np.maximum(prof, 1), -1, 1)
    img = _plastic_body(rng, bg, frame, inside, across, look, colour)
    if rng.random() < 0.6:  # moulded rings
        ribs = 1 - 0.12 * (np.sin(2 * np.pi * u * rng.uniform(8, 20)) > 0.6)
        img = img * np.where(inside > 0, ribs, 1.0)[..., None]
    if rng.random() < 0.65:  # a printed label around the body
        a, b = sorted(rng.uniform(0.15, 0.65, 2))
        b = max(b, a + 0.12)
        band = inside * ((u > a) & (u < b))
        lab = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 1.0), rng.uniform(0.4, 1.0))
        shade = (0.6 + 0.4 * np.sqrt(np.clip(1 - across**2, 0, 1)))[..., None]
        img = _over(img, lab * shade, band)
        t = _text_layer(rng, band.shape, band, 0.02 * px_per_m, int(rng.integers(1, 4)))
        img = _over(img, _hsv(rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 0.9)), t)
        parts.append("label")
    cap = ((u >= 0.92) & (u < 1.0) & (np.abs(frame.v) < neck * 1.15)).astype(np.float32)
    cap_colour = _hsv(rng.uniform(0, 1), rng.uniform(0.0, 1.0), rng.uniform(0.5, 1.0))
    img = _over(img, cap_colour * (0.7 + 0.3 * np.cos(np.clip(frame.v / (neck * 1.15), -1, 1) * 1.3))[..., None], cap)
    return img, np.maximum(inside, cap)


def _lid(rng, shape, frame: _Frame, px_per_m, look, colour, bg, parts):
    r = rng.uniform(0.02, 0.07) * px_per_m
    squash = rng.uniform(0.6, 1.0)
    d = np.hypot(frame.u, frame.v / squash) / r
    inside = np.clip((1 - d) * r, 0, 1).astype(np.float32)
    if look == "clear":
        img = _refract(bg, frame, np.clip(frame.v / r, -1, 1), 3, colour * 0.92)
    else:
        img = colour * (0.75 + 0.25 * (1 - d))[..., None]
    rings = (np.abs(np.sin(2 * np.pi * d * rng.uniform(2, 6))) > 0.9) * (d < 1)
    img = img * (1 - 0.15 * rings[..., None])
    rim = np.exp(-((d - 0.92) ** 2) / 0.002)
    img = img + (rim * rng.uniform(0.1, 0.5))[..., None]
    hl = np.exp(-((frame.u - r * rng.uniform(-0.5, 0.5)) ** 2 + (frame.v - r * rng.uniform(-0.5, 0.5)) ** 2) / (2 * (0.15 * r) ** 2))
    return img + (hl * rng.uniform(0.2, 0.8))[..., None], inside


def _rounded_rect(frame: _Frame, L: float, W: float, r: float) -> np.ndarray:
    """Signed distance (px, negative inside) to a rounded rectangle in the object's frame."""
    qx, qy = np.abs(frame.u) - (L / 2 - r), np.abs(frame.v) - (W / 2 - r)
    return np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0) - r


def _tray(rng, shape, frame: _Frame, px_per_m, look, colour, bg, parts):
    L, W = rng.uniform(0.1, 0.25) * px_per_m, rng.uniform(0.08, 0.18) * px_per_m
    sd = _rounded_rect(frame, L, W, rng.uniform(0.1, 0.3) * min(L, W))
    inside = np.clip(0.5 - sd, 0, 1).astype(np.float32)
    if look in ("clear", "amber") or rng.random() < 0.3:
        img = _refract(bg, frame, np.clip(frame.v / (W / 2), -1, 1), 2, _plastic_colour(rng, "clear") * 0.93)
    else:
        img = colour * (0.8 + 0.1 * np.clip(-sd / 10, 0, 1))[..., None]
    for depth, gain in ((2, 0.5), (0.05 * min(L, W), -0.25), (0.1 * min(L, W), 0.3)):  # rim lines, bright and dark
        line = np.exp(-((sd + depth) ** 2) / 1.5)
        img = img + (gain * line)[..., None]
    if rng.random() < 0.35:  # a price sticker
        at = (rng.uniform(-0.3, 0.3) * L, rng.uniform(-0.3, 0.3) * W)
        sticker = (np.hypot(frame.u - at[0], frame.v - at[1]) < 0.08 * L).astype(np.float32)
        img = _over(img, _hsv(rng.uniform(0, 0.15), rng.uniform(0.6, 1), 1.0), sticker)
        parts.append("sticker")
    return img, inside


def _cup(rng, shape, frame: _Frame, px_per_m, look, colour, bg, parts):
    hgt = rng.uniform(0.07, 0.15) * px_per_m
    top, bottom = rng.uniform(0.035, 0.06) * px_per_m, None
    bottom = top * rng.uniform(0.65, 0.9)
    u = frame.u / hgt + 0.5
    half = bottom + (top - bottom) * u
    body = ((u > 0) & (u < 1) & (np.abs(frame.v) < half)).astype(np.float32)
    mouth = ((((frame.u - hgt / 2) / (0.25 * top)) ** 2 + (frame.v / top) ** 2) < 1).astype(np.float32)
    inside = np.maximum(body, mouth)
    across = np.clip(frame.v / np.maximum(half, 1), -1, 1)
    img = _plastic_body(rng, bg, frame, body, across, look, colour)
    img = _over(img, colour * 0.6 if look != "clear" else img * 0.85, mouth)
    rim = np.exp(-((((frame.u - hgt / 2) / (0.25 * top)) ** 2 + (frame.v / top) ** 2 - 1) ** 2) / 0.02)
    return img + (rim * 0.4)[..., None], inside


def _bag(rng, shape, frame: _Frame, px_per_m, look, colour, bg, parts):
    r0 = rng.uniform(0.06, 0.2) * px_per_m
    n = 24
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rad = r0 * (1 + 0.3 * np.convolve(np.r_[rng.normal(0, 1, n), rng.normal(0, 1, 3)], np.ones(3) / 3, "same")[:n])
    outline = frame.to_canvas(np.stack([np.cos(ang) * rad, np.sin(ang) * rad * rng.uniform(0.5, 1.0)], 1))
    inside = _poly(outline, shape)
    alpha = rng.uniform(0.35, 0.75) if look == "clear" else rng.uniform(0.75, 1.0)
    creases = _noise(rng, shape, rng.uniform(1.5, 4))
    ridge = np.exp(-(creases**2) / 0.05)  # thin lines where the film folds
    base = _refract(bg, frame, creases * 0.15, 6, colour) if look == "clear" else colour * (0.75 + 0.15 * creases)[..., None]
    img = bg * (1 - alpha) + base * alpha
    img = img + (ridge * rng.uniform(0.2, 0.6))[..., None] - (np.exp(-((creases - 1) ** 2) / 0.05) * 0.15)[..., None]
    if rng.random() < 0.4:  # printed bag
        t = _text_layer(rng, shape, inside, 0.03 * px_per_m, int(rng.integers(1, 3)))
        img = _over(img, _hsv(rng.uniform(0, 1), rng.uniform(0.3, 1), rng.uniform(0.2, 0.8)), t)
    return img, inside


_PLASTIC = {"bottle": _bottle, "lid": _lid, "tray": _tray, "cup": _cup, "bag": _bag}


def _plastic(rng: np.random.Generator, shape: tuple[int, int], px_per_m: float, opts: PhotoOptions,
             bg: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    kind, look = _pick(rng, opts.plastic_kinds), _pick(rng, opts.plastics)
    h, w = shape
    centre = np.array([w / 2, h / 2]) + rng.normal(0, 0.12, 2) * np.array([w, h])
    frame = _Frame(shape, centre, rng.uniform(0, 2 * np.pi))
    parts = [kind, look]
    img, mask = _PLASTIC[kind](rng, shape, frame, px_per_m, look, _plastic_colour(rng, look), bg, parts)
    return img.astype(np.float32), mask.astype(np.float32), "/".join(parts)


RENDERERS = {"carton": _carton, "plastic": _plastic}


# ---------------------------------------------------------------------------------------------------
# the scene and the camera


def _camera(rng: np.random.Generator, img: np.ndarray, opts: PhotoOptions) -> np.ndarray:
    h, w = img.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xs, ys = xs / w - 0.5, ys / h - 0.5
    grad = 1 + rng.uniform(-0.2, 0.2) * xs + rng.uniform(-0.2, 0.2) * ys
    vignette = 1 - rng.uniform(*opts.vignetting) * (xs**2 + ys**2) * 2
    t, g = rng.uniform(*opts.colour_temperature), rng.uniform(*opts.green_tint)
    wb = np.array([1 + t, 1 + g, 1 - t], np.float32)
    img = img * (rng.uniform(*opts.gain) * grad * vignette)[..., None] * wb
    if rng.random() < opts.glare_p:
        c = rng.uniform(-0.4, 0.4, 2)
        s = rng.uniform(0.08, 0.25)
        img = img + (np.exp(-((xs - c[0]) ** 2 + (ys - c[1]) ** 2) / (2 * s * s)) * rng.uniform(0.3, 1.0))[..., None]
    return img


def defocus_and_noise(rng: np.random.Generator, img: np.ndarray, opts: PhotoOptions, px_scale: float = 1) -> np.ndarray:
    """The lens and the sensor: a Gaussian defocus of :attr:`PhotoOptions.blur_px` (times ``px_scale``
    for a picture drawn larger than the output), then noise that grows with the signal (shot noise)."""
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), px_scale * rng.uniform(*opts.blur_px))
    return img + rng.normal(0, rng.uniform(*opts.noise), img.shape).astype(np.float32) * np.sqrt(np.clip(img, 0.05, 1))


def jpeg(rng: np.random.Generator, out: np.ndarray, opts: PhotoOptions) -> np.ndarray:
    """A uint8 RGB picture JPEG-compressed at a drawn quality in a share :attr:`PhotoOptions.jpeg_p`."""
    if rng.random() < opts.jpeg_p:
        q = int(rng.integers(opts.jpeg_quality[0], opts.jpeg_quality[1] + 1))
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, q])
        out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out


def object_extent(mask: np.ndarray) -> float:
    """The longer side of the box round ``mask`` (> 0.5) as a share of the frame's side along it
    (1: the object spans the frame; 0 for an empty mask)."""
    ys, xs = np.nonzero(mask > 0.5)
    if len(xs) == 0:
        return 0.0
    h, w = mask.shape
    return max((xs.max() - xs.min() + 1) / w, (ys.max() - ys.min() + 1) / h)


def _framed_scale(material: str, rng: np.random.Generator, shape: tuple[int, int], options: PhotoOptions,
                  bg: np.ndarray, extent: float) -> float:
    """Pixels per metre at which the object the renderer will draw next (the generator's state is
    left as it was) spans ``extent`` of the frame: it is drawn once in a wide view, measured, and
    scaled; an object touching that view's border is drawn again in a view twice as wide."""
    state = rng.bit_generator.state
    view = PROBE_VIEW_M
    for _ in range(4):
        px = shape[1] / view
        _, mask, _ = RENDERERS[material](rng, shape, px, options, bg)
        rng.bit_generator.state = state
        inside = mask > 0.5
        if not (inside[0].any() or inside[-1].any() or inside[:, 0].any() or inside[:, -1].any()):
            break
        view *= 2
    return px * extent / max(object_extent(mask), 1.0 / shape[1])


def draw_object(material: str, rng: np.random.Generator, shape: tuple[int, int], px_per_m: float,
                options: PhotoOptions, bg: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """The object of one picture, framed as ``options.framing`` says: (image, mask, kind) on the
    canvas ``shape``; ``px_per_m`` is the platform camera's scale (object framing replaces it)."""
    if options.framing == "object":
        extent = rng.uniform(*(options.closeup_extent if rng.random() < options.closeup_p else options.object_extent))
        px_per_m = _framed_scale(material, rng, shape, options, bg, extent)
    state = rng.bit_generator.state
    obj, mask, kind = RENDERERS[material](rng, shape, px_per_m, options, bg)
    share = float(mask.mean())
    if options.framing == "platform" and share < options.min_object_share:  # the same object, seen closer
        rng.bit_generator.state = state
        px_per_m *= 1.1 * np.sqrt(options.min_object_share / max(share, 1e-4))
        obj, mask, kind = RENDERERS[material](rng, shape, px_per_m, options, bg)
    return obj, mask, kind


def render_photo(material: str, rng: np.random.Generator, size: int = IMAGE_SIZE,
                 options: PhotoOptions = DEFAULT_OPTIONS) -> MaterialSample:
    """One ``(size, size, 3)`` uint8 RGB photo of a ``material`` object (``carton`` or ``plastic``)."""
    if material not in RENDERERS:
        raise ValueError(f"no photo simulator for material {material!r}; simulated: {sorted(RENDERERS)}")
    squash = rng.random() < options.squash_p
    h = 2 * size
    w = int(round(h * 4 / 3)) if squash else h
    shape = (h, w)
    px_per_m = w / rng.uniform(*options.field_of_view_m)
    bg_kind = _pick(rng, options.backgrounds)
    bg = _background(rng, shape, bg_kind)
    obj, mask, kind = draw_object(material, rng, shape, px_per_m, options, bg)
    scene = bg
    if rng.random() < options.shadow_p:  # the object's soft shadow on the support, away from the light
        off = rng.normal(0, 0.02, 2) * w
        M = np.float32([[1, 0, off[0]], [0, 1, off[1]]])
        shadow = cv2.warpAffine(mask, M, (w, h))
        shadow = cv2.GaussianBlur(shadow, (0, 0), rng.uniform(2, 10))
        scene = scene * (1 - rng.uniform(0.15, 0.45) * shadow[..., None])
    scene = _over(scene, obj, mask)
    scene = _camera(rng, scene, options)
    scene = defocus_and_noise(rng, scene, options, px_scale=2)  # drawn at twice the output size
    out = cv2.resize((np.clip(scene, 0, 1) * 255 + 0.5).astype(np.uint8), (size, size), interpolation=cv2.INTER_AREA)
    out = jpeg(rng, out, options)
    return MaterialSample(image=np.ascontiguousarray(out), material=material, kind=f"{kind}/{bg_kind}")


def render_framed_photo(material: str, rng: np.random.Generator, size: int = IMAGE_SIZE) -> MaterialSample:
    """:func:`render_photo` with :data:`FRAMED_OPTIONS` (the ``framed`` style)."""
    return render_photo(material, rng, size, FRAMED_OPTIONS)


__all__ = ["BACKGROUNDS", "DEFAULT_OPTIONS", "FRAMED_OPTIONS", "FRAMINGS", "PhotoOptions", "check_weights", "defocus_and_noise",
           "draw_object", "jpeg", "object_extent",
           "render_framed_photo", "render_photo"]
