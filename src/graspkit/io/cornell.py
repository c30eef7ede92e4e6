"""The Cornell grasping dataset, read exactly as it is stored.

One image ``pcdXXXX`` is a set of files in one folder (the dataset ships them flat or in numbered
sub-folders ``01/ .. 10/``; both are found)::

    pcdXXXXr.png      640x480 RGB (Kinect)
    pcdXXXXd.tiff     float32 depth in metres (made from the point cloud; optional)
    pcdXXXX.txt       PCD v0.7 ASCII point cloud; field 4 ("index") is the pixel index, row = i // 640
    pcdXXXXcpos.txt   positive rectangles: 4 lines "x y" per rectangle, p0 -> p1 spans the opening
    pcdXXXXcneg.txt   negative rectangles, same layout

Real rectangle files contain ``NaN NaN`` lines: such a line invalidates its own rectangle only.
When no tiff exists the depth is made from the point cloud: the pixel holds the point's distance
from the camera (as the tiffs of GG-CNN / GR-ConvNet do); pixels without a point hold 0 (= no data).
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

#: Cornell images are 640 x 480; the point cloud's pixel index is row * WIDTH + col
WIDTH, HEIGHT = 640, 480
_NAME = re.compile(r"^pcd(\d+)cpos\.txt$")


@dataclass(frozen=True)
class CornellFiles:
    """Paths of one Cornell image; ``depth`` / ``cloud`` may be missing (``None``)."""

    name: str  # "pcd0100"
    rgb: Path
    positives: Path
    negatives: Path | None
    depth: Path | None
    cloud: Path | None


def find_cornell(root: str | Path) -> list[CornellFiles]:
    """Every Cornell image under ``root`` (flat or nested), sorted by name."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such folder")
    found = []
    for pos in sorted(root.rglob("pcd*cpos.txt")):
        if not _NAME.match(pos.name):
            continue
        stem = pos.name[: -len("cpos.txt")]
        folder = pos.parent

        def maybe(suffix: str) -> Path | None:
            p = folder / f"{stem}{suffix}"
            return p if p.is_file() else None

        rgb = folder / f"{stem}r.png"
        if not rgb.is_file():
            raise DataFormatError(f"rectangles without their image (expected {rgb.name})", path=pos)
        found.append(CornellFiles(stem, rgb, pos, maybe("cneg.txt"), maybe("d.tiff"), maybe(".txt")))
    found.sort(key=lambda f: f.name)
    return found


def find_unlabelled_cornell(root: str | Path) -> list[tuple[Path, str]]:
    """Images under ``root`` (``pcd<n>r.png``) with no ``pcd<n>cpos.txt``: ``(image, reason)`` each,
    so that an evaluation reports them rather than silently leaving them out."""
    out = []
    for rgb in sorted(Path(root).rglob("pcd*r.png")):
        stem = rgb.name[: -len("r.png")]
        if re.match(r"^pcd\d+$", stem) and not (rgb.parent / f"{stem}cpos.txt").is_file():
            out.append((rgb, f"no label file {stem}cpos.txt"))
    return out


def read_rectangles(path: str | Path) -> Grasps:
    """Rectangles of a ``cpos``/``cneg`` file as :class:`Grasps`; rectangles with a NaN line are dropped."""
    path = Path(path)
    return parse_rectangles(read_text(path), path)


def format_rectangles(grasps: Grasps) -> str:
    """The text of a ``cpos``/``cneg`` file: 4 lines ``x y`` per rectangle (corners, 3 decimals),
    ``p0 -> p1`` spanning the opening, as :func:`read_rectangles` reads them."""
    return "".join(f"{x:.3f} {y:.3f}\n" for rect in grasps.corners() for x, y in rect)


def parse_rectangles(text: str, path: str | Path | None = None) -> Grasps:
    """:func:`read_rectangles` on a file's text (``path`` only names it in errors)."""
    rows: list[tuple[float, float]] = []
    lines = text.splitlines()
    content = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip()]
    if len(content) % 4:
        raise DataFormatError(f"expected 4 lines per rectangle, found {len(content)} non-empty lines",
                              path=path, line=content[-1][0] if content else None)
    for lineno, ln in content:
        parts = ln.split()
        if len(parts) != 2:
            raise DataFormatError(f"expected 'x y', found {len(parts)} fields: {ln.strip()!r}", path=path, line=lineno)
        try:
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise DataFormatError(f"not a number: {ln.strip()!r}", path=path, line=lineno) from None
    corners = np.array(rows, dtype=np.float64).reshape(-1, 4, 2)
    keep = np.all(np.isfinite(corners), axis=(1, 2))
    # degenerate rectangles (two equal corners) occur too; they cannot be a grasp
    e_open = np.linalg.norm(corners[:, 1] - corners[:, 0], axis=1)
    e_jaw = np.linalg.norm(corners[:, 2] - corners[:, 1], axis=1)
    keep &= (np.nan_to_num(e_open) > 1e-6) & (np.nan_to_num(e_jaw) > 1e-6)
    if np.any(~keep):
        # Cornell's own files hold such rows; counted in the log rather than silently left out
        log.info("%s: left out %d of %d rectangles (NaN or zero size)", path, int((~keep).sum()), len(keep))
    if not np.any(keep):
        return Grasps.empty()
    return Grasps.from_corners(corners[keep])


