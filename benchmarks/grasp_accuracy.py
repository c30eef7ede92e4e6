"""Accuracy (rectangle metric, top grasp) of a grasp model on held-out simulated scenes and on the
real Cornell and Jacquard samples, plus the label-centred protocol for comparison only.

    .venv/bin/python benchmarks/grasp_accuracy.py --sim /tmp/grasp-data/sim [--model DIR] [--seed 0]

``--sim`` must be the folder the model was trained from, with the same ``--seed``: its
object-wise test part (objects never seen in training or validation) is evaluated. Default
protocol everywhere: the bundle's fixed crop, labels unseen before predicting.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from graspkit.grasp.evaluate import evaluate
from graspkit.grasp.inference import GraspPredictor
from graspkit.grasp.sample import find_samples
from graspkit.grasp.splits import select

REAL = Path("/work/shared/realdata")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", type=Path, required=True)
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default="torch")
    args = ap.parse_args()
    pred = GraspPredictor.load(args.model, backend=args.backend)
    def sim_test(depth: str):
        return select(find_samples(args.sim, "jacquard", depth), "test", "object", args.seed)

    runs = [
        ("sim object-wise test (stereo depth)", sim_test("stereo"), {}),
        ("sim object-wise test (perfect depth)", sim_test("perfect"), {}),
        ("real Cornell (20 images)", find_samples(REAL / "cornell", "cornell"), {}),
        ("real Cornell, crop 0.67", find_samples(REAL / "cornell", "cornell"), {"crop_fraction": 0.67}),
        ("real Jacquard (8 views, perfect depth)", find_samples(REAL / "jacquard", "jacquard", "perfect"), {}),
        ("real Jacquard (8 views, stereo depth)", find_samples(REAL / "jacquard", "jacquard", "stereo"), {}),
        ("real Cornell, label-centred crop (comparison only)", find_samples(REAL / "cornell", "cornell"),
         {"protocol": "label-centred"}),
    ]
    rows = []
    for name, refs, kw in runs:
        r = evaluate(pred, refs, **kw)
        rows.append({"set": name, "accuracy": round(r.accuracy, 4), "n": r.n, "ms_per_image": round(r.ms_per_image, 1)})
        print(json.dumps(rows[-1]), flush=True)
    print("\n| set | accuracy | n | ms/image |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['set']} | {r['accuracy']:.3f} | {r['n']} | {r['ms_per_image']} |")


if __name__ == "__main__":
    main()
