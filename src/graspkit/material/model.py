"""The modified LeNet of paper 001 section 4.3 (carton / plastic, or any list of classes).

Input ``(N, 3, 150, 150)`` RGB in [0, 1]; three 3x3 convolutions (32, 32, 64 filters), each followed
by ReLU and 2x2 max pooling; a dense layer of 64 units with ReLU and dropout 0.5; a dense layer with
one unit per class. ``forward`` returns logits (the softmax is applied by :meth:`predict` and inside
the cross-entropy loss, which is numerically safer than a softmax layer followed by a log).

The paper writes "2x2 max pooling ... with a stride of 1"; we pool with stride 2 (the Keras default
for ``MaxPooling2D((2, 2))``): with stride 1 the 64x146x146 feature map would feed 87 M weights into
the 64-unit dense layer, which is no LeNet. With stride 2 the model has 1.2 M parameters.
"""

from __future__ import annotations

import torch
from torch import nn

from graspkit.nn.bundle import register_architecture


class MaterialLeNet(nn.Module):
    def __init__(self, num_classes: int = 2, channels: tuple[int, ...] = (32, 32, 64), dense: int = 64,
                 dropout: float = 0.5, input_size: int = 150) -> None:
        super().__init__()
        if num_classes < 2:
            raise ValueError(f"num_classes must be >= 2, got {num_classes}")
        layers: list[nn.Module] = []
        c_in, side = 3, input_size
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3), nn.ReLU(inplace=True), nn.MaxPool2d(2)]
            c_in, side = c, (side - 2) // 2
        if side < 1:
            raise ValueError(f"input_size {input_size} is too small for {len(channels)} conv/pool stages")
        self.features = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(c_in * side * side, dense), nn.ReLU(inplace=True),
                                  nn.Dropout(dropout), nn.Linear(dense, num_classes))
        self.input_size = input_size
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """He (Kaiming) initialisation for the ReLU layers, zero biases: with PyTorch's default
        (a uniform of a third of that scale) plain SGD at lr 0.01 barely moves in ten epochs."""
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, 3, S, S)`` -> logits ``(N, num_classes)``."""
        if not torch.jit.is_tracing() and (x.ndim != 4 or tuple(x.shape[1:]) != (3, self.input_size, self.input_size)):
            raise ValueError(f"expected input (N, 3, {self.input_size}, {self.input_size}), got {tuple(x.shape)}")
        return self.head(self.features(x))

    @torch.no_grad()
    def predict(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """Named outputs: ``probabilities`` ``(N, C)`` and ``label`` ``(N,)``."""
        p = torch.softmax(self.forward(x), dim=1)
        return {"probabilities": p, "label": p.argmax(dim=1)}


@register_architecture("material.lenet", example=({"num_classes": 3, "channels": [4, 4, 8], "dense": 8, "input_size": 32}, (3, 32, 32)))
def build_lenet(num_classes: int = 2, channels: list[int] | tuple[int, ...] = (32, 32, 64), dense: int = 64,
                dropout: float = 0.5, input_size: int = 150) -> MaterialLeNet:
    return MaterialLeNet(num_classes, tuple(channels), dense, dropout, input_size)


class _Block(nn.Module):
    """A basic residual block (two 3x3 convolutions with BatchNorm; a 1x1 projection when the shape changes)."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.skip = (nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), nn.BatchNorm2d(c_out))
                     if stride != 1 or c_in != c_out else nn.Identity())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        return torch.relu(self.bn2(self.conv2(y)) + self.skip(x))


class MaterialResNet(nn.Module):
    """A small residual network beside the paper's LeNet (issue 20): a stride-2 stem, one residual
    block per stage (each halving the resolution), global average pooling, dropout, one output per
    class. Global pooling makes it judge texture and material over the whole picture rather than
    where things lie, and it has a quarter of the LeNet's parameters (docs/material.md)."""

    def __init__(self, num_classes: int = 2, widths: tuple[int, ...] = (24, 32, 64, 128), dropout: float = 0.2,
                 input_size: int = 128) -> None:
        super().__init__()
        if num_classes < 2:
            raise ValueError(f"num_classes must be >= 2, got {num_classes}")
        if len(widths) < 2:
            raise ValueError(f"widths: expected a stem width and at least one stage, got {list(widths)}")
        if input_size < 2 ** len(widths):
            raise ValueError(f"input_size {input_size} is too small for {len(widths)} stride-2 stages")
        self.stem = nn.Sequential(nn.Conv2d(3, widths[0], 3, 2, 1, bias=False), nn.BatchNorm2d(widths[0]),
                                  nn.ReLU(inplace=True))
        self.stages = nn.Sequential(*[_Block(a, b, 2) for a, b in zip(widths[:-1], widths[1:])])
        self.head = nn.Sequential(nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Dropout(dropout),
                                  nn.Linear(widths[-1], num_classes))
        self.input_size = input_size
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, 3, S, S)`` -> logits ``(N, num_classes)``."""
        if not torch.jit.is_tracing() and (x.ndim != 4 or tuple(x.shape[1:]) != (3, self.input_size, self.input_size)):
            raise ValueError(f"expected input (N, 3, {self.input_size}, {self.input_size}), got {tuple(x.shape)}")
        return self.head(self.stages(self.stem(x)))


@register_architecture("material.resnet", example=({"num_classes": 2, "widths": [4, 8, 8], "input_size": 32}, (3, 32, 32)))
def build_resnet(num_classes: int = 2, widths: list[int] | tuple[int, ...] = (24, 32, 64, 128), dropout: float = 0.2,
                 input_size: int = 128) -> MaterialResNet:
    return MaterialResNet(num_classes, tuple(widths), dropout, input_size)


#: the architectures ``graspkit material train --arch`` offers, with their default hyper-parameters
ARCHITECTURES = {
    "lenet": ("material.lenet", {"channels": [32, 32, 64], "dense": 64, "dropout": 0.5}),
    "resnet": ("material.resnet", {"widths": [24, 32, 64, 128], "dropout": 0.2}),
}