def read_pcd_depth(path: str | Path, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    """Depth image ``(height, width)`` float32 (metres, 0 = no point) from a Cornell PCD v0.7 ASCII cloud.

    Each point goes to pixel ``index`` (row ``index // width``); its value is the point's distance
    from the origin. Clouds stored in millimetres (median range above 20) are converted to metres.
    """
    path = Path(path)
    with open(path, encoding="ascii", errors="replace") as f:
        header: dict[str, list[str]] = {}
        lineno = 0
        for raw in f:
            lineno += 1
            ln = raw.strip()
            if not ln or ln.startswith("#"):
                continue
            key, *vals = ln.split()
            header[key.upper()] = vals
            if key.upper() == "DATA":
                break
        else:
            raise DataFormatError("no DATA line: not a PCD file", path=path)
        if header["DATA"] != ["ascii"]:
            raise DataFormatError(f"only ASCII PCD is supported, found DATA {' '.join(header['DATA'])}",
                                  path=path, line=lineno, field="DATA")
        fields = [v.lower() for v in header.get("FIELDS", [])]
        for need in ("x", "y", "z", "index"):
            if need not in fields:
                raise DataFormatError(f"FIELDS lacks {need!r} (found {' '.join(fields)})", path=path, field="FIELDS")
        data_start = lineno
        text = f.read()
    try:
        values = np.loadtxt(text.splitlines(), dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise DataFormatError(f"bad point line after the header ({exc})", path=path, line=data_start + 1) from None
    if values.shape[1] != len(fields):
        raise DataFormatError(f"expected {len(fields)} values per point, found {values.shape[1]}",
                              path=path, line=data_start + 1)
    xyz = values[:, [fields.index("x"), fields.index("y"), fields.index("z")]]
    index = values[:, fields.index("index")].astype(np.int64)
    bad = (index < 0) | (index >= width * height)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise DataFormatError(f"pixel index {index[i]} outside the {width}x{height} image",
                              path=path, line=data_start + 1 + i, field="index")
    rng = np.linalg.norm(xyz, axis=1)
    finite = np.isfinite(rng)
    if finite.any() and np.median(rng[finite]) > 20.0:
        rng = rng / 1000.0  # millimetres
    depth = np.zeros(width * height, dtype=np.float32)
    depth[index[finite]] = rng[finite]
    return depth.reshape(height, width)


def read_cornell(files: CornellFiles) -> GraspSample:
    """One :class:`graspkit.io.grasp_sample.GraspSample` (RGB, depth in metres, positive grasps)."""
    import cv2

    bgr = cv2.imread(str(files.rgb), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataFormatError("cannot read image", path=files.rgb)
    if files.depth is not None:
        depth = cv2.imread(str(files.depth), cv2.IMREAD_UNCHANGED)
        if depth is None or depth.ndim != 2:
            raise DataFormatError("cannot read a single-channel depth tiff", path=files.depth)
        depth = depth.astype(np.float32)
    elif files.cloud is not None:
        depth = read_pcd_depth(files.cloud, bgr.shape[1], bgr.shape[0])
    else:
        raise DataFormatError(f"no depth: neither {files.name}d.tiff nor {files.name}.txt", path=files.rgb.parent)
    if depth.shape != bgr.shape[:2]:
        raise DataFormatError(f"depth is {depth.shape[1]}x{depth.shape[0]}, image {bgr.shape[1]}x{bgr.shape[0]}",
                              path=files.depth or files.cloud)
    grasps = read_rectangles(files.positives)
    return GraspSample(rgb=np.ascontiguousarray(bgr[:, :, ::-1]), depth=depth, grasps=grasps,
                       object_id=files.name, name=files.name, source=str(files.rgb.parent))
