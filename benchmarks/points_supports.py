"""Supports (paper 003): centre-of-gravity IoU, grasp-point IoU, two-stage vs one-stage.

Usage: .venv/bin/python benchmarks/points_supports.py --one-stage DIR [--two-stage DIR] [--views N] [--scenes 200] [--json]
Simulates held-out support scenes (seed never used for training), each with its original
background and with the three replaced backgrounds of paper 003 (light, dark, black), and
evaluates the two-stage model (default: the shipped points-supports) and a one-stage model
trained on the same data (the command is in docs/points.md), each with its own test-time views
(inference.views in its config) unless --views says otherwise. Targets: IoU >= 0.90 for both.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--two-stage", default=None)
    ap.add_argument("--one-stage", default=None)
    ap.add_argument("--skip-two-stage", action="store_true", help="evaluate only --one-stage")
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=9101)
    ap.add_argument("--data", default=None, help="keep the held-out set here (reused if it exists)")
    ap.add_argument("--views", type=int, default=None, help="test-time views for every model (default: each model's)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from graspkit.points.dataset import load_set
    from graspkit.points.evaluate import evaluate_maps
    from graspkit.points.predict import Predictor
    from graspkit.points.simulate import simulate

    models = {}
    if not args.skip_two_stage:
        models["two-stage"] = Predictor.load(args.two_stage, "supports", views=args.views)
    if args.one_stage:
        models["one-stage"] = Predictor.load(args.one_stage, "supports", views=args.views)
    out = {"benchmark": "supports IoU (paper 003)", "scenes": args.scenes, "models": {}}
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(args.data) if args.data else Path(tmp_dir)
        if not (tmp / "labels.json").is_file():
            simulate("supports", args.scenes, tmp, seed=args.seed, backgrounds=["light", "dark", "black"])
        t = next(iter(models.values())).transform
        data = load_set(tmp, t)
        out["frames"] = len(data.images)
        for name, pred in models.items():
            maps = pred.maps(pred.transform.normalise(data.images))
            ev = evaluate_maps(maps["heatmap"], data.grasp, data.points, t.classes, t.stride, pred.locator_radius,
                               pred.threshold, centre_pred=maps.get("cog"), centre_targets=data.centres)
            res = ev.to_json()
            by_bg = {}
            for bg in ("original", "light", "dark", "black"):
                idx = [i for i, m in enumerate(data.meta) if m["background"] == bg]
                e = evaluate_maps(maps["heatmap"][idx], data.grasp[idx], [data.points[i] for i in idx], t.classes,
                                  t.stride, pred.locator_radius, pred.threshold,
                                  centre_pred=None if "cog" not in maps else maps["cog"][idx],
                                  centre_targets=data.centres[idx])
                by_bg[bg] = {"grasp_iou": e.iou, "accuracy": e.accuracy, "centre_iou": e.centre_iou}
            res["by_background"] = by_bg
            res["parameters"] = sum(p.numel() for p in pred.model.parameters())
            res["model"] = str(pred.path)
            res["views"] = pred.views
            res.pop("confusion")
            out["models"][name] = res
    if "one-stage" in out["models"] and "two-stage" in out["models"]:
        two, one = out["models"]["two-stage"], out["models"]["one-stage"]
        out["two_stage_beats_one_stage"] = {"grasp_iou": two["iou"] > one["iou"], "accuracy": two["accuracy"] > one["accuracy"]}
    out["targets"] = {"centre_iou": 0.90, "grasp_iou": 0.90}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for name, r in out["models"].items():
            print(f"{name}: grasp IoU {r['iou']:.4f}, centre IoU {r.get('centre_iou', float('nan')):.4f}, "
                  f"accuracy {r['accuracy']:.4f}, {r['parameters']:,} parameters, {r['views']} view(s)")
            for bg, v in r["by_background"].items():
                print(f"   {bg:8s} grasp IoU {v['grasp_iou']:.4f}  accuracy {v['accuracy']:.4f}  centre IoU {v['centre_iou']}")


if __name__ == "__main__":
    main()
