"""The scene job on the bin cell's piles as dropped, before any pick: how its clusters match the
objects, and where its tool choice differs from paper 001's rule on the true geometry.

For each seed and run, the pile of :func:`graspkit.cell.binpick.run_bin` is drawn and dropped the
same way (the same names, poses and camera noise as the run's first picture), the overhead camera
takes its picture, and :func:`graspkit.scene.pipeline.plan_picks` plans every object with the bin
cell's scene config. Against MuJoCo's segmentation render (the truth, never given to the scene job):

- ``merged``: planned clusters in which two or more objects each hold at least 20 % of the pixels;
- ``fragments``: clusters whose main object shows less than half of its pixels in them;
- ``split``: objects (at least 200 pixels in view) spread over two clusters holding 20 % each;
- ``wrong_tool``: planned objects (a tool chosen) whose tool is not paper 001's rule on the main
  object's true geometry (:func:`graspkit.cell.binpick.paper_tool`), by kind (``merged``,
  ``fragment``, or ``whole``: one object, measured wrong) with each case listed (``measured``: the
  footprint's length, width and height; ``grip_width``: what the tool rule read, the jaws' span at
  the goal where the bin cell's ``jaw_width`` took it).

The run's picks judge only the first choice of each picture; this reads every planned object of
the first picture, so its rates are not the run's right-tool figure (``first_judged`` and
``first_wrong`` count the first object of each plan only, the one a run picks first; each case names its
``rank``). No motion: a pile takes about
a second. Usage: ``PYTHONPATH=src MUJOCO_GL=egl .venv/bin/python benchmarks/cell_bin_segmentation.py
--seeds 3-10 --json OUT.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def _seeds(text: str) -> list[int]:
    """``3-10`` or ``3,5,7`` -> the seeds (a ValueError, which argparse reports, for anything else)."""
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def pile_figures(seed: int, run: int, jaws: bool = False, split: bool | None = None) -> dict:
    from graspkit.cell import binpick
    from graspkit.io.pointcloud import cloud_from_depth
    from graspkit.scene.pipeline import plan_picks

    rng = np.random.default_rng([seed, run])  # run_bin's stream: names, drop, then the first picture
    names = binpick.pile_names(rng, binpick.N_OBJECTS)
    br = binpick.BinRun(names, seed, run)
    out = {"clusters": 0, "merged": 0, "fragments": 0, "objects": 0, "split": 0, "judged": 0,
           "wrong_tool": 0, "first_judged": 0, "first_wrong": 0, "wrong_by_kind": {"merged": 0, "fragment": 0, "whole": 0}, "cases": []}
    try:
        cell = br.cell
        data = cell.new_data()
        br.changer.reset(data)
        br.set_tool(None)
        binpick.drop_pile(br, data, rng)
        picture = br.rig.render(data, rng)
        seg = br.rig.segmentation(data).reshape(-1)
        owner = np.full(cell.model.ngeom, -1)
        for k, geoms in enumerate(cell.geoms_of):
            owner[geoms] = k
        truth = np.where(seg >= 0, owner[np.maximum(seg, 0)], -1)
        cfg = binpick.scene_config(jaws=jaws, split=split)
        cloud = cloud_from_depth(picture.depth, picture.camera)
        t0 = time.perf_counter()
        plan = plan_picks(cloud, cfg, picture.T_world_camera)
        out["plan_ms"] = [round(1e3 * (time.perf_counter() - t0), 1)]
        labels = plan.segmentation.labels
        shown = np.bincount(truth[truth >= 0], minlength=len(names))
        for planned in plan.objects:
            ks = truth[labels == planned.cluster]
            ks = ks[ks >= 0]
            if not len(ks):
                continue
            counts = np.bincount(ks, minlength=len(names))
            k = int(counts.argmax())
            merged = int((counts >= 0.2 * counts.sum()).sum()) > 1
            fragment = bool(counts[k] < 0.5 * shown[k])
            out["clusters"] += 1
            out["merged"] += merged
            out["fragments"] += fragment
            if planned.choice.tool == "none":
                continue
            true = binpick.true_dimensions(binpick.object_points(cell, data, k))
            right = binpick.paper_tool(true, cfg.tool)
            out["judged"] += 1
            out["first_judged"] += planned.rank == 0
            out["first_wrong"] += planned.rank == 0 and planned.choice.tool != right
            if planned.choice.tool != right:
                kind = "merged" if merged else "fragment" if fragment else "whole"
                out["wrong_tool"] += 1
                out["wrong_by_kind"][kind] += 1
                out["cases"].append({"seed": seed, "run": run, "rank": planned.rank, "object": names[k], "tool": planned.choice.tool,
                                     "right_tool": right, "kind": kind,
                                     "measured": np.round(planned.geometry.dimensions, 3).tolist(),
                                     "grip_width": round(float(planned.geometry.grip_width), 3),
                                     "true": np.round(true, 3).tolist()})
        for k in range(len(names)):
            if shown[k] < 200:
                continue
            out["objects"] += 1
            ls = labels[truth == k]
            ls = ls[ls >= 0]
            out["split"] += bool(len(ls)) and int((np.bincount(ls) >= 0.2 * shown[k]).sum()) > 1
    finally:
        br.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=_seeds, default="3-10", help="bin seeds, e.g. 3-10 or 3,5,7")
    ap.add_argument("--runs", type=int, default=5, help="runs (piles) per seed")
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--jaws", action="store_true",
                    help="the tool rule on the jaws' span at the goal (jaw_width 22 mm); default: the footprint's width, as the cell")
    ap.add_argument("--split", choices=("on", "off"), default=None,
                    help="cut clusters too wide for the gripper where touching objects meet (default: as the cell)")
    args = ap.parse_args()
    from rich.progress import track

    from graspkit.io import write_text

    total: dict = {}
    jobs = [(s, r) for s in args.seeds for r in range(args.runs)]
    for seed, run in track(jobs, description="piles"):
        figures = pile_figures(seed, run, jaws=args.jaws,
                               split=None if args.split is None else args.split == "on")
        for key, value in figures.items():
            if isinstance(value, dict):
                total.setdefault(key, {})
                for kk, vv in value.items():
                    total[key][kk] = total[key].get(kk, 0) + vv
            elif isinstance(value, list):
                total.setdefault(key, []).extend(value)
            else:
                total[key] = total.get(key, 0) + value
    total["piles"] = len(jobs)
    total["plan_ms_median"] = float(np.median(total.pop("plan_ms")))  # the scene job on each first picture
    text = json.dumps(total, indent=1)
    if args.json:
        write_text(args.json, text)
    print(text)


if __name__ == "__main__":
    main()
