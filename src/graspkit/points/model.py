"""One scalable U-Net (paper 003, fig. 5) that also gives paper 002's reduced U-Net, and the
two-stage pipeline of paper 003 built from two of them.

Each encoding level halves width and height and doubles the channels; ``depth`` levels below the
full-resolution stem, ``filters`` channels in the stem. The decoder climbs back up only to
``1 / output_stride`` of the input (paper 002 cuts the two top decoder levels: 288 -> 72). Stage
two takes ``extra_channels`` more inputs (the centre-of-gravity schematic, upsampled to the
input size). Every network of this job returns named outputs: ``{"heatmap", "logits"}``.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from graspkit.nn.bundle import register_architecture


def _block(cin: int, cout: int) -> nn.Sequential:
    """Two 3x3 convolutions with batch norm and ReLU (the U-Net unit)."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
    )


class ScalableUNet(nn.Module):
    """U-Net with ``depth`` poolings and ``filters`` stem channels, output at ``1/output_stride``.

    Input ``(B, in_channels + extra_channels, H, W)`` with H, W multiples of ``2**depth``; output
    ``heatmap`` ``(B, out_channels, H / output_stride, W / output_stride)`` in [0, 1].
    """

    def __init__(self, in_channels: int = 3, out_channels: int = 4, depth: int = 4, filters: int = 16,
                 output_stride: int = 4, extra_channels: int = 0) -> None:
        super().__init__()
        levels = int(round(math.log2(output_stride)))
        if 2 ** levels != output_stride or not 0 <= levels <= depth:
            raise ValueError(f"output_stride must be a power of two <= 2**depth, got {output_stride} (depth {depth})")
        self.depth, self.output_stride = depth, output_stride
        self.in_channels, self.extra_channels = in_channels, extra_channels
        ch = [filters * 2 ** i for i in range(depth + 1)]
        self.encoder = nn.ModuleList([_block(in_channels + extra_channels, ch[0])] +
                                     [_block(ch[i - 1], ch[i]) for i in range(1, depth + 1)])
        # decoder levels: from the bottleneck (level depth) up to level `levels`
        self.up = nn.ModuleList()
        self.decoder = nn.ModuleList()
        for i in range(depth, levels, -1):
            self.up.append(nn.ConvTranspose2d(ch[i], ch[i - 1], 2, stride=2))
            self.decoder.append(_block(2 * ch[i - 1], ch[i - 1]))
        self.head = nn.Conv2d(ch[levels], out_channels, 1)
        nn.init.constant_(self.head.bias, -4.0)  # start near an empty schematic

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        skips = []
        for i, enc in enumerate(self.encoder):
            x = enc(x if i == 0 else F.max_pool2d(x, 2))
            skips.append(x)
        for j, (up, dec) in enumerate(zip(self.up, self.decoder)):
            x = dec(torch.cat([up(x), skips[self.depth - 1 - j]], dim=1))
        logits = self.head(x)
        return {"heatmap": torch.sigmoid(logits), "logits": logits}


class TwoStage(nn.Module):
    """Paper 003: stage 1 maps the image to a centre-of-gravity schematic; stage 2 maps the image
    plus that schematic (upsampled to the input size) to the grasp-point schematic.

    Outputs ``heatmap`` (grasp points), ``logits`` and ``cog`` (the stage-1 schematic).
    """

    def __init__(self, stage1: dict, stage2: dict) -> None:
        super().__init__()
        self.stage1 = ScalableUNet(**stage1)
        self.stage2 = ScalableUNet(**{**stage2, "extra_channels": self.stage1.head.out_channels})
        if self.stage2.in_channels != self.stage1.in_channels:
            raise ValueError("both stages must see the same image channels")

    def support(self, x: torch.Tensor) -> torch.Tensor:
        """The stage-1 schematic upsampled to the input size: ``(B, K1, H, W)``."""
        cog = self.stage1(x)["heatmap"]
        return F.interpolate(cog, size=x.shape[-2:], mode="bilinear", align_corners=False)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        cog = self.stage1(x)["heatmap"]
        up = F.interpolate(cog, size=x.shape[-2:], mode="bilinear", align_corners=False)
        out = self.stage2(torch.cat([x, up], dim=1))
        return {**out, "cog": cog}


@register_architecture("points.unet", example=({"in_channels": 3, "out_channels": 2, "depth": 2, "filters": 4}, (3, 32, 32)))
def build_unet(**hparams) -> ScalableUNet:
    return ScalableUNet(**hparams)


@register_architecture("points.two_stage", example=({"stage1": {"in_channels": 1, "out_channels": 1, "depth": 2, "filters": 4},
                                                    "stage2": {"in_channels": 1, "out_channels": 2, "depth": 2, "filters": 4}},
                                                   (1, 32, 32)))
def build_two_stage(stage1: dict, stage2: dict) -> TwoStage:
    return TwoStage(stage1, stage2)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
