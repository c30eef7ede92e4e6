"""How many labelled images of a user's camera buy how many points (issue 19, item 4): k-fold
fine-tuning of a grasp bundle on the visible real Cornell images.

The 20 images of ``../shared/realdata/cornell`` (sorted by name) are cut into 4 folds of 5
consecutive images. For each fold the bundle is fine-tuned on ``n`` of the other 15 (the first
``n`` of a seeded order; n = 5, 10, 15) and scored on the fold's 5 with the rectangle metric
(top grasp, the bundle's fixed protocol); n = 0 is the bundle as shipped. The recipe is fixed
before any run and not tuned here: :func:`graspkit.grasp.train.fine_tune_samples`, RAdam at lr
1e-4 (a tenth of training's), batch 4, 12 epochs, cosine decay, the training augmentation, every
layer trained, the last epoch kept. The gain per n is the paired difference over the 20 test
predictions, with a 95 % bootstrap interval. The fine-tuned models are thrown away: no shipped
model is trained on these images.

Run: .venv/bin/python benchmarks/grasp_kfold.py [--model NAME|DIR] [--budgets 5,10,15] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

import numpy as np
import torch
from bootstrap_ci import gain_row

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "realdata" / "cornell"


def main() -> None:
    from graspkit.geometry import top_grasp_correct
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import find_samples
    from graspkit.grasp.train import TrainConfig, fine_tune_samples

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--data", default=str(REAL))
    ap.add_argument("--budgets", default="5,10,15")
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--batch-size", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    base = GraspPredictor.load(args.model, device="cpu", backend="torch")
    refs = sorted(find_samples(args.data, "cornell"), key=lambda r: r.name)
    samples = [r.load() for r in refs]
    n_img = len(samples)
    budgets = [int(b) for b in args.budgets.split(",")]
    correct = {n: np.zeros(n_img) for n in [0, *budgets]}

    def score(predictor, idx) -> np.ndarray:
        return np.array([top_grasp_correct(predictor.predict(samples[i].rgb, samples[i].depth).grasps,
                                           samples[i].grasps) for i in idx], float)

    for j, test in enumerate(np.array_split(np.arange(n_img), args.folds)):
        pool = np.setdiff1d(np.arange(n_img), test)
        order = np.random.default_rng(j).permutation(pool)
        correct[0][test] = score(base, test)
        for n in budgets:
            net = copy.deepcopy(base.engine.model)
            cfg = TrainConfig(data=[args.data], format="cornell", epochs=args.epochs, lr=args.lr,
                              batch_size=args.batch_size, seed=j)
            fine_tune_samples(net, base.transform, [samples[i] for i in order[:n]], cfg)

            def run(x, net=net):
                with torch.no_grad():
                    return {k: v.numpy() for k, v in net(torch.from_numpy(x)).items()}

            tuned = GraspPredictor(transform=base.transform, extraction=base.extraction, run=run)
            correct[n][test] = score(tuned, test)
            print(f"fold {j}: n {n:2d}: {correct[n][test].mean():.2f} (shipped {correct[0][test].mean():.2f})",
                  file=sys.stderr)
    rows = [{"labelled_images": n, **gain_row(correct[n], correct[0])} for n in [0, *budgets]]
    out = {"model": args.model or "grasp-default", "images": n_img, "folds": args.folds, "epochs": args.epochs,
           "lr": args.lr, "batch_size": args.batch_size, "rows": rows}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{'labelled':>8s} {'accuracy':>9s} {'95 %':>15s} {'gain (points)':>14s} {'95 %':>16s}")
    for r in rows:
        print(f"{r['labelled_images']:8d} {r['accuracy']:9.3f} [{r['accuracy_95'][0]:.3f}, {r['accuracy_95'][1]:.3f}] "
              f"{r['gain_points']:14.1f} [{r['gain_95'][0]:+.1f}, {r['gain_95'][1]:+.1f}]")


if __name__ == "__main__":
    main()
