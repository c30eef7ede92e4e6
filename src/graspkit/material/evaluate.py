"""Evaluation of the material classifier: accuracy, per-class figures, confusion matrix (paper 001, 6.3)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from graspkit.material.data import MaterialDataset
from graspkit.material.transform import MaterialTransform

if TYPE_CHECKING:
    import torch


def confusion_matrix(truth: np.ndarray, pred: np.ndarray, n_classes: int) -> np.ndarray:
    """``(C, C)`` counts: row = true class, column = predicted class."""
    cm = np.zeros((n_classes, n_classes), np.int64)
    np.add.at(cm, (truth, pred), 1)
    return cm


def scores_from_confusion(cm: np.ndarray, classes: list[str]) -> dict[str, Any]:
    """Accuracy and per-class recall (= accuracy on that class), precision and support.

    Undefined figures (a class with no images, or never predicted) are ``None``, not NaN, so that
    the report stays valid JSON.
    """
    total = int(cm.sum())
    per_class = {}
    for k, name in enumerate(classes):
        support = int(cm[k].sum())
        predicted = int(cm[:, k].sum())
        per_class[name] = {"recall": float(cm[k, k] / support) if support else None,
                           "precision": float(cm[k, k] / predicted) if predicted else None,
                           "support": support}
    return {"accuracy": float(np.trace(cm) / total) if total else None, "n": total,
            "per_class": per_class, "confusion": cm.tolist(), "classes": list(classes)}


def predict_logits(model: "torch.nn.Module", transform: MaterialTransform, images: np.ndarray,
                   device: "str | torch.device" = "cpu", batch_size: int = 64) -> np.ndarray:
    """Logits ``(N, C)`` for uint8 RGB images ``(N, H, W, 3)``, model in eval mode (``(0, 0)`` for none)."""
    import torch

    out = []
    model.eval()
    with torch.no_grad():
        for i in range(0, len(images), batch_size):
            out.append(model(transform.to_tensor(images[i:i + batch_size]).to(device)).cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, 0), np.float32)


def predict_probabilities(model: "torch.nn.Module", transform: MaterialTransform, images: np.ndarray,
                          device: "str | torch.device" = "cpu", batch_size: int = 64) -> np.ndarray:
    """Class probabilities ``(N, C)`` for uint8 RGB images ``(N, H, W, 3)``, model in eval mode."""
    import torch

    z = predict_logits(model, transform, images, device, batch_size)
    return torch.softmax(torch.from_numpy(z), dim=1).numpy() if len(z) else z


def evaluate_classifier(model: "torch.nn.Module", transform: MaterialTransform, data: MaterialDataset,
                        device: "str | torch.device" = "cpu") -> dict[str, Any]:
    """Score ``model`` on ``data`` as it is (no augmentation); adds ``loss`` and ``ms_per_image``."""
    t0 = time.perf_counter()
    p = predict_probabilities(model, transform, data.images, device)
    return score_probabilities(p, data, time.perf_counter() - t0)


def evaluate_predictor(classifier: Any, data: MaterialDataset) -> dict[str, Any]:
    """:func:`evaluate_classifier` through a loaded :class:`~graspkit.material.predict.MaterialClassifier`,
    so that it runs whichever backend the classifier does (torch or onnxruntime); the same report."""
    t0 = time.perf_counter()
    p = classifier.probabilities(data.images) if len(data) else np.zeros((0, len(data.classes)), np.float32)
    return score_probabilities(p, data, time.perf_counter() - t0)


def score_probabilities(p: np.ndarray, data: MaterialDataset, seconds: float) -> dict[str, Any]:
    """The report of class probabilities ``p`` ``(N, C)`` on ``data``: scores, loss, errors, ms per image."""
    pred = p.argmax(axis=1)
    report = scores_from_confusion(confusion_matrix(data.labels, pred, len(data.classes)), data.classes)
    report["loss"] = float(-np.mean(np.log(np.clip(p[np.arange(len(p)), data.labels], 1e-12, 1))))
    report["ms_per_image"] = 1000 * seconds / max(len(data), 1)
    report["errors"] = [{"file": data.files[i], "true": data.classes[data.labels[i]],
                         "predicted": data.classes[pred[i]], "p": float(p[i, pred[i]])}
                        for i in np.flatnonzero(pred != data.labels)]
    return report


def confusion_figure(report: dict[str, Any], title: str = "material confusion matrix"):
    """A matplotlib figure of the confusion matrix (counts and row-normalised percentages)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cm = np.asarray(report["confusion"], float)
    classes = report["classes"]
    rows = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.6 * len(classes) + 2, 1.4 * len(classes) + 1.5))
    ax.imshow(rows, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(classes)):
        for j in range(len(classes)):
            ax.text(j, i, f"{int(cm[i, j])}\n{100 * rows[i, j]:.1f} %", ha="center", va="center",
                    color="white" if rows[i, j] > 0.5 else "black")
    ax.set_xticks(range(len(classes)), classes)
    ax.set_yticks(range(len(classes)), classes)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(f"{title} (accuracy {100 * report['accuracy']:.2f} %)")
    fig.tight_layout()
    return fig
