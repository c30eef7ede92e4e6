"""Evaluation of paper 002 (confusion matrix per type plus free space) and paper 003 (IoU).

A labelled grasp point counts as found with type ``t`` when the locator puts a peak of channel
``t`` within ``tolerance`` pixels of paper 002's 72 x 72 map of it (``MAP_STRIDE`` = 4 input pixels
each; default 1.5: the labelled map pixel or one of its 8 neighbours, i.e. "falls on the labelled
grasp point on the 72 x 72 map"). The tolerance is measured on that map whatever the model's own
output stride, so a finer-output model is held to the same criterion, not a stricter one. Peaks and
labels are paired one to one, right-type pairs first, then by distance. Unpaired labels land in
the "free space predicted" column; unpaired peaks in the "free space actual" row.

IoU (paper 003): both the predicted and the target schematic are binarised at ``iou_level``
(0.5: the inner half of each gradient circle); IoU = intersection / union summed over all pixels,
channels and images of the set.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from graspkit.io.point_labels import LabelledPoint
from graspkit.points.locator import Detection, locate

log = logging.getLogger(__name__)

DEFAULT_TOLERANCE = 1.5   # pixels of the 72 x 72 map of paper 002
MAP_STRIDE = 4            # input pixels per pixel of that map (288 / 72)
DEFAULT_IOU_LEVEL = 0.5


@dataclass
class Evaluation:
    """Counts and scores over a set; ``confusion[actual, predicted]`` with free space last."""

    classes: list[str]
    confusion: np.ndarray
    n_images: int
    inter: float = 0.0
    union: float = 0.0
    image_ious: list[float] = field(default_factory=list)
    errors_px: list[float] = field(default_factory=list)
    tolerance: float = DEFAULT_TOLERANCE
    threshold: float = 0.5
    centre_inter: float = 0.0
    centre_union: float = 0.0

    @property
    def n_points(self) -> int:
        return int(self.confusion[:-1].sum())

    @property
    def accuracy(self) -> float:
        k = len(self.classes)
        return float(np.trace(self.confusion[:k, :k]) / max(self.n_points, 1))

    @property
    def iou(self) -> float:
        return self.inter / self.union if self.union else 1.0

    @property
    def centre_iou(self) -> float | None:
        return self.centre_inter / self.centre_union if self.centre_union else None

    def to_json(self) -> dict[str, Any]:
        k = len(self.classes)
        c = self.confusion
        recall = {name: float(c[i, i] / max(c[i].sum(), 1)) for i, name in enumerate(self.classes)}
        precision = {name: float(c[i, i] / max(c[:, i].sum(), 1)) for i, name in enumerate(self.classes)}
        out = {
            "accuracy": self.accuracy,
            "n_images": self.n_images,
            "n_points": self.n_points,
            "false_positives": int(c[k, :k].sum()),
            "missed": int(c[:k, k].sum()),
            "confusion": {"rows_actual": self.classes + ["free space"],
                          "cols_predicted": self.classes + ["free space"], "counts": c.tolist()},
            "recall": recall,
            "precision": precision,
            "iou": self.iou,
            "iou_mean_per_image": float(np.mean(self.image_ious)) if self.image_ious else None,
            "mean_error_px": float(np.mean(self.errors_px)) if self.errors_px else None,
            "tolerance_map_px": self.tolerance,
            "threshold": self.threshold,
        }
        if self.centre_iou is not None:
            out["centre_iou"] = self.centre_iou
        return out


def match(detections: list[Detection], labels: list[LabelledPoint], classes: list[str],
          tolerance: float = DEFAULT_TOLERANCE) -> tuple[list[tuple[int, int]], list[int], list[int]]:
    """Pair detections with labels (within ``tolerance`` pixels of the 72 x 72 map, i.e.
    ``tolerance * MAP_STRIDE`` input px): (pairs, unmatched labels, unmatched detections)."""
    index = {c: k for k, c in enumerate(classes)}
    cands = []
    for li, lab in enumerate(labels):
        for di, det in enumerate(detections):
            d = float(np.hypot(det.x - lab.x, det.y - lab.y)) / MAP_STRIDE
            if d <= tolerance:
                cands.append((det.type != index[lab.type], d, li, di))
    cands.sort()
    used_l, used_d, pairs = set(), set(), []
    for _, _, li, di in cands:
        if li in used_l or di in used_d:
            continue
        used_l.add(li)
        used_d.add(di)
        pairs.append((li, di))
    return pairs, [i for i in range(len(labels)) if i not in used_l], [i for i in range(len(detections)) if i not in used_d]


def evaluate_maps(pred: np.ndarray, targets: np.ndarray, labels: list[list[LabelledPoint]], classes: list[str],
                  stride: int, radius: float, threshold: float = 0.5, tolerance: float = DEFAULT_TOLERANCE,
                  iou_level: float = DEFAULT_IOU_LEVEL, centre_pred: np.ndarray | None = None,
                  centre_targets: np.ndarray | None = None) -> Evaluation:
    """Score predicted schematics ``(N, K, h, w)`` against targets of the same shape and the labels
    (input px); ``radius`` = the locator's filter size in output px."""
    k = len(classes)
    ev = Evaluation(classes=list(classes), confusion=np.zeros((k + 1, k + 1), np.int64), n_images=len(pred),
                    tolerance=tolerance, threshold=threshold)
    index = {c: i for i, c in enumerate(classes)}
    for i in range(len(pred)):
        dets = locate(pred[i], radius, threshold, stride)
        pairs, miss, extra = match(dets, labels[i], classes, tolerance)
        for li, di in pairs:
            t = index[labels[i][li].type]
            ev.confusion[t, dets[di].type] += 1
            if dets[di].type == t:
                ev.errors_px.append(float(np.hypot(dets[di].x - labels[i][li].x, dets[di].y - labels[i][li].y)))
        for li in miss:
            ev.confusion[index[labels[i][li].type], k] += 1
        for di in extra:
            ev.confusion[k, dets[di].type] += 1
        p, t = pred[i] > iou_level, targets[i] > iou_level
        inter, union = float((p & t).sum()), float((p | t).sum())
        ev.inter += inter
        ev.union += union
        ev.image_ious.append(inter / union if union else 1.0)
    if centre_pred is not None and centre_targets is not None:
        p, t = centre_pred > iou_level, centre_targets > iou_level
        ev.centre_inter, ev.centre_union = float((p & t).sum()), float((p | t).sum())
    return ev


