"""Verification metrics: accuracy per class, FN/FP rates, ROC AUC, confusion, errors per mode.

Labels follow paper 000: 0 = success, 1 = failure (the positive class). A false negative is a
failed grasp predicted successful (``p_failure < threshold`` for label 1); a false positive a
successful grasp predicted failed. The paper's acceptance criteria: FN < 5 %, FP < 1 %.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

FN_LIMIT = 0.05
FP_LIMIT = 0.01


def roc_curve(scores: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(fpr, tpr, thresholds)``: predict failure when ``score >= threshold``; thresholds descending."""
    s = np.asarray(scores, np.float64)
    y = np.asarray(labels).astype(bool)
    order = np.argsort(-s, kind="stable")
    s, y = s[order], y[order]
    last = np.r_[np.flatnonzero(np.diff(s)), s.size - 1]  # last index of each distinct score
    tp = np.cumsum(y)[last]
    fp = np.cumsum(~y)[last]
    npos, nneg = max(int(y.sum()), 1), max(int((~y).sum()), 1)
    return (np.r_[0.0, fp / nneg], np.r_[0.0, tp / npos], np.r_[np.inf, s[last]])


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve by the rank (Mann-Whitney) statistic; ties count one half."""
    from scipy.stats import rankdata

    y = np.asarray(labels).astype(bool)
    n1, n0 = int(y.sum()), int((~y).sum())
    if n1 == 0 or n0 == 0:
        return float("nan")
    ranks = rankdata(np.asarray(scores, np.float64))
    return float((ranks[y].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


@dataclass
class Calibration:
    threshold: float
    fn_rate: float
    fp_rate: float
    met: bool


def calibrate_threshold(scores: np.ndarray, labels: np.ndarray, fn_limit: float = FN_LIMIT,
                        fp_limit: float = FP_LIMIT) -> Calibration:
    """The threshold that best meets ``FN < fn_limit`` and ``FP < fp_limit``.

    Among candidate thresholds (midpoints between distinct scores) minimise
    ``max(FN / fn_limit, FP / fp_limit)``; the criteria are met when that value is below 1. A tie
    takes the middle of the tied range (the widest margin on both sides).
    """
    s = np.asarray(scores, np.float64)
    y = np.asarray(labels).astype(bool)
    u = np.unique(s)
    cand = np.r_[u[0] - 1e-6, (u[:-1] + u[1:]) / 2, u[-1] + 1e-6] if u.size else np.array([0.5])
    pos = np.sort(s[y])
    neg = np.sort(s[~y])
    fn = np.searchsorted(pos, cand, side="left") / max(pos.size, 1)   # failures scored below t
    fp = (neg.size - np.searchsorted(neg, cand, side="left")) / max(neg.size, 1)  # successes >= t
    cost = np.maximum(fn / fn_limit, fp / fp_limit)
    best = np.flatnonzero(cost <= cost.min() + 1e-12)
    k = best[len(best) // 2]
    t = float(np.clip(cand[k], 0.0, 1.0))
    return Calibration(threshold=t, fn_rate=float(fn[k]), fp_rate=float(fp[k]),
                       met=bool(fn[k] < fn_limit and fp[k] < fp_limit))


def evaluate_scores(scores: np.ndarray, labels: np.ndarray, threshold: float,
                    modes: Sequence[str] | None = None) -> dict:
    """Every figure of the issue at one decision ``threshold`` (failure when ``p >= threshold``)."""
    s = np.asarray(scores, np.float64)
    y = np.asarray(labels).astype(bool)
    pred = s >= threshold
    tn, fp = int(np.sum(~y & ~pred)), int(np.sum(~y & pred))
    fn, tp = int(np.sum(y & ~pred)), int(np.sum(y & pred))
    n0, n1 = tn + fp, fn + tp
    out = {
        "pairs": int(s.size), "successes": n0, "failures": n1, "threshold": float(threshold),
        "accuracy": (tn + tp) / max(s.size, 1),
        # a rate over no pair of its class is undefined: None (JSON null), not NaN, which JSON cannot
        # hold (a recording of successes alone is a user's data set, not an error)
        "accuracy_success": tn / n0 if n0 else None,
        "accuracy_failure": tp / n1 if n1 else None,
        "fn_rate": fn / n1 if n1 else None,
        "fp_rate": fp / n0 if n0 else None,
        "roc_auc": roc_auc(s, y) if n0 and n1 else None,
        "confusion": {"rows": "true success, true failure", "cols": "predicted success, predicted failure",
                      "matrix": [[tn, fp], [fn, tp]]},
    }
    out["criteria_met"] = bool(n1 and n0 and out["fn_rate"] < FN_LIMIT and out["fp_rate"] < FP_LIMIT)
    if modes is not None:
        out["per_mode"] = errors_by_mode(pred, y, modes)
    return out


def errors_by_mode(pred: np.ndarray, y: np.ndarray, modes: Sequence[str]) -> dict[str, dict]:
    """Errors per outcome (first ``+`` token of ``mode``) and per nuisance tag (the others)."""
    groups: dict[str, list[int]] = defaultdict(list)
    for i, m in enumerate(modes):
        parts = m.split("+")
        groups[parts[0]].append(i)
        for tag in parts[1:]:
            groups["with " + tag].append(i)
    out = {}
    for name in sorted(groups, key=lambda g: (g.startswith("with "), g)):
        idx = np.array(groups[name])
        wrong = int(np.sum(pred[idx] != y[idx]))
        out[name] = {"pairs": int(idx.size), "errors": wrong, "error_rate": wrong / idx.size,
                     "false_negatives": int(np.sum(y[idx] & ~pred[idx])),
                     "false_positives": int(np.sum(~y[idx] & pred[idx]))}
    return out


def plot_roc(scores, labels, threshold: float, title: str = "ROC"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fpr, tpr, thr = roc_curve(scores, labels)
    fig, ax = plt.subplots(figsize=(4.5, 4.2))
    ax.plot(fpr, tpr, lw=2, label=f"AUC {roc_auc(scores, labels):.4f}")
    ax.plot([0, 1], [0, 1], "k:", lw=1)
    k = int(np.searchsorted(-thr, -threshold, side="right")) - 1
    ax.plot(fpr[k], tpr[k], "ro", label=f"threshold {threshold:.3f}")
    ax.axvline(FP_LIMIT, color="grey", ls="--", lw=0.8)
    ax.axhline(1 - FN_LIMIT, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("false-positive rate (successes called failed)")
    ax.set_ylabel("true-positive rate (failures caught)")
    ax.set_title(title)
    ax.legend(loc="lower right")
    return fig


def plot_confusion(matrix, title: str = "confusion"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = np.asarray(matrix)
    fig, ax = plt.subplots(figsize=(4, 3.6))
    ax.imshow(m / np.maximum(m.sum(axis=1, keepdims=True), 1), cmap="Blues", vmin=0, vmax=1)
    for i in range(2):
        for j in range(2):
            ax.text(j, i, f"{m[i, j]}\n{m[i, j] / max(m[i].sum(), 1):.1%}", ha="center", va="center")
    ax.set_xticks([0, 1], ["success", "failure"])
    ax.set_yticks([0, 1], ["success", "failure"])
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title)
    return fig


def evaluate_verifier(verifier, pairs, out, load_info: dict | None = None) -> dict:
    """``graspkit verify eval``: score ``verifier`` on ``pairs``, write ``out/metrics.json``, ``roc.png``,
    ``confusion.png`` and an HTML report (each plot drawn once, for both the report and its PNG)."""
    import shutil
    from pathlib import Path

    from graspkit.io.atomic import write_json
    from graspkit.report import Report

    out = Path(out)
    if len(pairs) == 0:
        raise ValueError("no evaluable pairs")
    v = verifier
    p = v.p_failure(v.transform.standardise(pairs.raw))
    m = evaluate_scores(p, pairs.labels, v.threshold, pairs.modes)
    best = calibrate_threshold(p, pairs.labels)
    m["model"] = str(v.path)
    if load_info is not None:
        m["load"] = load_info
    def pct(x):
        return "n/a" if x is None else f"{x:.2%}"

    m["criteria_statement"] = (f"FN {pct(m['fn_rate'])} (< 5 %) and FP {pct(m['fp_rate'])} (< 1 %) at the model's "
                               f"threshold {v.threshold:.3f}: " + ("met" if m["criteria_met"] else "NOT met"))
    m["threshold_on_this_data"] = {"threshold": best.threshold, "fn_rate": best.fn_rate, "fp_rate": best.fp_rate,
                                   "met": best.met, "note": "calibrated on the evaluated data itself (optimistic)"}
    report = Report("graspkit verify eval", out)
    sec = report.section("verification")
    sec.text(m["criteria_statement"])
    roc = sec.image("roc", plot_roc(p, pairs.labels, v.threshold, f"ROC ({len(p)} pairs)"))
    confusion = sec.image("confusion", plot_confusion(m["confusion"]["matrix"]))
    sec.table(["mode", "pairs", "errors", "FN", "FP"],
              [[k, d["pairs"], d["errors"], d["false_negatives"], d["false_positives"]]
               for k, d in m["per_mode"].items()])
    shutil.copyfile(roc, out / "roc.png")
    shutil.copyfile(confusion, out / "confusion.png")
    m["report"] = str(report.write())
    write_json(out / "metrics.json", m)
    return m


__all__ = ["Calibration", "FN_LIMIT", "FP_LIMIT", "calibrate_threshold", "errors_by_mode", "evaluate_scores",
           "evaluate_verifier", "plot_confusion", "plot_roc", "roc_auc", "roc_curve"]
