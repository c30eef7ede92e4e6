"""The Jacquard grasping dataset, read and written exactly as it is stored.

One view ``<n>_<id>`` of object ``<id>`` is a set of files in one folder (the dataset nests them in
``<id>/`` folders; flat folders work too)::

    <n>_<id>_RGB.png              RGB image (1024x1024 in the real dataset; any size here)
    <n>_<id>_perfect_depth.tiff   float32 depth in metres, rendered without noise
    <n>_<id>_stereo_depth.tiff    float32 depth from simulated stereo, -1 = invalid
    <n>_<id>_mask.png             object mask (0 / 255)
    <n>_<id>_grasps.txt           one grasp a line: x;y;theta;w;h (theta in degrees, image y down,
                                  so its sign flips relative to graspkit's angle; w = opening, h = jaw)

The simulator writes this format too (:func:`write_jacquard`), so one reader loads both.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.geometry import Grasps
from graspkit.io.errors import DataFormatError
from graspkit.io.textfile import read_text
from graspkit.io.grasp_sample import GraspSample

log = logging.getLogger(__name__)

DEPTH_KINDS = ("perfect", "stereo")
_NAME = re.compile(r"^(\d+)_(.+)_grasps\.txt$")


@dataclass(frozen=True)
class JacquardFiles:
    name: str  # "<n>_<id>"
    object_id: str
    folder: Path

    def path(self, suffix: str) -> Path:
        return self.folder / f"{self.name}_{suffix}"


def find_jacquard(root: str | Path) -> list[JacquardFiles]:
    """Every Jacquard view under ``root`` (flat or nested), sorted by object id then view number."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such folder")
    found = []
    for g in root.rglob("*_grasps.txt"):
        m = _NAME.match(g.name)
        if m:
            found.append((m.group(2), int(m.group(1)), JacquardFiles(f"{m.group(1)}_{m.group(2)}", m.group(2), g.parent)))
    found.sort(key=lambda t: (t[0], t[1], str(t[2].folder)))
    return [f for *_, f in found]


def find_unlabelled_jacquard(root: str | Path) -> list[tuple[Path, str]]:
    """Views under ``root`` with an RGB image but no ``_grasps.txt``: ``(image, reason)`` each, so that
    an evaluation reports them rather than silently leaving them out."""
    out = []
    for rgb in sorted(Path(root).rglob("*_RGB.png")):
        stem = rgb.name[: -len("_RGB.png")]
        if not (rgb.parent / f"{stem}_grasps.txt").is_file():
            out.append((rgb, f"no label file {stem}_grasps.txt"))
    return out


def read_grasps_txt(path: str | Path) -> Grasps:
    """The grasps of a ``_grasps.txt`` file (``x;y;theta;w;h`` lines)."""
    path = Path(path)
    return parse_grasps_txt(read_text(path), path)


def format_grasps_txt(grasps: Grasps) -> str:
    """The text of a ``_grasps.txt`` file, one ``x;y;theta;w;h`` line per grasp, as Jacquard writes it."""
    return "".join(f"{x:.5f};{y:.5f};{t:.4f};{o:.4f};{j:.4f}\n" for x, y, t, o, j in grasps.to_jacquard())


def parse_grasps_txt(text: str, path: str | Path | None = None) -> Grasps:
    """:func:`read_grasps_txt` on a file's text (``path`` only names it in errors)."""
    rows = []
    for lineno, ln in enumerate(text.splitlines(), start=1):
        if not ln.strip():
            continue
        parts = ln.strip().split(";")
        if len(parts) != 5:
            raise DataFormatError(f"expected 5 fields x;y;theta;w;h, found {len(parts)}", path=path, line=lineno)
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise DataFormatError(f"not a number in {ln.strip()!r}", path=path, line=lineno) from None
        for name, v in zip(("x", "y", "theta", "w", "h"), vals):
            if not np.isfinite(v):
                raise DataFormatError(f"{name} is not finite", path=path, line=lineno, field=name)
        if vals[3] <= 0 or vals[4] <= 0:
            raise DataFormatError(f"w and h must be > 0 (got {vals[3]:g}, {vals[4]:g})", path=path, line=lineno,
                                  field="w" if vals[3] <= 0 else "h")
        rows.append(vals)
    if not rows:
        return Grasps.empty()
    return Grasps.from_jacquard(np.array(rows))


