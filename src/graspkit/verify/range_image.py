"""Single-view spherical range images of container scans (paper 000, section 4.1).

A fixed ``(yaw, pitch)`` grid ``D`` is filled by nearest-neighbour interpolation in angle space
(a k-d tree over the scan's ``(yaw, pitch)`` samples), so the image has the same size whatever the
scanner's sample rate. Layout follows the paper's ``D``: row 0 is ``pitch_max`` (top), the last
row ``pitch_min``; column 0 is ``yaw_min``.

Scans whose rows have one pitch each (the state-table form) take an exact shortcut of the same
nearest-neighbour rule (:func:`rectilinear_sample_map`); per-point pitches use the k-d tree.

A cell is *valid* only when its nearest sample lies within ``max_gap_deg`` (angle) and that sample
has a return. Invalid cells carry ``fill_mm`` (the scanner's 8191 "no return" code, as in the
paper) in the range channel *and* ``False`` in the separate validity mask, so a missing return is
never mistaken for a short (or any) distance.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass

import numpy as np

from graspkit.io.container_scans import NO_RETURN_MM, ContainerScan


@dataclass(frozen=True)
class RangeGrid:
    """The image grid: field of view (degrees) and resolution (pixels)."""

    yaw_min: float = 30.0
    yaw_max: float = 109.0
    pitch_min: float = -25.0
    pitch_max: float = 45.0
    width: int = 64
    height: int = 48
    max_gap_deg: float = 2.0
    fill_mm: float = NO_RETURN_MM

    def __post_init__(self) -> None:
        if not (self.yaw_max > self.yaw_min and self.pitch_max > self.pitch_min):
            raise ValueError(f"grid: expected yaw_min < yaw_max and pitch_min < pitch_max, got {self}")
        if self.width < 1 or self.height < 1 or self.max_gap_deg <= 0:
            raise ValueError(f"grid: width, height and max_gap_deg must be positive, got {self}")

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    def angles(self) -> tuple[np.ndarray, np.ndarray]:
        """``(yaw, pitch)`` of every cell centre, each ``(H, W)`` degrees (the paper's ``D``)."""
        yaw = np.linspace(self.yaw_min, self.yaw_max, self.width)
        pitch = np.linspace(self.pitch_max, self.pitch_min, self.height)
        return np.meshgrid(yaw, pitch)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RangeGrid:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


@dataclass
class RangeImage:
    """``range_mm`` ``(H, W)`` float32 (``fill_mm`` where invalid) and ``valid`` ``(H, W)`` bool."""

    range_mm: np.ndarray
    valid: np.ndarray


class _PatternCache:
    """Nearest-sample index maps of recently seen scan patterns (the scanner repeats its pattern,
    so the k-d tree is built once per pattern, not once per scan)."""

    def __init__(self, size: int = 16) -> None:
        self.size = size
        self._items: OrderedDict[tuple, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    def get(self, key):
        item = self._items.get(key)
        if item is not None:
            self._items.move_to_end(key)
        return item

    def put(self, key, value) -> None:
        self._items[key] = value
        if len(self._items) > self.size:
            self._items.popitem(last=False)


_cache = _PatternCache()


def nearest_sample_map(yaw_deg: np.ndarray, pitch_deg: np.ndarray, grid: RangeGrid) -> tuple[np.ndarray, np.ndarray]:
    """For every grid cell the index of the nearest scan sample (k-d tree on ``(yaw, pitch)``).

    ``yaw_deg``, ``pitch_deg``: ``(N,)`` angles of the samples. Returns ``index`` ``(H, W)`` int
    and ``covered`` ``(H, W)`` bool (nearest sample within ``grid.max_gap_deg``).
    """
    from scipy.spatial import cKDTree

    pts = np.column_stack([np.asarray(yaw_deg, np.float64).ravel(), np.asarray(pitch_deg, np.float64).ravel()])
    if len(pts) == 0:
        return np.zeros(grid.shape, np.int64), np.zeros(grid.shape, bool)
    gy, gp = grid.angles()
    dist, idx = cKDTree(pts).query(np.column_stack([gy.ravel(), gp.ravel()]), k=1,
                                   distance_upper_bound=grid.max_gap_deg)
    covered = np.isfinite(dist)
    idx = np.where(covered, idx, 0)
    return idx.reshape(grid.shape).astype(np.int64), covered.reshape(grid.shape)


def _nearest_1d(values: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Index of the nearest of ``values`` (any order) for each query."""
    order = np.argsort(values, kind="stable")
    v = values[order]
    j = np.clip(np.searchsorted(v, queries), 1, max(len(v) - 1, 1))
    left = np.abs(queries - v[j - 1]) <= np.abs(v[np.minimum(j, len(v) - 1)] - queries)
    return order[np.where(left, j - 1, np.minimum(j, len(v) - 1))]


def rectilinear_sample_map(yaws: np.ndarray, row_pitches: np.ndarray, grid: RangeGrid) -> tuple[np.ndarray, np.ndarray]:
    """:func:`nearest_sample_map` for a scan whose rows share the yaws and have one pitch each.

    On such a grid the squared angular distance separates into ``dyaw**2 + dpitch**2``, so the
    nearest sample is (nearest yaw, nearest row): exactly the k-d tree's answer (up to exact ties),
    found with two sorted searches instead of a tree build.
    """
    yaws = np.asarray(yaws, np.float64)
    rows = np.asarray(row_pitches, np.float64)
    gy = np.linspace(grid.yaw_min, grid.yaw_max, grid.width)
    gp = np.linspace(grid.pitch_max, grid.pitch_min, grid.height)
    k = _nearest_1d(yaws, gy)
    r = _nearest_1d(rows, gp)
    dist = np.hypot((yaws[k] - gy)[None, :], (rows[r] - gp)[:, None])
    return r[:, None] * len(yaws) + k[None, :], dist <= grid.max_gap_deg


def project_scan(scan: ContainerScan, grid: RangeGrid, *, cache: bool = True) -> RangeImage:
    """Project one scan onto ``grid`` (see the module docstring)."""
    key = None
    if cache:
        key = (grid, scan.yaws.tobytes(), scan.pitches.tobytes(), scan.n_rows)
        hit = _cache.get(key)
    else:
        hit = None
    if hit is None:
        if scan.pitches.size == scan.n_rows:
            hit = rectilinear_sample_map(scan.yaws, scan.pitches, grid)
        else:
            hit = nearest_sample_map(scan.yaw_grid.ravel(), scan.pitch_grid.ravel(), grid)
        if cache:
            _cache.put(key, hit)
    idx, covered = hit
    d = scan.distances.ravel()
    r = d[idx]
    valid = covered & (r > 0) & (r < scan.max_range_mm)
    return RangeImage(range_mm=np.where(valid, r, grid.fill_mm).astype(np.float32), valid=valid)


__all__ = ["RangeGrid", "RangeImage", "nearest_sample_map", "project_scan", "rectilinear_sample_map"]
