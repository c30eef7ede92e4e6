"""Prediction maps located points back to the caller's image pixels, whatever its size."""

import numpy as np
import pytest
import torch

from graspkit.io.errors import DataFormatError
from graspkit.io.point_labels import LabelledPoint
from graspkit.nn.bundle import Bundle
from graspkit.points.dataset import PointTransform
from graspkit.points.model import ScalableUNet
from graspkit.nn.views import view_average
from graspkit.points.predict import Predictor, export_points_onnx, overlay
from graspkit.points.targets import render_schematic


class _Fixed(torch.nn.Module):
    """A stand-in network whose schematic is known: it ignores the image."""

    def __init__(self, maps: np.ndarray) -> None:
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.maps = torch.from_numpy(maps)

    def forward(self, x):
        return {"heatmap": self.maps[None].repeat(len(x), 1, 1, 1) + 0 * self.w, "logits": self.maps[None]}


def _config(t: PointTransform, architecture: str = "points.unet") -> dict:
    """A bundle config for ``t``: the locator radius as a shipped bundle stores it."""
    return {"architecture": {"name": architecture}, "preprocessing": t.to_config(),
            "thresholds": {"peak": 0.5, "locator_radius": t.radius / t.stride}}


def test_points_come_back_in_original_pixels():
    t = PointTransform(classes=["a", "b"], input_size=64, channels="rgb", mean=[0.5] * 3, std=[0.25] * 3, radius=8.0)
    truth_net = [LabelledPoint(21.5, 41.5, "b", 8.0), LabelledPoint(45.5, 13.5, "a", 8.0)]  # network-input px
    maps = render_schematic(truth_net, t.classes, (64, 64), 4, 8.0)
    bundle = Bundle(model=_Fixed(maps), config=_config(t))
    pred = Predictor.from_bundle(bundle)
    image = np.random.default_rng(0).integers(0, 255, (128, 256, 3), dtype=np.uint8)  # 4x wider, 2x taller
    res = pred.predict(image)
    got = sorted((p.type, round(p.x, 3), round(p.y, 3)) for p in res.points)
    # x' = (x + 0.5) * 256/64 - 0.5, y' = (y + 0.5) * 128/64 - 0.5
    assert got == [("a", 183.5, 27.5), ("b", 87.5, 83.5)]
    pic = overlay(image, res.points, t.classes)
    assert pic.shape == (128, 256, 3) and pic.any()


def test_scale_points_is_the_inverse():
    t = PointTransform(classes=["a"], input_size=64)
    p = t.scale_points([LabelledPoint(87.5, 83.5, "a", 16.0)], 64 / 256, 64 / 128)[0]
    assert (p.x, p.y) == (21.5, 41.5)


def _net_maps(net):
    def run(x):
        with torch.no_grad():
            return {"heatmap": net(torch.from_numpy(x))["heatmap"].numpy()}
    return run


def test_view_average_is_the_mean_of_the_turned_back_views():
    torch.manual_seed(0)
    net = ScalableUNet(in_channels=1, out_channels=2, depth=2, filters=3, output_stride=4).eval()
    x = np.random.default_rng(0).normal(size=(2, 1, 32, 32)).astype(np.float32)
    t = torch.from_numpy(x)
    # second implementation, in torch: view = mirror(turn(x)), output turned back by the inverse
    expected = []
    for mirror in (False, True):
        for k in range(4):
            v = torch.rot90(t, k, dims=(2, 3))
            v = torch.flip(v, dims=(3,)) if mirror else v
            with torch.no_grad():
                out = net(v)["heatmap"]
            out = torch.flip(out, dims=(3,)) if mirror else out
            expected.append(torch.rot90(out, -k, dims=(2, 3)).numpy())
    got4 = view_average(_net_maps(net), x, 4)["heatmap"]
    got8 = view_average(_net_maps(net), x, 8)["heatmap"]
    np.testing.assert_allclose(got4, np.mean(expected[:4], axis=0), rtol=1e-5, atol=0)
    np.testing.assert_allclose(got8, np.mean(expected, axis=0), rtol=1e-5, atol=0)
    single = view_average(_net_maps(net), x, 1)["heatmap"]
    assert not np.allclose(single, got4, rtol=1e-3, atol=0)  # the network is not symmetric: the views differ


