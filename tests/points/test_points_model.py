"""The scalable U-Net, the two-stage pipeline and their bundles."""

import numpy as np
import pytest
import torch

from graspkit.nn.bundle import load_bundle, make_config, save_bundle
from graspkit.points.model import ScalableUNet, TwoStage


@pytest.mark.parametrize("depth, filters, stride, size", [(4, 4, 4, 288), (2, 4, 4, 64), (3, 2, 1, 32), (2, 2, 2, 32)])
def test_output_is_input_over_stride(depth, filters, stride, size):
    net = ScalableUNet(in_channels=3, out_channels=5, depth=depth, filters=filters, output_stride=stride).eval()
    with torch.no_grad():
        out = net(torch.randn(2, 3, size, size))
    assert out["heatmap"].shape == (2, 5, size // stride, size // stride)
    assert float(out["heatmap"].min()) >= 0 and float(out["heatmap"].max()) <= 1
    torch.testing.assert_close(out["heatmap"], torch.sigmoid(out["logits"]))


def test_paper002_reduced_unet_288_to_72_and_scaling():
    small = ScalableUNet(3, 4, depth=4, filters=4)
    wide = ScalableUNet(3, 4, depth=4, filters=8)
    deep = ScalableUNet(3, 4, depth=5, filters=4)
    n = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    assert n(small) < n(wide) and n(small) < n(deep)
    # encoder channels double per level; the decoder stops at level 2 (stride 4): depth - 2 decoders
    assert [blk[0].out_channels for blk in small.encoder] == [4, 8, 16, 32, 64]
    assert len(small.decoder) == 2 and small.head.in_channels == 16


def test_bad_stride():
    with pytest.raises(ValueError, match="output_stride"):
        ScalableUNet(depth=2, output_stride=8)
    with pytest.raises(ValueError, match="output_stride"):
        ScalableUNet(depth=4, output_stride=3)


def test_two_stage_feeds_the_schematic_to_stage_two():
    two = TwoStage(dict(in_channels=1, out_channels=3, depth=2, filters=4),
                   dict(in_channels=1, out_channels=3, depth=2, filters=4)).eval()
    assert two.stage2.encoder[0][0].in_channels == 1 + 3
    x = torch.randn(1, 1, 64, 64)
    with torch.no_grad():
        out = two(x)
        assert out["cog"].shape == (1, 3, 16, 16) and out["heatmap"].shape == (1, 3, 16, 16)
        # stage 2 depends on the stage-1 schematic: changing stage 1 changes the grasp output
        before = out["heatmap"].clone()
        two.stage1.head.bias.add_(3.0)
        assert not torch.allclose(two(x)["heatmap"], before)


def test_bundle_round_trip(tmp_path):
    hp = {"stage1": dict(in_channels=1, out_channels=2, depth=2, filters=2),
          "stage2": dict(in_channels=1, out_channels=3, depth=2, filters=2)}
    from graspkit.points.model import build_two_stage

    model = build_two_stage(**hp).eval()
    save_bundle(tmp_path / "m", model, make_config("points.two_stage", hp, preprocessing={"input_size": 32}), "card")
    loaded = load_bundle(tmp_path / "m")
    x = torch.randn(1, 1, 32, 32)
    with torch.no_grad():
        np.testing.assert_allclose(loaded.model(x)["heatmap"].numpy(), model(x)["heatmap"].numpy(), atol=1e-6)
