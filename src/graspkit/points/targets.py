"""Schematic target images (paper 002, fig. 6): one channel per object type, a radial gradient
circle at each labelled point (1 at the centre, 0 at the radius), at the network's output stride.

Coordinates: an output pixel ``(row i, column j)`` covers input pixels ``[s*j, s*j + s)``, so its
centre lies at input ``x = s*j + (s - 1)/2``; :func:`input_to_output` and :func:`output_to_input`
convert between the two grids.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from graspkit.io.point_labels import LabelledPoint


def input_to_output(x: np.ndarray | float, stride: int) -> np.ndarray | float:
    """Input-pixel coordinate -> output-map coordinate (same formula for x and y)."""
    return (np.asarray(x, dtype=np.float64) - (stride - 1) / 2.0) / stride


def output_to_input(u: np.ndarray | float, stride: int) -> np.ndarray | float:
    """Output-map coordinate -> input-pixel coordinate."""
    return np.asarray(u, dtype=np.float64) * stride + (stride - 1) / 2.0


def render_schematic(points: Sequence[LabelledPoint], classes: Sequence[str], input_hw: tuple[int, int],
                     stride: int, default_radius: float) -> np.ndarray:
    """Target image ``(K, H // stride, W // stride)`` float32 in [0, 1] for ``K = len(classes)``.

    Each point draws ``max(0, 1 - d / r)`` into its type's channel (``d`` the distance to the point,
    ``r`` its radius, both in output pixels); overlapping circles keep the maximum.
    """
    h, w = input_hw
    if h % stride or w % stride:
        raise ValueError(f"input size {input_hw} is not a multiple of the output stride {stride}")
    oh, ow = h // stride, w // stride
    out = np.zeros((len(classes), oh, ow), dtype=np.float32)
    index = {c: k for k, c in enumerate(classes)}
    rows = np.arange(oh, dtype=np.float64)[:, None]
    cols = np.arange(ow, dtype=np.float64)[None, :]
    for p in points:
        r = (p.radius if p.radius is not None else default_radius) / stride
        u, v = input_to_output(p.x, stride), input_to_output(p.y, stride)
        i0, i1 = max(int(np.floor(v - r)), 0), min(int(np.ceil(v + r)) + 1, oh)
        j0, j1 = max(int(np.floor(u - r)), 0), min(int(np.ceil(u + r)) + 1, ow)
        if i0 >= i1 or j0 >= j1:
            continue
        d = np.hypot(rows[i0:i1] - v, cols[:, j0:j1] - u)
        val = np.clip(1.0 - d / r, 0.0, 1.0).astype(np.float32)
        ch = out[index[p.type], i0:i1, j0:j1]
        np.maximum(ch, val, out=ch)
    return out


def schematic_rgb(maps: np.ndarray) -> np.ndarray:
    """Colour a ``(K, h, w)`` schematic as paper 002 does (red, green, blue, white for 4 types; more
    types get further hues): ``(h, w, 3)`` float in [0, 1]."""
    import matplotlib

    base = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)]
    k = maps.shape[0]
    extra = [matplotlib.colormaps["hsv"](t)[:3] for t in np.linspace(0.1, 0.9, max(k - 4, 0))]
    colours = np.array((base + extra)[:k], dtype=np.float32)
    rgb = np.einsum("khw,kc->hwc", maps.astype(np.float32), colours)
    return np.clip(rgb, 0.0, 1.0)
