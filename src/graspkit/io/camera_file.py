"""Camera intrinsics files: JSON ``{"fx", "fy", "cx", "cy", "width", "height"}`` or
``{"K": 3x3, "width", "height"}``, read into a :class:`graspkit.geometry.PinholeCamera`.

The file format lives in io (not on the camera class) so that geometry imports nothing above it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from graspkit.geometry.camera import PinholeCamera
from graspkit.io.errors import DataFormatError
from graspkit.io.textfile import read_text


def read_camera(path: str | Path) -> PinholeCamera:
    """Read ``{"fx", "fy", "cx", "cy", "width", "height"}`` or ``{"K": 3x3, "width", "height"}`` JSON.

    Each field is checked and a bad one named: width and height positive integers, fx and fy
    finite and > 0, cx and cy finite and within ``-size .. 2 * size`` of the image (a principal
    point further out is a wrong file, not a camera: it would put every grasp off the table)."""
    path = Path(path)
    try:
        d = json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"not valid JSON ({exc.msg}, line {exc.lineno})", path=path) from None
    if not isinstance(d, dict):
        raise DataFormatError(f"expected a JSON object of camera intrinsics, got {type(d).__name__}", path=path)
    keys = ("K", "width", "height") if "K" in d else ("fx", "fy", "cx", "cy", "width", "height")
    for key in keys:
        if key not in d:
            raise DataFormatError("expected keys fx, fy, cx, cy, width, height (or K, width, height)",
                                  path=path, field=key)
    values = dict(d)
    if "K" in d:
        K = d["K"]
        if not (isinstance(K, list) and len(K) == 3 and all(isinstance(r, list) and len(r) == 3 for r in K)):
            raise DataFormatError("expected a 3x3 matrix (a list of 3 rows of 3 numbers)", path=path, field="K")
        for i, row in enumerate(K):
            for j, v in enumerate(row):
                _number(path, f"K[{i}][{j}]", v)
        values.update(fx=K[0][0], fy=K[1][1], cx=K[0][2], cy=K[1][2])
    size = {}
    for key in ("width", "height"):
        v = values[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != int(v) or not 0 < v <= 100_000:
            raise DataFormatError(f"expected a positive whole number of pixels, got {v!r}", path=path, field=key)
        size[key] = int(v)
    for key in ("fx", "fy"):
        v = _number(path, key, values[key])
        if v <= 0:
            raise DataFormatError(f"expected a focal length > 0 (pixels), got {v!r}", path=path, field=key)
    for key, side in (("cx", size["width"]), ("cy", size["height"])):
        v = _number(path, key, values[key])
        if not -side <= v <= 2 * side:
            raise DataFormatError(f"principal point {v!r} px is far outside the {side} px image "
                                  f"(expected {-side} .. {2 * side})", path=path, field=key)
    return PinholeCamera(float(values["fx"]), float(values["fy"]), float(values["cx"]), float(values["cy"]),
                         size["width"], size["height"])


def _number(path: Path, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DataFormatError(f"expected a finite number, got {value!r}", path=path, field=key)
    return float(value)
