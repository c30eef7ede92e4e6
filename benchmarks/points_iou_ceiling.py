"""Supports (paper 003): how much of the IoU shortfall is position error, not circle shape?

Usage: .venv/bin/python benchmarks/points_iou_ceiling.py [--data DIR] [--model DIR] [--scenes 200] [--json]

1. Synthetic: a perfectly shaped gradient circle (the label's own radius) drawn ``e`` input pixels
   away from the label, binarised at 0.5 as in ``graspkit.points.evaluate``; mean IoU over random
   sub-pixel positions and directions (seed 0), per support size, for the shipped radii and for
   larger grasp radii (x1.5, x2), and the shipped grasp radius drawn and scored at the input
   resolution (stride 1) instead of the 72 x 72 output map.
2. Held-out set (the same 200 scenes x 4 backgrounds as benchmarks/points_supports.py, seed 9101):
   the model's measured IoU against the IoU of ideal circles re-drawn at the model's own located
   points (same labels' radii). The second figure is what a network with perfect circle shapes and
   this model's positions would score: the part of the shortfall that position error explains.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

import numpy as np

ERRORS_PX = (0.0, 0.25, 0.5, 0.84, 1.0, 1.5)
LEVEL = 0.5


def shifted_iou(radius: float, err: float, rng: np.random.Generator, n: int = 300, stride: int = 4) -> float:
    """Pooled IoU of a circle of ``radius`` (input px) against itself moved by ``err`` input px."""
    from graspkit.io.point_labels import LabelledPoint
    from graspkit.points.targets import render_schematic

    inter = union = 0.0
    for _ in range(n):
        x, y = rng.uniform(100, 188, 2)
        a = rng.uniform(0, 2 * math.pi)
        t = render_schematic([LabelledPoint(x, y, "a", radius)], ["a"], (288, 288), stride, radius) > LEVEL
        p = render_schematic([LabelledPoint(x + err * math.cos(a), y + err * math.sin(a), "a", radius)], ["a"],
                             (288, 288), stride, radius) > LEVEL
        inter += float((t & p).sum())
        union += float((t | p).sum())
    return inter / union


def synthetic() -> dict:
    from graspkit.sim.supports import SupportGeometry, analytic_centre_of_gravity, cog_radius, grasp_radius

    rng = np.random.default_rng(0)
    out = {}
    for size in ("small", "medium", "large"):
        _, area = analytic_centre_of_gravity(SupportGeometry.of_size(size))
        radii = {"centre": cog_radius(area), "grasp": grasp_radius(size),
                 "grasp x1.5": 1.5 * grasp_radius(size), "grasp x2": 2.0 * grasp_radius(size)}
        out[size] = {name: {"radius_input_px": r, "radius_output_px": r / 4,
                            "iou_by_error_px": {str(e): shifted_iou(r, e, rng) for e in ERRORS_PX}}
                     for name, r in radii.items()}
        # the same circle drawn and scored at the input resolution (stride 1): is the 72 x 72 grid the cause?
        out[size]["grasp, stride 1"] = {"radius_input_px": radii["grasp"], "radius_output_px": radii["grasp"],
                                        "iou_by_error_px": {str(e): shifted_iou(radii["grasp"], e, rng, n=60, stride=1)
                                                            for e in ERRORS_PX}}
    return out


def redrawn_iou(maps: np.ndarray, targets: np.ndarray, labels, classes, stride: int, radius: float,
                threshold: float) -> dict:
    """Measured IoU and the IoU of ideal circles drawn at the located points (matched: the label's
    radius; unmatched peaks: the median label radius of their type)."""
    from graspkit.io.point_labels import LabelledPoint
    from graspkit.points.evaluate import DEFAULT_TOLERANCE, match
    from graspkit.points.locator import locate
    from graspkit.points.targets import render_schematic

    med = {c: float(np.median([p.radius for ls in labels for p in ls if p.type == c] or [radius * stride]))
           for c in classes}
    mi = mu = ri = ru = 0.0
    errs = []
    for i in range(len(maps)):
        dets = locate(maps[i], radius, threshold, stride)
        pairs, _, extra = match(dets, labels[i], classes, DEFAULT_TOLERANCE)
        drawn = []
        for li, di in pairs:
            lab, det = labels[i][li], dets[di]
            drawn.append(LabelledPoint(det.x, det.y, classes[det.type], lab.radius))
            if classes[det.type] == lab.type:
                errs.append(math.hypot(det.x - lab.x, det.y - lab.y))
        drawn += [LabelledPoint(dets[d].x, dets[d].y, classes[dets[d].type], med[classes[dets[d].type]])
                  for d in extra]
        t = targets[i] > LEVEL
        p = maps[i] > LEVEL
        r = render_schematic(drawn, classes, (288, 288), stride, radius * stride) > LEVEL
        mi += float((p & t).sum())
        mu += float((p | t).sum())
        ri += float((r & t).sum())
        ru += float((r | t).sum())
    return {"measured_iou": mi / mu, "redrawn_iou": ri / ru, "mean_error_px": float(np.mean(errs)),
            "median_error_px": float(np.median(errs)), "n_matched": len(errs)}


def held_out(args) -> dict:
    from graspkit.points.dataset import load_set
    from graspkit.points.predict import Predictor
    from graspkit.points.simulate import simulate

    pred = Predictor.load(args.model, "supports")
    t = pred.transform
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(args.data) if args.data else Path(tmp_dir)
        if not (tmp / "labels.json").is_file():
            simulate("supports", args.scenes, tmp, seed=args.seed, backgrounds=["light", "dark", "black"])
        data = load_set(tmp, t)
    maps = pred.maps(t.normalise(data.images))
    out = {"model": str(pred.path), "frames": len(data.images),
           "grasp": redrawn_iou(maps["heatmap"], data.grasp, data.points, t.classes, t.stride,
                                pred.locator_radius, pred.threshold)}
    if "cog" in maps and data.centres is not None:
        cc = t.centre_classes or t.classes
        out["centre"] = redrawn_iou(maps["cog"], data.centres, data.centre_points, cc, t.stride,
                                    t.centre_radius / t.stride, 0.5)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--model", default=None, help="supports model (default: the shipped points-supports)")
    ap.add_argument("--data", default=None, help="held-out set folder (simulated there if missing)")
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=9101)
    ap.add_argument("--skip-model", action="store_true", help="only the synthetic table")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = {"benchmark": "supports IoU ceiling from position error", "level": LEVEL, "synthetic": synthetic()}
    if not args.skip_model:
        out["held_out"] = held_out(args)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for size, rows in out["synthetic"].items():
        for name, r in rows.items():
            vals = "  ".join(f"{e}px {v:.3f}" for e, v in r["iou_by_error_px"].items())
            print(f"{size:6s} {name:10s} r={r['radius_output_px']:.2f} out px: {vals}")
    for name, r in out.get("held_out", {}).items():
        if isinstance(r, dict):
            print(f"{name}: measured IoU {r['measured_iou']:.4f}, ideal circles at the located points "
                  f"{r['redrawn_iou']:.4f}, mean error {r['mean_error_px']:.2f} px ({r['n_matched']} points)")


if __name__ == "__main__":
    main()
