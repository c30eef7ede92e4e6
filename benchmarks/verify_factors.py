"""Issue 21, item 1: which factors make the verifier learn a new cell poorly, one run per factor.

Every variant trains the CNN on the new cell's training part (``split_by_sequence``, 30 % test,
seed 0: the split of ``verify train``, ``verify_floor.py`` and ``verify_learning_curve.py``) and is
scored once on the fixed test part: AUC with a 95 % interval over whole test sequences (the floor's
bootstrap), FN / FP at the threshold calibrated on the run's own validation sequences, and the
errors per outcome. The baseline is the shipped default's recipe from scratch (its 80 x 96 grid
over pitch -25..45 deg, 4 channels, network, 12 epochs, mirroring on, no class weights); each
variant changes one thing:

- ``coarse``: a 40 x 48 grid (2 deg yaw x 1.5 deg pitch cells); ``fine``: 80 x 140 (0.5 deg pitch,
  the new cell's own row spacing is 0.45-0.6 deg);
- ``tall``: the pitch range -25..65 deg at the baseline's row spacing (80 x 128): the new cell's
  rows reach 64 deg and the baseline drops those above 45;
- ``no-context``: the paper's 3 channels (G and the two validity masks);
- ``no-augment``: no left-right mirroring; ``balance``: failures weighted successes / failures;
- ``long``: 30 epochs instead of 12;
- ``init``: fine-tuned from verify-default (the baseline's grid and network; already in the
  learning curve, repeated here so every factor sits in one table);
- ``pool-head``: the baseline's convolutions with a global average + max pooling head instead of the
  flatten (``head: pool``, graspkit's addition to the paper's family: 113 k instead of 623 k
  parameters, position-independent); ``pool-long``: the same for 30 epochs (training length on the
  best of the one-factor variants);
- ``searched``: the member ``--hparams FILE`` names (the best of the Hyperband search on the same
  training part, ``benchmarks/verify_search_cellb.sh``), on the paper's 3 channels as searched.

Registration (scanner pose drift) needs no training run; ``--registration`` measures it: for each
success pair without the arm in view, the integer row / column shift of the after scan (-1..1)
that minimises the median |after - before| on the scanner's own grid.

    tar xzf ../shared/cell-b/cell-b.tgz -C /tmp/cellb
    .venv/bin/python benchmarks/verify_factors.py /tmp/cellb/cell-b --variants base coarse fine \\
        --json runs/verify_factors_1.json
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from verify_floor import score  # noqa: E402  (the floor's scoring and bootstrap, so figures compare)

#: variant -> (grid changes, settings changes); "init" fine-tunes verify-default
VARIANTS = {
    "base": ({}, {}),
    "coarse": ({"width": 40, "height": 48}, {}),
    "fine": ({"width": 80, "height": 140}, {}),
    "tall": ({"height": 128, "pitch_max": 65.0}, {}),
    "no-context": ({}, {"context": False}),
    "no-augment": ({}, {"augment": False}),
    "balance": ({}, {"balance": True}),
    "long": ({}, {"epochs": 30}),
    "init": ({}, {"init": "verify-default"}),
    "pool-head": ({}, {}),
    "pool-long": ({}, {"epochs": 30}),
    "searched": ({}, {"context": False}),
}


def registration(folder: Path) -> dict:
    """Best integer shift of after vs before for success pairs without the arm (see the docstring)."""
    from graspkit.io.container_scans import NO_RETURN_MM, read_pick_labels, read_state_table
    from graspkit.verify.data import find_tables

    states = {}
    for path in find_tables(folder):
        for s in read_state_table(path):
            states[s.seq_num] = s.distances.reshape(s.n_rows, -1).astype(np.float64)
    shifts: Counter = Counter()
    medians = []
    for lab in read_pick_labels(folder / "labels.csv"):
        if lab.label != 0 or "arm" in lab.mode or lab.before_seq not in states or lab.after_seq not in states:
            continue
        a, b = states[lab.before_seq], states[lab.after_seq]
        if a.shape != b.shape:
            continue
        best = None
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                aa = a[2:-2, 2:-2]
                bb = np.roll(np.roll(b, dr, 0), dc, 1)[2:-2, 2:-2]
                both = (aa < NO_RETURN_MM) & (bb < NO_RETURN_MM)
                m = float(np.median(np.abs(bb - aa)[both]))
                if best is None or m < best[0]:
                    best = (m, dr, dc)
        shifts[f"{best[1]},{best[2]}"] += 1
        medians.append(best[0])
    return {"pairs": int(sum(shifts.values())), "best_shift_rows_cols": dict(shifts),
            "median_abs_difference_mm": float(np.median(medians)) if medians else None}


def projection_check(folder: Path, grid) -> dict:
    """Scans stored with one pitch per point: how far the pitches vary within a row, and in how many
    cells the k-d tree projection differs from the per-row (rectilinear) one."""
    from graspkit.io.container_scans import read_state_table
    from graspkit.verify.data import find_tables
    from graspkit.verify.range_image import nearest_sample_map, rectilinear_sample_map

    scans = per_point = 0
    spread, differ, cells = [], 0, 0
    for path in find_tables(folder):
        for s in read_state_table(path):
            scans += 1
            if s.pitches.size == s.n_rows:
                continue
            per_point += 1
            pg = s.pitch_grid
            spread.append(float(np.max(np.ptp(pg, axis=1))))
            a, ca = nearest_sample_map(s.yaw_grid.ravel(), pg.ravel(), grid)
            b, cb = rectilinear_sample_map(s.yaws, pg.mean(axis=1), grid)
            both = ca & cb
            differ += int(np.sum(s.distances.ravel()[a][both] != s.distances.ravel()[b][both]) + np.sum(ca != cb))
            cells += int(both.sum())
    return {"scans": scans, "per_point_pitch_scans": per_point,
            "largest_pitch_spread_in_a_row_deg": max(spread) if spread else None,
            "cells_differing_kdtree_vs_per_row": differ, "covered_cells": cells}


def by_pitch_form(p: np.ndarray, test) -> dict:
    """AUC on the test sequences stored with one pitch per row and with one per point (cell B's
    README: even- and odd-numbered files)."""
    from graspkit.verify.evaluate import roc_auc

    odd = np.array([int("".join(c for c in Path(g).stem if c.isdigit()) or 0) % 2 == 1 for g in test.groups])
    return {f"{name}_files": {"pairs": int(m.sum()), "auc": round(roc_auc(p[m], test.labels[m]), 4)}
            for name, m in (("odd", odd), ("even", ~odd)) if m.any() and len(np.unique(test.labels[m])) == 2}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="the new cell's verify data folder (state tables + labels.csv)")
    ap.add_argument("--variants", nargs="+", default=["base"], choices=sorted(VARIANTS))
    ap.add_argument("--registration", action="store_true", help="also measure the before/after registration")
    ap.add_argument("--projection", action="store_true", help="also compare per-point and per-row projections")
    ap.add_argument("--hparams", help="the member of the 'searched' variant (a JSON file or inline JSON)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()

    import torch
    from rich.console import Console
    from rich.table import Table

    import graspkit
    from graspkit.verify.data import load_pairs, split_by_sequence
    from graspkit.verify.search import read_hparams
    from graspkit.verify.train import TrainSettings, load_warm_start, predict_scores, train_verifier

    console = Console()
    t0 = time.perf_counter()
    default = graspkit.load("verify-default", device="cpu")
    base_grid = default.transform.grid
    hp = {k: v for k, v in default.config.architecture.hparams.items() if k not in ("in_channels", "height", "width")}
    if "searched" in args.variants and not args.hparams:
        ap.error("the searched variant needs --hparams FILE")
    loaded: dict = {}
    rows = []
    for name in args.variants:
        grid_change, settings_change = VARIANTS[name]
        grid = replace(base_grid, **grid_change)
        if grid not in loaded:
            pairs, _ = load_pairs(args.data, grid)
            tr, te = split_by_sequence(pairs.groups, 0.3, 0)
            loaded[grid] = (pairs.subset(tr), pairs.subset(te))
        train, test = loaded[grid]
        init = load_warm_start(settings_change["init"]) if "init" in settings_change else None
        settings = replace(TrainSettings(epochs=12, seed=0, context=True, test_fraction=0.05), **settings_change)
        t = time.perf_counter()
        torch.manual_seed(0)
        member = read_hparams(args.hparams) if name == "searched" else {**hp, "head": "pool"} if name in ("pool-head", "pool-long") else hp
        out = train_verifier(train, grid, None if init else member, settings, device="cpu", init=init)
        p = predict_scores(out.model, out.transform.standardise(test.raw)).astype(np.float64)
        row = score(name, p, test.labels, test.groups, out.threshold, f"{grid.width} x {grid.height} cells, pitch "
                    f"{grid.pitch_min:g}..{grid.pitch_max:g}; {settings_change or 'baseline'}", test.modes)
        row.update(scores=[round(float(v), 5) for v in p], groups=test.groups.tolist(), train_pairs=len(train), best_epoch=out.fit.best_epoch, hparams=None if init else member,
                   seconds=round(time.perf_counter() - t, 1))
        rows.append(row)
        console.print({k: row[k] for k in ("model", "auc", "fn_rate", "fp_rate", "interval_95", "seconds")})
        console.print({"by_pitch_form": by_pitch_form(p, test)})
    table = Table(title=f"verify factors on {args.data} (fixed test part)")
    for col in ("variant", "input / change", "AUC [95 %]", "FN", "FP", "train s"):
        table.add_column(col)
    for r in rows:
        lo, hi = r["interval_95"]["auc"]
        table.add_row(r["model"], r["how"], f"{r['auc']:.3f} [{lo:.3f}, {hi:.3f}]", f"{r['fn_rate']:.1%}",
                      f"{r['fp_rate']:.1%}", str(r["seconds"]))
    console.print(table)
    reg = registration(args.data) if args.registration else None
    if reg:
        console.print({"registration": reg})
    proj = projection_check(args.data, base_grid) if args.projection else None
    if proj:
        console.print({"projection": proj})
    if args.json:
        from graspkit.io.atomic import write_json

        write_json(args.json, {
            "benchmark": "verify_factors", "issue": 21, "data": str(args.data), "rows": rows, "registration": reg, "projection": proj,
            "seconds": round(time.perf_counter() - t0, 1), "threads": torch.get_num_threads(),
            "machine": f"{platform.machine()}, {os.cpu_count()} CPU",
            "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")})


if __name__ == "__main__":
    main()
