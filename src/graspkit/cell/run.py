"""A scenario run: trials, their JSON lines, the summary and the HTML report, written atomically.

``OUT/trials.jsonl`` (one trial per line, rewritten after each object, so a stopped run keeps what
it finished), ``OUT/summary.json`` and ``OUT/index.html`` with key frames of each object's first
trial (the camera's picture with the executed grasp, the grasp, the hold, the place).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from graspkit.cell.objects import DEFAULT_TABLETOP, check_object_names
from graspkit.io.atomic import write_json, write_text

SCENARIOS = ("tabletop",)
NOT_YET = ("bin", "container", "conveyor")


def check_scenario(name: str) -> str:
    if name in SCENARIOS:
        return name
    if name in NOT_YET:
        raise ValueError(f"--scenario: {name!r} is not built yet; this graspkit runs: {', '.join(SCENARIOS)}")
    raise ValueError(f"--scenario: unknown scenario {name!r}; choose {', '.join(SCENARIOS)}")


def _draw_grasp(rgb: np.ndarray, grasps) -> np.ndarray:
    from skimage.draw import line

    img = rgb.copy()
    if grasps is None or not len(grasps):
        return img
    a, b = grasps.jaw_points()
    h, w = img.shape[:2]
    for off in (-1, 0, 1):
        rr, cc = line(int(round(a[0, 1])) + off, int(round(a[0, 0])), int(round(b[0, 1])) + off, int(round(b[0, 0])))
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        img[rr[ok], cc[ok]] = (230, 20, 20)
    return img


def run_tabletop(out: str | Path, trials: int, seed: int, objects: list[str] | None = None,
                 model: str | None = None, device: str = "auto", image_size: int = 320,
                 progress=None, command: str = "") -> dict:
    """Run ``trials`` picks of each object (default: :data:`DEFAULT_TABLETOP`), write the outputs in
    ``out`` and return the summary. ``progress(iterable, description, total)`` wraps the trial loop."""
    from graspkit.cell.tabletop import TabletopCell, run_trial, summarise
    from graspkit.models.registry import load

    if trials < 1:
        raise ValueError(f"--trials: expected at least 1 trial per object, got {trials}")
    names = check_object_names(list(objects) if objects else list(DEFAULT_TABLETOP))
    out = Path(out)
    # one thread: the cell runs one step at a time, and on a shared 2-core machine a 2-thread
    # forward pass waits on the busier core (measured: the same ~55 ms quiet, far worse loaded)
    predictor = load(model or "grasp-default", device=device, threads=1)
    results, frames = [], {}
    wall0 = time.perf_counter()
    jobs = [(k, name, t) for k, name in enumerate(names) for t in range(trials)]
    it = progress(jobs, "tabletop trials", len(jobs)) if progress else jobs
    cell, cell_key = None, None
    for k, name, t in it:
        if cell_key != (k, name):
            if cell is not None:
                cell.close()
                _write_trials(out, results)
            cell, cell_key = TabletopCell(name, k, seed, image_size=image_size), (k, name)
        keep = t == 0
        shots: list[tuple[str, np.ndarray]] = []

        def on_frame(label, image, grasps, shots=shots):
            shots.append((label, _draw_grasp(image, grasps) if label == "camera" else image))

        r = run_trial(cell, predictor, seed, k, t, on_frame=on_frame if keep else None)
        if keep:
            frames[name] = (shots, r)
        results.append(r)
    if cell is not None:
        cell.close()
    wall = time.perf_counter() - wall0
    summary = summarise(results)
    summary.update({"seed": seed, "trials_per_object": trials, "objects": names, "wall_s": round(wall, 1),
                    "real_time_factor": round(summary["sim_time_s"] / wall, 2) if wall > 0 else 0.0,
                    "model": model or "grasp-default", "out": str(out), "command": command})
    _write_trials(out, results)
    write_json(out / "summary.json", summary)
    summary["report"] = str(_report(out, summary, results, frames))
    return summary


def _write_trials(out: Path, results) -> None:
    write_text(out / "trials.jsonl", "".join(json.dumps(r.to_dict()) + "\n" for r in results))


def _report(out: Path, summary: dict, results, frames) -> Path:
    from graspkit.report.html import Report

    rep = Report("graspkit cell: tabletop (paper 004's protocol in physics)", out)
    s = rep.section("Summary")
    s.text(f"{summary['trials']} trials ({summary['trials_per_object']} per object, seed {summary['seed']}): "
           f"{summary['successes']} successes ({summary['success_rate']:.1%}); held 10 cm for 3 s in "
           f"{summary['held_rate']:.1%}. Picks per hour (simulated time): {summary['picks_per_hour_sim']}. "
           f"Perception median {summary['perception_ms']['median']} ms; simulation ran "
           f"{summary['real_time_factor']}x real time.")
    s.table(["cause", "trials"], [[c, n] for c, n in summary["failures"].items()])
    s.code(summary.get("command", ""))
    o = rep.section("Per object")
    o.table(["object", "trials", "held", "successes", "success rate"],
            [[n, e["trials"], e["held"], e["successes"], e["success_rate"]] for n, e in summary["per_object"].items()])
    k = rep.section("Key frames")
    for name, (shots, r) in frames.items():
        verdict = "success" if r.success else f"failure: {r.cause}" + (f" ({r.reason})" if r.reason else "")
        for label, image in shots:
            k.image(f"{name}-{label}", image, caption=f"{name}, trial 0, {label} - {verdict}")
    t = rep.section("Trials")
    t.table(["object", "trial", "success", "cause", "grasp rank (refused)", "perception ms", "planning ms",
             "execution s (sim)"],
            [[r.object, r.trial, r.success, r.cause or "",
              ("-" if r.rank is None else str(r.rank)) + "".join(f" {x['rank']}: {x['why']}" for x in r.refused),
              round(r.perception_ms, 1), round(r.planning_ms, 1),
              round(r.execution_s, 2)] for r in results])
    return rep.write()
