"""The one label format of the ``points`` job: a folder of images plus ``labels.json``.

Layout::

    DIR/labels.json
    DIR/images/000000.png ...

``labels.json``::

    {
      "format": "graspkit-points",
      "version": 1,
      "classes": ["nut", "plate", "bracket", "clip"],      # object types, in channel order
      "images": [
        {"file": "images/000000.png",                        # relative to DIR
         "width": 288, "height": 288,                        # pixels
         "surface": "wood",                                  # optional free-text metadata
         "points": [{"x": 120.5, "y": 80.0, "type": "nut", "radius": 12.0}],
         "centres": [{"x": 118.0, "y": 90.2, "type": "support-m", "radius": 16.0}]}
      ]
    }

``x`` is the column and ``y`` the row in input-image pixels (origin top-left, pixel centres at
integers). ``points`` are grasp points; ``centres`` (optional, paper 003) are centres of gravity.
``radius`` (optional, input pixels) is the size of that point's gradient circle; when absent the
model's default radius is used. Every error names the file and the JSON field path.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspkit.io.atomic import write_json
from graspkit.io.errors import DataFormatError

log = logging.getLogger(__name__)

FORMAT = "graspkit-points"
VERSION = 1
LABELS = "labels.json"


@dataclass(frozen=True)
class LabelledPoint:
    """One labelled point in input-image pixels; ``radius`` is None when the default applies."""

    x: float
    y: float
    type: str
    radius: float | None = None

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"x": round(self.x, 3), "y": round(self.y, 3), "type": self.type}
        if self.radius is not None:
            d["radius"] = round(self.radius, 3)
        return d


@dataclass
class ImageLabels:
    """Labels of one image: its file (relative to the dataset folder), size, grasp points, centres."""

    file: str
    width: int
    height: int
    points: list[LabelledPoint] = field(default_factory=list)
    centres: list[LabelledPoint] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"file": self.file, "width": self.width, "height": self.height, **self.meta,
                             "points": [p.to_json() for p in self.points]}
        if self.centres:
            d["centres"] = [p.to_json() for p in self.centres]
        return d


@dataclass
class PointDataset:
    """A labelled folder: ``root``, the class names (channel order) and one record per image."""

    root: Path
    classes: list[str]
    images: list[ImageLabels]
    centre_classes: list[str] = field(default_factory=list)

    def image_path(self, i: int) -> Path:
        return self.root / self.images[i].file

    def __len__(self) -> int:
        return len(self.images)


def write_point_labels(root: str | Path, classes: list[str], images: list[ImageLabels],
                       centre_classes: list[str] | None = None) -> Path:
    """Write ``root/labels.json`` atomically (the images are written by the caller)."""
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "classes": list(classes)}
    if centre_classes:
        doc["centre_classes"] = list(centre_classes)
    doc["images"] = [im.to_json() for im in images]
    return write_json(Path(root) / LABELS, doc)


def read_point_labels(root: str | Path, check_files: bool = True) -> PointDataset:
    """Read ``root/labels.json`` (or a path to the JSON file itself) and validate every field."""
    root = Path(root)
    path = root if root.suffix == ".json" else root / LABELS
    root = path.parent
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such label file (a points dataset holds {LABELS} and images/)")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"invalid JSON ({exc.msg})", path=path, line=exc.lineno) from None
    except UnicodeDecodeError:
        raise DataFormatError("not UTF-8 text", path=path) from None
    if not isinstance(doc, dict):
        raise DataFormatError("expected a JSON object at the top level", path=path)
    if doc.get("format") != FORMAT:
        raise DataFormatError(f"expected {FORMAT!r}, found {doc.get('format')!r}", path=path, field="format")
    if not isinstance(doc.get("version"), int) or doc["version"] > VERSION:
        raise DataFormatError(f"expected version <= {VERSION}, found {doc.get('version')!r}", path=path,
                              field="version")
    classes = _names(doc.get("classes"), path, "classes")
    centre_classes = _names(doc.get("centre_classes", []), path, "centre_classes", allow_empty=True)
    raw = doc.get("images")
    if not isinstance(raw, list):
        raise DataFormatError("expected a list of image records", path=path, field="images")
    images = []
    seen: set[str] = set()
    for i, rec in enumerate(raw):
        where = f"images[{i}]"
        if not isinstance(rec, dict):
            raise DataFormatError("expected an object", path=path, field=where)
        file = rec.get("file")
        if not isinstance(file, str) or not file:
            raise DataFormatError("expected a relative image path", path=path, field=f"{where}.file")
        if file in seen:
            raise DataFormatError(f"image {file!r} is listed twice", path=path, field=f"{where}.file")
        seen.add(file)
        if check_files and not (root / file).is_file():
            raise DataFormatError(f"image file {file!r} does not exist", path=path, field=f"{where}.file")
        width, height = (_positive_int(rec.get(k), path, f"{where}.{k}") for k in ("width", "height"))
        points = _points(rec.get("points"), classes, width, height, path, f"{where}.points")
        centres = _points(rec.get("centres", []), centre_classes or classes, width, height, path,
                          f"{where}.centres")
        meta = {k: v for k, v in rec.items() if k not in ("file", "width", "height", "points", "centres")}
        images.append(ImageLabels(file, width, height, points, centres, meta))
    if check_files:  # images beside the labels that labels.json does not list are not used: say so
        folders = {(root / f).parent for f in seen}
        unlisted = sorted(str(p.relative_to(root)) for d in folders if d.is_dir() for p in d.iterdir()
                          if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
                          and str(p.relative_to(root)) not in seen)
        if unlisted:
            log.warning("%s: %d image(s) beside the labelled ones are not listed and are not used (first: %s)",
                        path, len(unlisted), unlisted[0])
    return PointDataset(root=root, classes=classes, images=images, centre_classes=centre_classes)


def _names(value: Any, path: Path, where: str, allow_empty: bool = False) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise DataFormatError("expected a list of non-empty names", path=path, field=where)
    if not value and not allow_empty:
        raise DataFormatError("expected at least one class name", path=path, field=where)
    if len(set(value)) != len(value):
        raise DataFormatError(f"duplicate names in {value}", path=path, field=where)
    return list(value)


def _positive_int(value: Any, path: Path, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise DataFormatError(f"expected a positive integer, found {value!r}", path=path, field=where)
    return value


def _number(value: Any, path: Path, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DataFormatError(f"expected a finite number, found {value!r}", path=path, field=where)
    return float(value)


def _points(value: Any, classes: list[str], width: int, height: int, path: Path, where: str) -> list[LabelledPoint]:
    if not isinstance(value, list):
        raise DataFormatError("expected a list of points", path=path, field=where)
    out = []
    for j, p in enumerate(value):
        w = f"{where}[{j}]"
        if not isinstance(p, dict):
            raise DataFormatError("expected an object with x, y and type", path=path, field=w)
        x, y = _number(p.get("x"), path, f"{w}.x"), _number(p.get("y"), path, f"{w}.y")
        if not (-0.5 <= x <= width - 0.5):
            raise DataFormatError(f"x = {x} lies outside the image (width {width})", path=path, field=f"{w}.x")
        if not (-0.5 <= y <= height - 0.5):
            raise DataFormatError(f"y = {y} lies outside the image (height {height})", path=path, field=f"{w}.y")
        t = p.get("type")
        if t not in classes:
            raise DataFormatError(f"unknown type {t!r}; expected one of {classes}", path=path, field=f"{w}.type")
        r = p.get("radius")
        if r is not None:
            r = _number(r, path, f"{w}.radius")
            if r <= 0:
                raise DataFormatError(f"radius must be positive, found {r}", path=path, field=f"{w}.radius")
        out.append(LabelledPoint(x, y, t, r))
    return out
