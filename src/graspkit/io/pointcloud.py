"""Point clouds in and out: PCD/PLY files (through Open3D) and depth images plus intrinsics.

Organised clouds (a Kinect's 640x480 grid, NaN where the sensor had no return) keep their grid:
:attr:`PointCloud.points` is then ``(H, W, 3)``, otherwise ``(N, 3)``. Coordinates are metres in
the sensor's frame (x right, y down, z forward for a camera).

Formats read:

- ``.pcd`` (PCL's format, ASCII, binary and binary_compressed; the header is checked here so that a
  bad file names its line, the data is read by Open3D);
- ``.ply`` (ASCII and binary, read and checked here: Open3D only warns about a truncated file;
  Open3D reads the rare layouts with list properties before the vertices);
- depth images ``.png`` (16-bit, millimetres by default), ``.tif``/``.tiff`` (float metres) and ``.npy``
  (float metres, read without pickle), which need camera intrinsics.

:func:`write_pcd` writes organised binary PCD (with an optional per-point ``label`` field, the
ground truth of simulated scenes), which PCL, Open3D and :func:`read_cloud` all read.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.geometry.camera import PinholeCamera
from graspkit.io.atomic import write_bytes
from graspkit.io.camera_file import read_camera
from graspkit.io.errors import DataFormatError

log = logging.getLogger(__name__)

CLOUD_SUFFIXES = (".pcd", ".ply")
DEPTH_SUFFIXES = (".png", ".tif", ".tiff", ".npy")
PNG_DEPTH_SCALE = 0.001  #: metres per unit of a 16-bit depth PNG (millimetres, as Kinect tools write)
_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")


@dataclass
class PointCloud:
    """Points ``(H, W, 3)`` (organised) or ``(N, 3)``, metres, NaN = no return; colours in [0, 1]."""

    points: np.ndarray
    colors: np.ndarray | None = None
    labels: np.ndarray | None = None  # per-point int labels (ground truth of simulated clouds), same grid
    source: str | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64)
        if p.ndim not in (2, 3) or p.shape[-1] != 3:
            raise ValueError(f"points: expected (N, 3) or (H, W, 3), got {p.shape}")
        self.points = p
        for name in ("colors", "labels"):
            v = getattr(self, name)
            if v is not None and v.shape[:p.ndim - 1] != p.shape[:-1]:
                raise ValueError(f"{name}: shape {v.shape} does not match points {p.shape}")

    @property
    def organised(self) -> bool:
        return self.points.ndim == 3

    @property
    def grid(self) -> tuple[int, int] | None:
        """``(height, width)`` of an organised cloud, else ``None``."""
        return self.points.shape[:2] if self.organised else None

    def flat(self) -> tuple[np.ndarray, np.ndarray]:
        """The finite points ``(M, 3)`` and their indices ``(M,)`` into the flattened grid."""
        p = self.points.reshape(-1, 3)
        idx = np.flatnonzero(np.isfinite(p[:, 0] + p[:, 1] + p[:, 2]))  # column sums: fast, NaN/inf-propagating
        return p[idx], idx

    def __len__(self) -> int:
        return int(np.prod(self.points.shape[:-1]))


# ---------------------------------------------------------------------------------------------------
# PCD header


@dataclass(frozen=True)
class PcdHeader:
    fields: tuple[str, ...]
    sizes: tuple[int, ...]
    types: tuple[str, ...]
    counts: tuple[int, ...]
    width: int
    height: int
    points: int
    data: str
    data_offset: int  # byte offset of the data section


def read_pcd_header(path: str | Path) -> PcdHeader:
    """Parse and check a PCD header; errors name the file, line and field."""
    path = Path(path)
    with open(path, "rb") as f:
        raw = f.read(4096)
    entries: dict[str, tuple[int, list[str]]] = {}
    offset = 0
    for lineno, line in enumerate(raw.split(b"\n"), start=1):
        offset += len(line) + 1
        text = line.decode("ascii", errors="replace").strip()
        if not text or text.startswith("#"):
            continue
        key, *values = text.split()
        if key.upper() not in _PCD_KEYS:
            raise DataFormatError(f"unknown PCD header entry {key!r} (expected one of {', '.join(_PCD_KEYS)})",
                                  path=path, line=lineno, field=key)
        entries[key.upper()] = (lineno, values)
        if key.upper() == "DATA":
            break
    else:
        raise DataFormatError("no DATA line in the first 4096 bytes: not a PCD file", path=path)
    for key in ("FIELDS", "WIDTH", "POINTS", "DATA"):
        if key not in entries:
            raise DataFormatError(f"PCD header lacks {key}", path=path, field=key)

    def ints(key: str, default: list[int] | None = None) -> list[int]:
        if key not in entries:
            if default is None:
                raise DataFormatError(f"PCD header lacks {key}", path=path, field=key)
            return default
        lineno, values = entries[key]
        try:
            return [int(v) for v in values]
        except ValueError:
            raise DataFormatError(f"expected integers, got {' '.join(values)!r}", path=path, line=lineno,
                                  field=key) from None

    fields = tuple(entries["FIELDS"][1])
    n = len(fields)
    sizes, counts = ints("SIZE", [4] * n), ints("COUNT", [1] * n)
    types = tuple(entries["TYPE"][1]) if "TYPE" in entries else ("F",) * n
    for key, vals in (("SIZE", sizes), ("TYPE", types), ("COUNT", counts)):
        if len(vals) != n:
            raise DataFormatError(f"{len(vals)} entries for {n} FIELDS", path=path,
                                  line=entries.get(key, (None,))[0], field=key)
    (width,), height_list, (points,) = ints("WIDTH"), ints("HEIGHT", [1]), ints("POINTS")
    height = height_list[0]
    if width * height != points:
        raise DataFormatError(f"WIDTH {width} x HEIGHT {height} = {width * height}, but POINTS is {points}",
                              path=path, line=entries["POINTS"][0], field="POINTS")
    missing = [c for c in "xyz" if c not in fields]
    if missing:
        raise DataFormatError(f"no {', '.join(missing)} field (FIELDS {' '.join(fields)})", path=path,
                              line=entries["FIELDS"][0], field="FIELDS")
    data = entries["DATA"][1][0].lower() if entries["DATA"][1] else ""
    if data not in ("ascii", "binary", "binary_compressed"):
        raise DataFormatError(f"DATA must be ascii, binary or binary_compressed, got {data!r}", path=path,
                              line=entries["DATA"][0], field="DATA")
    return PcdHeader(fields, tuple(sizes), types, tuple(counts), width, height, points, data, offset)


# ---------------------------------------------------------------------------------------------------
# PLY (Open3D only prints a warning on a truncated or corrupt PLY file and returns a cloud of the
# declared size, filled with whatever was in memory; it also refuses a valid file with a Latin-1
# comment): the header and data are checked, and the usual layouts read, here

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_PLY_HEADER_MAX = 65536


@dataclass(frozen=True)
class PlyElement:
    name: str
    count: int
    properties: tuple[str, ...]
    types: tuple[str | None, ...]  # numpy type of each property; None = a list property
    line: int  # header line of the ``element`` entry

    @property
    def fixed(self) -> bool:
        return all(t is not None for t in self.types)

    def row_bytes(self) -> int:
        return sum(np.dtype(t).itemsize for t in self.types)


@dataclass(frozen=True)
class PlyHeader:
    format: str  # ascii, binary_little_endian or binary_big_endian
    elements: tuple[PlyElement, ...]
    header_lines: int
    data_offset: int

    @property
    def vertex(self) -> PlyElement:
        return next(e for e in self.elements if e.name == "vertex")

    @property
    def vertices(self) -> int:
        return self.vertex.count

    def before_vertex(self) -> list[PlyElement]:
        return list(self.elements[:[e.name for e in self.elements].index("vertex")])


def read_ply_header(path: str | Path) -> PlyHeader:
    """Parse and check a PLY header; errors name the file, line and field."""
    path = Path(path)
    with open(path, "rb") as f:
        raw = f.read(_PLY_HEADER_MAX)
    if not raw.startswith(b"ply"):
        raise DataFormatError("not a PLY file (it does not start with 'ply')", path=path, line=1)
    end = raw.find(b"end_header")
    if end < 0:
        raise DataFormatError(f"no end_header in the first {_PLY_HEADER_MAX} bytes: not a PLY file", path=path)
    nl = raw.find(b"\n", end)
    if nl < 0:
        raise DataFormatError("nothing after end_header: no data", path=path)
    lines = raw[:nl].decode("latin-1").split("\n")
    fmt, elements = None, []
    for lineno, text in enumerate(lines[1:], start=2):
        parts = text.split()
        if not parts or parts[0] in ("comment", "obj_info", "end_header"):
            continue
        if parts[0] == "format":
            if len(parts) < 2 or parts[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise DataFormatError(f"unknown PLY format {' '.join(parts[1:])!r}", path=path, line=lineno,
                                      field="format")
            fmt = parts[1]
        elif parts[0] == "element":
            if len(parts) != 3 or not parts[2].isdigit():
                raise DataFormatError(f"expected 'element NAME COUNT', got {text.strip()!r}", path=path,
                                      line=lineno, field="element")
            elements.append((parts[1], int(parts[2]), [], [], lineno))
        elif parts[0] == "property":
            if not elements:
                raise DataFormatError("property before any element", path=path, line=lineno, field="property")
            if len(parts) == 5 and parts[1] == "list":
                elements[-1][2].append(parts[4])
                elements[-1][3].append(None)
            elif len(parts) == 3 and parts[1] in _PLY_TYPES:
                elements[-1][2].append(parts[2])
                elements[-1][3].append(_PLY_TYPES[parts[1]])
            else:
                raise DataFormatError(f"unknown property {' '.join(parts[1:])!r}", path=path, line=lineno,
                                      field="property")
        else:
            raise DataFormatError(f"unknown PLY header entry {parts[0]!r}", path=path, line=lineno, field=parts[0])
    if fmt is None:
        raise DataFormatError("PLY header lacks a format line", path=path, field="format")
    elems = tuple(PlyElement(n, c, tuple(p), tuple(t), ln) for n, c, p, t, ln in elements)
    vertex = next((e for e in elems if e.name == "vertex"), None)
    if vertex is None:
        raise DataFormatError("no vertex element: not a point cloud", path=path, field="element vertex")
    missing = [c for c in "xyz" if c not in vertex.properties]
    if missing:
        raise DataFormatError(f"no {', '.join(missing)} vertex property", path=path, line=vertex.line,
                              field="element vertex")
    if vertex.count == 0:
        raise DataFormatError("the header declares 0 vertices: no points", path=path, line=vertex.line,
                              field="element vertex")
    return PlyHeader(fmt, elems, len(lines), nl + 1)


def read_ply_vertices(path: Path, header: PlyHeader) -> np.ndarray | None:
    """The vertex table ``(N, properties)`` as float64, after checking that the data holds the vertices
    the header declares (as numbers, in ASCII); ``None`` where list properties come first (Open3D reads those)."""
    before, vertex = header.before_vertex(), header.vertex
    where = {"path": path, "line": vertex.line, "field": "element vertex"}
    size = path.stat().st_size - header.data_offset
    if header.format != "ascii":
        if not all(e.fixed for e in (*before, vertex)):
            return None
        skip = sum(e.count * e.row_bytes() for e in before)
        need = skip + vertex.count * vertex.row_bytes()
        if size < need:
            have = max(0, size - skip) // vertex.row_bytes()
            raise DataFormatError(f"the header declares {vertex.count} vertices ({need} bytes), the data holds "
                                  f"only {max(size, 0)} bytes ({have} vertices): truncated or corrupt", **where)
        order = "<" if header.format == "binary_little_endian" else ">"
        dtype = np.dtype([(f"p{k}", order + t) for k, t in enumerate(vertex.types)])
        with open(path, "rb") as f:
            f.seek(header.data_offset + skip)
            rec = np.frombuffer(f.read(vertex.count * dtype.itemsize), dtype=dtype)
        return np.stack([rec[n].astype(np.float64) for n in dtype.names], axis=1)
    with open(path, "rb") as f:
        f.seek(header.data_offset)
        data = f.read()
    lines = data.split(b"\n")
    skip = sum(e.count for e in before)
    rows = lines[skip:skip + vertex.count]
    if len(rows) < vertex.count or not rows[-1].strip():
        n = sum(1 for r in rows if r.strip())
        raise DataFormatError(f"the header declares {vertex.count} vertices, the data has {n} lines: truncated",
                              **where)
    n_props = len(vertex.properties)
    if vertex.fixed:
        tokens = b" ".join(rows).split()
        if len(tokens) == n_props * vertex.count:
            try:
                return np.array(tokens, dtype=np.float64).reshape(vertex.count, n_props)
            except ValueError:
                pass
    first_line = header.header_lines + 1 + skip
    for k, row in enumerate(rows):  # slow path: name the first bad line
        parts = row.split()
        if len(parts) < n_props or (vertex.fixed and len(parts) != n_props):
            raise DataFormatError(f"expected {n_props} values ({' '.join(vertex.properties)}), found {len(parts)}",
                                  path=path, line=first_line + k)
        for name, v in zip(vertex.properties, parts):
            try:
                float(v)
            except ValueError:
                raise DataFormatError(f"not a number: {v.decode('ascii', errors='replace')!r}", path=path,
                                      line=first_line + k, field=name) from None
    return None  # list properties in the vertex element: checked, Open3D reads them


def _read_ply(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    header = read_ply_header(path)
    table = read_ply_vertices(path, header)
    if table is None:
        return _read_open3d(path, header.vertices)
    props = header.vertex.properties
    pts = table[:, [props.index(c) for c in "xyz"]]
    colors = None
    if all(c in props for c in ("red", "green", "blue")):
        k = [props.index(c) for c in ("red", "green", "blue")]
        colors = table[:, k]
        t = header.vertex.types[k[0]]
        if t is not None and t[0] in "iu":  # integer colours: 0-255 (or 0-65535)
            colors = colors / float(np.iinfo(np.dtype(t)).max)
    return pts, colors


# ---------------------------------------------------------------------------------------------------
# readers


def _read_open3d(path: Path, expected: int | None) -> tuple[np.ndarray, np.ndarray | None]:
    from graspkit._deps import open3d

    o3d = open3d()
    # Open3D reports a failed read as a warning on stdout, not an error: the files are checked before
    # this, and what it would still print is silenced (the error raised here names the file)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        pcd = o3d.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
    pts = np.asarray(pcd.points, dtype=np.float64)
    if expected is not None and len(pts) != expected:
        raise DataFormatError(f"header promises {expected} points, but only {len(pts)} could be read "
                              f"(truncated or corrupt data)", path=path, field="POINTS")
    if len(pts) == 0:
        raise DataFormatError("no points could be read (empty or not a point cloud)", path=path)
    colors = np.asarray(pcd.colors, dtype=np.float64) if pcd.has_colors() else None
    return pts, colors


def check_pcd_data(path: Path, header: PcdHeader) -> None:
    """Check that the data section holds ``POINTS`` points (Open3D fills a short file with garbage)."""
    row = sum(s * c for s, c in zip(header.sizes, header.counts))
    size = path.stat().st_size - header.data_offset
    if header.data == "ascii":
        _check_ascii_data(path, header)
    elif header.data == "binary":
        if size < row * header.points:
            raise DataFormatError(f"header promises {header.points} points ({row * header.points} bytes), "
                                  f"the data has only {max(size, 0)} bytes", path=path, field="POINTS")
    else:
        with open(path, "rb") as f:
            f.seek(header.data_offset)
            sizes = np.frombuffer(f.read(8), "<u4")
        if len(sizes) != 2 or sizes[1] != row * header.points or size - 8 < sizes[0]:
            raise DataFormatError(f"compressed data does not hold {header.points} points of {row} bytes",
                                  path=path, field="POINTS")


def _check_ascii_data(path: Path, header: PcdHeader) -> None:
    """Every ASCII data line holds one number per field value (Open3D reads ``abc def ghi`` as the
    point (0, 0, 0) without a word); ``nan`` / ``inf`` are numbers here (no return)."""
    with open(path, "rb") as f:
        f.seek(header.data_offset)
        data = f.read()
    with open(path, "rb") as f:  # the header's lines come first: count them to name a data line
        first_line = f.read(header.data_offset).count(b"\n") + 1
    lines = data.split(b"\n")
    content = [ln for ln in lines if ln.strip()]
    if len(content) != header.points:
        raise DataFormatError(f"header promises {header.points} points, the data has {len(content)} lines",
                              path=path, field="POINTS")
    per_line = sum(header.counts)
    tokens = data.split()
    try:
        if len(tokens) == per_line * header.points:
            np.array(tokens, dtype=np.float64)
            return
    except ValueError:
        pass
    for k, ln in enumerate(lines):  # slow path: find the first bad line, to name it
        parts = ln.split()
        if not parts:
            continue
        if len(parts) != per_line:
            raise DataFormatError(f"expected {per_line} values ({' '.join(header.fields)}), found {len(parts)}",
                                  path=path, line=first_line + k)
        for name, v in zip((f for f, c in zip(header.fields, header.counts) for _ in range(c)), parts):
            try:
                float(v)
            except ValueError:
                raise DataFormatError(f"not a number: {v.decode('ascii', errors='replace')!r}", path=path,
                                      line=first_line + k, field=name) from None
    raise DataFormatError("unreadable ASCII data", path=path)  # pragma: no cover - the fast path was wrong


def _read_pcd_labels(path: Path, header: PcdHeader) -> np.ndarray | None:
    """The ``label`` field of a binary PCD (the one :func:`write_pcd` writes), else ``None``."""
    if "label" not in header.fields or header.data != "binary":
        return None
    dtype = np.dtype([(f, _pcd_dtype(t, s)) if c == 1 else (f, _pcd_dtype(t, s), (c,))
                      for f, s, t, c in zip(header.fields, header.sizes, header.types, header.counts)])
    with open(path, "rb") as f:
        f.seek(header.data_offset)
        buf = f.read(dtype.itemsize * header.points)
    if len(buf) != dtype.itemsize * header.points:
        raise DataFormatError("binary data is shorter than the header promises", path=path, field="POINTS")
    return np.frombuffer(buf, dtype=dtype)["label"].astype(np.int64)


def _pcd_dtype(t: str, size: int) -> str:
    kind = {"F": "f", "U": "u", "I": "i"}.get(t.upper())
    if kind is None:
        raise ValueError(f"unknown PCD TYPE {t!r}")
    return f"<{kind}{size}"


def read_cloud_file(path: str | Path) -> PointCloud:
    """Read a ``.pcd`` or ``.ply`` file; organised PCD clouds come back as ``(H, W, 3)``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such point-cloud file")
    suffix = path.suffix.lower()
    if suffix == ".pcd":
        header = read_pcd_header(path)
        check_pcd_data(path, header)
        pts, colors = _read_open3d(path, header.points)
        labels = _read_pcd_labels(path, header)
        if header.height > 1:
            shape = (header.height, header.width)
            pts = pts.reshape(*shape, 3)
            colors = None if colors is None else colors.reshape(*shape, 3)
            labels = None if labels is None else labels.reshape(shape)
        return PointCloud(pts, colors, labels, source=str(path))
    if suffix == ".ply":
        pts, colors = _read_ply(path)
        return PointCloud(pts, colors, source=str(path))
    raise DataFormatError(f"unknown point-cloud suffix {suffix!r} (expected {', '.join(CLOUD_SUFFIXES)})", path=path)


