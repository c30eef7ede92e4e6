"""Material of picked objects from their images, with the shipped default model or any bundle."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.material.evaluate import predict_probabilities
from graspkit.material.transform import MaterialTransform

DEFAULT_MODEL = "material-default"


@dataclass
class MaterialClassifier:
    """A loaded bundle plus its stored transform; ``classify`` answers one record per image."""

    model: Any
    transform: MaterialTransform
    classes: list[str]
    device: Any = "cpu"
    config: dict[str, Any] = field(default_factory=dict)  # the bundle's config (training, metrics, ...)
    onnx: Any = None  # an OnnxModel when loaded with backend="onnx"

    @classmethod
    def load(cls, path: str | Path | None = None, device: str = "cpu", backend: str = "torch",
             threads: int | None = None) -> "MaterialClassifier":
        """Load a bundle folder (default: the model shipped in the package).

        ``backend="onnx"`` exports the model once (a second or two) into a temporary folder and runs
        it with onnxruntime on ``threads`` threads: about 5x faster per image on a CPU than eager torch
        (benchmarks/material_accuracy.py).
        """
        import graspkit.material.model  # noqa: F401  (registers the architecture)
        from graspkit.nn.bundle import load_bundle, packaged_model
        from graspkit.runtime import resolve_device

        dev = resolve_device(device)
        bundle = load_bundle(path or packaged_model(DEFAULT_MODEL), dev)
        if not bundle.classes:
            raise ValueError(f"{bundle.path}: the bundle names no classes")
        clf = cls(bundle.model, MaterialTransform.from_config(bundle.preprocessing), bundle.classes, dev,
                  bundle.config)
        if backend == "onnx":
            clf.onnx = _export(clf, threads)
        elif backend != "torch":
            raise ValueError(f"backend must be 'torch' or 'onnx', got {backend!r}")
        return clf

    def probabilities(self, images: np.ndarray | list[np.ndarray]) -> np.ndarray:
        """``(N, C)`` class probabilities for uint8 RGB images of any size."""
        batch = np.stack([self.transform.resize(np.asarray(im)) for im in images])
        if self.onnx is not None:
            logits = self.onnx(self.transform.to_array(batch))["logits"]
            e = np.exp(logits - logits.max(axis=1, keepdims=True))
            return e / e.sum(axis=1, keepdims=True)
        return predict_probabilities(self.model, self.transform, batch, self.device)

    def classify(self, images: np.ndarray | list[np.ndarray]) -> list[dict[str, Any]]:
        p = self.probabilities(images)
        return [{"material": self.classes[int(k)], "confidence": float(row[k]),
                 "probabilities": {c: float(v) for c, v in zip(self.classes, row)}}
                for row, k in zip(p, p.argmax(axis=1))]


def _export(clf: MaterialClassifier, threads: int | None):
    """The classifier as an onnxruntime session (the exported file is removed once loaded)."""
    import tempfile

    from graspkit.nn.export import OnnxModel, export_onnx

    example = clf.transform.to_tensor(np.zeros((1, clf.transform.size, clf.transform.size, 3), np.uint8))
    with tempfile.TemporaryDirectory(prefix="graspkit-material-") as folder:
        path = export_onnx(clf.model.cpu(), example, Path(folder) / "material.onnx", ["logits"])
        return OnnxModel(path, threads=threads)
