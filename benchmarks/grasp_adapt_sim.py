"""Choosing a fine-tuning recipe on simulation, not on the real images (issue 19, item 4).

The k-fold fine-tuning on the visible Cornell images (benchmarks/grasp_kfold.py) may use only a
recipe fixed before it runs. This script is where such a recipe is chosen: a simulated "user's
camera" whose views the bundle did not train on (structured-light, varied-RGB views of seed 11:
`graspkit --seed 11 grasp simulate --n 300 --out ADAPT_SL --sensor structured-light --rgb varied`,
a seed no candidate is chosen on; objects unseen by the bundle's split), labelled as a person labels a real image: ``--keep``
grasps per view (Cornell has about 5 rectangles per image against the simulator's hundreds). For
each recipe and each number of labelled views ``n`` the bundle is fine-tuned on ``n`` views of the
first ``--pool`` and scored on the remaining views (all their labels, rectangle metric), ``--repeats``
times with other draws; the gain is the paired difference to the bundle as shipped, with a 95 %
bootstrap interval over test views. Nothing here reads a real image; the models are thrown away.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/grasp_adapt_sim.py --data ADAPT_SL [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from dataclasses import replace

import numpy as np
import torch
from bootstrap_ci import interval

#: name -> (learning rate, epochs); "kfold" is the recipe benchmarks/grasp_kfold.py was first run with
RECIPES = {"kfold": (1e-4, 12), "gentle": (3e-5, 12), "short": (1e-4, 4)}


def sparse(sample, keep: int, rng: np.random.Generator):
    """The sample with ``keep`` of its labelled grasps (one jaw size each), as a person would draw them."""
    g = sample.grasps
    if keep <= 0 or len(g) <= keep:  # keep 0: every label (the simulator's dense labelling, a control)
        return sample
    return replace(sample, grasps=g[np.sort(rng.choice(len(g), keep, replace=False))])


def main() -> None:
    from graspkit.geometry import top_grasp_correct
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.inference import resolve_model_dir
    from graspkit.grasp.sample import bundle_seen_objects, find_samples
    from graspkit.grasp.train import TrainConfig, fine_tune_samples, usable_samples

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--data", required=True)
    ap.add_argument("--budgets", default="5,15")
    ap.add_argument("--keep", type=int, default=5)
    ap.add_argument("--pool", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--recipes", default=",".join(RECIPES))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    base = GraspPredictor.load(args.model, device="cpu", backend="torch")
    seen = bundle_seen_objects(resolve_model_dir(args.model))
    refs = sorted((r for r in find_samples(args.data, "jacquard", depth="stereo") if r.object_id not in seen),
                  key=lambda r: r.name)
    samples, _ = usable_samples([r.load() for r in refs], "all")
    pool, test = samples[:args.pool], samples[args.pool:]

    def score(predictor) -> np.ndarray:
        return np.array([top_grasp_correct(predictor.predict(s.rgb, s.depth).grasps, s.grasps) for s in test], float)

    shipped = score(base)
    budgets = [int(b) for b in args.budgets.split(",")]
    rows = []
    for name in args.recipes.split(","):
        lr, epochs = RECIPES[name]
        for n in budgets:
            gains = []
            for rep in range(args.repeats):
                rng = np.random.default_rng([rep, n])
                chosen = [sparse(pool[i], args.keep, rng) for i in rng.choice(len(pool), n, replace=False)]
                net = copy.deepcopy(base.engine.model)
                cfg = TrainConfig(data=[args.data], epochs=epochs, lr=lr, batch_size=4, seed=rep)
                fine_tune_samples(net, base.transform, chosen, cfg)

                def run(x, net=net):
                    with torch.no_grad():
                        return {k: v.numpy() for k, v in net(torch.from_numpy(x)).items()}

                gains.append(score(GraspPredictor(transform=base.transform, extraction=base.extraction, run=run)) - shipped)
            gain = np.mean(gains, axis=0)
            rows.append({"recipe": name, "lr": lr, "epochs": epochs, "labelled_views": n,
                         "gain_points": float(100 * gain.mean()), "gain_95": interval(gain, scale=100)})
            print(f"{name:7s} n {n:3d}: {rows[-1]['gain_points']:+.1f} points", file=sys.stderr)
    out = {"model": args.model or "grasp-default", "data": args.data, "test_views": len(test),
           "shipped_accuracy": float(shipped.mean()), "keep": args.keep, "repeats": args.repeats, "rows": rows}
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"shipped {out['shipped_accuracy']:.3f} on {len(test)} test views")
    for r in rows:
        print(f"{r['recipe']:7s} lr {r['lr']:.0e} {r['epochs']:2d} ep  n {r['labelled_views']:3d}: "
              f"{r['gain_points']:+.1f} [{r['gain_95'][0]:+.1f}, {r['gain_95'][1]:+.1f}]")


if __name__ == "__main__":
    main()
