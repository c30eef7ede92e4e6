"""Prediction maps located points back to the caller's image pixels, whatever its size."""

import numpy as np
import torch

from graspkit.io.point_labels import LabelledPoint
from graspkit.nn.bundle import Bundle
from graspkit.points.dataset import PointTransform
from graspkit.points.predict import Predictor, overlay
from graspkit.points.targets import render_schematic


class _Fixed(torch.nn.Module):
    """A stand-in network whose schematic is known: it ignores the image."""

    def __init__(self, maps: np.ndarray) -> None:
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.maps = torch.from_numpy(maps)

    def forward(self, x):
        return {"heatmap": self.maps[None].repeat(len(x), 1, 1, 1) + 0 * self.w, "logits": self.maps[None]}


def test_points_come_back_in_original_pixels():
    t = PointTransform(classes=["a", "b"], input_size=64, channels="rgb", mean=[0.5] * 3, std=[0.25] * 3, radius=8.0)
    truth_net = [LabelledPoint(21.5, 41.5, "b", 8.0), LabelledPoint(45.5, 13.5, "a", 8.0)]  # network-input px
    maps = render_schematic(truth_net, t.classes, (64, 64), 4, 8.0)
    bundle = Bundle(model=_Fixed(maps), config={"preprocessing": t.to_config(), "thresholds": {"peak": 0.5}})
    pred = Predictor(bundle)
    image = np.zeros((128, 256, 3), np.uint8)  # 4x wider, 2x taller than the network input
    res = pred.predict(image)
    got = sorted((p["type"], round(p["x"], 3), round(p["y"], 3)) for p in res.points)
    # x' = (x + 0.5) * 256/64 - 0.5, y' = (y + 0.5) * 128/64 - 0.5
    assert got == [("a", 183.5, 27.5), ("b", 87.5, 83.5)]
    pic = overlay(image, res.points, t.classes)
    assert pic.shape == (128, 256, 3) and pic.any()


def test_scale_points_is_the_inverse():
    t = PointTransform(classes=["a"], input_size=64)
    p = t.scale_points([LabelledPoint(87.5, 83.5, "a", 16.0)], 64 / 256, 64 / 128)[0]
    assert (p.x, p.y) == (21.5, 41.5)