MAX_DEPTH_SCALE = 10.0  #: metres per depth unit beyond which a --depth-scale is a typo
MM_LOOKING_FLOAT = 20.0  #: float depth (metres) whose median valid value exceeds this is not metres


def check_depth_scale(depth_scale: float | None) -> None:
    """``--depth-scale`` (metres per depth unit): ``None`` (the format's default) or in (0, 10]."""
    if depth_scale is None:
        return
    if (isinstance(depth_scale, bool) or not isinstance(depth_scale, (int, float)) or not np.isfinite(depth_scale)
            or not 0 < depth_scale <= MAX_DEPTH_SCALE):
        raise ValueError(f"--depth-scale: expected metres per depth unit, > 0 and <= {MAX_DEPTH_SCALE:g} "
                         f"(0.001 = millimetres), got {depth_scale!r}")


def read_depth_image(path: str | Path, depth_scale: float | None = None) -> np.ndarray:
    """Depth ``(H, W)`` in metres (0 = no data) from a 16-bit PNG (``depth_scale`` m per unit,
    default millimetres), a float TIFF (metres) or a float ``.npy`` (metres, no pickle).

    Refused, naming the file: an 8-bit PNG (no millimetres fit in 8 bits), float depth whose values
    look like millimetres (median > 20), and an image of one flat value (no sensor gives that)."""
    check_depth_scale(depth_scale)
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such depth image")
    return decode_depth_image(path.read_bytes(), path, depth_scale, path.suffix)


