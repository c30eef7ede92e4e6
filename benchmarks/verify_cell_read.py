"""Issue 21: read finished verifier candidates once on a cell's fixed test part.

Each model (a bundle folder or a shipped model's name) scores the cell's 30 % test sequences
(``split_by_sequence(groups, 0.3, seed 0)``: the part of ``verify_floor.py``, the factors and the
learning curve) at its own grid and threshold: AUC with a 95 % interval over whole test sequences,
FN / FP at the bundle's calibrated threshold and the errors per outcome (the floor's ``score``).
``--recalibrated`` adds, for reference only, FN / FP at the threshold that the same rule (paper 000's
FN < 5 %, FP < 1 %) would pick on the cell's *training* part, i.e. what a user who recalibrates on
their own labelled pairs would get; the AUC does not depend on the threshold.

Follow the selection rule in docs/verify.md: a candidate is read here once, after its settings are
fixed; nothing is changed after the read.

    .venv/bin/python benchmarks/verify_cell_read.py /tmp/cellb/cell-b --models verify-default /tmp/v21/T1 \\
        --json runs/verify_cell_read.json
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from verify_floor import score  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--models", nargs="+", required=True)
    ap.add_argument("--recalibrated", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()

    from rich.console import Console
    from rich.table import Table

    import graspkit
    from graspkit.verify.data import load_pairs, split_by_sequence
    from graspkit.verify.evaluate import calibrate_threshold, evaluate_scores

    console = Console()
    loaded: dict = {}
    rows = []
    for name in args.models:
        v = graspkit.load(name, device="cpu")
        grid = v.transform.grid
        if grid not in loaded:
            pairs, _ = load_pairs(args.data, grid)
            tr, te = split_by_sequence(pairs.groups, 0.3, 0)
            loaded[grid] = (pairs.subset(tr), pairs.subset(te))
        train, test = loaded[grid]

        def scores(part) -> np.ndarray:
            return v.p_failure(v.transform.standardise(part.raw))  # the engine batches; float64

        p = scores(test)
        threshold = float(v.threshold)
        row = score(str(name), p, test.labels, test.groups, threshold, "bundle threshold", test.modes)
        if args.recalibrated:
            cal = calibrate_threshold(scores(train), train.labels)
            e = evaluate_scores(p, test.labels, cal.threshold)
            row["recalibrated_on_train_part"] = {"threshold": round(cal.threshold, 4), "fn_rate": round(e["fn_rate"], 4),
                                                 "fp_rate": round(e["fp_rate"], 4)}
        rows.append(row)
    table = Table(title=f"{args.data}: the fixed test part ({len(next(iter(loaded.values()))[1])} pairs), read once")
    for col in ("model", "AUC [95 %]", "FN", "FP", "threshold", "recalibrated FN / FP"):
        table.add_column(col)
    for r in rows:
        lo, hi = r["interval_95"]["auc"]
        rc = r.get("recalibrated_on_train_part")
        table.add_row(r["model"], f"{r['auc']:.3f} [{lo:.3f}, {hi:.3f}]", f"{r['fn_rate']:.1%}", f"{r['fp_rate']:.1%}",
                      f"{r['threshold']:.3f}", f"{rc['fn_rate']:.1%} / {rc['fp_rate']:.1%}" if rc else "")
    console.print(table)
    if args.json:
        from graspkit.io.atomic import write_json

        write_json(args.json, {"benchmark": "verify_cell_read", "issue": 21, "data": str(args.data), "rows": rows,
                               "machine": f"{platform.machine()}, {os.cpu_count()} CPU",
                               "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")})


if __name__ == "__main__":
    main()
