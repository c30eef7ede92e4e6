"""Cell figures: tabletop success (paper 004's protocol), physics speed against real time, and the
grasp model's time per pick, on this CPU; or, with ``--scenario bin``, paper 001's recycling cell.

``--scenario tabletop`` (default):

1. ``--objects`` x ``--trials`` tabletop trials through :func:`graspkit.cell.run.run_tabletop`
   (the command's own code path): success and held rates, failures by cause, picks per hour
   (simulated time), perception ms (median / max);
2. physics alone: the arm carrying a held carton back and forth with the gripper closed (the
   heaviest part of a cycle), simulated seconds per wall second, no rendering;
3. perception alone: the model on one picture, ``--runs`` times after a warm-up (median ms);
4. issue 16 item 5, ``rect_vs_physics``: on the same trials, how well the rectangle metric and the
   geometric holds-check (:mod:`graspkit.cell.rectcheck`) foretell the physics' verdict (held:
   lifted 10 cm, held 3 s): agreement, precision, recall and confusion counts of each over the
   executed grasps. ``--rect-only`` runs the trials and this block alone (no 2. and 3.);
   ``--no-rect`` leaves the judges out; ``--rect-gripper mu=0.8,...`` gives the judges another
   :class:`graspkit.sim.tabletop.Gripper` (the physics is the same trial for trial).

``--scenario conveyor``: ``--trials`` runs of ``--pile`` parts through
:func:`graspkit.cell.run.run_conveyor_scenario`: parts in the bin of their type, failures by cause,
the points job's localisation (mm from the true grasp point) and type accuracy, parts per hour
(simulated time), ms per picture, simulation speed.

``--scenario container``: ``--trials`` unloading sequences of up to ``--pile`` picks through
:func:`graspkit.cell.run.run_container_scenario`: the physics' outcomes and the verify job's FN and
FP against them (issue 16: FN <= 2 %, FP <= 1 %), ms per scan and per verdict, simulation speed.

``--scenario bin``: ``--trials`` runs of a ``--pile``-object pile through
:func:`graspkit.cell.run.run_bin_scenario` (the command's code path): clearance, attempts per
object, right tool, right bin, material-job accuracy, failures by cause, picks per hour (simulated
time), the scene job's and the material job's ms, simulation speed; with the manual-sort bin
(default; ``--no-manual-bin``: every object by its best guess) the objects set aside and the share of
all objects in their right bin beside the right bin of those sorted; against issue 16's targets
(clearance >= 95 % within 1.5 attempts per object; right tool and right bin >= 95 %; perception
< 100 ms per pick).

Run: .venv/bin/python benchmarks/cell_bench.py --trials 5 [--objects a,b,...] [--out DIR]
     .venv/bin/python benchmarks/cell_bench.py --rect-only --trials 2 --objects a,b,... --seed 0
     .venv/bin/python benchmarks/cell_bench.py --scenario bin --trials 3 --pile 6 [--seed S]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import numpy as np

import graspkit.cell  # noqa: F401  (MUJOCO_GL before MuJoCo)


def physics_speed(seconds: float = 10.0) -> dict:
    from graspkit.cell.execute import CLOSED, Executor
    from graspkit.cell.motion import Kinematics, time_parameterise, top_down_rotation
    from graspkit.cell.objects import object_spec
    from graspkit.cell.world import HOME, PICK_CENTRE, build_cell, place_object

    cell = build_cell(object_spec("carton", np.random.default_rng(0)))
    d = cell.new_data()
    place_object(cell, d, float(PICK_CENTRE[0]), float(PICK_CENTRE[1]), 0.0)
    k = Kinematics()
    R = top_down_rotation(0.0)
    top = max(d.geom_xpos[g][2] + cell.model.geom_size[g][2] for g in cell.object_geoms)
    q_grasp = k.inverse([PICK_CENTRE[0], PICK_CENTRE[1], top - 0.03], R, seeds=[HOME])
    q_up = k.inverse([PICK_CENTRE[0], PICK_CENTRE[1], top + 0.1], R, seeds=[q_grasp])
    d.qpos[cell.arm_qpos] = q_grasp
    ex = Executor(cell, d)
    ex.target = q_grasp
    ex.set_gripper(CLOSED, 0.8)
    back_forth = time_parameterise([q_grasp, q_up, HOME, q_up])
    t0, s0 = time.perf_counter(), d.time
    while d.time - s0 < seconds:
        ex.follow(back_forth, settle=0.0)
        back_forth = time_parameterise([q_up, HOME, q_up])
    wall = time.perf_counter() - t0
    return {"sim_s": round(d.time - s0, 2), "wall_s": round(wall, 2), "real_time_factor": round((d.time - s0) / wall, 2)}


def perception_ms(runs: int) -> dict:
    from graspkit.cell.camera import CameraRig
    from graspkit.cell.objects import object_spec
    from graspkit.cell.tabletop import grasp_in_world
    from graspkit.cell.world import PICK_CENTRE, build_cell, place_object
    from graspkit.models.registry import load

    rng = np.random.default_rng(0)
    cell = build_cell(object_spec("005_tomato_soup_can", rng))
    d = cell.new_data()
    place_object(cell, d, float(PICK_CENTRE[0]), float(PICK_CENTRE[1]), 0.3)
    rig = CameraRig(cell.model, cell.camera)
    pic = rig.render(d, rng)
    p = load("grasp-default", device="cpu", threads=1)
    grasp_in_world(p.predict((pic.rgb, pic.depth)), pic)  # warm-up
    ms, render = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        pic = rig.render(d, rng)
        t1 = time.perf_counter()
        grasp_in_world(p.predict((pic.rgb, pic.depth)), pic)
        ms.append((time.perf_counter() - t1) * 1e3)
        render.append((t1 - t0) * 1e3)
    rig.close()
    return {"perception_ms_median": round(statistics.median(ms), 1), "perception_ms_max": round(max(ms), 1),
            "render_ms_median": round(statistics.median(render), 1)}


def judges_gripper(spec: str, ap: argparse.ArgumentParser):
    """``--rect-gripper KEY=VALUE,...`` as a :class:`graspkit.sim.tabletop.Gripper` (``None`` when empty)."""
    from dataclasses import fields, replace

    from graspkit.sim.tabletop import Gripper

    if not spec:
        return None
    known = {f.name for f in fields(Gripper) if f.type in ("float", float)}
    values = {}
    for item in spec.split(","):
        key, _, value = item.partition("=")
        if key.strip() not in known:
            ap.error(f"--rect-gripper: {key.strip()!r} is not a number of Gripper; choose {', '.join(sorted(known))}")
        try:
            values[key.strip()] = float(value)
        except ValueError:
            ap.error(f"--rect-gripper: {key.strip()}={value!r} is not a number")
    return replace(Gripper(), **values)


def rect_table(out: str) -> list[str]:
    """One line per trial of ``out/trials.jsonl``: object, trial, held, the two judges on the executed grasp."""
    from pathlib import Path

    rows = [json.loads(x) for x in (Path(out) / "trials.jsonl").read_text().splitlines()]
    return [f"{r['object']} {r['trial']}: held {r['held']}, rectangle {r['rectangle_ok']}, holds {r['holds_ok']}, "
            f"rank {r['rank']}, cause {r['cause']}" for r in rows]


def bin_figures(trials: int, pile: int, seed: int, out: str, manual_sort: bool = True, model: str | None = None) -> dict:
    from graspkit.cell.run import run_bin_scenario

    s = run_bin_scenario(out, trials, seed, pile=pile, device="cpu", manual_sort=manual_sort, model=model)
    keys = ("trials", "objects", "picks", "clearance", "attempts_per_object", "right_tool_rate", "right_bin_rate",
            "manual_sort", "set_aside", "set_aside_rate", "sorted_right_rate", "material_accuracy", "material_sure",
            "tools", "tool_changes", "bin_swaps", "fallbacks", "failures", "stops", "picks_per_hour_sim", "perception_ms",
            "classify_ms",
            "render_ms", "planning_ms", "sim_time_s", "wall_s", "real_time_factor", "verification")
    figures = {k: s[k] for k in keys}
    figures["material_model"] = s["material_model"]
    figures["targets"] = {
        "clearance >= 0.95": s["clearance"] >= 0.95,
        "attempts_per_object <= 1.5": s["attempts_per_object"] <= 1.5,
        "right_tool_rate >= 0.95": (s["right_tool_rate"] or 0) >= 0.95,
        "right_bin_rate >= 0.95": (s["right_bin_rate"] or 0) >= 0.95,
        "perception median < 100 ms": s["perception_ms"]["median"] < 100,
        "simulation >= real time": s["real_time_factor"] >= 1.0,
    }
    return {"bin": figures, "per_object": s["per_object"], "out": out}


def container_figures(trials: int, picks: int, seed: int, out: str, record: bool = False) -> dict:
    from graspkit.cell.run import run_container_scenario

    s = run_container_scenario(out, trials, seed, picks=picks, device="cpu", record=record)
    keys = ("trials", "picks", "successes", "success_rate", "outcomes", "verification", "picks_per_hour_sim",
            "verify_ms", "scan_ms", "sim_time_s", "wall_s", "real_time_factor")
    figures = {k: s[k] for k in keys}
    v = s["verification"]
    figures["targets"] = {"verify FN <= 2 %": v["fn_rate"] is not None and v["fn_rate"] <= 0.02,
                          "verify FP <= 1 %": v["fp_rate"] is not None and v["fp_rate"] <= 0.01,
                          "simulation >= real time": s["real_time_factor"] >= 1.0}
    return {"container": figures, "per_object": s["per_object"], "out": out}


def conveyor_figures(trials: int, parts: int, seed: int, out: str) -> dict:
    from graspkit.cell.run import run_conveyor_scenario

    s = run_conveyor_scenario(out, trials, seed, parts=parts, device="cpu")
    keys = ("trials", "parts", "successes", "success_rate", "attempts", "failures", "seen_rate", "localisation_mm",
            "type_accuracy", "belt_speed_m_s", "picks_per_hour_sim", "pictures", "perception_ms", "sim_time_s",
            "wall_s", "real_time_factor")
    figures = {k: s[k] for k in keys}
    figures["targets"] = {"perception median < 100 ms": s["perception_ms"]["median"] < 100,
                          "simulation >= real time": s["real_time_factor"] >= 1.0}
    return {"conveyor": figures, "per_object": s["per_object"], "out": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", choices=("tabletop", "bin", "container", "conveyor"), default="tabletop")
    ap.add_argument("--pile", type=int, default=6, help="bin: objects per pile; conveyor: parts per run; "
                    "container: picks per run")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--objects", default="", help="comma-separated (default: the 20 of DEFAULT_TABLETOP; FIRST_TABLETOP names the first 22)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--out", default="")
    ap.add_argument("--no-manual-bin", action="store_true",
                    help="bin: every object to the bin of its best guess (no manual-sort bin for unsure answers)")
    ap.add_argument("--model", default=None, help="bin: the material model (default: the cell's, material-station)")
    ap.add_argument("--jaws", action="store_true",
                    help="bin: the tool rule on the jaws' span at the goal (the bin cell's scene config with "
                         "jaw_width = the 2F-85's 22 mm pads, as shipped from the twenty-fourth session until "
                         "the twenty-fifth judged it off; everything else the same)")
    ap.add_argument("--record", action="store_true",
                    help="container: also write OUT/recording/, the scans and the physics' labels as a verify data set")
    ap.add_argument("--rect-only", action="store_true", help="tabletop: the trials and rect_vs_physics alone")
    ap.add_argument("--no-rect", action="store_true", help="tabletop: without the rectangle / holds judges")
    ap.add_argument("--rect-gripper", default="",
                    help="tabletop: the judges' gripper as KEY=VALUE,... of graspkit.sim.tabletop.Gripper "
                         "(e.g. mu=0.8,finger_depth=0.03); default: the grasp simulator's")
    args = ap.parse_args()
    if args.rect_only and args.no_rect:
        ap.error("--rect-only and --no-rect exclude each other")
    from graspkit.cell.run import run_tabletop

    out = args.out or tempfile.mkdtemp(prefix="cell-bench-")
    if args.jaws and args.scenario != "bin":
        ap.error("--jaws: only the bin scenario chooses tools by the scene job")
    if args.jaws:  # the bin run reads binpick.scene_config() for every pile
        from functools import partial

        import graspkit.cell.binpick as binpick

        binpick.scene_config = partial(binpick.scene_config, jaws=True)
    if args.scenario == "bin":
        print(json.dumps(bin_figures(args.trials, args.pile, args.seed, out, manual_sort=not args.no_manual_bin,
                                     model=args.model),
                         indent=2))
        return
    if args.scenario == "container":
        print(json.dumps(container_figures(args.trials, args.pile, args.seed, out, record=args.record), indent=2))
        return
    if args.scenario == "conveyor":
        print(json.dumps(conveyor_figures(args.trials, args.pile, args.seed, out), indent=2))
        return
    objects = [o for o in args.objects.split(",") if o] or None
    s = run_tabletop(out, args.trials, args.seed, objects, device="cpu", rect=not args.no_rect,
                     rect_gripper=judges_gripper(args.rect_gripper, ap))
    result = {"tabletop": {k: s[k] for k in ("trials", "successes", "success_rate", "held_rate", "failures",
                                              "picks_per_hour_sim", "perception_ms", "planning_ms", "sim_time_s",
                                              "wall_s", "real_time_factor")},
              "per_object": {n: e["success_rate"] for n, e in s["per_object"].items()}}
    if not args.no_rect:
        result["rect_vs_physics"] = s["rect_vs_physics"]
        result["rect_per_trial"] = rect_table(out)
    if not args.rect_only:
        result.update({"physics": physics_speed(), "perception": perception_ms(args.runs)})
    result["out"] = out
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
