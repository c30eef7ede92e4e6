"""The grasp sample: one RGB-D image with its ground-truth grasps, as the Cornell and Jacquard
readers return it. It lives beside the readers (not in the grasp job) so that io imports no job;
``graspkit.grasp.sample`` re-exports it for the job."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.geometry import Grasps


@dataclass
class GraspSample:
    """One RGB-D image with its ground-truth grasps, in the image's own pixel coordinates.

    ``rgb`` ``(H, W, 3)`` uint8; ``depth`` ``(H, W)`` float32 metres, 0 = no data; ``grasps``
    positive grasps; ``object_id`` names the object (object-wise splits group by it);
    ``mask`` ``(H, W)`` bool object mask when the dataset has one.
    """

    rgb: np.ndarray
    depth: np.ndarray
    grasps: Grasps
    object_id: str
    name: str
    source: str = ""
    mask: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3:
            raise ValueError(f"{self.name}: rgb must be (H, W, 3), got {self.rgb.shape}")
        if self.depth.shape != self.rgb.shape[:2]:
            raise ValueError(f"{self.name}: depth {self.depth.shape} and rgb {self.rgb.shape[:2]} differ in size")
