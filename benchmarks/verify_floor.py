"""The floor every verify figure is read against (issue 21, item 2): gradient boosting on hand-counted
features of the raw difference image, trained on a cell's own labelled pairs.

Two floors, both scikit-learn's ``HistGradientBoostingClassifier`` with its defaults (nothing tuned):

* ``features``: 24 numbers per pair counted on the raw pair (difference G = after - before where
  both scans have a return, and the two validity masks): the share of cells farther / nearer than
  30, 100, 300, 600 mm; where the changed cells are (mean row and column, their spreads, the size
  of the largest connected change); validity lost and gained; mean and spread of G; the before
  range at the changed cells (the tracker's "about 20 hand-counted features", issue 21);
* ``coarse map``: the same boosting on a 16 x 10 map of the share of cells farther, nearer (|G| >
  100 mm) and with a return lost per block, the "richer floor" that the tracker saw score 0.77 on
  unseen cell-B pairs.

Beside them, the shipped ``verify-default`` is scored on the same test pairs (not trained on them).
Split by sequence (``split_by_sequence``, 70 / 30, seed 0), as ``verify train`` splits. Each figure
has a 95 % interval from 1,000 bootstrap resamples of whole test sequences. The decision threshold
of each floor is calibrated on out-of-fold scores of its training part (5 folds by sequence), as
``verify train`` calibrates on validation scores; FN / FP are then read at it on the test part.

``--blend FILE`` (a ``verify_factors.py`` JSON, whose rows keep their test-part scores) also scores
a fixed blend of the feature floor with each of those CNNs: the mean of the two test scores' ranks,
equal weights, nothing fitted; its threshold is the blend's quantile at the training part's share
of successes (the prevalence, not a fit on the test). Whether the CNN and the hand counts see
different things.

    tar xzf ../shared/cell-b/cell-b.tgz -C /tmp/cellb
    .venv/bin/python benchmarks/verify_floor.py /tmp/cellb/cell-b --json runs/verify_floor_cellb.json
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

THRESHOLDS_MM = (30.0, 100.0, 300.0, 600.0)
CHANGED_MM = 100.0
COARSE = (16, 10)  # rows x columns of the coarse map


def pair_features(raw: np.ndarray) -> np.ndarray:
    """``raw`` ``(N, 4, H, W)`` (G mm, valid before, valid after, before range mm) -> ``(N, 24)``."""
    from scipy import ndimage

    n, _, h, w = raw.shape
    out = np.zeros((n, 24), np.float64)
    rows, cols = np.mgrid[0:h, 0:w]
    for i in range(n):
        g, vb, va, rb = raw[i, 0], raw[i, 1] > 0, raw[i, 2] > 0, raw[i, 3]
        both = vb & va
        nb = max(int(both.sum()), 1)
        f = [float((g[both] > t).sum()) / nb for t in THRESHOLDS_MM]        # farther: something went
        f += [float((g[both] < -t).sum()) / nb for t in THRESHOLDS_MM]      # nearer: something came
        changed = both & (np.abs(g) > CHANGED_MM)
        if changed.any():
            r, c = rows[changed] / h, cols[changed] / w
            labels, k = ndimage.label(changed)
            largest = np.bincount(labels.ravel())[1:].max() / (h * w) if k else 0.0
            f += [r.mean(), c.mean(), r.std(), c.std(), largest, float(k), float(rb[changed].mean())]
        else:
            f += [0.0] * 7
        f += [float((vb & ~va).sum()) / (h * w), float((~vb & va).sum()) / (h * w),  # validity lost / gained
              float(vb.mean()), float(va.mean())]
        gb = g[both]
        f += [float(gb.mean()) if gb.size else 0.0, float(gb.std()) if gb.size else 0.0,
              float(np.percentile(gb, 99)) if gb.size else 0.0, float(np.percentile(gb, 1)) if gb.size else 0.0,
              float(np.abs(gb).mean()) if gb.size else 0.0]
        out[i] = f
    return out


def coarse_map(raw: np.ndarray) -> np.ndarray:
    """Per block of a 16 x 10 grid: the share of cells farther, nearer (|G| > 100 mm, both valid),
    and with a return lost, ``(N, 480)``."""
    n, _, h, w = raw.shape
    both = (raw[:, 1] > 0) & (raw[:, 2] > 0)
    maps = [(both & (raw[:, 0] > CHANGED_MM)), (both & (raw[:, 0] < -CHANGED_MM)), (raw[:, 1] > 0) & ~(raw[:, 2] > 0)]
    rb = np.linspace(0, h, COARSE[0] + 1).astype(int)
    cb = np.linspace(0, w, COARSE[1] + 1).astype(int)
    out = np.zeros((n, len(maps), COARSE[0], COARSE[1]))
    for m, changed in enumerate(maps):
        changed = changed.astype(np.float64)
        for a in range(COARSE[0]):
            for b in range(COARSE[1]):
                out[:, m, a, b] = changed[:, rb[a]:rb[a + 1], cb[b]:cb[b + 1]].mean(axis=(1, 2))
    return out.reshape(n, -1)


def out_of_fold(model_factory, X: np.ndarray, y: np.ndarray, groups: np.ndarray, folds: int = 5) -> np.ndarray:
    """Scores of each training pair by a model that did not see its sequence."""
    names = np.unique(groups)
    order = np.random.default_rng(1).permutation(len(names))
    fold_of = {names[j]: k % folds for k, j in enumerate(order)}
    fold = np.array([fold_of[g] for g in groups])
    s = np.zeros(len(y))
    for k in range(folds):
        m = model_factory().fit(X[fold != k], y[fold != k])
        s[fold == k] = m.predict_proba(X[fold == k])[:, 1]
    return s


def bootstrap(scores: np.ndarray, y: np.ndarray, groups: np.ndarray, threshold: float, n: int = 1000,
              seed: int = 0) -> dict[str, list[float]]:
    """95 % intervals of AUC, FN and FP over resamples of whole sequences."""
    from graspkit.verify.evaluate import roc_auc

    names = np.unique(groups)
    idx = {g: np.flatnonzero(groups == g) for g in names}
    rng = np.random.default_rng(seed)
    got = {"auc": [], "fn": [], "fp": []}
    for _ in range(n):
        take = np.concatenate([idx[g] for g in rng.choice(names, len(names), replace=True)])
        s, t = scores[take], y[take].astype(bool)
        if t.all() or not t.any():
            continue
        got["auc"].append(roc_auc(s, t))
        got["fn"].append(float(np.mean(s[t] < threshold)))
        got["fp"].append(float(np.mean(s[~t] >= threshold)))
    return {k: [round(float(np.percentile(v, 2.5)), 4), round(float(np.percentile(v, 97.5)), 4)] for k, v in got.items()}


def score(name: str, s_test: np.ndarray, y_test: np.ndarray, g_test: np.ndarray, threshold: float,
          how: str, modes: list[str] | None = None) -> dict:
    from graspkit.verify.evaluate import evaluate_scores

    e = evaluate_scores(s_test, y_test, threshold, modes)
    return {"model": name, "how": how, "threshold": round(threshold, 4), "auc": round(e["roc_auc"], 4),
            "fn_rate": round(e["fn_rate"], 4), "fp_rate": round(e["fp_rate"], 4), "pairs": e["pairs"],
            "failures": e["failures"], "interval_95": bootstrap(s_test, y_test, g_test, threshold),
            "per_mode": e.get("per_mode")}


def contact_sheet(pairs, idx: np.ndarray, scores: np.ndarray, threshold: float, path: Path) -> None:
    """The difference image G and the two validity masks of each pair in ``idx``, with its label,
    mode and score: what a person looks at to judge whether the outcome can be seen at all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(idx)
    fig, axes = plt.subplots(n, 3, figsize=(7.5, 2.2 * n), squeeze=False)
    for row, (i, s) in enumerate(zip(idx, scores)):
        g, vb, va = pairs.raw[i, 0], pairs.raw[i, 1], pairs.raw[i, 2]
        axes[row, 0].imshow(np.clip(g, -600, 600), cmap="coolwarm", vmin=-600, vmax=600)
        axes[row, 1].imshow(vb, cmap="gray")
        axes[row, 2].imshow(va, cmap="gray")
        truth = "failure" if pairs.labels[i] else "success"
        axes[row, 0].set_title(f"#{i} {truth} ({pairs.modes[i]}); p={s:.2f} vs {threshold:.2f}", fontsize=7, loc="left")
        for a in axes[row]:
            a.set_xticks([]), a.set_yticks([])
    axes[0, 1].set_title("valid before", fontsize=7)
    axes[0, 2].set_title("valid after", fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="a verify data folder (state tables + labels.csv), e.g. cell-B's")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--seed", type=int, default=0, help="the split's seed (verify train's default is 0)")
    ap.add_argument("--sheet", type=Path, help="PNG: a random sample of the feature floor's test errors")
    ap.add_argument("--sheet-n", type=int, default=16)
    ap.add_argument("--blend", type=Path, action="append", default=[],
                    help="a verify_factors.py JSON: blend the feature floor with each of its CNNs (ranks)")
    args = ap.parse_args()
    os.environ.setdefault("COLUMNS", "160")

    from rich.console import Console
    from rich.table import Table
    from sklearn.ensemble import HistGradientBoostingClassifier

    import graspkit
    from graspkit.verify.data import load_pairs, split_by_sequence
    from graspkit.verify.evaluate import calibrate_threshold

    console = Console()
    t0 = time.perf_counter()
    default = graspkit.load("verify-default", device="cpu", backend="onnx")
    pairs, info = load_pairs(args.data, default.transform.grid)
    tr, te = split_by_sequence(pairs.groups, 0.3, args.seed)
    y = pairs.labels
    console.print(f"{len(pairs)} labelled usable pairs ({int(y.sum())} failures), {len(np.unique(pairs.groups))} "
                  f"sequences; train {len(tr)}, test {len(te)} (by sequence, seed {args.seed})")
    rows = []
    for name, make in (("features", pair_features), ("coarse map", coarse_map)):
        X = make(pairs.raw)
        factory = lambda: HistGradientBoostingClassifier(random_state=0)  # noqa: E731 - defaults, untuned
        oof = out_of_fold(factory, X[tr], y[tr], pairs.groups[tr])
        cal = calibrate_threshold(oof, y[tr])
        model = factory().fit(X[tr], y[tr])
        s_te = model.predict_proba(X[te])[:, 1]
        rows.append(score(f"floor: boosting on {name}", s_te, y[te], pairs.groups[te], cal.threshold,
                          "trained on the train part; threshold from its out-of-fold scores",
                          [pairs.modes[i] for i in te]))
        rows[-1]["scores"] = [round(float(v), 5) for v in s_te]
        if name == "features":
            floor_scores = s_te
        if name == "features" and args.sheet:  # a random sample of the floor's errors, to judge by eye
            wrong = np.flatnonzero((s_te >= cal.threshold) != (y[te] == 1))
            pick = np.sort(np.random.default_rng(0).choice(wrong, min(args.sheet_n, len(wrong)), replace=False))
            contact_sheet(pairs, te[pick], s_te[pick], cal.threshold, args.sheet)
            console.print(f"wrote {args.sheet}: {len(pick)} of the floor's {len(wrong)} test errors, at random")
    from scipy.stats import rankdata

    for path in args.blend:
        for other in json.loads(path.read_text())["rows"]:
            if "scores" not in other:
                continue
            if other.get("groups") != pairs.groups[te].tolist():
                raise SystemExit(f"{path}: {other['model']} was scored on another test part (its groups differ)")
            cnn = np.asarray(other["scores"], float)
            blend = (rankdata(floor_scores) + rankdata(cnn)) / (2 * len(cnn))
            threshold = float(np.quantile(blend, 1 - y[tr].mean()))
            rows.append(score(f"blend: floor + {other['model']}", blend, y[te], pairs.groups[te], threshold,
                              f"mean of the two ranks ({path.name}); threshold at the training prevalence",
                              [pairs.modes[i] for i in te]))
    p = default.p_failure(default.transform.standardise(pairs.raw[te]))
    rows.append(score("verify-default (not trained on this cell)", p, y[te], pairs.groups[te], default.threshold,
                      "its own calibrated threshold", [pairs.modes[i] for i in te]))
    t = Table(title=f"verify floor on {args.data} (test part: {len(te)} pairs of "
                    f"{len(np.unique(pairs.groups[te]))} sequences)")
    for col in ("model", "AUC [95 %]", "FN [95 %]", "FP [95 %]", "threshold"):
        t.add_column(col)
    for r in rows:
        iv = r["interval_95"]
        t.add_row(r["model"], f"{r['auc']:.3f} [{iv['auc'][0]:.3f}, {iv['auc'][1]:.3f}]",
                  f"{r['fn_rate']:.1%} [{iv['fn'][0]:.1%}, {iv['fn'][1]:.1%}]",
                  f"{r['fp_rate']:.1%} [{iv['fp'][0]:.1%}, {iv['fp'][1]:.1%}]", f"{r['threshold']:.3f}")
    console.print(t)
    pm = Table(title="errors per outcome and nuisance (test part)")
    for col in ("mode", "pairs", *[r["model"].split(" (")[0] for r in rows]):
        pm.add_column(col)
    for mode in sorted(rows[0]["per_mode"] or {}):
        cells = [(r["per_mode"] or {}).get(mode, {}) for r in rows]
        pm.add_row(mode, str(cells[0].get("pairs")), *[f"{c.get('error_rate', float('nan')):.1%}" for c in cells])
    console.print(pm)
    import sklearn

    report = {"benchmark": "verify_floor", "issue": 21, "data": str(args.data), "load": info.to_dict(),
              "split": {"by": "sequence", "test_fraction": 0.3, "seed": args.seed, "train": len(tr), "test": len(te)},
              "rows": rows, "seconds": round(time.perf_counter() - t0, 1),
              "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "machine": f"{platform.machine()}, {os.cpu_count()} CPU", "sklearn": sklearn.__version__}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
        console.print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
