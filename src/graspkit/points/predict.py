"""Prediction: image -> schematic (network) -> grasp points (locator), plus an overlay picture.

:class:`Predictor` is the points job's :class:`graspkit.nn.contract.Predictor`: a loaded bundle (or
an ONNX export of it) with the bundle's transform, so that eval, predict and the demo run exactly
the same preprocessing.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graspkit.io.errors import DataFormatError
from graspkit.nn.contract import BundleConfig, Engine, InputError, blas_single_thread, check_image
from graspkit.nn.contract import Predictor as BasePredictor
from graspkit.nn.views import check_views, config_views, view_average
from graspkit.points.dataset import MIN_IMAGE_SIDE, PointTransform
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
    network returns them. ``example``: a normalised batch ``(B, C, S, S)``. A bundle exports with
    :meth:`Predictor.export_onnx` (checked against torch); this is for a bare network."""
    import torch

    from graspkit.nn.export import export_onnx

    x = torch.from_numpy(np.ascontiguousarray(example, dtype=np.float32))
    with torch.no_grad():
        outputs = [k for k in model.eval()(x) if k != "logits"]
    return export_onnx(model, x, path, output_names=outputs)


@dataclass(frozen=True)
class GraspPoint:
    """One located grasp point of a known object type."""

    x: float       # image column, pixels of the caller's image
    y: float       # image row, pixels
    type: str      # the object type (one of the model's classes)
    score: float   # the schematic's peak value, in [0, 1]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class PointPrediction:
    """The points job's typed result: points of one image in its own pixels, plus the schematic(s)
    at output resolution."""

    points: list[GraspPoint]
    heatmap: np.ndarray                # (K, h, w)
    cog: np.ndarray | None = None      # (K2, h, w) for two-stage models

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the points (the maps stay out)."""
        return {"points": [p.to_dict() for p in self.points]}


class Predictor(BasePredictor):
    """Runs a points bundle: ``maps(x)`` on normalised batches, ``predict(image)`` on one image."""

    job = "points"
    default_model = DEFAULT_MODELS["conveyor"]
    output_names = ("heatmap",)

    def __init__(self, engine: Engine, views: int | None = None) -> None:
        config = engine.config
        self.engine = engine
        self.views = config_views({"inference": config.inference or {}}, config.where) if views is None \
            else check_views(views)
        self.transform = PointTransform.from_config(config.preprocessing)
        self.threshold = config.threshold("peak", 0.0, 1.0)
        self.locator_radius = config.threshold("locator_radius", 0.0)

    @classmethod
    def load(cls, name_or_path: str | Path | None = None, kind: str = "conveyor", **kw: Any) -> "Predictor":
        """A bundle (name or folder), or the shipped model of ``kind`` (``conveyor`` or ``supports``)."""
        if name_or_path is None:
            if kind not in DEFAULT_MODELS:
                raise ValueError(f"kind must be one of {list(DEFAULT_MODELS)}, got {kind!r}")
            name_or_path = DEFAULT_MODELS[kind]
        return super().load(name_or_path, **kw)

    @classmethod
    def from_bundle(cls, bundle, threads: int | None = None, onnx_path: str | Path | None = None,
                    views: int | None = None) -> "Predictor":
        """Around an already loaded :class:`graspkit.nn.bundle.Bundle` (torch, or ``onnx_path``)."""
        config = bundle.spec
        names = cls.outputs_of(config)
        if onnx_path is not None:
            from graspkit.nn.export import OnnxModel

            engine = Engine(bundle.path, config, names, onnx=OnnxModel(onnx_path, threads=threads), threads=threads)
        else:
            engine = Engine(bundle.path, config, names, model=bundle.model.eval(), device=bundle.model_device,
                            threads=threads)
        return cls(engine, views)

    @classmethod
    def outputs_of(cls, config: BundleConfig) -> tuple[str, ...]:
        return ("heatmap", "cog") if config.architecture.name == "points.two_stage" else ("heatmap",)

    @classmethod
    def check_config(cls, config: BundleConfig) -> None:
        t = PointTransform.from_config(config.preprocessing)
        hp = config.architecture.hparams
        net = hp.get("stage2", hp) if config.architecture.name == "points.two_stage" else hp
        outs = net.get("out_channels")
        cls.require(config, outs is None or outs == len(t.classes), "preprocessing.classes",
                    f"{len(t.classes)} classes but the network paints {outs} schematics "
                    f"(architecture.hparams{'.stage2' if net is not hp else ''}.out_channels)")
        ins = net.get("in_channels")
        cls.require(config, ins is None or ins == t.n_channels, "preprocessing.channels",
                    f"{t.channels!r} images ({t.n_channels} channels) but the network reads {ins} "
                    f"(architecture.hparams{'.stage2' if net is not hp else ''}.in_channels)")
        stride = net.get("output_stride")
        cls.require(config, stride is None or stride == t.stride, "preprocessing.stride",
                    f"stride {t.stride} but the network's output stride is {stride}")
        cls.require(config, not config.classes or config.classes == t.classes, "classes",
                    f"{config.classes} but preprocessing.classes (what the network paints) is {t.classes}")
        if "peak" in config.thresholds:  # the locator keeps values > peak of a sigmoid map
            peak = config.thresholds["peak"]
            cls.require(config, 0 < peak < 1, "thresholds.peak", f"expected a value in (0, 1), got {peak}")

    #: the peak threshold's range: a sigmoid map exceeds 0 everywhere and never exceeds 1
    @staticmethod
    def check_threshold(value: float, name: str = "threshold") -> float:
        import math

        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not 0 < value < 1:
            raise ValueError(f"{name}: expected a peak threshold in (0, 1), got {value!r}")
        return float(value)

    @classmethod
    def input_shape_of(cls, config: BundleConfig) -> tuple[int, ...]:
        t = PointTransform.from_config(config.preprocessing)
        return (t.n_channels, t.input_size, t.input_size)

    @classmethod
    def from_engine(cls, engine: Engine, views: int | None = None) -> "Predictor":
        return cls(engine, views)

    @property
    def classes(self) -> list[str]:
        return self.transform.classes

    @property
    def model(self):
        """The torch network (``None`` when onnxruntime runs it)."""
        return self.engine.model

    @property
    def path(self) -> Path | None:
        return self.engine.folder

    def maps(self, x: np.ndarray, batch: int = 16) -> dict[str, np.ndarray]:
        """Normalised input ``(N, C, S, S)`` -> ``{"heatmap": (N, K, s, s)[, "cog": ...]}``, averaged
        over the bundle's test-time views (:func:`view_average`)."""
        return view_average(lambda v: self.engine.run(v, batch), x, self.views)

    def detect(self, heatmap: np.ndarray) -> list[Detection]:
        return locate(heatmap, self.locator_radius, self.threshold, self.transform.stride)

    #: least image side (px) the locator's answer means anything on
    min_image_side = MIN_IMAGE_SIDE

    def check_input(self, image: np.ndarray) -> None:
        """Refuse (:class:`InputError` naming ``image``) an image below 32 px or of one value."""
        check_image(image, "image", self.min_image_side)

    def predict(self, image: np.ndarray) -> PointPrediction:
        """Points of one image (RGB ``(H, W, 3)`` or grey ``(H, W)`` uint8) in that image's pixels."""
        self.check_input(image)
        with blas_single_thread():
            prepared, sx, sy = self.transform.prepare(image)
            x = self.transform.normalise(prepared[None])
        maps = self.maps(x)
        heat = maps["heatmap"][0]
        points = [GraspPoint((d.x + 0.5) / sx - 0.5, (d.y + 0.5) / sy - 0.5, self.classes[d.type], float(d.score))
                  for d in self.detect(heat)]
        cog = maps["cog"][0] if "cog" in maps else None
        return PointPrediction(points, heat, cog)