#: the first bytes of each depth format graspkit reads, for uploads whose name says nothing
DEPTH_MAGIC = {b"\x89PNG": ".png", b"II*\x00": ".tiff", b"MM\x00*": ".tiff", b"\x93NUMPY": ".npy"}


def decode_depth_image(data: bytes, where: str | Path, depth_scale: float | None = None,
                       suffix: str | None = None) -> np.ndarray:
    """:func:`read_depth_image` of a file's bytes (an upload); errors name ``where``. The format is
    told by ``suffix`` (the file name's), or by the data's first bytes when ``suffix`` is None."""
    import io

    import cv2

    check_depth_scale(depth_scale)
    suffix = (suffix or next((s for m, s in DEPTH_MAGIC.items() if data.startswith(m)), "")).lower()
    if suffix == ".npy":
        try:
            d = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise DataFormatError(f"not a numeric .npy array ({exc})", path=where) from None
    else:
        d = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
        if d is None:
            raise DataFormatError("not a readable image", path=where)
    if d.ndim != 2:
        raise DataFormatError(f"a depth image has one channel, got shape {d.shape}", path=where)
    if np.issubdtype(d.dtype, np.integer):
        if suffix != ".png" and depth_scale is None:
            raise DataFormatError(f"integer depth ({d.dtype}) needs --depth-scale (metres per unit)", path=where)
        if d.dtype.itemsize == 1 and depth_scale is None:
            raise DataFormatError("8-bit image: expected a 16-bit PNG in millimetres", path=where)
        d = d.astype(np.float64) * (PNG_DEPTH_SCALE if depth_scale is None else depth_scale)
    elif np.issubdtype(d.dtype, np.floating):
        d = d.astype(np.float64)
        if depth_scale is None:
            valid = d[np.isfinite(d) & (d > 0)]
            median = float(np.median(valid)) if valid.size else 0.0
            if 50 <= median <= 20_000:  # 5 cm - 20 m once divided by 1000
                raise DataFormatError(f"looks like millimetres; float depth is in metres (median of the valid "
                                      f"values {median:.4g})", path=where)
            if median > MM_LOOKING_FLOAT:
                raise DataFormatError(f"implausible depth: the median valid value is {median:.4g} (float depth is "
                                      f"metres, 0.05-{MM_LOOKING_FLOAT:g} m)", path=where)
        else:
            d *= depth_scale
    else:
        raise DataFormatError(f"unsupported depth dtype {d.dtype}", path=where)
    d[~np.isfinite(d) | (d < 0)] = 0.0
    valid = d[d > 0]
    if valid.size > 1 and valid.min() == valid.max():
        raise DataFormatError(f"one flat value ({valid[0]:.4g} m at every valid pixel): not a sensor's depth image",
                              path=where)
    return d


