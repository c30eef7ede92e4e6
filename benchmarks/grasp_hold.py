"""Would the model's top grasp hold? Simulated views scored by the geometry, beside the rectangle metric.

The rectangle metric compares the top grasp with the listed true grasps. Those are a sample:
a few hundred centres and 12 directions per object. So a sound grasp that lies between the
sampled ones counts as wrong. For simulated views the world is known, so this script also asks
:func:`graspkit.sim.tabletop.grasps_hold` whether each top grasp passes the checks the labels
come from: contacts in the friction cone, jaws clear, palm clear, and an opening that fits.

Each view is rendered again from the folder's ``simulation.json`` (seed, size, dressing) by
:func:`graspkit.sim.tabletop.view_scene`, which checks that the rendered RGB equals the file's, so a
folder from other code fails loudly. (``graspkit grasp eval --holds`` gives the holding share alone.)
By default (``--part unseen``) only views whose object none of the models saw are kept: not in
the train or val part of any bundle's own split, as in ``grasp_variants.py``. ``--part val`` (or
``test``) keeps instead the views of ``--data`` in that part of the split the models were trained on
(they must share it): the validation views are where extraction settings are chosen without
touching a test set.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/grasp_hold.py --data /tmp/s6j/unseen-undressed \\
        --model default=src/graspkit/models/grasp-default [--model other=DIR] [--part unseen|val|test] [--json]

Per model it prints: the rectangle accuracy; the share of top grasps that hold; how many
rectangle-wrong views hold anyway; how many rectangle-right ones do not; and the errors per object
kind. ``--json`` adds every view (its camera tilt, top grasp and both verdicts). Per view it also reports the share of the true grasps that pass the check, which is the
check's agreement with the labels.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from grasp_variants import seen_by_bundle


def split_part(models: dict[str, str], folder: Path, part: str, depth: str) -> list:
    """The views of ``folder`` in ``part`` of the split the models were all trained on: read from each
    bundle's ``split.json`` (a fine-tuned model keeps its base's objects in their parts, so its split
    cannot be made again from its folders alone), else made again from the folders its config names."""
    from graspkit.grasp.sample import find_samples, read_split_record, split_folders
    from graspkit.nn.bundle import read_config

    keys, ids = {}, {}
    for name, d in models.items():
        t = read_config(d)["training"]
        record = read_split_record(d)
        folders = t["data"] if record is None else record["folders"]
        data = tuple(str(Path(f).resolve()) for f in folders)
        keys[name] = (data, t["format"], t["split_by"], t["seed"])
        if record is not None:
            ids[name] = frozenset(record["objects"][part])
    if len(set(keys.values())) != 1 or (ids and (len(ids) != len(models) or len(set(ids.values())) != 1)):
        raise SystemExit(f"--part {part}: the models were trained on different splits: {keys}")
    data, fmt, kind, seed = next(iter(keys.values()))
    if str(folder.resolve()) not in data:
        raise SystemExit(f"--part {part}: {folder} is not one of the models' training folders {list(data)}")
    if ids:
        members = next(iter(ids.values()))
        return [r for r in find_samples(folder, fmt, depth=depth) if r.object_id in members]
    parts = split_folders(data, fmt, depth, kind, seed)
    return [r for r in parts[part] if r.files.folder.resolve().is_relative_to(folder.resolve())]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="Folder written by `graspkit grasp simulate`.")
    ap.add_argument("--model", action="append", required=True, metavar="NAME=DIR")
    ap.add_argument("--depth", default="stereo")
    ap.add_argument("--part", choices=("unseen", "val", "test"), default="unseen",
                    help="unseen: objects no model saw; val/test: that part of the models' shared split.")
    ap.add_argument("--split-of", default=None, metavar="NAME",
                    help="With --part val|test: that part of this model's split alone (the other models may "
                         "have trained on some of its views; a fine-tuned model's data is made again, so its "
                         "split differs from its base's).")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from graspkit.geometry import Grasps
    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import find_samples
    from graspkit.runtime import track
    from graspkit.sim.tabletop import SIMULATION_FILE, grasps_hold, object_kind, view_scene

    folder = Path(args.data)
    if not (folder / SIMULATION_FILE).is_file():
        raise SystemExit(f"{folder / SIMULATION_FILE}: missing; --data must be a folder written by `graspkit grasp simulate`")
    models = dict(m.split("=", 1) for m in args.model)
    if args.part == "unseen":
        seen: set[str] = set()
        for d in models.values():
            seen |= seen_by_bundle(d)
        refs = [r for r in find_samples(folder, "jacquard", depth=args.depth) if r.object_id not in seen]
    else:
        which = models if args.split_of is None else {args.split_of: models[args.split_of]}
        refs = split_part(which, folder, args.part, args.depth)

    from graspkit.grasp.train import usable_samples

    # views a predictor refuses (a sensor that lost most of the depth) are left out, and listed
    left_out, usable = [], []
    for r in refs:
        _, out = usable_samples([r.load()], args.part)
        refused = [o for o in out if o["reason"] != "no labelled grasp"]  # evaluate skips and reports those
        left_out += refused
        if not refused:
            usable.append(r)
    refs = usable
    per_model = {}
    for name, d in models.items():
        res = evaluate(GraspPredictor.load(d), refs)
        per_model[name] = {p["name"]: p for p in res.per_image}

    label_share, tilt, held = {}, {}, {name: {} for name in models}
    for ref in track(refs, "check grasps"):
        sample = ref.load()
        if sample.name not in next(iter(per_model.values())):
            continue  # no valid ground truth: evaluate skipped it
        scene = view_scene(ref.files.folder, sample.name, sample.rgb)
        label_share[sample.name] = float(grasps_hold(scene, scene.grasps).mean())
        tilt[sample.name] = round(float(np.degrees(np.arccos(-scene.T_world_camera[2, 2]))), 1)
        for name in models:
            g = per_model[name][sample.name]["grasp"]
            top = Grasps.from_arrays(*([g[k]] for k in ("x", "y", "angle", "opening", "jaw"))) if g else Grasps.empty()
            held[name][sample.name] = bool(grasps_hold(scene, top)[0]) if len(top) else False

    rows = []
    for name in models:
        views = per_model[name]
        right = {k: bool(v["correct"]) for k, v in views.items()}
        kinds, wrong_kind, fail_kind = Counter(), Counter(), Counter()
        for k, v in views.items():
            kind = object_kind(v["object_id"])
            kinds[kind] += 1
            wrong_kind[kind] += not right[k]
            fail_kind[kind] += not held[name][k]
        n = len(views)
        rows.append({
            "model": name, "n": n,
            "rectangle_accuracy": sum(right.values()) / n,
            "holds": sum(held[name].values()) / n,
            "wrong_but_holds": sum(not right[k] and held[name][k] for k in views),
            "wrong": sum(not r for r in right.values()),
            "right_but_fails": sum(right[k] and not held[name][k] for k in views),
            "per_kind": {k: {"views": kinds[k], "rectangle_wrong": wrong_kind[k], "does_not_hold": fail_kind[k]}
                         for k in sorted(kinds) if wrong_kind[k] or fail_kind[k]},
            "per_view": [{"name": k, "object_id": v["object_id"], "rectangle_right": right[k], "holds": held[name][k],
                          "camera_tilt_deg": tilt[k], "grasp": v["grasp"]} for k, v in views.items()],
        })
    shares = np.array(list(label_share.values()))
    out = {"data": str(folder), "views": len(label_share), "true_grasps_that_hold": {
        "mean": float(shares.mean()), "min": float(shares.min()), "p10": float(np.percentile(shares, 10))},
        "models": rows, "left_out": left_out}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{folder}: {len(label_share)} unseen views; true grasps that pass the check: mean "
          f"{shares.mean():.3f}, 10th percentile {np.percentile(shares, 10):.3f}")
    for o in left_out:
        print(f"left out {o['name']}: {o['reason']}")
    print("| model | rectangle accuracy | top grasp holds | wrong but holds | right but fails |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['rectangle_accuracy']:.3f} | {r['holds']:.3f} | "
              f"{r['wrong_but_holds']} of {r['wrong']} | {r['right_but_fails']} |")
    for r in rows:
        for k, v in r["per_kind"].items():
            print(f"{r['model']}: {k}: {v['views']} views, rectangle wrong {v['rectangle_wrong']}, "
                  f"does not hold {v['does_not_hold']}")


if __name__ == "__main__":
    main()
