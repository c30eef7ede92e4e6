"""The training loss: Smooth L1 (beta 1, paper 004 eq. 5) on each of the four maps, summed."""

from __future__ import annotations

import torch
from torch.nn import functional as F

from graspkit.grasp.model import OUTPUTS


def grasp_loss(pred: dict[str, torch.Tensor], target: torch.Tensor, beta: float = 1.0) -> dict[str, torch.Tensor]:
    """Per-map and total loss; ``target`` ``(B, 4, H, W)`` in the order quality, cos, sin, width."""
    parts = {name: F.smooth_l1_loss(pred[name], target[:, i:i + 1], beta=beta) for i, name in enumerate(OUTPUTS)}
    parts["loss"] = sum(parts.values())
    return parts
