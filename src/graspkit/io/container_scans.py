"""Container scans of paper 000: the state table (table 1), the one-state scan file, pick labels.

Formats (see docs/verify.md and DESIGN.md):

* **State table** (``.tsv``): a header line, then one container state per line with the columns
  ``seq_num``, ``n_rows``, ``distances/mm`` (``n_rows * n_yaw`` numbers, row-major), ``yaws/°``
  (``n_yaw`` angles) and ``pitches/°`` (one per row or one per point). Columns are matched by the
  name before any ``/unit`` suffix, case-insensitive; extra columns are kept verbatim.
* **Scan file**: ``# key: value`` header lines (at least ``seq_num``, ``n_rows``, ``yaw_min``,
  ``yaw_max``, ``yaw_step``, ``max_range_mm``), then one point per line ``r theta phi x y z``
  (mm, yaw degrees, pitch degrees, mm), rows in scan order.
* **Binary scan** (``.npz``, numpy's zip of arrays, read without pickle): the scan file's content
  as arrays ``distances`` (mm, ``(n_rows, n_yaw)``), ``yaws``, ``pitches`` (degrees), scalars
  ``seq_num`` and ``max_range_mm``, and ``extra`` (a JSON object of strings), for a controller
  that has the scanner's arrays at hand: a fraction of a millisecond to read where a 12,000-point
  text scan takes about 20 ms.
* **Pick labels** (``.csv``): ``before_seq,after_seq,label,mode``; label 0 (success), 1 (failure)
  or empty (not evaluable).

Numbers are written with Python's shortest round-trip ``repr``, so ``read(write(x)) == x`` exactly.
A distance of ``0`` or ``>= max_range_mm`` (8191 for a SICK LMS 200) means "no return".
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.geometry.spherical import spherical_to_cartesian
from graspkit.io.atomic import write_bytes, write_text
from graspkit.io.errors import DataFormatError
from graspkit.io.textfile import read_text_exact

log = logging.getLogger(__name__)

#: SICK LMS 200 code for "no return" (the largest value of its 13-bit range field), in mm
NO_RETURN_MM = 8191.0
TABLE_COLUMNS = ("seq_num", "n_rows", "distances", "yaws", "pitches")
TABLE_HEADER = ("seq_num", "n_rows", "distances/mm", "yaws/°", "pitches/°")
SCAN_KEYS = ("seq_num", "n_rows", "yaw_min", "yaw_max", "yaw_step", "max_range_mm")
LABEL_COLUMNS = ("before_seq", "after_seq", "label", "mode")
#: tolerance (mm) of the x y z columns of a scan file against r, theta, phi
XYZ_TOLERANCE_MM = 2.0


@dataclass
class ContainerScan:
    """One container state as the laser scanner saw it.

    ``distances`` is ``(n_rows, n_yaw)`` in mm (row ``r`` at ``yaws[k]``); ``pitches`` is either
    ``(n_rows,)`` (one per row) or ``(n_rows * n_yaw,)`` (one per point), degrees, kept as given so
    that the writer reproduces the input. ``extra`` holds unknown table columns or scan-file header
    keys, verbatim.
    """

    seq_num: int
    distances: np.ndarray
    yaws: np.ndarray
    pitches: np.ndarray
    max_range_mm: float = NO_RETURN_MM
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.distances = np.asarray(self.distances, dtype=np.float64)
        self.yaws = np.asarray(self.yaws, dtype=np.float64).reshape(-1)
        self.pitches = np.asarray(self.pitches, dtype=np.float64).reshape(-1)
        if self.distances.ndim != 2 or self.distances.shape[1] != self.yaws.size:
            raise ValueError(f"distances: expected shape (n_rows, {self.yaws.size}), got {self.distances.shape}")
        if self.pitches.size not in (self.n_rows, self.distances.size):
            raise ValueError(f"pitches: expected {self.n_rows} (per row) or {self.distances.size} (per point) "
                             f"values, got {self.pitches.size}")

    @property
    def n_rows(self) -> int:
        return int(self.distances.shape[0])

    @property
    def n_yaw(self) -> int:
        return int(self.yaws.size)

    @property
    def n_points(self) -> int:
        return int(self.distances.size)

    @property
    def pitch_grid(self) -> np.ndarray:
        """Pitch of every point, ``(n_rows, n_yaw)`` degrees."""
        if self.pitches.size == self.n_rows:
            return np.repeat(self.pitches[:, None], self.n_yaw, axis=1)
        return self.pitches.reshape(self.n_rows, self.n_yaw)

    @property
    def yaw_grid(self) -> np.ndarray:
        """Yaw of every point, ``(n_rows, n_yaw)`` degrees."""
        return np.broadcast_to(self.yaws[None, :], self.distances.shape)

    @property
    def valid(self) -> np.ndarray:
        """``(n_rows, n_yaw)`` bool: the point has a return (``0 < r < max_range_mm``)."""
        return (self.distances > 0) & (self.distances < self.max_range_mm)

    def points(self) -> np.ndarray:
        """Cartesian points of the valid returns, ``(N, 3)`` mm, scanner at the origin."""
        v = self.valid
        return spherical_to_cartesian(self.distances[v], self.yaw_grid[v], self.pitch_grid[v])

    def equals(self, other: ContainerScan) -> bool:
        """Exact equality of every number (pitches compared point by point, whichever form holds them)."""
        return (self.seq_num == other.seq_num and self.max_range_mm == other.max_range_mm
                and self.extra == other.extra and self.distances.shape == other.distances.shape
                and np.array_equal(self.distances, other.distances) and np.array_equal(self.yaws, other.yaws)
                and np.array_equal(self.pitch_grid, other.pitch_grid))


@dataclass(frozen=True)
class PickLabel:
    """The outcome of the pick between two states: 0 success, 1 failure, ``None`` not evaluable."""

    before_seq: int
    after_seq: int
    label: int | None
    mode: str = ""


@dataclass
class ReadReport:
    """What a tolerant read skipped: ``(path, line or None, message)`` per bad record."""

    skipped: list[tuple[str, int | None, str]] = field(default_factory=list)

    @property
    def n_skipped(self) -> int:
        return len(self.skipped)


# ----------------------------------------------------------------------------- number lists

def _fmt(x: float) -> str:
    return repr(float(x))


def _fmt_list(values: Iterable[float]) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def _parse_number(text: str, *, path, line, fld: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise DataFormatError(f"{what}: expected a number, found {text.strip()[:40]!r}",
                              path=path, line=line, field=fld) from None
    if not math.isfinite(value):
        raise DataFormatError(f"{what}: expected a finite number, found {text.strip()!r}",
                              path=path, line=line, field=fld)
    return value


def _parse_int(text: str, *, path, line, fld: str) -> int:
    value = _parse_number(text, path=path, line=line, fld=fld, what="value")
    if value != int(value):
        raise DataFormatError(f"expected an integer, found {text.strip()!r}", path=path, line=line, field=fld)
    return int(value)


def _parse_list(text: str, *, path, line, fld: str) -> np.ndarray:
    """``"[1.0, 2.0, ...]"`` -> float array; errors name the item that is wrong."""
    s = text.strip()
    if not (s.startswith("[") and s.endswith("]")):
        raise DataFormatError(f"expected a bracketed list '[a, b, ...]', found {s[:30]!r}"
                              + ("... (truncated line?)" if s.startswith("[") else ""),
                              path=path, line=line, field=fld)
    body = s[1:-1].strip()
    if not body:
        return np.zeros(0)
    items = body.split(",")
    try:
        arr = np.array(items, dtype=np.float64)
    except ValueError:
        for i, item in enumerate(items):
            _parse_number(item, path=path, line=line, fld=fld, what=f"item {i}")
        raise  # pragma: no cover - every bad item raises above
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise DataFormatError(f"item {i}: expected a finite number, found {items[i].strip()!r}",
                              path=path, line=line, field=fld)
    return arr


def _check_distances(d: np.ndarray, *, path, line, fld: str) -> None:
    if d.size and d.min() < 0:
        i = int(np.argmin(d))
        raise DataFormatError(f"item {i}: distances cannot be negative, found {d[i]!r}", path=path, line=line,
                              field=fld)


# ----------------------------------------------------------------------------- state table

def read_state_table(path: str | os.PathLike, *, skip_bad: bool = False,
                     report: ReadReport | None = None) -> list[ContainerScan]:
    """Read a state table (``.tsv``). With ``skip_bad`` a bad line is logged, counted in ``report``
    and skipped; otherwise it raises :class:`DataFormatError` naming file, line and field."""
    path = Path(path)
    text = read_text_exact(path)
    return parse_state_table(text, path=path, skip_bad=skip_bad, report=report)


def parse_state_table(text: str, *, path: str | os.PathLike | None = None, skip_bad: bool = False,
                      report: ReadReport | None = None) -> list[ContainerScan]:
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise DataFormatError("empty file: expected a header line", path=path, line=1)
    header = [h.rstrip("\r") for h in lines[0].split("\t")]
    keys = [h.split("/", 1)[0].strip().lower() for h in header]
    col = {}
    for i, k in enumerate(keys):
        if k in TABLE_COLUMNS:
            if k in col:
                raise DataFormatError(f"column {k!r} appears twice", path=path, line=1, field=header[i])
            col[k] = i
    missing = [k for k in TABLE_COLUMNS if k not in col]
    if missing:
        raise DataFormatError(f"missing column(s) {', '.join(missing)}; header has {header}", path=path,
                              line=1, field=missing[0])
    extra_cols = [i for i, k in enumerate(keys) if k not in TABLE_COLUMNS]
    scans = []
    for n, raw in enumerate(lines[1:], start=2):
        raw = raw.rstrip("\r")
        if not raw.strip():
            continue
        try:
            scans.append(_parse_table_line(raw, header, col, extra_cols, path=path, line=n))
        except DataFormatError as exc:
            if not skip_bad:
                raise
            log.warning("skipping %s", exc)
            if report is not None:
                report.skipped.append((str(path), n, str(exc)))
    return scans


def _parse_table_line(raw: str, header, col, extra_cols, *, path, line) -> ContainerScan:
    cells = raw.split("\t")
    if len(cells) != len(header):
        raise DataFormatError(f"expected {len(header)} tab-separated fields, found {len(cells)} (truncated line?)",
                              path=path, line=line, field=header[min(len(cells), len(header) - 1)])
    f = {k: header[i] for k, i in col.items()}
    seq = _parse_int(cells[col["seq_num"]], path=path, line=line, fld=f["seq_num"])
    n_rows = _parse_int(cells[col["n_rows"]], path=path, line=line, fld=f["n_rows"])
    if n_rows < 1:
        raise DataFormatError(f"expected at least 1 row, found {n_rows}", path=path, line=line, field=f["n_rows"])
    yaws = _parse_list(cells[col["yaws"]], path=path, line=line, fld=f["yaws"])
    if yaws.size < 1:
        raise DataFormatError("expected at least one yaw angle", path=path, line=line, field=f["yaws"])
    dist = _parse_list(cells[col["distances"]], path=path, line=line, fld=f["distances"])
    if dist.size != n_rows * yaws.size:
        raise DataFormatError(f"expected {n_rows * yaws.size} numbers (n_rows {n_rows} x {yaws.size} yaws), "
                              f"found {dist.size}", path=path, line=line, field=f["distances"])
    _check_distances(dist, path=path, line=line, fld=f["distances"])
    pitches = _parse_list(cells[col["pitches"]], path=path, line=line, fld=f["pitches"])
    if pitches.size not in (n_rows, dist.size):
        raise DataFormatError(f"expected {n_rows} (one per row) or {dist.size} (one per point) pitches, "
                              f"found {pitches.size}", path=path, line=line, field=f["pitches"])
    extra = {header[i]: cells[i] for i in extra_cols}
    return ContainerScan(seq_num=seq, distances=dist.reshape(n_rows, yaws.size), yaws=yaws, pitches=pitches,
                         extra=extra)


def format_state_table(scans: Sequence[ContainerScan]) -> str:
    """The text of a state table; extra columns (the union over ``scans``) follow the five standard ones."""
    extra_names: list[str] = []
    for s in scans:
        for k in s.extra:
            if k not in extra_names:
                extra_names.append(k)
    out = io.StringIO()
    out.write("\t".join([*TABLE_HEADER, *extra_names]) + "\n")
    for s in scans:
        cells = [str(int(s.seq_num)), str(s.n_rows), _fmt_list(s.distances.ravel()), _fmt_list(s.yaws),
                 _fmt_list(s.pitches)] + [s.extra.get(k, "") for k in extra_names]
        for c in cells:
            if "\t" in c or "\n" in c:
                raise ValueError(f"extra column value {c[:20]!r} contains a tab or newline")
        out.write("\t".join(cells) + "\n")
    return out.getvalue()


def write_state_table(path: str | os.PathLike, scans: Sequence[ContainerScan]) -> Path:
    return write_text(path, format_state_table(scans))


# ----------------------------------------------------------------------------- scan file

def read_scan_file(path: str | os.PathLike) -> ContainerScan:
    """Read a one-state scan file (text, or binary ``.npz``); pitches come back one per row when
    constant within every row (text files)."""
    path = Path(path)
    if path.suffix.lower() == NPZ_SUFFIX:
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such scan file")
        return parse_scan_npz(path.read_bytes(), path=path)
    text = read_text_exact(path)
    return parse_scan_file(text, path=path)


def parse_scan_file(text: str, *, path: str | os.PathLike | None = None) -> ContainerScan:
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    meta: dict[str, str] = {}
    meta_line: dict[str, int] = {}
    n = 0
    while n < len(lines) and lines[n].lstrip().startswith("#"):
        body = lines[n].lstrip()[1:]
        if ":" not in body:
            raise DataFormatError("expected a '# key: value' header line", path=path, line=n + 1)
        key, value = body.split(":", 1)
        meta[key.strip()] = value.strip()
        meta_line[key.strip()] = n + 1
        n += 1
    for key in SCAN_KEYS:
        if key not in meta:
            raise DataFormatError(f"missing header '# {key}: ...' (needs {', '.join(SCAN_KEYS)})",
                                  path=path, line=n + 1 if n < len(lines) else max(n, 1), field=key)
    num = {k: _parse_number(meta[k], path=path, line=meta_line[k], fld=k, what="header") for k in SCAN_KEYS}
    for k in ("seq_num", "n_rows"):
        if num[k] != int(num[k]):
            raise DataFormatError(f"expected an integer, found {meta[k]!r}", path=path, line=meta_line[k], field=k)
    n_rows = int(num["n_rows"])
    if num["yaw_step"] <= 0 or num["yaw_max"] < num["yaw_min"] or n_rows < 1:
        bad = "yaw_step" if num["yaw_step"] <= 0 else "yaw_max" if num["yaw_max"] < num["yaw_min"] else "n_rows"
        raise DataFormatError(f"invalid value {meta[bad]!r}", path=path, line=meta_line[bad], field=bad)
    n_yaw = int(round((num["yaw_max"] - num["yaw_min"]) / num["yaw_step"])) + 1
    body = [(i + 1, ln) for i, ln in enumerate(lines[n:], start=n) if ln.strip()]
    expected = n_rows * n_yaw
    if len(body) != expected:
        raise DataFormatError(f"expected {expected} point lines (n_rows {n_rows} x {n_yaw} yaws), found {len(body)}",
                              path=path, line=body[-1][0] if body else n + 1, field="n_rows")
    names = ("r", "theta", "phi", "x", "y", "z")
    data = _fast_point_lines([ln for _, ln in body])
    if data is None:  # the strict reader says which line and field is wrong
        data = _strict_point_lines(body, names, path)
    r, theta, phi = data[:, 0], data[:, 1], data[:, 2]
    if r.min() < 0:
        j = int(np.argmin(r))
        raise DataFormatError(f"distances cannot be negative, found {r[j]!r}", path=path, line=body[j][0], field="r")
    yaws = theta[:n_yaw].copy()
    grid = theta.reshape(n_rows, n_yaw)
    off = np.abs(grid - yaws[None, :]) > 1e-6
    if off.any():
        j = int(np.flatnonzero(off.ravel())[0])
        raise DataFormatError(f"yaw {theta[j]!r} differs from the first row's {yaws[j % n_yaw]!r} in the same column",
                              path=path, line=body[j][0], field="theta")
    lo, hi = min(yaws.min(), yaws.max()), max(yaws.min(), yaws.max())
    if abs(lo - num["yaw_min"]) > 1e-6 or abs(hi - num["yaw_max"]) > 1e-6:
        raise DataFormatError(f"the points span yaw {lo!r}..{hi!r}, the header says {num['yaw_min']!r}..{num['yaw_max']!r}",
                              path=path, line=meta_line["yaw_min"], field="yaw_min")
    max_range = num["max_range_mm"]
    ok = (r > 0) & (r < max_range)
    xyz = spherical_to_cartesian(r, theta, phi)
    err = np.where(ok, np.abs(xyz - data[:, 3:]).max(axis=1), 0.0)
    tol = np.maximum(XYZ_TOLERANCE_MM, 1e-3 * r)
    if np.any(err > tol):
        j = int(np.flatnonzero(err > tol)[0])
        c = 3 + int(np.argmax(np.abs(xyz[j] - data[j, 3:])))
        raise DataFormatError(f"{names[c]} = {data[j, c]!r} mm disagrees with r, theta, phi (expected "
                              f"{xyz[j, c - 3]:.1f} mm)", path=path, line=body[j][0], field=names[c])
    extra = {k: v for k, v in meta.items() if k not in SCAN_KEYS}
    pgrid = phi.reshape(n_rows, n_yaw)
    pitches = pgrid[:, 0].copy() if np.all(pgrid == pgrid[:, :1]) else phi  # one per row when constant
    return ContainerScan(seq_num=int(num["seq_num"]), distances=r.reshape(n_rows, n_yaw), yaws=yaws, pitches=pitches,
                         max_range_mm=max_range, extra=extra)


def _fast_point_lines(lines: list[str]) -> np.ndarray | None:
    """``lines`` of 6 finite numbers each as an ``(n, 6)`` array by numpy's C reader, or ``None``
    when any line is not (the strict line-by-line reader then says which and why): 5x faster on a
    12,000-point scan, which is what a service answering every pick reads."""
    if not lines:
        return None
    try:
        data = np.loadtxt(lines, dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        return None
    if data.shape != (len(lines), 6) or not np.isfinite(data).all():
        return None
    return data


def _strict_point_lines(body: list[tuple[int, str]], names: tuple[str, ...], path) -> np.ndarray:
    """``(line number, text)`` point lines as an ``(n, 6)`` array, one number at a time: the first
    line that is not 6 finite numbers raises a DataFormatError naming its line and field."""
    data = np.empty((len(body), 6))
    for j, (ln_no, ln) in enumerate(body):
        parts = ln.split()
        if len(parts) != 6:
            raise DataFormatError(f"expected 6 numbers 'r theta phi x y z', found {len(parts)}", path=path,
                                  line=ln_no, field=names[min(len(parts), 5)])
        for c in range(6):
            data[j, c] = _parse_number(parts[c], path=path, line=ln_no, fld=names[c], what="value")
    return data


def format_scan_file(scan: ContainerScan) -> str:
    """The text of a scan file; x y z (mm, 3 decimals) are 0 for points without a return."""
    if scan.n_yaw > 1:
        steps = np.diff(scan.yaws)
        step = float(np.abs(steps).mean())
    else:
        step = 1.0
    out = io.StringIO()
    head = {"seq_num": str(int(scan.seq_num)), "n_rows": str(scan.n_rows), "yaw_min": _fmt(scan.yaws.min()),
            "yaw_max": _fmt(scan.yaws.max()), "yaw_step": _fmt(step), "max_range_mm": _fmt(scan.max_range_mm)}
    for k, v in {**head, **scan.extra}.items():
        if "\n" in str(v) or ":" in k:
            raise ValueError(f"header {k!r} cannot hold a newline or a ':' in its key")
        out.write(f"# {k}: {v}\n")
    r, yaw, pitch = scan.distances.ravel(), scan.yaw_grid.ravel(), scan.pitch_grid.ravel()
    xyz = spherical_to_cartesian(r, yaw, pitch)
    xyz[~scan.valid.ravel()] = 0.0
    for ri, yi, pi, (x, y, z) in zip(r.tolist(), yaw.tolist(), pitch.tolist(), xyz.tolist()):
        out.write(f"{ri!r} {yi!r} {pi!r} {x:.3f} {y:.3f} {z:.3f}\n")
    return out.getvalue()


def write_scan_file(path: str | os.PathLike, scan: ContainerScan) -> Path:
    """A scan as a text scan file, or as a binary scan when ``path`` ends in ``.npz``."""
    if Path(path).suffix.lower() == NPZ_SUFFIX:
        return write_bytes(path, format_scan_npz(scan))
    return write_text(path, format_scan_file(scan))


NPZ_SUFFIX = ".npz"
NPZ_ARRAYS = ("seq_num", "distances", "yaws", "pitches", "max_range_mm")


def format_scan_npz(scan: ContainerScan) -> bytes:
    """The bytes of a binary scan (``.npz``; float64 arrays, so reading gives back every number)."""
    import json

    buf = io.BytesIO()
    np.savez(buf, seq_num=np.int64(scan.seq_num), distances=scan.distances, yaws=scan.yaws, pitches=scan.pitches,
             max_range_mm=np.float64(scan.max_range_mm), extra=np.str_(json.dumps(scan.extra)))
    return buf.getvalue()


def parse_scan_npz(data: bytes, *, path: str | os.PathLike | None = None) -> ContainerScan:
    """A binary scan from its bytes; every array checked (present, numeric, finite, its shape), a
    DataFormatError naming ``path`` and the array otherwise. Object arrays are refused (no pickle)."""
    import json
    import zipfile

    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            names = set(z.files)
            missing = [k for k in NPZ_ARRAYS if k not in names]
            if missing:
                raise DataFormatError(f"missing array {missing[0]!r} (a binary scan holds {', '.join(NPZ_ARRAYS)})",
                                      path=path, field=missing[0])
            arrays = {k: z[k] for k in (*NPZ_ARRAYS, *(("extra",) if "extra" in names else ()))}
    except DataFormatError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise DataFormatError(f"not a binary scan (.npz of arrays, no pickle): {exc}", path=path) from None
    for k in NPZ_ARRAYS:
        a = arrays[k]
        if a.dtype.kind not in "iuf":
            raise DataFormatError(f"expected numbers, got dtype {a.dtype}", path=path, field=k)
        if not np.all(np.isfinite(a)):
            raise DataFormatError(f"item {int(np.flatnonzero(~np.isfinite(a.ravel()))[0])}: expected finite numbers",
                                  path=path, field=k)
    for k in ("seq_num", "max_range_mm"):
        if arrays[k].shape != ():
            raise DataFormatError(f"expected one number, got shape {arrays[k].shape}", path=path, field=k)
    seq = float(arrays["seq_num"])
    if seq != int(seq):
        raise DataFormatError(f"expected an integer, got {seq!r}", path=path, field="seq_num")
    if not float(arrays["max_range_mm"]) > 0:
        raise DataFormatError(f"expected a range > 0 mm, got {float(arrays['max_range_mm'])!r}", path=path,
                              field="max_range_mm")
    d = arrays["distances"]
    if d.size and d.min() < 0:
        raise DataFormatError(f"distances cannot be negative, found {float(d.min())!r}", path=path, field="distances")
    extra: dict[str, str] = {}
    if "extra" in arrays:
        e = arrays["extra"]
        try:
            extra = json.loads(str(e)) if e.shape == () and e.dtype.kind == "U" else None
        except json.JSONDecodeError:
            extra = None
        if not isinstance(extra, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in extra.items()):
            raise DataFormatError("expected a JSON object of strings", path=path, field="extra")
    try:
        return ContainerScan(seq_num=int(seq), distances=d, yaws=arrays["yaws"], pitches=arrays["pitches"],
                             max_range_mm=float(arrays["max_range_mm"]), extra=extra)
    except ValueError as exc:  # the shapes do not fit together; the message names the array
        raise DataFormatError(str(exc).split(":", 1)[1].strip(), path=path, field=str(exc).split(":", 1)[0]) from None


SCAN_SUFFIXES = (".scan", ".txt", NPZ_SUFFIX)


def read_scan_dir(folder: str | os.PathLike, *, skip_bad: bool = False,
                  report: ReadReport | None = None) -> list[ContainerScan]:
    """Read every scan file (``*.scan``, ``*.txt``) of a folder, sorted by name.

    A bad file raises unless ``skip_bad``; then it is logged, counted in ``report`` and skipped.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder")
    out = []
    for p in sorted(q for q in folder.iterdir() if q.suffix in SCAN_SUFFIXES and q.is_file()):
        try:
            out.append(read_scan_file(p))
        except DataFormatError as exc:
            if not skip_bad:
                raise
            log.warning("skipping %s", exc)
            if report is not None:
                report.skipped.append((str(p), exc.line, str(exc)))
    return out


