"""The one transform of the ``points`` job and the in-memory dataset that training and evaluation read.

:class:`PointTransform` is serialised into a bundle's ``config["preprocessing"]`` and used by
train, eval and predict alike: resize to ``input_size`` (points scaled with it), channel order,
normalisation, output stride and default circle radii.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graspkit.io.errors import DataFormatError
from graspkit.io.point_labels import LabelledPoint, PointDataset, read_point_labels
from graspkit.points.targets import render_schematic
from graspkit.runtime import track

log = logging.getLogger(__name__)


@dataclass
class PointTransform:
    """Image -> network input, labels -> schematic targets (sizes in input pixels)."""

    classes: list[str]
    input_size: int = 288
    channels: str = "rgb"            # "rgb" (3 channels, R first) or "gray" (1 channel)
    mean: list[float] = field(default_factory=lambda: [0.5])
    std: list[float] = field(default_factory=lambda: [0.25])
    stride: int = 4                  # input pixels per output pixel
    radius: float = 12.0             # default grasp-point circle radius
    centre_classes: list[str] = field(default_factory=list)
    centre_radius: float = 16.0      # default centre-of-gravity circle radius

    @property
    def n_channels(self) -> int:
        return 3 if self.channels == "rgb" else 1

    def to_config(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> "PointTransform":
        known = {k: v for k, v in cfg.items() if k in cls.__dataclass_fields__}
        if "classes" not in known:
            raise ValueError("preprocessing.classes: missing")
        return cls(**known)

    def __post_init__(self) -> None:
        from graspkit.nn.contract import check_number

        for name in ("classes", "centre_classes"):
            names = getattr(self, name)
            if not isinstance(names, list) or not all(isinstance(c, str) and c for c in names) \
                    or len(set(names)) != len(names):
                raise ValueError(f"preprocessing.{name}: expected distinct class names, got {names!r}")
        if not self.classes:
            raise ValueError("preprocessing.classes: expected at least one class")
        if self.channels not in ("rgb", "gray"):
            raise ValueError(f"preprocessing.channels: expected 'rgb' or 'gray', got {self.channels!r}")
        check_number("preprocessing.input_size", self.input_size, 16, 4096, integer=True)
        check_number("preprocessing.stride", self.stride, 1, 64, integer=True)
        if self.input_size % self.stride:
            raise ValueError(f"preprocessing.stride: {self.stride} does not divide the input size {self.input_size}")
        check_number("preprocessing.radius", self.radius, 0.0, open_low=True)
        check_number("preprocessing.centre_radius", self.centre_radius, 0.0, open_low=True)
        for name in ("mean", "std"):
            values = getattr(self, name)
            if not isinstance(values, list) or len(values) not in (1, self.n_channels):
                raise ValueError(f"preprocessing.{name}: expected 1 or {self.n_channels} numbers, got {values!r}")
            for k, v in enumerate(values):
                check_number(f"preprocessing.{name}[{k}]", v, 0.0 if name == "std" else None, open_low=name == "std")

    def read_image(self, path: str | Path) -> np.ndarray:
        """Read an image file as ``(H, W, 3)`` RGB or ``(H, W)`` grey uint8."""
        flag = cv2.IMREAD_COLOR if self.channels == "rgb" else cv2.IMREAD_GRAYSCALE
        img = cv2.imread(str(path), flag)
        if img is None:
            raise DataFormatError("cannot read this image (missing, empty or not an image)", path=path)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB) if self.channels == "rgb" else img

    def prepare(self, image: np.ndarray) -> tuple[np.ndarray, float, float]:
        """Resize an image to the input size: ``(S, S[, 3])`` uint8 and the (x, y) scale factors."""
        if self.channels == "rgb" and (image.ndim != 3 or image.shape[2] != 3):
            raise ValueError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
        if self.channels == "gray" and image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        h, w = image.shape[:2]
        s = self.input_size
        if (h, w) != (s, s):
            image = cv2.resize(image, (s, s), interpolation=cv2.INTER_AREA if h > s else cv2.INTER_LINEAR)
        return image, s / w, s / h

    def normalise(self, images: np.ndarray) -> np.ndarray:
        """uint8 ``(N, S, S[, 3])`` -> float32 ``(N, C, S, S)``, (x / 255 - mean) / std."""
        x = images.astype(np.float32) / 255.0
        x = x[:, None] if x.ndim == 3 else x.transpose(0, 3, 1, 2)
        mean = np.asarray(self.mean, np.float32).reshape(1, -1, 1, 1)
        std = np.asarray(self.std, np.float32).reshape(1, -1, 1, 1)
        return (x - mean) / std

    def scale_points(self, points: list[LabelledPoint], sx: float, sy: float) -> list[LabelledPoint]:
        """Labels into network-input pixels (pixel centres scale about -0.5)."""
        k = (sx + sy) / 2
        return [LabelledPoint((p.x + 0.5) * sx - 0.5, (p.y + 0.5) * sy - 0.5, p.type,
                              None if p.radius is None else p.radius * k) for p in points]

    def targets(self, points: list[LabelledPoint]) -> np.ndarray:
        return render_schematic(points, self.classes, (self.input_size,) * 2, self.stride, self.radius)

    def centre_targets(self, centres: list[LabelledPoint]) -> np.ndarray:
        return render_schematic(centres, self.centre_classes or self.classes, (self.input_size,) * 2, self.stride,
                                self.centre_radius)


@dataclass
class LoadedSet:
    """A dataset in memory, at the network's input size (labels scaled to it)."""

    images: np.ndarray                    # (N, S, S[, 3]) uint8
    grasp: np.ndarray                     # (N, K, s, s) float32 targets
    centres: np.ndarray | None            # (N, K2, s, s) float32 targets, or None
    points: list[list[LabelledPoint]]     # per image, in input pixels
    centre_points: list[list[LabelledPoint]]
    meta: list[dict[str, Any]]
    files: list[str]


