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
    so that it runs whichever backend the classifier does (torch or onnxruntime); the same report,
    plus the calibration of its (temperature-scaled) confidences and what its ``unsure_below``
    threshold does (:func:`confidence_report`)."""
    t0 = time.perf_counter()
    p = classifier.probabilities(data.images) if len(data) else np.zeros((0, len(data.classes)), np.float32)
    report = score_probabilities(p, data, time.perf_counter() - t0)
    report.update(confidence_report(p, data.labels, getattr(classifier, "unsure_below", None)))
    return report


def calibration(confidence: np.ndarray, correct: np.ndarray, bins: int = 10, low: float = 0.5) -> dict[str, Any]:
    """Expected calibration error (Guo et al. 2017) over ``bins`` equal-width bins of the top-class
    confidence from ``low`` (1 / classes: the least a top confidence can be) to 1, and the bins that
    hold any picture (``n``, mean ``confidence``, ``accuracy``)."""
    confidence, correct = np.asarray(confidence, float), np.asarray(correct, float)
    edges = np.linspace(low, 1.0, bins + 1)
    which = np.clip(np.digitize(confidence, edges[1:-1]), 0, bins - 1)
    rows, ece = [], 0.0
    for b in range(bins):
        m = which == b
        if m.any():
            ece += m.mean() * abs(confidence[m].mean() - correct[m].mean())
            rows.append({"bin": [float(edges[b]), float(edges[b + 1])], "n": int(m.sum()),
                         "confidence": float(confidence[m].mean()), "accuracy": float(correct[m].mean())})
    return {"ece": float(ece), "bins": rows}


def confidence_report(p: np.ndarray, labels: np.ndarray, unsure_below: float | None) -> dict[str, Any]:
    """``calibration`` of the top-class probabilities ``p`` ``(N, C)`` against ``labels``, and
    ``unsure``: at the threshold, the share answered (confidence >= it) and their accuracy (``None``
    without a threshold or without pictures)."""
    if not len(p):
        return {"calibration": {"ece": None, "bins": []}, "unsure": None}
    conf, correct = p.max(axis=1), (p.argmax(axis=1) == labels)
    out: dict[str, Any] = {"calibration": calibration(conf, correct, low=1.0 / p.shape[1]), "unsure": None}
    if unsure_below is not None:
        sure = conf >= unsure_below
        out["unsure"] = {"unsure_below": float(unsure_below), "answered": float(sure.mean()),
                         "answered_accuracy": float(correct[sure].mean()) if sure.any() else None}
    return out


def reliability_figure(cal: dict[str, Any], title: str, low: float = 0.5):
    """A matplotlib figure of :func:`calibration`'s bins against the diagonal (a calibrated model)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot([low, 1], [low, 1], "k--", lw=1, label="calibrated")
    conf = [r["confidence"] for r in cal["bins"]]
    acc = [r["accuracy"] for r in cal["bins"]]
    ax.scatter(conf, acc, s=[12 * r["n"] for r in cal["bins"]], alpha=0.6, label="bins (area = pictures)")
    ax.plot(conf, acc, "-", alpha=0.6)
    ax.set_xlim(low - 0.05, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("confidence")
    ax.set_ylabel("accuracy")
    ax.set_title(f"{title}\nECE {cal['ece']:.3f}", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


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
