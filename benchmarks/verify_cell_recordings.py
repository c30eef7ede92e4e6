"""Issue 16: score verify models on the container cell's recorded physical picks.

``graspkit cell run --scenario container --record`` (or ``benchmarks/cell_bench.py --scenario
container --record``) writes OUT/recording/, every scan and the physics' truth of every pick. The
physics does not depend on the verifier, so one recorded run judges any number of models on the
same picks. For each model and each run folder: FN (failures judged successes) and FP (successes
judged failures) at the bundle's own threshold, the misses by physical outcome, and the pooled
figures with Wilson 95 % intervals. Untouched picks are not evaluated (the recording leaves their
label empty, as paper 000 leaves unlabelled the pairs where only the robot moved).

As a check of the recording, the model the run itself used (its summary's ``model``) must give
the run's own verdicts: the largest difference of ``p_failure`` against picks.jsonl is reported.

    .venv/bin/python benchmarks/verify_cell_recordings.py /tmp/c/s9 /tmp/c/s10 \\
        --models verify-default /tmp/VP2 --json runs/verify_cell_recordings.json
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import platform
from pathlib import Path

import numpy as np
from scipy.stats import binomtest


def wilson(k: int, n: int, level: float = 0.95) -> list[float] | None:
    """Wilson score interval of the proportion ``k / n``."""
    if n == 0:
        return None
    ci = binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    return [round(float(ci.low), 4), round(float(ci.high), 4)]


def confusion(p: np.ndarray, labels: np.ndarray, modes: list[str], threshold: float) -> dict:
    failed = p >= threshold
    y = labels.astype(bool)
    fn = int(np.sum(y & ~failed))
    fp = int(np.sum(~y & failed))
    missed: dict[str, int] = {}
    for m, miss in zip(modes, y & ~failed):
        if miss:
            missed[m] = missed.get(m, 0) + 1
    return {"failures": int(y.sum()), "fn": fn, "successes": int((~y).sum()), "fp": fp, "missed_by_outcome": missed}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="container run folders (each with recording/, picks.jsonl)")
    ap.add_argument("--models", nargs="+", default=["verify-default"])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()

    from rich.console import Console
    from rich.table import Table

    from graspkit.io.atomic import write_json
    from graspkit.verify.data import load_pairs
    from graspkit.verify.predict import Verifier

    for run in args.runs:
        if not (run / "recording" / "labels.csv").is_file():
            ap.error(f"{run}: no recording/labels.csv (run the container scenario with --record)")
    out: dict = {"runs": [str(r) for r in args.runs], "models": {}, "checks": {},
                 "machine": platform.node(), "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="minutes")}
    loaded: dict = {}
    for name in args.models:
        v = Verifier.load(name, device="cpu")
        per_run = {}
        for run in args.runs:
            key = (str(run), v.transform.grid)
            if key not in loaded:
                loaded[key] = load_pairs(run / "recording", v.transform.grid)[0]
            pairs = loaded[key]
            p = v.p_failure(v.transform.standardise(pairs.raw))
            per_run[str(run)] = confusion(p, pairs.labels, pairs.modes, v.threshold)
            summary = json.loads((run / "summary.json").read_text()) if (run / "summary.json").is_file() else {}
            if Path(str(summary.get("model", ""))).name == Path(name).name:
                picks = {(q["run"], q["pick"]): q for q in map(json.loads, (run / "picks.jsonl").read_text().splitlines())}
                own = np.array([picks[(int(b) // 1000, int(b) % 1000)]["p_failure"] for b in pairs.before_seq])
                out["checks"][str(run)] = {"model": name, "pairs": len(own),
                                           "max_abs_p_failure_difference": float(np.abs(own - p).max())}
        tot = {k: sum(r[k] for r in per_run.values()) for k in ("failures", "fn", "successes", "fp")}
        missed: dict[str, int] = {}
        for r in per_run.values():
            for m, c in r["missed_by_outcome"].items():
                missed[m] = missed.get(m, 0) + c
        tot.update(fn_rate=tot["fn"] / tot["failures"] if tot["failures"] else None,
                   fn_wilson=wilson(tot["fn"], tot["failures"]),
                   fp_rate=tot["fp"] / tot["successes"] if tot["successes"] else None,
                   fp_wilson=wilson(tot["fp"], tot["successes"]), missed_by_outcome=missed,
                   threshold=v.threshold)
        out["models"][name] = {"per_run": per_run, "pooled": tot}

    table = Table(title="verify models on the cell's recorded picks (FN: failures judged successes)")
    for col in ("model", *[r.name for r in args.runs], "pooled FN", "pooled FP", "misses by outcome"):
        table.add_column(col)
    for name, m in out["models"].items():
        t = m["pooled"]
        table.add_row(name, *[f"{r['fn']}/{r['failures']}, {r['fp']}/{r['successes']}" for r in m["per_run"].values()],
                      f"{t['fn']}/{t['failures']} {t['fn_wilson']}", f"{t['fp']}/{t['successes']} {t['fp_wilson']}",
                      json.dumps(t["missed_by_outcome"]))
    Console().print(table)
    for run, c in out["checks"].items():
        Console().print(f"check {run}: {c['model']} against the run's own verdicts, max |dp| {c['max_abs_p_failure_difference']:.2e}")
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
