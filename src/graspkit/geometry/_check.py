"""Shape and value checks with messages that say what was expected (kornia style)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def as_array(x, name: str, dtype=np.float64) -> np.ndarray:
    try:
        return np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected numbers, got {type(x).__name__} ({exc})") from None


def check_shape(x: np.ndarray, shape: Sequence[int | None], name: str) -> None:
    """Raise unless ``x`` has ``shape``; ``None`` matches any size, a leading ``...`` is not allowed."""
    if x.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, x.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(x.shape)}")


def check_last_dims(x: np.ndarray, tail: Sequence[int], name: str) -> None:
    if x.ndim < len(tail) or tuple(x.shape[-len(tail):]) != tuple(tail):
        want = "(..., " + ", ".join(map(str, tail)) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(x.shape)}")


def check_finite(x: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0]
        raise ValueError(f"{name}: expected finite values, found {x[tuple(bad)]} at index {tuple(bad.tolist())}")
