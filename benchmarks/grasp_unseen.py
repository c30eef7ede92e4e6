"""Rectangle-metric accuracy on freshly simulated scenes whose objects the model never saw.

The object-wise test parts of the training folders hold only 90 images (one image = 1.1 pp). This
script scores a larger set: scenes of a new seed, keeping only those whose object is in neither the
``train`` nor the ``val`` part of the model's own object-wise split (procedural objects of a new
seed are always new; YCB objects count only when the training split put them in ``test``).

    graspkit --seed 9 grasp simulate --scenes 400 --out /tmp/grasp-unseen/undressed --no-dressing
    graspkit --seed 9 grasp simulate --scenes 400 --out /tmp/grasp-unseen/dressed
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/grasp_unseen.py --data /tmp/grasp-unseen/undressed \\
        --train-data /tmp/grasp-data/sim2 --train-data /tmp/grasp-data2/sim4 [--model DIR] [--views 4]

Without ``--train-data`` the model's own ``split.json`` (written by ``grasp train``) says what it
saw. With it, the split is recomputed exactly as ``grasp train`` makes it (``graspkit.grasp.sample.seen_objects``: ``split_folders`` over
the union of the training folders, seed ``--split-seed``). To score two models trained on different
folders on the same views, name the other model with ``--also-unseen-by BUNDLE`` (or its folders,
``DIR,DIR``): views whose object that split saw are dropped too. Prints JSON, with the errors per object kind (YCB
objects by name, procedural ones by shape).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="New simulated scenes (Jacquard layout).")
    ap.add_argument("--train-data", action="append", default=None,
                    help="The model's training folders (default: the split stored in the model's split.json).")
    ap.add_argument("--model", default=None)
    ap.add_argument("--depth", default="stereo")
    ap.add_argument("--views", type=int, default=None)
    ap.add_argument("--split-seed", type=int, default=0)
    ap.add_argument("--also-unseen-by", action="append", default=[], metavar="BUNDLE|DIR[,DIR...]",
                    help="Another model (its bundle folder) or its training folders: keep only views unseen "
                         "by its split too.")
    args = ap.parse_args()

    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor, resolve_model_dir
    from graspkit.grasp.sample import bundle_seen_objects, find_samples, seen_objects
    from graspkit.nn.bundle import CONFIG
    from graspkit.sim.tabletop import object_kind

    def seen_by(spec: str | list[str]) -> set[str]:
        if isinstance(spec, str) and (Path(spec) / CONFIG).is_file():
            return bundle_seen_objects(spec)
        folders = spec.split(",") if isinstance(spec, str) else spec
        return seen_objects(folders, "jacquard", args.depth, args.split_seed)

    seen = seen_by(args.train_data) if args.train_data else bundle_seen_objects(resolve_model_dir(args.model))
    for other in args.also_unseen_by:
        seen |= seen_by(other)
    refs = find_samples(args.data, "jacquard", depth=args.depth)
    unseen = [r for r in refs if r.object_id not in seen]
    predictor = GraspPredictor.load(args.model, views=args.views)
    res = evaluate(predictor, unseen)
    out = res.to_dict()
    per_image = out.pop("per_image")
    ycb = [p for p in per_image if p["object_id"].startswith("ycb-")]
    out.update(model=str(args.model or "default"), views=predictor.views, data=args.data, scenes=len(refs),
               unseen_images=len(unseen), seen_objects_excluded=len(refs) - len(unseen),
               ycb_images=len(ycb), ycb_accuracy=(sum(p["correct"] for p in ycb) / len(ycb)) if ycb else None,
               also_unseen_by=args.also_unseen_by)
    kinds, wrong = Counter(), Counter()
    for p in per_image:
        kind = object_kind(p["object_id"])
        kinds[kind] += 1
        wrong[kind] += not p["correct"]
    out["wrong_per_kind"] = {k: f"{wrong[k]}/{kinds[k]}" for k in sorted(kinds, key=lambda k: (-wrong[k], k)) if wrong[k]}
    out["images_per_shape"] = {k: kinds[k] for k in sorted(kinds) if not k.startswith("ycb-")}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
