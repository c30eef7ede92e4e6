"""Prediction: image -> schematic (network) -> grasp points (locator), plus an overlay picture.

:class:`Predictor` wraps a loaded bundle (or an ONNX export of it) with the bundle's transform,
so that eval, predict and the demo run exactly the same preprocessing.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graspkit.nn.views import check_views, config_views, view_average
from graspkit.points.dataset import PointTransform
from graspkit.points.locator import Detection, locate

log = logging.getLogger(__name__)

DEFAULT_MODELS = {"conveyor": "points-conveyor", "supports": "points-supports"}


def batched_maps(run, x: np.ndarray, batch: int = 16) -> dict[str, np.ndarray]:
    """Output maps (all but ``logits``) of ``run`` (a batch ``(B, C, S, S)`` -> dict of arrays) on
    ``x``, ``batch`` images at a time: the one batching loop of the torch and onnxruntime paths."""
    outs: dict[str, list[np.ndarray]] = {}
    for i in range(0, len(x), batch):
        for k, v in run(np.ascontiguousarray(x[i:i + batch])).items():
            if k != "logits":
                outs.setdefault(k, []).append(np.asarray(v))
    return {k: np.concatenate(v) for k, v in outs.items()}


def network_maps(model, x: np.ndarray, batch: int = 16) -> dict[str, np.ndarray]:
    """Output maps of a points network (all but ``logits``) on a normalised batch ``(N, C, S, S)``,
    run ``batch`` images at a time without gradients on the model's device: the one torch forward
    of prediction, evaluation and training's validation."""
    import torch

    device = next(model.parameters()).device

    def run(xb: np.ndarray) -> dict[str, np.ndarray]:
        with torch.no_grad():
            out = model(torch.from_numpy(xb).to(device))
            return {k: v.cpu().numpy() for k, v in out.items() if k != "logits"}  # no logits copy off the device

    return batched_maps(run, x, batch)


def export_points_onnx(model, example: np.ndarray, path: str | Path) -> Path:
    """Export a points network to ONNX with its output maps (all but ``logits``), in the order the
    network returns them, for :class:`Predictor`'s onnxruntime path. ``example``: a normalised
    batch ``(B, C, S, S)``."""
    import torch

    from graspkit.nn.export import export_onnx

    x = torch.from_numpy(np.ascontiguousarray(example, dtype=np.float32))
    with torch.no_grad():
        outputs = [k for k in model.eval()(x) if k != "logits"]
    return export_onnx(model, x, path, output_names=outputs)


@dataclass
class PointPrediction:
    """Points of one image in its own pixels, plus the schematic(s) at output resolution."""

    points: list[dict[str, Any]]
    heatmap: np.ndarray                # (K, h, w)
    cog: np.ndarray | None = None      # (K2, h, w) for two-stage models


class Predictor:
    """Runs a points bundle: ``maps(x)`` on normalised batches, ``predict(image)`` on one image."""

    def __init__(self, bundle, threads: int | None = None, onnx_path: str | Path | None = None,
                 views: int | None = None) -> None:
        self.bundle = bundle
        if views is None:
            views = config_views(bundle.config, Path(bundle.path or ".") / "config.json")
        self.views = check_views(views)
        self.model = bundle.model.eval()
        self.transform = PointTransform.from_config(bundle.preprocessing)
        self.threshold = float(bundle.thresholds.get("peak", 0.5))
        self.locator_radius = float(bundle.thresholds.get("locator_radius", self.transform.radius / self.transform.stride))
        self.threads = threads
        self.onnx = None
        if onnx_path is not None:
            from graspkit.nn.export import OnnxModel

            self.onnx = OnnxModel(onnx_path, threads=threads)

    @classmethod
    def load(cls, model: str | Path | None, kind: str = "conveyor", device: str = "cpu", **kw) -> "Predictor":
        from graspkit.nn.bundle import load_bundle, packaged_model

        if model is None:
            if kind not in DEFAULT_MODELS:
                raise ValueError(f"kind must be one of {list(DEFAULT_MODELS)}, got {kind!r}")
            model = packaged_model(DEFAULT_MODELS[kind])
        return cls(load_bundle(model, device), **kw)

    @property
    def classes(self) -> list[str]:
        return self.transform.classes

    def maps(self, x: np.ndarray, batch: int = 16) -> dict[str, np.ndarray]:
        """Normalised input ``(N, C, S, S)`` -> ``{"heatmap": (N, K, s, s)[, "cog": ...]}``, averaged
        over the bundle's test-time views (:func:`view_average`)."""
        return view_average(lambda v: self._maps_once(v, batch), x, self.views)

    def _maps_once(self, x: np.ndarray, batch: int) -> dict[str, np.ndarray]:
        if self.onnx is None:
            return network_maps(self.model, x, batch)
        return batched_maps(self.onnx, x, batch)

    def detect(self, heatmap: np.ndarray) -> list[Detection]:
        return locate(heatmap, self.locator_radius, self.threshold, self.transform.stride)

    def predict(self, image: np.ndarray) -> PointPrediction:
        """Points of one image (RGB ``(H, W, 3)`` or grey ``(H, W)`` uint8) in that image's pixels."""
        prepared, sx, sy = self.transform.prepare(image)
        maps = self.maps(self.transform.normalise(prepared[None]))
        heat = maps["heatmap"][0]
        points = []
        for d in self.detect(heat):
            points.append({"x": (d.x + 0.5) / sx - 0.5, "y": (d.y + 0.5) / sy - 0.5, "type": self.classes[d.type],
                           "score": d.score})
        cog = maps["cog"][0] if "cog" in maps else None
        return PointPrediction(points, heat, cog)


def overlay(image: np.ndarray, points: list[dict[str, Any]], classes: list[str],
            truth: list | None = None) -> np.ndarray:
    """RGB uint8 picture: the image with one coloured cross and label per predicted point
    (colours as paper 002's schematic) and, if given, the labelled points as white circles."""
    from graspkit.points.targets import schematic_rgb

    img = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB) if image.ndim == 2 else image.copy()
    scale = max(1, int(round(max(img.shape[:2]) / 288)))
    eye = np.eye(len(classes), dtype=np.float32)[:, :, None, None]
    colours = [tuple(int(255 * c) for c in schematic_rgb(eye[k])[0, 0]) for k in range(len(classes))]
    for t in truth or []:
        cv2.circle(img, (int(round(t.x)), int(round(t.y))), 7 * scale, (255, 255, 255), 1, cv2.LINE_AA)
    for p in points:
        k = classes.index(p["type"])
        c = (int(round(p["x"])), int(round(p["y"])))
        col = colours[k] if colours[k] != (255, 255, 255) else (255, 255, 0)
        cv2.drawMarker(img, c, (0, 0, 0), cv2.MARKER_CROSS, 14 * scale, 4 * scale)
        cv2.drawMarker(img, c, col, cv2.MARKER_CROSS, 14 * scale, 2 * scale)
        cv2.putText(img, p["type"], (c[0] + 6, c[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, col, 1, cv2.LINE_AA)
    return img