def read_scans(path: str | os.PathLike, *, skip_bad: bool = False,
               report: ReadReport | None = None) -> list[ContainerScan]:
    """Any container-scan input: a state table (``.tsv``), a scan file, or a folder of scan files."""
    path = Path(path)
    if path.is_dir():
        return read_scan_dir(path, skip_bad=skip_bad, report=report)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".tsv":
        return read_state_table(path, skip_bad=skip_bad, report=report)
    return [read_scan_file(path)]


# ----------------------------------------------------------------------------- pick labels

def read_pick_labels(path: str | os.PathLike) -> list[PickLabel]:
    path = Path(path)
    text = read_text_exact(path)
    return parse_pick_labels(text, path=path)


def parse_pick_labels(text: str, *, path: str | os.PathLike | None = None) -> list[PickLabel]:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise DataFormatError("empty file: expected the header 'before_seq,after_seq,label,mode'", path=path, line=1)
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in LABEL_COLUMNS if c not in header]
    if missing:
        raise DataFormatError(f"missing column(s) {', '.join(missing)}; header has {rows[0]}", path=path, line=1,
                              field=missing[0])
    idx = {c: header.index(c) for c in LABEL_COLUMNS}
    out = []
    first_line: dict[tuple[int, int], int] = {}
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise DataFormatError(f"expected {len(header)} comma-separated fields, found {len(row)}", path=path,
                                  line=n, field=header[min(len(row), len(header) - 1)])
        b = _parse_int(row[idx["before_seq"]], path=path, line=n, fld="before_seq")
        a = _parse_int(row[idx["after_seq"]], path=path, line=n, fld="after_seq")
        lab = row[idx["label"]].strip()
        if lab not in ("", "0", "1"):
            raise DataFormatError(f"expected 0 (success), 1 (failure) or empty (not evaluable), found {lab!r}",
                                  path=path, line=n, field="label")
        seen = first_line.setdefault((b, a), n)
        if seen != n:  # a second verdict on one pick: contradictory, or one pair counted twice
            raise DataFormatError(f"pair {b} -> {a} is labelled again (first on line {seen})", path=path, line=n,
                                  field="before_seq")
        out.append(PickLabel(b, a, None if lab == "" else int(lab), row[idx["mode"]]))
    return out


def format_pick_labels(labels: Sequence[PickLabel]) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(LABEL_COLUMNS)
    for p in labels:
        w.writerow([int(p.before_seq), int(p.after_seq), "" if p.label is None else int(p.label), p.mode])
    return out.getvalue()


def write_pick_labels(path: str | os.PathLike, labels: Sequence[PickLabel]) -> Path:
    return write_text(path, format_pick_labels(labels))


def iter_table_pairs(scans: Sequence[ContainerScan]) -> Iterator[tuple[ContainerScan, ContainerScan]]:
    """Consecutive pairs (``seq_num`` differing by exactly 1) of a state table, in file order."""
    for a, b in zip(scans, scans[1:]):
        if b.seq_num == a.seq_num + 1:
            yield a, b


__all__ = ["ContainerScan", "NO_RETURN_MM", "PickLabel", "ReadReport", "format_pick_labels", "format_scan_file",
           "format_scan_npz", "parse_scan_npz",
           "format_state_table", "iter_table_pairs", "parse_pick_labels", "parse_scan_file", "parse_state_table",
           "read_pick_labels", "read_scan_dir", "read_scan_file", "read_scans", "read_state_table",
           "write_pick_labels", "write_scan_file", "write_state_table"]