def overlay(image: np.ndarray, points: list[GraspPoint], classes: list[str],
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
        k = classes.index(p.type)
        c = (int(round(p.x)), int(round(p.y)))
        col = colours[k] if colours[k] != (255, 255, 255) else (255, 255, 0)
        cv2.drawMarker(img, c, (0, 0, 0), cv2.MARKER_CROSS, 14 * scale, 4 * scale)
        cv2.drawMarker(img, c, col, cv2.MARKER_CROSS, 14 * scale, 2 * scale)
        cv2.putText(img, p.type, (c[0] + 6, c[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, col, 1, cv2.LINE_AA)
    return img


def predict_files(predictor: Predictor, images: list[str | Path], out: str | Path | None = None) -> dict[str, Any]:
    """``graspkit points predict``: the points of each image file; with ``out``, an overlay PNG per
    image and the returned document as ``out/points.json``."""
    from graspkit.io.atomic import write_json
    from graspkit.report import save_figure

    read = []
    for path in map(Path, images):  # every image read and checked before any is predicted or written
        img = predictor.transform.read_image(path)
        try:
            predictor.check_input(img)
        except InputError as exc:
            raise DataFormatError(exc.reason, path=path) from None
        read.append((path, img))
    results = []
    for path, img in read:
        res = predictor.predict(img)
        entry: dict[str, Any] = {"image": str(path), "points": [p.to_dict() for p in res.points]}
        if out is not None:
            png = Path(out) / f"{path.stem}-overlay.png"
            save_figure(overlay(img, res.points, predictor.classes), png)
            entry["overlay"] = str(png)
        results.append(entry)
    doc = {"model": str(predictor.path), "classes": predictor.classes, "images": results}
    if out is not None:
        write_json(Path(out) / "points.json", doc)
    return doc