def cloud_from_depth(depth: np.ndarray, camera: PinholeCamera, rgb: np.ndarray | None = None,
                     source: str | None = None) -> PointCloud:
    """Organised cloud ``(H, W, 3)`` (camera frame, NaN where depth is 0) from z-depth in metres."""
    pts = camera.depth_to_points(depth, organised=True)
    colors = None
    if rgb is not None:
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"rgb: shape {rgb.shape[:2]} does not match depth {depth.shape}")
        colors = rgb.astype(np.float64) / (255.0 if rgb.dtype == np.uint8 else 1.0)
    return PointCloud(pts, colors, source=source)


MIN_RANGE, MAX_RANGE = 0.05, 20.0  #: metres from the sensor of a plausible camera-frame point
MIN_EXTENT = 0.01  #: a scene spans at least this much (metres)


def check_camera_cloud(cloud: PointCloud, path: str | Path | None = None) -> None:
    """Refuse a cloud that cannot be a camera-frame scene in metres, naming ``path``: no finite point,
    every point at (0, 0, 0), most points beyond 20 m (millimetres, or garbage), most behind the
    camera (z <= 0), most outside 0.05-20 m, or every point at one place. Each would otherwise give a
    confident answer (no objects, or a plane fitted to noise) or an error that names no file."""
    where = path if path is not None else cloud.source
    pts, _ = cloud.flat()
    n = len(pts)
    if n < 3:
        raise DataFormatError(f"only {n} finite point{'s' if n != 1 else ''} (NaN / inf = no return): no data",
                              path=where)
    p = pts.astype(np.float64)
    r = np.sqrt((p * p).sum(axis=1))
    nonzero = r > 1e-9
    if not nonzero.any():
        raise DataFormatError(f"every one of the {n} points is (0, 0, 0): no data", path=where)
    p, r = p[nonzero], r[nonzero]
    median = float(np.median(r))
    span = f"expected {MIN_RANGE}-{MAX_RANGE:g} m, metres in the camera frame"
    if median > MAX_RANGE:
        if 1000 * MIN_RANGE <= median <= 1000 * MAX_RANGE:  # in range once divided by 1000
            raise DataFormatError(f"looks like millimetres, not metres: the median point is {median:.0f} m from "
                                  f"the sensor ({span})", path=where)
        raise DataFormatError(f"implausible coordinates: the median point is {median:.3g} m from the sensor "
                              f"({span})", path=where)
    behind = float((p[:, 2] <= 0).mean())
    if behind > 0.5:
        raise DataFormatError(f"{100 * behind:.0f} % of the points are behind the camera (z <= 0): expected a "
                              f"camera-frame cloud, z forward", path=where)
    valid = (r >= MIN_RANGE) & (r <= MAX_RANGE) & (p[:, 2] > 0)
    k = int(valid.sum())
    if k < 3 or k < 0.5 * n:
        raise DataFormatError(f"only {k} of the {n} points lie {MIN_RANGE}-{MAX_RANGE:g} m in front of the sensor "
                              f"({span})", path=where)
    q = p[valid]
    extent = float((q.max(axis=0) - q.min(axis=0)).max())
    if extent < MIN_EXTENT:
        raise DataFormatError(f"all {n} points lie within {1000 * extent:.1f} mm of each other: one spot, no scene",
                              path=where)


