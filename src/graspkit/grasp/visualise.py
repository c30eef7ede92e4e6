"""Pictures of predictions: the input, quality / angle / width maps, predicted and true rectangles."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def draw_grasps(ax, grasps, colour: str, limit: int | None = None, lw: float = 1.5) -> None:
    from matplotlib.patches import Polygon

    corners = grasps.corners()
    for i, c in enumerate(corners[:limit] if limit else corners):
        ax.add_patch(Polygon(c, closed=True, fill=False, edgecolor=colour, linewidth=lw))
        ax.plot(c[:2, 0], c[:2, 1], color=colour, linewidth=lw + 1)  # opening edge emphasised


def prediction_figure(sample, pred, correct: bool | None = None):
    """A matplotlib figure: RGB with true (green) and predicted (red) grasps, and the three maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2))
    axes[0].imshow(sample.rgb)
    draw_grasps(axes[0], sample.grasps, "lime", limit=40, lw=0.8)
    draw_grasps(axes[0], pred.grasps[:1] if len(pred.grasps) else pred.grasps, "red", lw=2.0)
    title = sample.name if correct is None else f"{sample.name}: {'correct' if correct else 'wrong'}"
    axes[0].set_title(title)
    angle = 0.5 * np.arctan2(pred.maps["sin"], pred.maps["cos"])
    for ax, (name, img, cmap) in zip(axes[1:], [("quality", pred.maps["quality"], "jet"),
                                                 ("angle (rad)", angle, "hsv"), ("width", pred.maps["width"], "viridis")]):
        im = ax.imshow(img, cmap=cmap)
        ax.set_title(name)
        fig.colorbar(im, ax=ax, fraction=0.046)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return fig


def save_prediction_figure(path: str | Path, sample, pred, correct: bool | None = None) -> Path:
    from graspkit.report import save_figure

    return save_figure(prediction_figure(sample, pred, correct), path)
