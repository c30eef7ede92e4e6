"""Tune the grasp extraction (quality / width smoothing) on the simulated VALIDATION part only.

    .venv/bin/python benchmarks/grasp_extraction.py --sim /tmp/grasp-data2/sim3 [--sim DIR ...] [--model DIR] [--seed 0]

Give every training folder of the model with ``--sim``: the object-wise split of ``--seed`` is made
over all of them, as ``grasp train`` makes it, and its validation part is scored. The network runs
once per validation image; the rectangle-metric accuracy of the top grasp is then computed for
every pair of Gaussian sigmas, with the bundle's workspace mask as prediction uses it. Only the top
grasp is scored, so ``min_distance`` and ``threshold`` (which only thin out lower peaks) cannot
change it. Real data and the test part are never read here.
"""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import replace
from pathlib import Path

from graspkit.geometry import top_grasp_correct
from graspkit.grasp.extract import extract_grasps
from graspkit.grasp.inference import GraspPredictor
from graspkit.grasp.sample import split_folders


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", type=Path, action="append", required=True)
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--depth", default="stereo")
    ap.add_argument("--sigmas", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0])
    ap.add_argument("--width-sigmas", type=float, nargs="+", default=[0.0, 1.0, 2.0])
    args = ap.parse_args()
    pred = GraspPredictor.load(args.model)
    refs = split_folders(args.sim, "jacquard", args.depth, "object", args.seed)["val"]
    cases = []
    for ref in refs:
        s = ref.load()
        if len(s.grasps) == 0:
            continue
        p = pred.predict(s.rgb, s.depth)
        cases.append((p.maps, p.frame, p.workspace, s.grasps))
    t = pred.transform
    rows = []
    for sigma, wsigma in itertools.product(args.sigmas, args.width_sigmas):
        settings = replace(pred.extraction, sigma=sigma, width_sigma=wsigma)
        ok = [top_grasp_correct(frame.inverse().map_grasps(extract_grasps(maps, t.width_scale, t.jaw_ratio, settings,
                                                                          workspace)), truth)
              for maps, frame, workspace, truth in cases]
        rows.append({"sigma": sigma, "width_sigma": wsigma, "val_accuracy": round(sum(ok) / len(ok), 4), "n": len(ok)})
        print(json.dumps(rows[-1]), flush=True)
    best = max(rows, key=lambda r: r["val_accuracy"])
    print("best:", json.dumps(best))


if __name__ == "__main__":
    main()
