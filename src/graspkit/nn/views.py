"""Test-time views: the mean of a fully convolutional network over symmetric views of its input.

A view turns the batch ``(N, C, H, W)`` by ``k`` quarter turns (``np.rot90`` on the image axes) and
then, for views 4-7, mirrors it left-right; every output map is turned back onto the original grid
before the mean. ``views`` = 1 is the network itself, 4 the quarter turns, 8 those and their mirror
images. Maps whose *values* change under a turn (grasp angle components) pass through ``fix``.

The views are stored with each model (``inference.views`` in its config), so evaluation, prediction
and the demo all average the same ones.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

VIEWS = (1, 4, 8)

Maps = dict[str, np.ndarray]


def check_views(views: Any, where: str = "views") -> int:
    """``views`` as an int in :data:`VIEWS`, else a ValueError naming ``where``."""
    if isinstance(views, bool) or not isinstance(views, int) or views not in VIEWS:
        raise ValueError(f"{where} must be one of {list(VIEWS)} (1 = the image as it is, 4 = its quarter turns, "
                         f"8 = the quarter turns and their mirror images), got {views!r}")
    return views


def config_views(config: dict[str, Any], path: Any) -> int:
    """``inference.views`` of a bundle config (1 when absent); a bad value is a DataFormatError."""
    from graspkit.io.errors import DataFormatError

    try:
        return check_views(config.get("inference", {}).get("views", 1), "inference.views")
    except (ValueError, AttributeError) as exc:
        raise DataFormatError(str(exc), path=path, field="inference.views") from None


def view_average(run: Callable[[np.ndarray], Maps], x: np.ndarray, views: int = 1,
                 fix: Callable[[str, np.ndarray, int, bool], np.ndarray] | None = None) -> Maps:
    """Mean of ``run`` over ``views`` views of ``x``. ``fix(name, map, k, mirrored)`` maps the values of
    a turned-back output of the view (``k`` quarter turns, then mirrored or not) into the original
    frame; the default leaves them as they are (heatmaps, widths)."""
    views = check_views(views)
    if views == 1:
        return run(x)
    total: dict[str, np.ndarray] = {}
    for v in range(views):
        k, mirror = v % 4, v >= 4
        xv = np.rot90(x, k, axes=(2, 3))
        if mirror:
            xv = xv[..., ::-1]
        for name, m in run(np.ascontiguousarray(xv)).items():
            m = np.asarray(m)
            if mirror:
                m = m[..., ::-1]
            m = np.rot90(m, -k, axes=(2, 3)).astype(np.float64)
            if fix is not None:
                m = fix(name, m, k, mirror)
            total[name] = total[name] + m if name in total else m
    return {name: np.ascontiguousarray(m / views, dtype=np.float32) for name, m in total.items()}
