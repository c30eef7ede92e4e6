"""Camera intrinsics files: JSON ``{"fx", "fy", "cx", "cy", "width", "height"}`` or
``{"K": 3x3, "width", "height"}``, read into a :class:`graspkit.geometry.PinholeCamera`.

The file format lives in io (not on the camera class) so that geometry imports nothing above it.
"""

from __future__ import annotations

import json
from pathlib import Path

from graspkit.geometry.camera import PinholeCamera
from graspkit.io.errors import DataFormatError
from graspkit.io.textfile import read_text


def read_camera(path: str | Path) -> PinholeCamera:
    """Read ``{"fx", "fy", "cx", "cy", "width", "height"}`` or ``{"K": 3x3, "width", "height"}`` JSON."""
    path = Path(path)
    try:
        d = json.loads(read_text(path))
        if "K" in d:
            return PinholeCamera.from_matrix(d["K"], d["width"], d["height"])
        return PinholeCamera(**{k: d[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
    except DataFormatError:
        raise
    except KeyError as exc:
        raise DataFormatError("expected keys fx, fy, cx, cy, width, height (or K, width, height)",
                              path=path, field=str(exc.args[0])) from None
    except (json.JSONDecodeError, TypeError, ValueError) as exc:
        raise DataFormatError(f"not valid camera intrinsics JSON ({exc})", path=path) from None