#: least image side (px) the locator's answer means anything on (the predictor refuses smaller ones too)
MIN_IMAGE_SIDE = 32


def read_checked(transform: PointTransform, path: Path) -> np.ndarray:
    """``transform.read_image``, refusing (naming the file) an image below :data:`MIN_IMAGE_SIDE` px
    or of one value (the model contract's ``check_image``): its labels could not be scored."""
    from graspkit.nn.contract import InputError, check_image

    img = transform.read_image(path)
    try:
        check_image(img, "image", MIN_IMAGE_SIDE)
    except InputError as exc:
        raise DataFormatError(exc.reason, path=path) from None
    return img


def check_classes(data: PointDataset, transform: PointTransform) -> None:
    if data.classes != transform.classes:
        raise DataFormatError(f"classes {data.classes} do not match the model's {transform.classes}",
                              path=data.root / "labels.json", field="classes")


def load_set(data: PointDataset | str | Path, transform: PointTransform, limit: int | None = None) -> LoadedSet:
    """Read every image and render its targets (the un-augmented data evaluation sees)."""
    if not isinstance(data, PointDataset):
        data = read_point_labels(data)
    check_classes(data, transform)
    n = len(data) if limit is None else min(limit, len(data))
    if n == 0:
        raise DataFormatError("lists no images: nothing to train or evaluate on", path=data.root / "labels.json",
                              field="images")
    images, grasp, centres, pts, cpts = [], [], [], [], []
    has_centres = any(im.centres for im in data.images[:n]) and transform.centre_classes
    for i in track(range(n), "read images", total=n):
        rec = data.images[i]
        img, sx, sy = transform.prepare(read_checked(transform, data.image_path(i)))
        p = transform.scale_points(rec.points, sx, sy)
        c = transform.scale_points(rec.centres, sx, sy)
        images.append(img)
        grasp.append(transform.targets(p))
        if has_centres:
            centres.append(transform.centre_targets(c))
        pts.append(p)
        cpts.append(c)
    log.info("read %d images from %s", n, data.root)
    return LoadedSet(np.stack(images), np.stack(grasp), np.stack(centres) if has_centres else None, pts, cpts,
                     [data.images[i].meta for i in range(n)], [data.images[i].file for i in range(n)])
