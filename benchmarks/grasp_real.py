"""The real samples as a test, read once per finished candidate (issue 19, item 3).

For each ``--model`` it scores the visible real Cornell images and Jacquard views with the
bundle's own protocol (fixed centred crop, labels unseen before predicting) and prints the
accuracy with a 95 % bootstrap interval over images, the share of top grasps off the fitted
support (``off_support``, target 0), the share farther from every labelled grasp than the widest
labelled opening (``off_labels``) and the errors by image. These figures decide nothing: models
and settings are chosen on simulated validation views (docs/grasp.md, "Selection discipline").

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/grasp_real.py --model default=grasp-default \\
        [--model gS=DIR ...] [--cornell DIR] [--jacquard DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from bootstrap_ci import interval

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"


def main() -> None:
    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import find_samples

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", action="append", required=True, help="NAME=BUNDLE (folder or shipped name)")
    ap.add_argument("--cornell", default=str(SHARED / "cornell"))
    ap.add_argument("--jacquard", default=str(SHARED / "jacquard"))
    ap.add_argument("--jacquard-depth", default="perfect", help="perfect | stereo (Jacquard's own files)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sets = {"cornell": find_samples(args.cornell, "cornell"),
            "jacquard": find_samples(args.jacquard, "jacquard", depth=args.jacquard_depth)}
    out = {}
    for spec in args.model:
        name, _, bundle = spec.partition("=")
        predictor = GraspPredictor.load(bundle or name, device="cpu")
        rows = {}
        for set_name, refs in sets.items():
            res = evaluate(predictor, refs)
            correct = np.array([r["correct"] for r in res.per_image], float)
            rows[set_name] = {"n": res.n, "accuracy": res.accuracy, "accuracy_95": interval(correct),
                              "off_support": res.off_support, "no_support": res.no_support,
                              "off_labels": res.off_labels,
                              "wrong": [r["name"] for r in res.per_image if not r["correct"]]}
        out[name] = {"bundle": bundle or name, **rows}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    for name, rows in out.items():
        for set_name in sets:
            r = rows[set_name]
            print(f"{name:10s} {set_name:9s} {r['accuracy']:.3f} [{r['accuracy_95'][0]:.3f}, {r['accuracy_95'][1]:.3f}] "
                  f"n {r['n']:3d}  off support {r['off_support']}  off labels {r['off_labels']}  wrong {r['wrong']}")


if __name__ == "__main__":
    main()
