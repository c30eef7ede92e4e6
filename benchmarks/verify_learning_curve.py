"""Issue 21, items 1 and 4: what N labelled pairs of a new cell buy, fine-tuned from the shipped
default (``--init``) and trained from scratch, on one fixed test part.

The cell's pairs are split once by sequence (``split_by_sequence``, 30 % test, seed 0: the split
``verify train`` and ``benchmarks/verify_floor.py`` use, so the figures sit beside the floor's).
For each N, whole training sequences are drawn at random (seed ``--draw-seed``) until N pairs are
in; ``train_verifier`` trains on them (its own validation part calibrates the threshold, as
``verify train`` does; its internal test part is kept to one sequence) and the model is scored on
the fixed test part: AUC, and FN / FP at its calibrated threshold.

Both arms use the grid, channels and network of `--init` (default: the shipped verify-default, 80 x 96), so they differ only in
the starting weights (and the standardisation: the fine-tuned one keeps the default's).

    tar xzf ../shared/cell-b/cell-b.tgz -C /tmp/cellb
    .venv/bin/python benchmarks/verify_learning_curve.py /tmp/cellb/cell-b --sizes 250 500 1000 2000 4000 \\
        --json runs/verify_curve.json
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import time
from pathlib import Path

import numpy as np


def draw_sequences(groups: np.ndarray, idx: np.ndarray, n: int, seed: int) -> np.ndarray:
    """Indices (a subset of ``idx``) of whole sequences drawn at random until at least ``n`` pairs."""
    names = np.unique(groups[idx])
    order = np.random.default_rng(seed).permutation(len(names))
    take, count = [], 0
    for j in order:
        members = idx[groups[idx] == names[j]]
        take.append(members)
        count += len(members)
        if count >= n:
            break
    return np.sort(np.concatenate(take))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="the new cell's verify data folder (state tables + labels.csv)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[250, 500])
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--draw-seed", type=int, default=0)
    ap.add_argument("--init", default="verify-default",
                    help="the bundle the fine-tuned arm starts from (a folder or a shipped model's name)")
    ap.add_argument("--arms", nargs="+", default=["init", "scratch"], choices=["init", "scratch"])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()


    from rich.console import Console
    from rich.table import Table

    import graspkit
    from graspkit.verify.data import load_pairs, split_by_sequence
    from graspkit.verify.evaluate import evaluate_scores
    from graspkit.verify.train import TrainSettings, load_warm_start, train_verifier

    console = Console()
    t0 = time.perf_counter()
    default = graspkit.load(args.init, device="cpu")
    grid = default.transform.grid
    pairs, _ = load_pairs(args.data, grid)
    tr, te = split_by_sequence(pairs.groups, 0.3, 0)
    test = pairs.subset(te)
    hp = {k: v for k, v in default.config.architecture.hparams.items() if k not in ("in_channels", "height", "width")}
    rows = []
    for n in args.sizes:
        sub = pairs.subset(draw_sequences(pairs.groups, tr, n, args.draw_seed))
        for arm in [f"fine-tuned from {args.init}" if a == "init" else "from scratch" for a in args.arms]:
            init = load_warm_start(args.init) if arm.startswith("fine") else None
            settings = TrainSettings(epochs=args.epochs, seed=0, context=default.transform.context,
                                     test_fraction=0.05, init=args.init if init else None)
            t = time.perf_counter()
            out = train_verifier(sub, grid, None if init else hp, settings, device="cpu", init=init)
            import torch

            out.model.eval()
            with torch.no_grad():
                x = torch.from_numpy(out.transform.standardise(test.raw))
                logits = torch.cat([out.model(x[i:i + 256]).reshape(-1) for i in range(0, len(x), 256)])
            p = torch.sigmoid(logits.double()).numpy()
            e = evaluate_scores(p, test.labels, out.threshold)
            rows.append({"pairs": len(sub), "sequences": int(len(np.unique(sub.groups))), "arm": arm,
                         "auc": round(e["roc_auc"], 4), "fn_rate": round(e["fn_rate"], 4),
                         "fp_rate": round(e["fp_rate"], 4), "threshold": round(out.threshold, 4),
                         "seconds": round(time.perf_counter() - t, 1)})
            console.print(rows[-1])
    table = Table(title=f"verify on {args.data}: N labelled pairs -> the fixed test part ({len(test)} pairs)")
    for col in ("labelled pairs", "arm", "AUC", "FN", "FP", "train s"):
        table.add_column(col)
    for r in rows:
        table.add_row(f"{r['pairs']} ({r['sequences']} seq.)", r["arm"], f"{r['auc']:.3f}", f"{r['fn_rate']:.1%}",
                      f"{r['fp_rate']:.1%}", str(r["seconds"]))
    console.print(table)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "benchmark": "verify_learning_curve", "issue": 21, "data": str(args.data), "test_pairs": len(test),
            "epochs": args.epochs, "draw_seed": args.draw_seed, "init": args.init, "rows": rows,
            "seconds": round(time.perf_counter() - t0, 1), "machine": f"{platform.machine()}, {os.cpu_count()} CPU",
            "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}, indent=2) + "\n")


if __name__ == "__main__":
    main()
