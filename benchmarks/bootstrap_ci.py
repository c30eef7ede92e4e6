"""95 % bootstrap intervals of a mean over test items (images, photos, views), shared by the
benchmarks that report a figure or a paired gain with its interval: 2,000 resamples of the items
drawn with seed 0, so two figures over the same items are resampled alike."""

from __future__ import annotations

import numpy as np


def interval(values, n: int = 2000, seed: int = 0, scale: float = 1.0) -> list[float]:
    """The 2.5th and 97.5th percentiles of the mean of ``values`` over ``n`` resamples, times ``scale``."""
    v = np.asarray(values, dtype=float)
    means = v[np.random.default_rng(seed).integers(0, len(v), (n, len(v)))].mean(axis=1)
    return [float(scale * np.percentile(means, 2.5)), float(scale * np.percentile(means, 97.5))]


def gain_row(correct: np.ndarray, base: np.ndarray) -> dict:
    """Accuracy of ``correct`` (0/1 per item) with its interval, and its paired gain over ``base`` in
    points with its interval."""
    gain = correct - base
    return {"accuracy": float(correct.mean()), "accuracy_95": interval(correct),
            "gain_points": float(100 * gain.mean()), "gain_95": interval(gain, scale=100)}
