"""Difference images ``G = I_after - I_before`` and the one transform shared by train, eval, predict.

Sign: a removed parcel uncovers what lay behind it, so ranges grow and ``G > 0``; a fallen
parcel in front of the wall shortens ranges, ``G < 0``. Where either image has no return, ``G``
is 0 and the two validity masks (channels 1 and 2) say what is missing.

:class:`PairTransform` holds the grid and the training set's mean and standard deviation of
``G`` (paper: standardisation ``r_s = (r - mean) / sigma``); it serialises into the bundle's
``config["preprocessing"]``, so every user of a model projects and scales exactly alike.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from graspkit.io.container_scans import ContainerScan
from graspkit.verify.range_image import RangeGrid, RangeImage, project_scan

#: input channels of the verification network
CHANNELS = ("difference_std", "valid_before", "valid_after")


def difference_image(before: RangeImage, after: RangeImage) -> np.ndarray:
    """``(H, W)`` float32 mm: ``after - before`` where both have a return, else 0."""
    both = before.valid & after.valid
    return np.where(both, after.range_mm - before.range_mm, 0.0).astype(np.float32)


def raw_pair(before: RangeImage, after: RangeImage) -> np.ndarray:
    """Unstandardised network input ``(3, H, W)``: G (mm), valid before, valid after."""
    return np.stack([difference_image(before, after), before.valid.astype(np.float32),
                     after.valid.astype(np.float32)])


@dataclass
class PairTransform:
    """Scan pair -> network input ``(3, H, W)`` float32; ``g_mean``/``g_std`` in mm."""

    grid: RangeGrid = field(default_factory=RangeGrid)
    g_mean: float = 0.0
    g_std: float = 1.0

    def images(self, before: ContainerScan, after: ContainerScan) -> tuple[RangeImage, RangeImage]:
        return project_scan(before, self.grid), project_scan(after, self.grid)

    def standardise(self, raw: np.ndarray) -> np.ndarray:
        """Raw pair(s) ``(..., 3, H, W)`` -> standardised input (G channel only)."""
        out = np.array(raw, dtype=np.float32, copy=True)
        out[..., 0, :, :] = (out[..., 0, :, :] - self.g_mean) / self.g_std
        return out

    def __call__(self, before: ContainerScan, after: ContainerScan) -> np.ndarray:
        return self.standardise(raw_pair(*self.images(before, after)))

    def fit(self, raws: Iterable[np.ndarray] | np.ndarray) -> PairTransform:
        """Set mean and standard deviation of G from training raw pairs ``(N, 3, H, W)``."""
        g = np.asarray(raws, dtype=np.float64)[:, 0]
        if g.size == 0:
            raise ValueError("cannot fit the standardisation on an empty training set")
        self.g_mean = float(g.mean())
        self.g_std = float(max(g.std(), 1e-6))
        return self

    def to_config(self) -> dict:
        return {"kind": "verify.pair_difference", "channels": list(CHANNELS), "grid": self.grid.to_dict(),
                "g_mean_mm": self.g_mean, "g_std_mm": self.g_std,
                "input_shape": [len(CHANNELS), self.grid.height, self.grid.width]}

    @classmethod
    def from_config(cls, cfg: dict) -> PairTransform:
        if cfg.get("kind") != "verify.pair_difference":
            raise ValueError(f"preprocessing kind {cfg.get('kind')!r} is not a verify pair transform")
        return cls(grid=RangeGrid.from_dict(cfg["grid"]), g_mean=float(cfg["g_mean_mm"]), g_std=float(cfg["g_std_mm"]))


__all__ = ["CHANNELS", "PairTransform", "difference_image", "raw_pair"]