def test_view_average_leaves_an_equivariant_map_alone():
    """Per-pixel work then 4 x 4 average pooling commutes with the turns and mirrors of a 32 x 32
    image: averaging the views must give back exactly the single-view map (a wrong inverse turn
    would not)."""

    def run(x):
        sq = (x ** 2).sum(1, keepdims=True)
        return {"heatmap": sq.reshape(len(x), 1, 8, 4, 8, 4).mean(axis=(3, 5))}

    x = np.random.default_rng(1).random((3, 2, 32, 32)).astype(np.float32)
    for views in (4, 8):
        np.testing.assert_allclose(view_average(run, x, views)["heatmap"], run(x)["heatmap"], rtol=1e-5)


def test_views_come_from_the_bundle_and_are_checked():
    t = PointTransform(classes=["a"], input_size=64, channels="gray", mean=[0.5], std=[0.25], radius=8.0)
    maps = render_schematic([LabelledPoint(21.5, 41.5, "a", 8.0)], t.classes, (64, 64), 4, 8.0)
    config = {**_config(t), "inference": {"views": 4}}
    assert Predictor.from_bundle(Bundle(model=_Fixed(maps), config=config)).views == 4
    assert Predictor.from_bundle(Bundle(model=_Fixed(maps), config=config), views=1).views == 1
    with pytest.raises(DataFormatError, match="inference.views"):
        Predictor.from_bundle(Bundle(model=_Fixed(maps), config={**config, "inference": {"views": 2}}))


def test_thresholds_are_required_never_defaulted():
    t = PointTransform(classes=["a"], input_size=64, channels="gray", mean=[0.5], std=[0.25], radius=8.0)
    maps = np.zeros((1, 16, 16), np.float32)
    for drop in ("peak", "locator_radius"):
        config = _config(t)
        del config["thresholds"][drop]
        with pytest.raises(DataFormatError, match=f"thresholds.{drop}"):
            Predictor.from_bundle(Bundle(model=_Fixed(maps), config=config))
    with pytest.raises(DataFormatError, match="thresholds.peak"):
        Predictor.from_bundle(Bundle(model=_Fixed(maps), config={**_config(t), "thresholds": {"peak": 1.5,
                                                                                           "locator_radius": 2.0}}))


def test_onnxruntime_path_gives_the_maps_and_points_of_torch(tmp_path):
    from graspkit.points.model import TwoStage

    torch.manual_seed(0)
    net = TwoStage({"in_channels": 3, "out_channels": 1, "depth": 2, "filters": 4, "output_stride": 4},
                   {"in_channels": 3, "out_channels": 2, "depth": 2, "filters": 4, "output_stride": 4}).eval()
    t = PointTransform(classes=["a", "b"], input_size=32, channels="rgb", mean=[0.5] * 3, std=[0.25] * 3, radius=4.0)
    bundle = Bundle(model=net, config=_config(t, "points.two_stage"))
    images = np.random.default_rng(2).integers(0, 255, size=(5, 40, 48, 3), dtype=np.uint8)
    x = np.stack([t.normalise(t.prepare(im)[0][None])[0] for im in images])
    path = export_points_onnx(net, x[:1], tmp_path / "points.onnx")
    torch_pred, onnx_pred = Predictor.from_bundle(bundle), Predictor.from_bundle(bundle, onnx_path=path)
    assert torch_pred.backend == "torch" and onnx_pred.backend == "onnx"
    # 5 images in batches of 2: the dynamic batch axis and the last, short batch
    want, got = torch_pred.maps(x, batch=2), onnx_pred.maps(x, batch=2)
    assert set(got) == set(want) == {"heatmap", "cog"}
    for k in want:
        assert got[k].shape == want[k].shape
        np.testing.assert_allclose(got[k], want[k], rtol=0, atol=1e-5)
    # a threshold that the random net's maps cross, so that there are points to compare
    for p in (torch_pred, onnx_pred):
        p.threshold = float(np.quantile(want["heatmap"], 0.99))
    a, b = torch_pred.predict(images[0]).points, onnx_pred.predict(images[0]).points
    assert a and [p.type for p in a] == [p.type for p in b]
    # sub-pixel positions: float differences of the two runtimes move them by far less than a pixel
    np.testing.assert_allclose([(p.x, p.y) for p in b], [(p.x, p.y) for p in a], rtol=0, atol=0.01)
