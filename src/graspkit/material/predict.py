"""Material of picked objects from their images: the material job's :class:`graspkit.nn.contract.Predictor`,
with the shipped default model or any bundle."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.material.data import MIN_IMAGE_SIDE
from graspkit.material.transform import MaterialTransform
from graspkit.nn.contract import BundleConfig, Engine, InputError, Predictor, check_image

DEFAULT_MODEL = "material-default"


@dataclass(frozen=True)
class MaterialResult:
    """The material of one image."""

    material: str                      # the most probable class
    confidence: float                  # its probability, in [0, 1] (calibrated by the bundle's temperature)
    probabilities: dict[str, float]    # every class's probability (softmax), summing to 1
    #: True when ``confidence`` is below the bundle's ``thresholds.unsure_below`` (send the object to
    #: manual sorting rather than to ``material``'s bin); None when the bundle stores no such threshold
    unsure: bool | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"material": self.material, "confidence": self.confidence, "probabilities": dict(self.probabilities),
                "unsure": self.unsure}


class MaterialClassifier(Predictor):
    """A loaded bundle plus its stored transform; ``predict`` answers one :class:`MaterialResult` per image.

    ``backend="onnx"`` runs onnxruntime on ``threads`` threads (a checked export made at load, a
    second or two): about 5x faster per image on a CPU than eager torch (benchmarks/material_accuracy.py).
    """

    job = "material"
    default_model = DEFAULT_MODEL
    output_names = ("logits",)
    batch_size = 64

    def __init__(self, engine: Engine, transform: MaterialTransform, classes: list[str], temperature: float = 1.0,
                 unsure_below: float | None = None) -> None:
        self.engine, self.transform, self.classes = engine, transform, classes
        self.temperature = temperature
        self.unsure_below = unsure_below

    @classmethod
    def input_shape_of(cls, config: BundleConfig) -> tuple[int, ...]:
        size = MaterialTransform.from_config(config.preprocessing).size
        return (3, size, size)

    @classmethod
    def check_config(cls, config: BundleConfig) -> None:
        hp = config.architecture.hparams
        cls.require(config, len(config.classes) == hp.get("num_classes", 2), "classes",
                    f"{len(config.classes)} class names but the network has {hp.get('num_classes', 2)} outputs "
                    f"(architecture.hparams.num_classes)")
        size = MaterialTransform.from_config(config.preprocessing).size
        cls.require(config, size == hp.get("input_size", 150), "preprocessing.size",
                    f"images of {size} px but the network takes {hp.get('input_size', 150)} px "
                    f"(architecture.hparams.input_size)")

    @classmethod
    def from_engine(cls, engine: Engine) -> "MaterialClassifier":
        from graspkit.io.errors import DataFormatError

        from graspkit.nn.contract import check_number

        config = engine.config
        if len(config.classes) < 2:
            raise DataFormatError("the bundle names fewer than two classes", path=config.where, field="classes")
        temperature = (config.inference or {}).get("temperature", 1.0)  # bundles before calibration: plain softmax
        try:
            check_number("inference.temperature", temperature, 0.0, open_low=True)
        except ValueError as exc:
            raise DataFormatError(str(exc).split(": ", 1)[-1], path=config.where, field="inference.temperature") from None
        unsure = config.threshold("unsure_below", 0.0, 1.0) if "unsure_below" in config.thresholds else None
        return cls(engine, MaterialTransform.from_config(config.preprocessing), list(config.classes),
                   float(temperature), unsure)

    @property
    def model(self):
        """The torch network (``None`` when onnxruntime runs it)."""
        return self.engine.model

    @property
    def device(self):
        return self.engine.device

    #: least image side (px): a smaller picture, resized to the network's 150 px, shows no material
    min_image_side = MIN_IMAGE_SIDE

    def check_input(self, image: np.ndarray, field: str = "image") -> None:
        """Refuse (:class:`InputError`) an image that is not RGB, below 16 px, or of one colour."""
        a = check_image(image, field, self.min_image_side)
        if a.ndim != 3 or a.shape[2] != 3:
            raise InputError(field, f"expected an (H, W, 3) RGB image, got shape {tuple(a.shape)}")

    def probabilities(self, images: np.ndarray | list[np.ndarray]) -> np.ndarray:
        """``(N, C)`` class probabilities for uint8 RGB images of any size (each checked first)."""
        for i, im in enumerate(images):
            self.check_input(im, f"images[{i}]" if len(images) > 1 else "image")
        logits = self.engine.run(self.transform.to_array(images), self.batch_size)["logits"] / self.temperature
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, inputs: np.ndarray) -> MaterialResult:
        """The material of one uint8 RGB image ``(H, W, 3)``."""
        return self.predict_many([inputs])[0]

    def predict_many(self, images: np.ndarray | list[np.ndarray]) -> list[MaterialResult]:
        p = self.probabilities(images)
        return [MaterialResult(self.classes[int(k)], float(row[k]), {c: float(v) for c, v in zip(self.classes, row)},
                               None if self.unsure_below is None else bool(row[k] < self.unsure_below))
                for row, k in zip(p, p.argmax(axis=1))]

    def classify(self, images: np.ndarray | list[np.ndarray]) -> list[dict[str, Any]]:
        """:meth:`predict_many` as JSON-able dicts."""
        return [r.to_dict() for r in self.predict_many(images)]


__all__ = ["DEFAULT_MODEL", "MaterialClassifier", "MaterialResult"]
