"""The grasp network: GR-ConvNet, the paper's improved net and a lean variant, as ONE definition.

Layout (GR-ConvNet, Kumra et al.; paper 004 fig. 1)::

    E: conv k×k (stride ``stem_stride``) -> conv 4x4 /2 -> conv 4x4 /2        (C, 2C, 4C channels)
    B: ``blocks`` residual blocks at 4C channels                 (``se``: SE-identity blocks, paper 004)
    D: conv-transpose x2 -> x2 -> final conv-transpose (k×k, or x2 when the stem strides)
       (``decoder_scse``: a residual scSE "F block" after the first two, paper 004)
    heads: one 2x2 conv each for quality, cos 2θ, sin 2θ, width (``dropout`` before them)

Options:

- ``variant="grconvnet"``: the baseline (9x9 stem, stride 1, dropout 0.1, plain residual blocks);
- ``variant="improved"``: SE-identity bottleneck + scSE residual decoder, no head dropout;
- ``stem_stride=2`` (with ``stem_kernel=5``): the lean variant: the 9x9 full-resolution layers that
  hold most of GR-ConvNet's 22 GFLOP run at half resolution instead, the last upsampling is a 4x4
  transposed convolution.

Every network returns ``{"quality", "cos", "sin", "width"}``, each ``(B, 1, H, W)`` for input
``(B, C, H, W)`` with ``H, W`` divisible by ``4 * stem_stride``.
"""

from __future__ import annotations

import torch
from torch import nn

from graspkit.nn.bundle import register_architecture

ARCHITECTURE = "grasp.grconvnet"
OUTPUTS = ("quality", "cos", "sin", "width")
VARIANTS = ("grconvnet", "improved")


def conv_bn(cin: int, cout: int, k: int, stride: int = 1, padding: int | None = None) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, k // 2 if padding is None else padding),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def deconv_bn(cin: int, cout: int, k: int, stride: int, padding: int, output_padding: int = 0) -> nn.Sequential:
    return nn.Sequential(nn.ConvTranspose2d(cin, cout, k, stride, padding, output_padding),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class SqueezeExcite(nn.Module):
    """Channel excitation (Hu et al.): ``x * sigmoid(MLP(mean(x)))``."""

    def __init__(self, channels: int, reduction: int = 16) -> None:
        super().__init__()
        hidden = max(channels // reduction, 4)
        self.fc = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Conv2d(channels, hidden, 1), nn.ReLU(inplace=True),
                                nn.Conv2d(hidden, channels, 1), nn.Sigmoid())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.fc(x)


class SpatialChannelSE(nn.Module):
    """scSE (Roy et al.): channel excitation plus spatial excitation, added."""

    def __init__(self, channels: int, reduction: int = 16) -> None:
        super().__init__()
        self.cse = SqueezeExcite(channels, reduction)
        self.sse = nn.Sequential(nn.Conv2d(channels, 1, 1), nn.Sigmoid())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cse(x) + x * self.sse(x)


class ResidualBlock(nn.Module):
    """Two 3x3 conv-BN layers plus the identity; ``se=True`` gives the SE-identity block of paper 004
    (the SE block re-weights the identity branch, in parallel with the residual branch)."""

    def __init__(self, channels: int, se: bool = False) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1), nn.BatchNorm2d(channels),
                                  nn.ReLU(inplace=True), nn.Conv2d(channels, channels, 3, padding=1),
                                  nn.BatchNorm2d(channels))
        self.identity = SqueezeExcite(channels) if se else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.identity(x))


