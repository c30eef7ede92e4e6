"""Difference images ``G = I_after - I_before`` and the one transform shared by train, eval, predict.

Sign: a removed parcel uncovers what lay behind it, so ranges grow and ``G > 0``; a fallen
parcel in front of the wall shortens ranges, ``G < 0``. Where either image has no return, ``G``
is 0 and the two validity masks (channels 1 and 2) say what is missing.

:class:`PairTransform` holds the grid and the training set's mean and standard deviation of
``G`` (paper: standardisation ``r_s = (r - mean) / sigma``); it serialises into the bundle's
``config["preprocessing"]``, so every user of a model projects and scales exactly alike.

``context`` (graspkit's addition, off by default as in the paper) adds a fourth channel: the
*before* range image, standardised. ``G`` alone says that something came nearer, but not where it
is, e.g. a parcel lying on the floor or the robot arm in mid-air close to the scanner.
"""

from __future__ import annotations

import math

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from graspkit.io.container_scans import ContainerScan
from graspkit.verify.range_image import RangeGrid, RangeImage, project_scan

#: input channels of the verification network (the paper's G plus the two validity masks)
CHANNELS = ("difference_std", "valid_before", "valid_after")
#: the extra channel of a ``context`` transform
CONTEXT_CHANNEL = "range_before_std"
#: channels of a raw pair (:func:`raw_pair`), from which every transform takes what it needs
RAW_CHANNELS = ("difference_mm", "valid_before", "valid_after", "range_before_mm")


def difference_image(before: RangeImage, after: RangeImage) -> np.ndarray:
    """``(H, W)`` float32 mm: ``after - before`` where both have a return, else 0."""
    both = before.valid & after.valid
    return np.where(both, after.range_mm - before.range_mm, 0.0).astype(np.float32)


def raw_pair(before: RangeImage, after: RangeImage) -> np.ndarray:
    """Unstandardised pair ``(4, H, W)`` (:data:`RAW_CHANNELS`): G (mm), valid before, valid after,
    the before range (mm, 0 where it has no return)."""
    return np.stack([difference_image(before, after), before.valid.astype(np.float32),
                     after.valid.astype(np.float32), np.where(before.valid, before.range_mm, 0.0).astype(np.float32)])


@dataclass
class PairTransform:
    """Scan pair -> network input ``(3, H, W)`` float32; ``g_mean``/``g_std`` in mm."""

    grid: RangeGrid = field(default_factory=RangeGrid)
    g_mean: float = 0.0
    g_std: float = 1.0
    context: bool = False
    r_mean: float = 0.0  # before range, mm (context only)
    r_std: float = 1.0

    @property
    def channels(self) -> tuple[str, ...]:
        return CHANNELS + ((CONTEXT_CHANNEL,) if self.context else ())

    def images(self, before: ContainerScan, after: ContainerScan) -> tuple[RangeImage, RangeImage]:
        return project_scan(before, self.grid), project_scan(after, self.grid)

    def standardise(self, raw: np.ndarray) -> np.ndarray:
        """Raw pair(s) ``(..., 4, H, W)`` -> network input ``(..., C, H, W)``: G standardised, the masks
        as they are, and (``context``) the before range standardised where valid, else 0."""
        raw = np.asarray(raw, dtype=np.float32)
        if raw.shape[-3] != len(RAW_CHANNELS):
            raise ValueError(f"expected raw pairs with {len(RAW_CHANNELS)} channels {RAW_CHANNELS}, got shape {raw.shape}")
        out = np.array(raw[..., :len(self.channels), :, :], dtype=np.float32, copy=True)
        out[..., 0, :, :] = (out[..., 0, :, :] - self.g_mean) / self.g_std
        if self.context:
            valid = raw[..., 1, :, :] > 0
            out[..., 3, :, :] = np.where(valid, (raw[..., 3, :, :] - self.r_mean) / self.r_std, 0.0)
        return out

    def __call__(self, before: ContainerScan, after: ContainerScan) -> np.ndarray:
        return self.standardise(raw_pair(*self.images(before, after)))

    def fit(self, raws: Iterable[np.ndarray] | np.ndarray) -> PairTransform:
        """Set mean and standard deviation of G (and of the valid before ranges, ``context``) from
        training raw pairs ``(N, 4, H, W)``."""
        raws = np.asarray(raws, dtype=np.float32)
        if raws.size == 0:
            raise ValueError("cannot fit the standardisation on an empty training set")
        g = raws[:, 0].astype(np.float64)
        self.g_mean = float(g.mean())
        self.g_std = float(max(g.std(), 1e-6))
        if self.context:
            r = raws[:, 3][raws[:, 1] > 0].astype(np.float64)
            if r.size:
                self.r_mean, self.r_std = float(r.mean()), float(max(r.std(), 1e-6))
        return self

    def to_config(self) -> dict:
        cfg = {"kind": "verify.pair_difference", "channels": list(self.channels), "grid": self.grid.to_dict(),
               "g_mean_mm": self.g_mean, "g_std_mm": self.g_std,
               "input_shape": [len(self.channels), self.grid.height, self.grid.width]}
        if self.context:
            cfg.update(r_mean_mm=self.r_mean, r_std_mm=self.r_std)
        return cfg

    @classmethod
    def from_config(cls, cfg: dict) -> PairTransform:
        if cfg.get("kind") != "verify.pair_difference":
            raise ValueError(f"preprocessing kind {cfg.get('kind')!r} is not a verify pair transform")
        channels = tuple(cfg.get("channels", CHANNELS))
        if channels not in (CHANNELS, CHANNELS + (CONTEXT_CHANNEL,)):
            raise ValueError(f"preprocessing channels {list(channels)} are not {list(CHANNELS)} "
                             f"(optionally plus {CONTEXT_CHANNEL!r})")
        context = len(channels) == 4
        names = ("g_mean_mm", "g_std_mm") + (("r_mean_mm", "r_std_mm") if context else ())
        for name in names:
            value = cfg.get(name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"preprocessing.{name}: expected a finite number, got {value!r}")
            if name.endswith("std_mm") and value <= 0:
                raise ValueError(f"preprocessing.{name}: a standard deviation must be > 0, got {value!r}")
        return cls(grid=RangeGrid.from_dict(cfg["grid"]), g_mean=float(cfg["g_mean_mm"]), g_std=float(cfg["g_std_mm"]),
                   context=context, r_mean=float(cfg["r_mean_mm"]) if context else 0.0,
                   r_std=float(cfg["r_std_mm"]) if context else 1.0)


__all__ = ["CHANNELS", "CONTEXT_CHANNEL", "RAW_CHANNELS", "PairTransform", "difference_image", "raw_pair"]
