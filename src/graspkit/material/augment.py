"""Training-time augmentation of paper 001 section 5.2: random rotation and illumination.

Applied to training batches only; validation, test and prediction read the images as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Augmentation:
    """Random rotation (degrees, either way), mirror, brightness gain, per-channel tint and gamma,
    applied to a fraction ``p`` of the training images (the rest are seen as they are)."""

    p: float = 0.5
    max_rotation_deg: float = 40.0
    gain: tuple[float, float] = (0.7, 1.3)
    tint: float = 0.08
    gamma: tuple[float, float] = (0.8, 1.25)
    flip: bool = True

    def __call__(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One ``(H, W, 3)`` uint8 image -> an augmented copy of the same shape and dtype."""
        if rng.random() >= self.p:
            return image
        h, w = image.shape[:2]
        angle = rng.uniform(-self.max_rotation_deg, self.max_rotation_deg)
        M = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), angle, 1.0)
        out = cv2.warpAffine(image, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if self.flip and rng.random() < 0.5:
            out = out[:, ::-1]
        x = out.astype(np.float32) / 255.0
        x = x ** rng.uniform(*self.gamma)
        x = x * rng.uniform(*self.gain) * (1 + rng.uniform(-self.tint, self.tint, 3)).astype(np.float32)
        return (np.clip(x, 0, 1) * 255 + 0.5).astype(np.uint8)

    def batch(self, images: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.stack([self(im, rng) for im in images])
