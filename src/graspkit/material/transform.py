"""The one preprocessing of the material classifier, shared by training, evaluation and prediction.

Paper 001 feeds 150x150 RGB images with pixel values scaled to [0, 1]. The transform is stored in
the model bundle (``config["preprocessing"]``), so a saved model always sees its inputs prepared the
way it was trained.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

if TYPE_CHECKING:
    import torch

from graspkit.sim.material_images import IMAGE_SIZE


@dataclass(frozen=True)
class MaterialTransform:
    """uint8 RGB images of any size -> float tensors ``(N, 3, size, size)``: ``(pixel * scale - mean) / std``."""

    size: int = IMAGE_SIZE
    channel_order: str = "RGB"
    scale: float = 1.0 / 255.0
    # centred on 0.5: plain SGD learns several times faster from zero-mean inputs (docs/material.md)
    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def resize(self, image: np.ndarray) -> np.ndarray:
        """One ``(H, W, 3)`` uint8 RGB image -> ``(size, size, 3)`` uint8 (area interpolation)."""
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"image: expected (H, W, 3) RGB, got shape {image.shape}")
        if image.shape[:2] == (self.size, self.size):
            return image
        return cv2.resize(image, (self.size, self.size), interpolation=cv2.INTER_AREA)

    def to_array(self, images: np.ndarray | list[np.ndarray]) -> np.ndarray:
        """Images ``(N, H, W, 3)`` uint8 RGB (or a list of them) -> ``(N, 3, size, size)`` float32."""
        batch = np.stack([self.resize(np.asarray(im)) for im in images])
        x = batch.astype(np.float32) * self.scale
        x = (x - np.asarray(self.mean, np.float32)) / np.asarray(self.std, np.float32)
        return np.ascontiguousarray(x.transpose(0, 3, 1, 2))

    def to_tensor(self, images: np.ndarray | list[np.ndarray]) -> "torch.Tensor":
        import torch

        return torch.from_numpy(self.to_array(images))

    def to_config(self) -> dict[str, Any]:
        return {"name": "material.rgb", **asdict(self)}

    @classmethod
    def from_config(cls, cfg: dict[str, Any]) -> "MaterialTransform":
        from graspkit.nn.contract import check_number

        if cfg.get("channel_order", "RGB") != "RGB":
            raise ValueError(f"preprocessing.channel_order: only RGB is supported, got {cfg['channel_order']!r}")
        for name in ("size", "scale", "mean", "std"):
            if name not in cfg:
                raise ValueError(f"preprocessing.{name}: missing")
        check_number("preprocessing.size", cfg["size"], 8, 4096, integer=True)
        check_number("preprocessing.scale", cfg["scale"], 0.0, open_low=True)
        for name in ("mean", "std"):
            if not isinstance(cfg[name], (list, tuple)) or len(cfg[name]) != 3:
                raise ValueError(f"preprocessing.{name}: expected 3 numbers (R, G, B), got {cfg[name]!r}")
            for k, v in enumerate(cfg[name]):
                check_number(f"preprocessing.{name}[{k}]", v, 0.0 if name == "std" else None, open_low=name == "std")
        return cls(size=int(cfg["size"]), scale=float(cfg["scale"]), mean=tuple(cfg["mean"]), std=tuple(cfg["std"]))
