"""How many labelled photos of a user's camera buy how many points (issue 20, item 4): k-fold
fine-tuning of a material bundle on the visible real photos.

The 80 photos of ``../shared/realdata/trashnet`` are split into 5 stratified folds of 16 (8 carton,
8 plastic; seed 0). For each fold, the bundle is fine-tuned on ``n`` photos of the other 64 (the
first ``n`` of a seeded, class-balanced order; n = 8, 16, 32, 64) and scored on the fold's 16; n = 0
is the bundle as shipped. The recipe is fixed before any run and not tuned here:
:func:`graspkit.material.train.fine_tune_arrays` with SGD at lr 0.003 (a third of training's), momentum
0.9, 10 epochs, batch 16, cosine decay, the training augmentation, every layer trained. The gain
per n is the paired difference over the 80 test predictions, with a 95 % bootstrap interval.
The fine-tuned models are thrown away: no shipped model is trained on these photos.

Run: .venv/bin/python benchmarks/material_kfold.py [--model NAME|DIR] [--budgets 8,16,32,64] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bootstrap_ci import gain_row  # noqa: E402
from material_real import REAL, real_set  # noqa: E402


def folds(labels: np.ndarray, k: int = 5, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    parts: list[list[int]] = [[] for _ in range(k)]
    for c in np.unique(labels):
        idx = rng.permutation(np.flatnonzero(labels == c))
        for j, chunk in enumerate(np.array_split(idx, k)):
            parts[j].extend(chunk.tolist())
    return [np.array(sorted(p)) for p in parts]


def balanced_order(labels: np.ndarray, pool: np.ndarray, seed: int) -> np.ndarray:
    """``pool`` reordered so that every prefix is as class-balanced as possible (seeded)."""
    rng = np.random.default_rng(seed)
    per = [rng.permutation(pool[labels[pool] == c]).tolist() for c in np.unique(labels)]
    out = []
    while any(per):
        for q in per:
            if q:
                out.append(q.pop(0))
    return np.array(out)


def main() -> None:
    from graspkit.material.predict import MaterialClassifier
    from graspkit.material.train import TrainSettings, fine_tune_arrays

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--budgets", default="8,16,32,64")
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--lr", type=float, default=0.003)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(2)
    base = MaterialClassifier.load(args.model, device="cpu", backend="torch")
    images, labels, _ = real_set(REAL, base.classes)
    budgets = [int(b) for b in args.budgets.split(",")]
    correct = {n: np.zeros(len(labels)) for n in [0, *budgets]}
    for j, test in enumerate(folds(labels)):
        pool = np.setdiff1d(np.arange(len(labels)), test)
        order = balanced_order(labels, pool, seed=j)
        p0 = base.probabilities(images[test])
        correct[0][test] = p0.argmax(1) == labels[test]
        for n in budgets:
            tuned = copy.deepcopy(base.model)
            take = order[:n]
            s = TrainSettings(epochs=args.epochs, lr=args.lr, seed=j)
            fine_tune_arrays(tuned, base.transform, images[take], labels[take], base.classes, s)
            tuned.eval()
            with torch.no_grad():
                logits = tuned(base.transform.to_tensor(images[test])).numpy()
            correct[n][test] = logits.argmax(1) == labels[test]
            print(f"fold {j}: n {n:3d}: {correct[n][test].mean():.3f} (shipped {correct[0][test].mean():.3f})",
                  file=sys.stderr)
    rows = [{"labelled_photos": n, **gain_row(correct[n], correct[0])} for n in [0, *budgets]]
    out = {"model": args.model or "material-default", "folds": 5, "test_per_fold": 16, "epochs": args.epochs,
           "lr": args.lr, "rows": rows}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"{'labelled':>8s} {'accuracy':>9s} {'95 %':>15s} {'gain (points)':>14s} {'95 %':>16s}")
    for r in rows:
        print(f"{r['labelled_photos']:8d} {r['accuracy']:9.3f} [{r['accuracy_95'][0]:.3f}, {r['accuracy_95'][1]:.3f}] "
              f"{r['gain_points']:14.1f} [{r['gain_95'][0]:+.1f}, {r['gain_95'][1]:+.1f}]")


if __name__ == "__main__":
    main()