def read_cloud(path: str | Path, intrinsics: str | Path | PinholeCamera | None = None,
               depth_scale: float | None = None) -> PointCloud:
    """One entry point: a PCD/PLY file, or a depth image plus intrinsics (JSON or a camera); the cloud
    is checked to be a plausible camera-frame scene in metres (:func:`check_camera_cloud`)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in CLOUD_SUFFIXES:
        cloud = read_cloud_file(path)
        check_camera_cloud(cloud, path)
        return cloud
    if suffix in DEPTH_SUFFIXES:
        if intrinsics is None:
            raise DataFormatError("a depth image needs camera intrinsics (--intrinsics camera.json)", path=path)
        cam = intrinsics if isinstance(intrinsics, PinholeCamera) else read_camera(intrinsics)
        depth = read_depth_image(path, depth_scale)
        if depth.shape != (cam.height, cam.width):
            raise DataFormatError(f"depth is {depth.shape[1]}x{depth.shape[0]}, the intrinsics say "
                                  f"{cam.width}x{cam.height}", path=path)
        cloud = cloud_from_depth(depth, cam, source=str(path))
        check_camera_cloud(cloud, path)
        return cloud
    raise DataFormatError(f"unknown suffix {suffix!r}: expected a point cloud ({', '.join(CLOUD_SUFFIXES)}) "
                          f"or a depth image ({', '.join(DEPTH_SUFFIXES)})", path=path)


# ---------------------------------------------------------------------------------------------------
# writer


def write_pcd(path: str | Path, cloud: PointCloud) -> Path:
    """Write binary PCD v0.7 (x y z [rgb] [label]), organised when the cloud is; atomic."""
    pts = cloud.points.reshape(-1, 3).astype(np.float32)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    cols: dict[str, np.ndarray] = {"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2]}
    if cloud.colors is not None:
        c = np.clip(np.round(cloud.colors.reshape(-1, 3) * 255), 0, 255).astype(np.uint32)
        fields.append(("rgb", "<u4"))
        cols["rgb"] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    if cloud.labels is not None:
        fields.append(("label", "<u4"))
        cols["label"] = np.asarray(cloud.labels).reshape(-1).astype(np.uint32)
    rec = np.empty(len(pts), dtype=np.dtype(fields))
    for name, _ in fields:
        rec[name] = cols[name]
    h, w = cloud.grid if cloud.organised else (1, len(pts))
    types = ["U" if name in ("rgb", "label") else "F" for name, _ in fields]
    header = "\n".join([
        "# .PCD v0.7 - Point Cloud Data file format (graspkit)", "VERSION 0.7",
        "FIELDS " + " ".join(n for n, _ in fields), "SIZE " + " ".join("4" for _ in fields),
        "TYPE " + " ".join(types), "COUNT " + " ".join("1" for _ in fields), f"WIDTH {w}", f"HEIGHT {h}",
        "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {len(pts)}", "DATA binary"]) + "\n"
    return write_bytes(path, header.encode("ascii") + rec.tobytes())


__all__ = ["PcdHeader", "PlyHeader", "PointCloud", "check_camera_cloud", "check_depth_scale", "cloud_from_depth", "read_cloud", "read_cloud_file", "read_depth_image",
           "read_pcd_header", "read_ply_header", "write_pcd"]
