"""Data filtering (paper 000, section 4.3): find container states unusable for training or judging.

Each rejected state gets exactly one reason (the first test it fails, in this order):

``calibration``  marked as calibration/maintenance in its metadata, or a field of view unlike
                 production scans (too few rows or too narrow a pitch or yaw span);
``empty``        too few points with a return (an empty or blinded container view);
``corrupted``    angles not monotone, or a block of consecutive rows with no return at all
                 (a truncated transfer), or many identical consecutive rows (a frozen buffer);
``saturated``    too many returns stuck at one value, or closer than the scanner's minimum range.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from graspkit.io.container_scans import ContainerScan

REASONS = ("calibration", "corrupted", "empty", "saturated")


@dataclass(frozen=True)
class FilterConfig:
    min_rows: int = 40
    min_pitch_span_deg: float = 15.0
    min_yaw_span_deg: float = 40.0
    max_empty_row_run: int = 10
    max_duplicate_row_fraction: float = 0.2
    min_valid_fraction: float = 0.25
    max_same_value_fraction: float = 0.3
    min_range_mm: float = 100.0
    max_too_close_fraction: float = 0.2
    #: metadata values (any extra column / header value, case-insensitive) that mark a non-production state
    marker_words: tuple[str, ...] = ("calibration", "maintenance")


@dataclass
class FilterResult:
    kept: list[ContainerScan]
    rejected: dict[int, str] = field(default_factory=dict)  # seq_num -> reason

    @property
    def counts(self) -> dict[str, int]:
        c = Counter(self.rejected.values())
        return {"kept": len(self.kept), **{r: c.get(r, 0) for r in REASONS}}


def rejection_reason(scan: ContainerScan, cfg: FilterConfig = FilterConfig()) -> str | None:
    """The reason ``scan`` is unusable, or ``None`` when it is fine."""
    meta = " ".join(str(v).lower() for v in scan.extra.values())
    if any(w in meta for w in cfg.marker_words):
        return "calibration"
    pitch = scan.pitch_grid[:, 0]
    if (scan.n_rows < cfg.min_rows or np.ptp(pitch) < cfg.min_pitch_span_deg
            or np.ptp(scan.yaws) < cfg.min_yaw_span_deg):
        return "calibration"
    valid = scan.valid
    if valid.mean() < cfg.min_valid_fraction:
        return "empty"
    if not (_monotone(scan.yaws) and _monotone(pitch)):
        return "corrupted"
    empty_rows = ~valid.any(axis=1)
    if _longest_run(empty_rows) > cfg.max_empty_row_run:
        return "corrupted"
    if scan.n_rows > 1:
        dup = np.all(scan.distances[1:] == scan.distances[:-1], axis=1) & valid[1:].any(axis=1)
        if dup.mean() > cfg.max_duplicate_row_fraction:
            return "corrupted"
    r = scan.distances[valid]
    if counts_of_most_common(r) / r.size > cfg.max_same_value_fraction or np.mean(r < cfg.min_range_mm) > cfg.max_too_close_fraction:
        return "saturated"
    return None


def filter_scans(scans: Sequence[ContainerScan], cfg: FilterConfig = FilterConfig()) -> FilterResult:
    out = FilterResult(kept=[])
    for s in scans:
        reason = rejection_reason(s, cfg)
        if reason is None:
            out.kept.append(s)
        else:
            out.rejected[s.seq_num] = reason
    return out


def counts_of_most_common(values: np.ndarray) -> int:
    """How often the most common value of ``values`` (non-empty) occurs. Scanners report whole
    millimetres, so that is a ``bincount`` (linear); other values take ``np.unique`` (a sort)."""
    if values.size and values.min() >= 0 and values.max() < 1 << 20 and np.all(values == np.floor(values)):
        return int(np.bincount(values.astype(np.int64)).max())
    return int(np.unique(values, return_counts=True)[1].max())


def _monotone(x: np.ndarray) -> bool:
    d = np.diff(x)
    return bool(np.all(d > 0) or np.all(d < 0)) if d.size else True


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best


__all__ = ["FilterConfig", "FilterResult", "REASONS", "filter_scans", "rejection_reason"]
