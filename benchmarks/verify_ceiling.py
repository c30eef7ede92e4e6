"""Issue 21: how many of a cell's pairs show their outcome at all, judged by eye, blind.

Draws N failures and N successes at random from the cell's test part (the fixed split), shuffles
them and draws blind sheets (``sheet-K.png``: per pair the difference image G, the before range
image and the validity changes; the title is only a number). A person writes one verdict per number
into a JSON file, ``{"3": "failure", "4": "success", ...}`` ("failure" = a sign of a failed pick can
be seen: the parcel still there or moved, something fallen in view, a neighbour gone; "success" =
the scans show a clean removal and nothing else), and only then runs ``--judge`` with it, which opens
the key (``key.json``, written beside the sheets) and reports the share of failures that look like
successes (no model can catch those from the scans) and of successes that look like failures, with
95 % intervals, per outcome.

    .venv/bin/python benchmarks/verify_ceiling.py /tmp/cellb/cell-b --out runs/ceiling --n 24
    # look at runs/ceiling/sheet-*.png, write runs/ceiling/verdicts.json, then:
    .venv/bin/python benchmarks/verify_ceiling.py /tmp/cellb/cell-b --out runs/ceiling --judge runs/ceiling/verdicts.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

PER_SHEET = 8


def draw(out: Path, pairs, idx: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for k in range(0, len(idx), PER_SHEET):
        chunk = idx[k:k + PER_SHEET]
        fig, axes = plt.subplots(len(chunk), 3, figsize=(8.0, 2.3 * len(chunk)), squeeze=False)
        for row, i in enumerate(chunk):
            g, vb, va, rb = pairs.raw[i]
            axes[row, 0].imshow(np.clip(g, -600, 600), cmap="coolwarm", vmin=-600, vmax=600)
            axes[row, 1].imshow(np.where(vb > 0, rb, np.nan), cmap="viridis", vmin=500, vmax=7000)
            change = (vb > 0).astype(int) - (va > 0).astype(int)  # +1 lost, -1 gained
            axes[row, 2].imshow(change, cmap="PiYG", vmin=-1, vmax=1)
            axes[row, 0].set_title(f"#{k + row}  G (red: farther, blue: nearer)", fontsize=7, loc="left")
            axes[row, 1].set_title("before range", fontsize=7)
            axes[row, 2].set_title("return lost (pink) / gained (green)", fontsize=7)
            for a in axes[row]:
                a.set_xticks([]), a.set_yticks([])
        fig.tight_layout()
        fig.savefig(out / f"sheet-{k // PER_SHEET}.png", dpi=100)
        plt.close(fig)


def wilson(k: int, n: int) -> list[float]:
    if n == 0:
        return [0.0, 1.0]
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return [round(float(ci.low), 3), round(float(ci.high), 3)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--n", type=int, default=24, help="failures and successes each")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--judge", type=Path, help="the verdicts JSON; reads the key and reports")
    args = ap.parse_args()
    key_path = args.out / "key.json"
    if args.judge:
        key = json.loads(key_path.read_text())
        verdicts = json.loads(args.judge.read_text())
        missing = [k for k in key if k not in verdicts]
        if missing:
            raise SystemExit(f"{args.judge}: no verdict for pairs {', '.join(missing[:10])}")
        rows: dict = {}
        for k, item in key.items():
            truth, mode = item["truth"], item["mode"].split("+")[0]
            seen = verdicts[k] == truth
            for name in (truth, f"{truth}: {mode}"):
                r = rows.setdefault(name, {"pairs": 0, "outcome_not_seen": 0})
                r["pairs"] += 1
                r["outcome_not_seen"] += int(not seen)
        for r in rows.values():
            r["share_not_seen"] = round(r["outcome_not_seen"] / r["pairs"], 3)
            r["interval_95"] = wilson(r["outcome_not_seen"], r["pairs"])
        result = {"verdicts": str(args.judge), "rows": rows}
        (args.out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
        for name, r in sorted(rows.items()):
            print(f"{name:40s} {r['outcome_not_seen']:3d} / {r['pairs']:3d} not seen ({r['share_not_seen']:.1%}, "
                  f"95 % {r['interval_95']})")
        return

    from graspkit import load
    from graspkit.verify.data import load_pairs, split_by_sequence

    grid = load("verify-default", device="cpu").transform.grid
    pairs, _ = load_pairs(args.data, grid)
    _, te = split_by_sequence(pairs.groups, 0.3, 0)
    rng = np.random.default_rng(args.seed)
    fail, succ = te[pairs.labels[te] == 1], te[pairs.labels[te] == 0]
    pick = np.concatenate([rng.choice(fail, args.n, replace=False), rng.choice(succ, args.n, replace=False)])
    pick = pick[rng.permutation(len(pick))]
    args.out.mkdir(parents=True, exist_ok=True)
    draw(args.out, pairs, pick)
    key = {str(k): {"pair": f"{pairs.before_seq[i]}->{pairs.after_seq[i]}", "truth": "failure" if pairs.labels[i] else "success",
                    "mode": pairs.modes[i]} for k, i in enumerate(pick)}
    key_path.write_text(json.dumps(key, indent=2) + "\n")
    print(f"wrote {len(pick)} pairs on {(len(pick) + PER_SHEET - 1) // PER_SHEET} sheets in {args.out} (key: {key_path}; "
          f"do not open it before judging)")


if __name__ == "__main__":
    main()
