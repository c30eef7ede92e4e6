"""The CNN family of paper 000 (section 4.3), one definition described by its config.

2..5 convolutions (3x3, same padding, 32..256 filters in steps of 32), each followed by batch norm
and ReLU and then max, average or no 2x2 pooling; flatten; one dense layer of 10..1000 units (step
10) with ReLU; dropout 0..0.5 (step 0.1); one output. The output is the failure *logit*: the
sigmoid of the paper is applied by :meth:`VerifyCNN.probability` and, in training, inside
``BCEWithLogitsLoss`` (the same binary cross-entropy, computed stably).

``head`` (graspkit's addition; ``"flatten"``, the paper's, is the default): ``"pool"`` replaces the
flatten by the global average and maximum of each last feature map (2 x filters values), so the
dense layer no longer learns one weight per image position: far fewer parameters, and a change
reads the same wherever it lies in the image (another cell's wall sits elsewhere in the scan).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from graspkit.nn.bundle import register_architecture

ARCHITECTURE = "verify.cnn"
POOLINGS = ("max", "avg", "none")
HEADS = ("flatten", "pool")


@dataclass(frozen=True)
class SearchSpace:
    """The paper's hyper-parameter space (exactly; see :mod:`graspkit.verify.search`)."""

    conv_layers: tuple[int, int] = (2, 5)
    filters: tuple[int, int, int] = (32, 256, 32)
    poolings: tuple[str, ...] = POOLINGS
    dense_units: tuple[int, int, int] = (10, 1000, 10)
    dropout: tuple[float, float, float] = (0.0, 0.5, 0.1)


def check_hparams(filters: list[int], pooling: list[str], dense_units: int, dropout: float,
                  space: SearchSpace = SearchSpace(), head: str = "flatten") -> None:
    """Raise ``ValueError`` unless the hyper-parameters name a member of the paper's family."""
    if head not in HEADS:
        raise ValueError(f"head: {head!r} is not one of {HEADS}")
    lo, hi = space.conv_layers
    if not lo <= len(filters) <= hi:
        raise ValueError(f"filters: expected {lo}..{hi} convolution layers, got {len(filters)}")
    if len(pooling) != len(filters):
        raise ValueError(f"pooling: expected one entry per convolution ({len(filters)}), got {len(pooling)}")
    f0, f1, fs = space.filters
    for f in filters:
        if not (f0 <= f <= f1 and (f - f0) % fs == 0):
            raise ValueError(f"filters: {f} is not in {f0}..{f1} step {fs}")
    for p in pooling:
        if p not in space.poolings:
            raise ValueError(f"pooling: {p!r} is not one of {space.poolings}")
    d0, d1, ds = space.dense_units
    if not (d0 <= dense_units <= d1 and (dense_units - d0) % ds == 0):
        raise ValueError(f"dense_units: {dense_units} is not in {d0}..{d1} step {ds}")
    if not (space.dropout[0] - 1e-9 <= dropout <= space.dropout[1] + 1e-9
            and abs(round(dropout / space.dropout[2]) * space.dropout[2] - dropout) < 1e-9):
        raise ValueError(f"dropout: {dropout} is not in 0..0.5 step 0.1")


def feature_shape(height: int, width: int, pooling: list[str]) -> tuple[int, int]:
    for p in pooling:
        if p != "none":
            height, width = height // 2, width // 2
    return height, width


def _head_inputs(c: int, height: int, width: int, pooling: list[str], head: str) -> int:
    h, w = feature_shape(height, width, pooling)
    return 2 * c if head == "pool" else c * h * w


def count_parameters(in_channels: int, height: int, width: int, filters: list[int], pooling: list[str],
                     dense_units: int, head: str = "flatten") -> int:
    """Parameters of a family member, without building it (for the search's size budget)."""
    n, c = 0, in_channels
    for f in filters:
        n += c * f * 9 + f + 2 * f  # conv weight + bias, batch norm scale + shift
        c = f
    return n + _head_inputs(c, height, width, pooling, head) * dense_units + dense_units + dense_units + 1


def count_macs(in_channels: int, height: int, width: int, filters: list[int], pooling: list[str],
               dense_units: int, head: str = "flatten") -> int:
    """Multiply-accumulates of one forward pass of a family member (its compute cost)."""
    n, c, h, w = 0, in_channels, height, width
    for f, p in zip(filters, pooling):
        n += c * f * 9 * h * w
        c = f
        if p != "none":
            h, w = h // 2, w // 2
    return n + _head_inputs(c, height, width, pooling, head) * dense_units + dense_units


class GlobalAvgMax(nn.Module):
    """``(B, C, H, W)`` -> ``(B, 2C)``: each map's mean, then each map's maximum."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([x.mean(dim=(2, 3)), x.amax(dim=(2, 3))], dim=1)


class VerifyCNN(nn.Module):
    """``(B, C, H, W)`` standardised pair input -> ``{"logit": (B,), "p_failure": (B,)}``."""

    def __init__(self, in_channels: int, height: int, width: int, filters: list[int], pooling: list[str],
                 dense_units: int, dropout: float, head: str = "flatten") -> None:
        super().__init__()
        check_hparams(filters, pooling, dense_units, dropout, head=head)
        layers: list[nn.Module] = []
        c = in_channels
        for f, p in zip(filters, pooling):
            layers += [nn.Conv2d(c, f, 3, padding=1), nn.BatchNorm2d(f), nn.ReLU(inplace=True)]
            if p == "max":
                layers.append(nn.MaxPool2d(2))
            elif p == "avg":
                layers.append(nn.AvgPool2d(2))
            c = f
        self.features = nn.Sequential(*layers)
        h, w = feature_shape(height, width, pooling)
        if h < 1 or w < 1:
            raise ValueError(f"pooling {pooling} shrinks a {height}x{width} input to nothing")
        reduce = GlobalAvgMax() if head == "pool" else nn.Flatten()
        self.head = nn.Sequential(reduce, nn.Linear(_head_inputs(c, height, width, pooling, head), dense_units),
                                  nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(dense_units, 1))

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The failure logit ``(B,)``."""
        return self.head(self.features(x)).squeeze(1)

    @torch.no_grad()
    def probability(self, x: torch.Tensor) -> torch.Tensor:
        """``p_failure`` ``(B,)``: sigmoid of the logit."""
        return torch.sigmoid(self.forward(x))


@register_architecture(ARCHITECTURE, example=({"in_channels": 4, "height": 24, "width": 32, "filters": [32, 32],
                                                   "pooling": ["max", "avg"], "dense_units": 10}, (4, 24, 32)))
def build_verify_cnn(in_channels: int = 3, height: int = 48, width: int = 64, filters: list[int] | None = None,
                     pooling: list[str] | None = None, dense_units: int = 100, dropout: float = 0.2,
                     head: str = "flatten") -> VerifyCNN:
    filters = list(filters or [32, 64])
    pooling = list(pooling or ["max"] * len(filters))
    return VerifyCNN(in_channels, height, width, filters, pooling, dense_units, dropout, head)


__all__ = ["ARCHITECTURE", "HEADS", "POOLINGS", "SearchSpace", "VerifyCNN", "build_verify_cnn", "check_hparams",
           "count_macs", "count_parameters"]
