"""Training-only augmentation: a random rotation, zoom and shift of the crop (grasps follow the
same map), plus photometric and depth jitter. Evaluation never calls this module."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.grasp.transform import Frame, GraspTransform, similarity


@dataclass(frozen=True)
class Augmentation:
    """Ranges of the random changes; ``zoom`` is the crop side as a fraction of the shorter image side."""

    rotation: float = np.pi  # uniform in [-rotation, rotation] radians
    zoom: tuple[float, float] = (0.6, 1.6)
    shift: float = 0.15  # of the crop side, each axis
    brightness: float = 0.25
    contrast: float = 0.25
    hue_swap: bool = True  # permute colour channels at random
    depth_noise: float = 0.002  # metres, Gaussian
    depth_dropout: float = 0.02  # fraction of pixels set to "no data" in blobs
    #: side of the training window (pixels at the input scale); smaller than ``input_size`` makes
    #: training steps cheaper on CPU while objects keep the size they have at evaluation
    train_size: int | None = None

    def frame(self, transform: GraspTransform, height: int, width: int, rng: np.random.Generator) -> Frame:
        side = rng.uniform(*self.zoom) * min(height, width)
        cx = (width - 1) / 2 + rng.uniform(-self.shift, self.shift) * side
        cy = (height - 1) / 2 + rng.uniform(-self.shift, self.shift) * side
        size = self.train_size or transform.input_size
        c = (size - 1) / 2
        return Frame(similarity(cx, cy, transform.input_size / side, rng.uniform(-self.rotation, self.rotation), c, c),
                     size)

    def photometric(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        x = rgb.astype(np.float32)
        if self.hue_swap:
            x = x[..., rng.permutation(3)]
        mean = x.mean()
        x = (x - mean) * (1 + rng.uniform(-self.contrast, self.contrast)) + mean
        x = x * (1 + rng.uniform(-self.brightness, self.brightness)) * rng.uniform(0.9, 1.1, size=3)
        x += rng.normal(0, 3.0, size=x.shape)
        return np.clip(x, 0, 255).astype(np.uint8)

    def depth(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        d = depth + rng.normal(0, self.depth_noise, size=depth.shape).astype(np.float32)
        if self.depth_dropout > 0:
            H, W = d.shape
            n = max(1, int(self.depth_dropout * H * W / 30))
            ys, xs = rng.integers(0, H, n), rng.integers(0, W, n)
            r = rng.integers(1, 4, n)
            for y, x, rr in zip(ys, xs, r):
                d[max(0, y - rr):y + rr, max(0, x - rr):x + rr] = np.nan
        return d


def augmented_input(transform: GraspTransform, aug: Augmentation, sample, rng: np.random.Generator):
    """One augmented training example: input ``(C, S, S)`` and the grasps in input pixels."""
    frame = aug.frame(transform, *sample.depth.shape, rng)
    rgb_w, d_w = transform.warp(sample.rgb, sample.depth, frame)
    x = transform.normalise(aug.photometric(rgb_w, rng), aug.depth(d_w, rng))
    return x, frame.map_grasps(sample.grasps), frame.size