def _read_depth(path: Path) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise DataFormatError("missing depth image", path=path)
    d = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if d is None or d.ndim != 2:
        raise DataFormatError("cannot read a single-channel depth tiff", path=path)
    d = d.astype(np.float32)
    d[~np.isfinite(d) | (d < 0)] = 0.0  # -1 marks invalid stereo depth; graspkit uses 0
    return d


def read_jacquard(files: JacquardFiles, depth: str = "perfect") -> GraspSample:
    """One :class:`graspkit.io.grasp_sample.GraspSample`; ``depth`` picks ``perfect`` or ``stereo``."""
    import cv2

    if depth not in DEPTH_KINDS:
        raise ValueError(f"depth must be one of {DEPTH_KINDS}, got {depth!r}")
    rgb_path = files.path("RGB.png")
    bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataFormatError("missing or unreadable image", path=rgb_path)
    d = _read_depth(files.path(f"{depth}_depth.tiff"))
    if d.shape != bgr.shape[:2]:
        raise DataFormatError(f"depth is {d.shape[1]}x{d.shape[0]}, image {bgr.shape[1]}x{bgr.shape[0]}",
                              path=files.path(f"{depth}_depth.tiff"))
    mask = None
    mask_path = files.path("mask.png")
    if mask_path.is_file():
        m = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
        if m is None or m.shape != d.shape:
            raise DataFormatError("mask unreadable or of another size than the image", path=mask_path)
        mask = m > 127
    return GraspSample(rgb=np.ascontiguousarray(bgr[:, :, ::-1]), depth=d, grasps=read_grasps_txt(files.path("grasps.txt")),
                       object_id=files.object_id, name=files.name, source=str(files.folder), mask=mask)


def write_jacquard(folder: str | Path, view: int, object_id: str, rgb: np.ndarray, perfect_depth: np.ndarray,
                   stereo_depth: np.ndarray, mask: np.ndarray, grasps: Grasps) -> JacquardFiles:
    """Write one view as Jacquard does (``stereo_depth`` 0/NaN -> -1), every file atomically."""
    import cv2

    from graspkit.io.atomic import atomic_path, write_text

    if not re.fullmatch(r"[\w\-]+", object_id):
        raise ValueError(f"object id {object_id!r}: use letters, digits, '-' and '_' only")
    folder = Path(folder)
    files = JacquardFiles(f"{int(view)}_{object_id}", object_id, folder)
    h, w = perfect_depth.shape
    for name, arr in (("rgb", rgb[..., 0]), ("stereo_depth", stereo_depth), ("mask", mask)):
        if arr.shape != (h, w):
            raise ValueError(f"{name}: expected {w}x{h} like the depth, got shape {arr.shape}")
    stereo = np.where(np.isfinite(stereo_depth) & (stereo_depth > 0), stereo_depth, -1.0).astype(np.float32)

    def imwrite(suffix: str, image: np.ndarray) -> None:
        with atomic_path(files.path(suffix)) as tmp:
            if not cv2.imwrite(str(tmp), image):
                raise OSError(f"cannot write {files.path(suffix)}")

    imwrite("RGB.png", np.ascontiguousarray(np.asarray(rgb, np.uint8)[:, :, ::-1]))
    imwrite("perfect_depth.tiff", np.asarray(perfect_depth, np.float32))
    imwrite("stereo_depth.tiff", stereo)
    imwrite("mask.png", np.where(np.asarray(mask, bool), 255, 0).astype(np.uint8))
    write_text(files.path("grasps.txt"), format_grasps_txt(grasps))
    return files
