"""Conveyor detection accuracy of the default points model on held-out simulated images.

Usage: .venv/bin/python benchmarks/points_accuracy.py [--seen 1000] [--unseen 250] [--model DIR] [--json]
Simulates new scenes (seeds never used for training) on the five training surfaces and on the
surface 'cork', never seen in training, and evaluates paper 002's criterion per surface.
Targets: 100 % on seen surfaces, >= 99 % on the unseen one.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", default=None)
    ap.add_argument("--seen", type=int, default=1000)
    ap.add_argument("--unseen", type=int, default=250)
    ap.add_argument("--seed", type=int, default=9001)
    ap.add_argument("--png", default=None, help="confusion-matrix PNG of the seen set")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()


    from graspkit.points.dataset import load_set
    from graspkit.points.evaluate import confusion_figure, evaluate_maps
    from graspkit.points.predict import Predictor
    from graspkit.points.simulate import simulate
    from graspkit.report import save_figure
    from graspkit.sim import conveyor

    pred = Predictor.load(args.model, "conveyor")
    t = pred.transform
    out = {"benchmark": "conveyor accuracy on held-out simulated images", "model": str(pred.path)}
    with tempfile.TemporaryDirectory() as tmp:
        for name, n, surfaces in [("seen", args.seen, conveyor.SURFACES), ("unseen", args.unseen, conveyor.UNSEEN_SURFACES)]:
            folder = Path(tmp) / name
            simulate("conveyor", n, folder, seed=args.seed + (0 if name == "seen" else 1), surfaces=surfaces)
            data = load_set(folder, t)
            heat = pred.maps(t.normalise(data.images))["heatmap"]
            ev = evaluate_maps(heat, data.grasp, data.points, t.classes, t.stride, pred.locator_radius, pred.threshold)
            res = ev.to_json()
            per_surface = {}
            for s in surfaces:
                idx = [i for i, m in enumerate(data.meta) if m["surface"] == s]
                e = evaluate_maps(heat[idx], data.grasp[idx], [data.points[i] for i in idx], t.classes, t.stride,
                                  pred.locator_radius, pred.threshold)
                per_surface[s] = {"accuracy": e.accuracy, "points": e.n_points,
                                  "false_positives": int(e.confusion[-1, :-1].sum()), "iou": e.iou}
            res["per_surface"] = per_surface
            out[name] = res
            if args.png and name == "seen":
                save_figure(confusion_figure(ev, "conveyor, held-out, seen surfaces"), args.png)
    out["targets"] = {"seen": 1.0, "unseen": 0.99}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for name in ("seen", "unseen"):
            r = out[name]
            print(f"{name}: accuracy {r['accuracy']:.4f} on {r['n_points']} points in {r['n_images']} images, "
                  f"false positives {r['false_positives']}, IoU {r['iou']:.3f}")
            for s, v in r["per_surface"].items():
                print(f"   {s:8s} {v['accuracy']:.4f} ({v['points']} points, {v['false_positives']} false peaks)")
            print("   confusion (rows actual, cols predicted, free space last):", r["confusion"]["counts"])


if __name__ == "__main__":
    main()
