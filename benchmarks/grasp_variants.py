"""Is a faster grasp network as accurate as the reference? Trained bundles, scored on the same images.

Issue 4 asks for a variant "faster at equal accuracy" than GR-ConvNet. Equal accuracy needs the
same training data and schedule for both networks and the same test images, so this script takes
trained bundles and scores every one of them on:

- each ``--sim`` folder (freshly simulated scenes), keeping only the views whose object none of the
  models saw: the ``train`` and ``val`` parts of each bundle's own object-wise split, read from its
  ``split.json`` or, for bundles older than that file, recomputed from its ``training`` config
  (``graspkit.grasp.sample.bundle_seen_objects``);
- each ``--real FORMAT=PATH`` set (Cornell / Jacquard samples; no model trains on them).

The first ``--model`` is the reference. Each other model is compared with it image by image: the
images only one of the two gets right decide, so it prints those counts, an exact two-sided
binomial (sign) test on them and a 95 % interval of the accuracy difference. It also times the
forward pass of each network on one ``1x4xSxS`` input (eager torch, ``--threads`` threads).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/grasp_variants.py \\
        --model ref=/tmp/s7/ref2 --model lean=/tmp/s7/lean2 \\
        --sim /tmp/s6j/unseen-undressed --sim /tmp/s6j/unseen-dressed \\
        --real cornell=../shared/realdata/cornell --real jacquard=../shared/realdata/jacquard [--json]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from grasp_forward import median_ms


def seen_by_bundle(folder: str) -> set[str]:
    """Object ids in the train and val parts of the split the bundle in ``folder`` was trained on."""
    from graspkit.grasp.sample import bundle_seen_objects

    try:
        return bundle_seen_objects(folder)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None


def paired(ref: dict[str, bool], other: dict[str, bool]) -> dict:
    """Image-by-image comparison: discordant counts, sign-test p-value, 95 % Wald interval of the
    accuracy difference (other - reference)."""
    from scipy.stats import binomtest

    names = sorted(ref)
    n = len(names)
    only_ref = sum(ref[k] and not other[k] for k in names)
    only_other = sum(other[k] and not ref[k] for k in names)
    d = (only_other - only_ref) / n
    se = math.sqrt(max(only_ref + only_other - n * d * d, 0.0)) / n
    p = binomtest(only_other, only_ref + only_other).pvalue if only_ref + only_other else 1.0
    return {"n": n, "only_reference_right": only_ref, "only_this_right": only_other,
            "difference": d, "ci95": [d - 1.96 * se, d + 1.96 * se], "p_sign_test": p}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", action="append", required=True, metavar="NAME=DIR",
                    help="A trained bundle; the first is the reference.")
    ap.add_argument("--sim", action="append", default=[], help="Simulated scenes (Jacquard layout).")
    ap.add_argument("--real", action="append", default=[], metavar="FORMAT=PATH")
    ap.add_argument("--depth", default="stereo", help="Jacquard depth of the --sim sets.")
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--threads", type=int, default=2, help="Torch threads for the forward timing.")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import torch

    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.model import count_parameters
    from graspkit.grasp.sample import find_samples
    from graspkit.nn.bundle import load_bundle

    models = dict(m.split("=", 1) for m in args.model)
    if len(models) != len(args.model):
        raise SystemExit("--model names must be unique")
    seen: set[str] = set()
    for folder in models.values():
        seen |= seen_by_bundle(folder)

    sets = {}
    for d in args.sim:
        refs = find_samples(d, "jacquard", depth=args.depth)
        sets[f"sim:{Path(d).name}"] = [r for r in refs if r.object_id not in seen]
    for r in args.real:
        fmt, path = r.split("=", 1)
        if f"real:{fmt}" in sets:
            raise SystemExit(f"--real {fmt} given twice")
        sets[f"real:{fmt}"] = find_samples(path, fmt)

    x = torch.randn(1, 4, args.size, args.size)
    rows = []
    for name, folder in models.items():
        net = load_bundle(folder).model.eval()
        torch.set_num_threads(args.threads)
        with torch.no_grad():
            ms = median_ms(lambda: net(x), args.repeats)
        torch.set_num_threads(1)
        predictor = GraspPredictor.load(folder, threads=1)
        row = {"model": name, "dir": folder, "parameters": count_parameters(net),
               f"forward_ms_{args.threads}t": round(ms, 2), "sets": {}}
        for set_name, refs in sets.items():
            res = evaluate(predictor, refs)
            row["sets"][set_name] = {"accuracy": res.accuracy, "n": res.n,
                                     "correct": {p["name"]: bool(p["correct"]) for p in res.per_image}}
        rows.append(row)

    ref = rows[0]
    for row in rows[1:]:
        row["vs_reference"] = {s: paired(ref["sets"][s]["correct"], row["sets"][s]["correct"]) for s in sets}
        all_ref = {f"{s}/{k}": v for s in sets for k, v in ref["sets"][s]["correct"].items()}
        all_row = {f"{s}/{k}": v for s in sets for k, v in row["sets"][s]["correct"].items()}
        row["vs_reference"]["all"] = paired(all_ref, all_row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    names = list(sets)
    print("| model | parameters | forward ms | " + " | ".join(f"{s} (n)" for s in names) + " |")
    print("|---" * (3 + len(names)) + "|")
    for r in rows:
        accs = [f"{r['sets'][s]['accuracy']:.3f} ({r['sets'][s]['n']})" for s in names]
        print(f"| {r['model']} | {r['parameters']:,} | {r[f'forward_ms_{args.threads}t']} | " + " | ".join(accs) + " |")
    for r in rows[1:]:
        for s, c in r["vs_reference"].items():
            print(f"{r['model']} vs {ref['model']} on {s}: only reference right {c['only_reference_right']}, "
                  f"only {r['model']} right {c['only_this_right']} of {c['n']}; difference {c['difference']:+.3f} "
                  f"(95 % CI {c['ci95'][0]:+.3f} to {c['ci95'][1]:+.3f}), sign test p = {c['p_sign_test']:.3f}")


if __name__ == "__main__":
    main()
