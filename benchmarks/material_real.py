"""A finished material model on the visible real photos, read once (issue 20): accuracy with a 95 %
bootstrap interval, per-class recall, calibration (ECE, reliability diagram) and what the bundle's
"unsure" threshold does (coverage and accuracy of the sure answers).

The photos (``../shared/realdata/trashnet``: ``cardboard/`` = carton, ``plastic/``) are a test, never
a selection signal: run this once per finished candidate and record every read in
benchmarks/RESULTS.md, the candidates that lost too. Nothing here trains or chooses.

Run: .venv/bin/python benchmarks/material_real.py --model NAME|DIR [--label TEXT] [--png RELIABILITY.png] [--json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from bootstrap_ci import interval

REAL = Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "trashnet"
FOLDERS = {"carton": "cardboard", "plastic": "plastic"}


def real_set(root: Path, classes: list[str]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    from graspkit.material.data import read_checked

    images, labels, files = [], [], []
    for cls, folder in FOLDERS.items():
        for p in sorted((root / folder).glob("*.jpg")):
            images.append(read_checked(p))
            labels.append(classes.index(cls))
            files.append(f"{folder}/{p.name}")
    return np.stack(images), np.array(labels), files


def main() -> None:
    from graspkit.material.evaluate import confidence_report, reliability_figure
    from graspkit.material.predict import MaterialClassifier
    from graspkit.report.html import save_figure

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=None, help="bundle folder or shipped name (default: material-default)")
    ap.add_argument("--label", default="", help="the candidate's name in the output")
    ap.add_argument("--real", type=Path, default=REAL)
    ap.add_argument("--png", type=Path, help="reliability diagram")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    clf = MaterialClassifier.load(args.model, device="cpu")
    images, labels, files = real_set(args.real, clf.classes)
    p = clf.probabilities(images)
    pred = p.argmax(1)
    correct = (pred == labels).astype(float)
    conf = p.max(1)
    per_class = {c: float(correct[labels == k].mean()) for k, c in enumerate(clf.classes)}
    rep = confidence_report(p, labels, clf.unsure_below)  # what `graspkit material eval` reports
    cal = rep["calibration"]
    out = {"model": args.model or "material-default", "label": args.label, "n": int(len(labels)),
           "accuracy": float(correct.mean()), "interval_95": interval(correct), "recall": per_class,
           "majority_baseline": float(max(np.mean(labels == k) for k in range(len(clf.classes)))),
           "temperature": clf.temperature, "ece": cal["ece"], "reliability": cal["bins"]}
    if rep["unsure"] is not None:
        out["unsure_below"] = rep["unsure"]["unsure_below"]
        out["sure_share"] = rep["unsure"]["answered"]
        out["sure_accuracy"] = rep["unsure"]["answered_accuracy"]
    out["coverage_curve"] = [{"unsure_below": t, "sure_share": float((conf >= t).mean()),
                              "sure_accuracy": float(correct[conf >= t].mean()) if (conf >= t).any() else None}
                             for t in (0.5, 0.6, 0.7, 0.8, 0.9, 0.95)]
    out["errors"] = [{"file": f, "true": clf.classes[t], "p": float(c)} for f, t, c, ok in zip(files, labels, conf, correct) if not ok]
    if args.png:
        args.png.parent.mkdir(parents=True, exist_ok=True)
        save_figure(reliability_figure(cal, f"{out['label'] or out['model']} on {out['n']} real photos"), args.png)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    lo, hi = out["interval_95"]
    print(f"{out['label'] or out['model']}: accuracy {out['accuracy']:.3f} [{lo:.3f}, {hi:.3f}] on {out['n']} real photos "
          f"(carton {per_class.get('carton', float('nan')):.3f}, plastic {per_class.get('plastic', float('nan')):.3f}); "
          f"ECE {out['ece']:.3f} (T {clf.temperature:.3f})")
    if "sure_share" in out:
        print(f"unsure below {out['unsure_below']}: {out['sure_share']:.2f} answered, accuracy of those {out['sure_accuracy']}")


if __name__ == "__main__":
    main()