def confusion_table(ev: Evaluation) -> tuple[list[str], list[list[Any]]]:
    names = ev.classes + ["free space"]
    headers = ["actual \\ predicted"] + names
    rows = [[names[i]] + [("-" if i == j == len(ev.classes) else int(v)) for j, v in enumerate(row)]
            for i, row in enumerate(ev.confusion)]
    return headers, rows


def confusion_figure(ev: Evaluation, title: str = "confusion matrix"):
    """A matplotlib figure of the confusion matrix (free space last, its diagonal cell irrelevant)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ev.classes + ["free space"]
    c = ev.confusion.astype(float)
    shown = c.copy()
    shown[-1, -1] = np.nan
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 1.0 * len(names) + 1.5))
    shade = np.log1p(np.nan_to_num(shown))
    ax.imshow(shade, cmap="Blues")
    for i in range(len(names)):
        for j in range(len(names)):
            dark = shade[i, j] > 0.6 * max(shade.max(), 1e-9)
            ax.text(j, i, "irrelevant" if i == j == len(names) - 1 else int(c[i, j]), ha="center", va="center",
                    fontsize=8, color="white" if dark else "black")
    ax.set_xticks(range(len(names)), [f"{n}\npred." for n in names], fontsize=8)
    ax.set_yticks(range(len(names)), [f"{n} actual" for n in names], fontsize=8)
    ax.set_title(f"{title}\naccuracy {ev.accuracy:.4f}, IoU {ev.iou:.3f}")
    fig.tight_layout()
    return fig


def evaluate_predictor(predictor, data_dir, tolerance: float = 1.5, limit: int | None = None):
    """``graspkit points eval``: ``predictor`` on the labelled set ``data_dir`` (read un-augmented)
    -> ``(Evaluation, JSON-able result)``."""
    from pathlib import Path

    from graspkit.points.dataset import load_set

    t = predictor.transform
    data_set = load_set(data_dir, t, limit=limit)
    maps = predictor.maps(t.normalise(data_set.images))
    ev = evaluate_maps(maps["heatmap"], data_set.grasp, data_set.points, t.classes, t.stride,
                       predictor.locator_radius, predictor.threshold, tolerance,
                       centre_pred=maps.get("cog"), centre_targets=data_set.centres)
    return ev, {**ev.to_json(), "model": str(predictor.path), "data": str(Path(data_dir)), "views": predictor.views}