class DecoderBlock(nn.Module):
    """The F block of paper 004: a residual 3x3 conv pair whose output is re-weighted by scSE."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1), nn.BatchNorm2d(channels),
                                  nn.ReLU(inplace=True), nn.Conv2d(channels, channels, 3, padding=1),
                                  nn.BatchNorm2d(channels))
        self.scse = SpatialChannelSE(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x + self.scse(self.body(x)))


class GraspNet(nn.Module):
    """Generative grasp network; see the module docstring for the options."""

    def __init__(self, in_channels: int = 4, channels: int = 32, blocks: int = 5, stem_kernel: int = 9,
                 stem_stride: int = 1, se: bool = False, decoder_scse: bool = False, dropout: float = 0.0) -> None:
        super().__init__()
        if stem_stride not in (1, 2):
            raise ValueError(f"stem_stride must be 1 or 2, got {stem_stride}")
        if stem_kernel % 2 == 0:
            raise ValueError(f"stem_kernel must be odd, got {stem_kernel}")
        c = channels
        self.stride = 4 * stem_stride
        self.encoder = nn.Sequential(conv_bn(in_channels, c, stem_kernel, stem_stride),
                                     conv_bn(c, 2 * c, 4, 2, 1), conv_bn(2 * c, 4 * c, 4, 2, 1))
        self.bottleneck = nn.Sequential(*(ResidualBlock(4 * c, se=se) for _ in range(blocks)))
        up: list[nn.Module] = [deconv_bn(4 * c, 2 * c, 4, 2, 1)]
        if decoder_scse:
            up.append(DecoderBlock(2 * c))
        up.append(deconv_bn(2 * c, c, 4, 2, 1))
        if decoder_scse:
            up.append(DecoderBlock(c))
        if stem_stride == 1:
            up.append(deconv_bn(c, c, stem_kernel, 1, stem_kernel // 2))
        else:
            up.append(deconv_bn(c, c, 4, 2, 1))
        self.decoder = nn.Sequential(*up)
        self.dropout = nn.Dropout(dropout) if dropout > 0 else nn.Identity()
        # 2x2 heads as in GR-ConvNet; padding (0, 1, 0, 1) keeps the input size exactly
        self.pad = nn.ZeroPad2d((0, 1, 0, 1))
        self.heads = nn.ModuleDict({name: nn.Conv2d(c, 1, 2) for name in OUTPUTS})

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        if not torch.jit.is_tracing() and (x.shape[-1] % self.stride or x.shape[-2] % self.stride):
            raise ValueError(f"input height and width must be divisible by {self.stride}, got {tuple(x.shape[-2:])}")
        f = self.pad(self.dropout(self.decoder(self.bottleneck(self.encoder(x)))))
        return {name: head(f) for name, head in self.heads.items()}


#: named presets; any key can be overridden
PRESETS: dict[str, dict] = {
    "grconvnet": dict(channels=32, blocks=5, stem_kernel=9, stem_stride=1, se=False, decoder_scse=False, dropout=0.1),
    "improved": dict(channels=32, blocks=5, stem_kernel=9, stem_stride=1, se=True, decoder_scse=True, dropout=0.0),
    # the default: GR-ConvNet's layout without head dropout, at 16 channels with a strided stem. It has no
    # SE / scSE blocks because their global pooling sees a different context in the 128x128 training
    # windows than in the 224x224 images of evaluation (measured: widths overshot 2x, accuracy dropped)
    "lean": dict(channels=16, blocks=4, stem_kernel=5, stem_stride=2, se=False, decoder_scse=False, dropout=0.0),
    # the paper's blocks at the lean geometry (train it on full-size inputs: --train-size 224)
    "lean-improved": dict(channels=16, blocks=4, stem_kernel=5, stem_stride=2, se=True, decoder_scse=True, dropout=0.0),
}


@register_architecture(ARCHITECTURE, example=({"in_channels": 4, "channels": 8, "blocks": 1, "stem_kernel": 5, "stem_stride": 2,
                                                   "se": True, "decoder_scse": True}, (4, 64, 64)))
def build_grasp_net(**hparams) -> GraspNet:
    return GraspNet(**hparams)


def preset(name: str, **overrides) -> dict:
    """Hyper-parameters of a named variant (``grconvnet``, ``improved``, ``lean``) with overrides."""
    if name not in PRESETS:
        raise ValueError(f"unknown model variant {name!r}; choose one of {sorted(PRESETS)}")
    return {**PRESETS[name], **overrides}


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
