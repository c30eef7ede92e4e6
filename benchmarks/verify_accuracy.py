"""Accuracy of a verify model on held-out simulated sequences never seen in training.

    .venv/bin/graspkit --seed 7 verify simulate --sequences 120 --first-index 5000 --out /tmp/verify-data/heldout
    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/verify_accuracy.py --data /tmp/verify-data/heldout [--model DIR]

Targets (issue 3): on >= 2,000 pairs FN <= 2 %, FP <= 0.5 %, ROC AUC >= 0.995, per failure mode.
The training sets of the default models used seed 0 (sequences 0..319), 11 (0..519), 12 (520..1039)
and 13 (1040..1559); held-out set A uses seed 7 and indices from 5000, set B
(`--seed 8 ... --first-index 5200 --out /tmp/s5/vheldout2`) seed 8 and indices from 5200, so no wall,
sequence or scan is shared. Prints JSON.
"""

from __future__ import annotations

import argparse
import json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--model", default=None)
    args = ap.parse_args()
    from graspkit.verify.data import load_pairs
    from graspkit.verify.evaluate import calibrate_threshold, evaluate_scores
    from graspkit.verify.predict import Verifier

    v = Verifier.load(args.model)
    pairs, info = load_pairs(args.data, v.transform.grid)
    p = v.p_failure(v.transform.standardise(pairs.raw))
    m = evaluate_scores(p, pairs.labels, v.threshold, pairs.modes)
    oracle = calibrate_threshold(p, pairs.labels, fn_limit=0.02, fp_limit=0.005)
    out = {"model": str(v.path), "load": info.to_dict(), "at_model_threshold": m,
           # a rate of a class the set lacks is None (undefined): its target is not met
           "targets": {"fn_rate <= 0.02": m["fn_rate"] is not None and m["fn_rate"] <= 0.02,
                       "fp_rate <= 0.005": m["fp_rate"] is not None and m["fp_rate"] <= 0.005,
                       "roc_auc >= 0.995": m["roc_auc"] is not None and m["roc_auc"] >= 0.995,
                       "pairs >= 2000": m["pairs"] >= 2000},
           "best_threshold_on_this_set_for_targets": vars(oracle)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
