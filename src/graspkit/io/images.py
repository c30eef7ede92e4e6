"""Pictures as bytes: one PNG encoder for whoever writes or serves a picture."""

from __future__ import annotations

import numpy as np


def encode_png(image: np.ndarray) -> bytes:
    """``image`` (uint8, grey or in OpenCV's BGR channel order) as PNG bytes."""
    import cv2

    ok, buf = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - cv2 encodes any uint8 array
        raise ValueError("cannot encode the picture as PNG")
    return buf.tobytes()
