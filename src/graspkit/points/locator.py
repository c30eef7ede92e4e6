"""The locator of paper 002 (section 3.4): local maxima of each channel of a schematic image.

Per channel, a maximum filter (a grey dilation) of the size of the circle radius merges nearby
maxima; a pixel is a peak where the map equals its dilation and exceeds a threshold. Ties on a
plateau are merged into one peak at their centre; the position is refined to sub-pixel by the
intensity-weighted centroid of the 3 x 3 neighbourhood. Points come back in input-image pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from graspkit.points.targets import output_to_input


@dataclass(frozen=True)
class Detection:
    """A located grasp point: ``x``, ``y`` in input pixels, ``type`` = channel index, ``score`` = peak value."""

    x: float
    y: float
    type: int
    score: float


def locate(maps: np.ndarray, radius: float, threshold: float = 0.5, stride: int = 4) -> list[Detection]:
    """Peaks of a schematic ``(K, h, w)`` in [0, 1]; ``radius`` in output pixels (the filter size).

    Returns detections sorted by decreasing score. ``stride`` maps output to input pixels.
    """
    maps = np.asarray(maps, dtype=np.float32)
    if maps.ndim != 3:
        raise ValueError(f"expected a (K, h, w) schematic, got shape {maps.shape}")
    size = max(3, int(round(radius)) | 1)  # odd, at least 3 x 3
    out: list[Detection] = []
    for k, m in enumerate(maps):
        dil = ndimage.maximum_filter(m, size=size, mode="constant", cval=0.0)
        peaks = (m == dil) & (m > threshold)
        if not peaks.any():
            continue
        labels, n = ndimage.label(peaks, structure=np.ones((3, 3)))
        centres = ndimage.center_of_mass(peaks, labels, range(1, n + 1))
        for cy, cx in centres:
            i, j = int(round(cy)), int(round(cx))
            u, v = _refine(m, i, j)
            out.append(Detection(float(output_to_input(u, stride)), float(output_to_input(v, stride)), k,
                                 float(m[i, j])))
    out.sort(key=lambda d: -d.score)
    return out


def _refine(m: np.ndarray, i: int, j: int) -> tuple[float, float]:
    """Sub-pixel (column, row) of a peak: weighted centroid of the 3 x 3 window above its floor."""
    i0, i1, j0, j1 = max(i - 1, 0), min(i + 2, m.shape[0]), max(j - 1, 0), min(j + 2, m.shape[1])
    win = m[i0:i1, j0:j1].astype(np.float64)
    win = win - win.min()
    total = win.sum()
    if total <= 0:
        return float(j), float(i)
    rows, cols = np.mgrid[i0:i1, j0:j1]
    return float((win * cols).sum() / total), float((win * rows).sum() / total)
