"""`graspkit cell ...`: the simulated picking cell (docs/cell.md). MuJoCo, torch and the planners
are imported inside the command."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def cell() -> None:
    """The whole pick cycle in MuJoCo physics, driven by graspkit's own perception."""


@app.command()
def run(
    scenario: str = typer.Option("tabletop", "--scenario", help="tabletop (paper 004's protocol), bin (paper "
                                 "001's recycling cell), container (paper 000's cell) or conveyor (paper 002's cell)."),
    trials: int = typer.Option(5, "--trials", help="Trials per object (tabletop) or runs (bin, container, conveyor)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of the run (default: graspkit --seed)."),
    objects: Optional[list[str]] = typer.Option(None, "--objects", help="Objects, comma-separated or repeated: YCB "
                                                "names (e.g. 005_tomato_soup_can) or carton / bottle; default: "
                                                "20 YCB objects (tabletop: the first set's 22 less the tuna can and pudding box, which no "
                                                "top grasp of the 2F-85 fits); for bin, the pile of every run."),
    pile: int = typer.Option(6, "--pile", help="bin: objects per pile when --objects is not given (drawn by the "
                             "seed from cartons, bottles and YCB boxes and bottles); conveyor: parts per run; "
                             "container: picks per run."),
    out: Path = typer.Option(..., "--out", help="Folder for the per-trial lines (tabletop: trials.jsonl; bin: "
                             "picks.jsonl, runs.jsonl; container: picks.jsonl; conveyor: parts.jsonl, "
                             "attempts.jsonl), summary.json and the HTML report."),
    model: Optional[str] = common.model_option("tabletop: the grasp model (default: grasp-default); conveyor: the "
                                               "points model (default: points-conveyor); container: the verify model "
                                               "(default: verify-default); bin: the material model (default: "
                                               "material-station, material-default fine-tuned on the "
                                               "cell's station); a shipped name or a bundle folder."),
    image_size: int = typer.Option(320, "--image-size", help="Camera image side in pixels."),
    manual_bin: bool = typer.Option(True, "--manual-bin/--no-manual-bin",
                                    help="bin: an object the material job is unsure of goes to the manual-sort "
                                    "bin for a person (--no-manual-bin: every object to the bin of its best "
                                    "guess, as paper 001's two-bin cell)."),
    station: bool = typer.Option(False, "--station", help="bin: also keep every classification picture in "
                                 "OUT/station/<true material>/, the class folders `graspkit material train` "
                                 "reads (to fine-tune a material model on this station's pictures with --init)."),
    video: bool = typer.Option(False, "--video", help="Also write OUT/video.mp4: the report's key frames, "
                               "half a second each."),
    record: bool = typer.Option(False, "--record", help="container: also write OUT/recording/, every scan and "
                                "the physics' label of every pick as a verify data set (`graspkit verify "
                                "eval OUT/recording` scores any verify model on the same picks)."),
    as_predicted: bool = typer.Option(False, "--as-predicted", help="tabletop: execute only the model's own "
                                      "grasps as predicted (paper 004's protocol to the letter): no finer "
                                      "extraction's grasps, no centring across the closing line, no slide along it."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option("Print the summary as JSON."),
) -> None:
    """Run a scenario's trials in the simulated cell and write per-trial lines, a summary and a report."""
    common.check_out_dir(out)
    common.check_range(trials, "--trials", low=1)
    common.check_range(image_size, "--image-size", low=64, high=1024)
    common.check_range(pile, "--pile", low=1, high=12)
    with common.user_errors():
        from graspkit.cell.run import check_bin_objects, check_scenario

        check_scenario(scenario)
        names = [n.strip() for o in (objects or []) for n in o.split(",") if n.strip()] or None
        if objects is not None and not names:
            raise ValueError("--objects: no object given")
        from graspkit.cell.objects import check_object_names

        if names and scenario == "conveyor":
            raise ValueError("--objects: the conveyor draws its parts (flange, bracket, plate, clip) by the seed; "
                             "give --pile for how many")
        if names and scenario == "container":
            raise ValueError("--objects: the container's parcel wall is drawn by the seed; give --pile for the "
                             "picks per run")
        if names:
            (check_bin_objects if scenario == "bin" else check_object_names)(names)
        if scenario != "bin" and not manual_bin:
            raise ValueError("--no-manual-bin: only the bin scenario sorts by material")
        if scenario != "bin" and station:
            raise ValueError("--station: only the bin scenario has a classification station")
        if scenario != "container" and record:
            raise ValueError("--record: only the container scenario has laser scans to record")
        if scenario != "tabletop" and as_predicted:
            raise ValueError("--as-predicted: only the tabletop executes the grasp model's grasps")
    from graspkit.runtime import track

    run_seed = common.settings().seed if seed is None else seed
    with common.user_errors(), common.progress():
        if scenario == "container":
            from graspkit.cell.run import run_container_scenario

            summary = run_container_scenario(out, trials, run_seed, picks=pile, model=model,
                                             device=common.device(device),
                                             progress=lambda it, what, n: track(it, what, total=n),
                                             command=common.command_line(), video=video, record=record)
        elif scenario == "conveyor":
            from graspkit.cell.run import run_conveyor_scenario

            summary = run_conveyor_scenario(out, trials, run_seed, parts=pile, model=model, device=common.device(device),
                                            progress=lambda it, what, n: track(it, what, total=n),
                                            command=common.command_line(), video=video)
        elif scenario == "bin":
            from graspkit.cell.run import run_bin_scenario

            summary = run_bin_scenario(out, trials, run_seed, names, pile=pile, device=common.device(device),
                                       image_size=image_size, progress=lambda it, what, n: track(it, what, total=n),
                                       command=common.command_line(), video=video, manual_sort=manual_bin,
                                       model=model, station=station)
        else:
            from graspkit.cell.run import run_tabletop

            summary = run_tabletop(out, trials, run_seed, names, model=model, device=common.device(device),
                                   image_size=image_size, progress=lambda it, what, n: track(it, what, total=n),
                                   command=common.command_line(), video=video, as_predicted=as_predicted)
    if scenario == "container":
        from graspkit.cell.run import percent as _pct

        v = summary["verification"]
        common.emit(summary, as_json, lambda: common.make_table(
            f"cell container: {summary['picks']} picks, {_pct(summary['success_rate'])} succeeded; verify job FN "
            f"{_pct(v['fn_rate'])}, FP {_pct(v['fp_rate'])} -> {summary['report']}",
            ["outcome (physics)", "picks", "judged failure"],
            [[k, e["picks"], e["judged_failure"]] for k, e in summary["per_object"].items()]))
        return
    if scenario == "conveyor":
        from graspkit.cell.run import percent as _pct

        common.emit(summary, as_json, lambda: common.make_table(
            f"cell conveyor: {summary['successes']}/{summary['parts']} parts in the bin of their type "
            f"({_pct(summary['success_rate'])}), type right {_pct(summary['type_accuracy'])} -> {summary['report']}",
            ["type", "parts", "in its bin", "rate"],
            [[n, e["parts"], e["successes"], e["success_rate"]] for n, e in summary["per_object"].items()]
            + [["failures", ", ".join(f"{c}: {k}" for c, k in summary["failures"].items() if k) or "none", "", ""]]))
        return
    if scenario == "bin":
        from graspkit.cell.run import percent as _pct

        common.emit(summary, as_json, lambda: common.make_table(
            f"cell bin: clearance {summary['clearance']:.1%} of {summary['objects']} objects, "
            f"{summary['attempts_per_object']} attempts per object, right tool "
            f"{_pct(summary['right_tool_rate'])}, right bin {_pct(summary['right_bin_rate'])} of those sorted, "
            f"{summary['set_aside']} set aside for manual sorting -> {summary['report']}",
            ["object", "objects", "in a bin", "right bin", "set aside", "picks"],
            [[n, e["objects"], e["in_a_bin"], e["right_bin"], e["set_aside"], e["picks"]]
             for n, e in summary["per_object"].items()]
            + [["failures", ", ".join(f"{c}: {k}" for c, k in summary["failures"].items() if k) or "none",
                "", "", "", ""]]))
        return
    common.emit(summary, as_json, lambda: common.make_table(
        f"cell {scenario}: {summary['successes']}/{summary['trials']} picks ({summary['success_rate']:.1%}) -> "
        f"{summary['report']}", ["object", "trials", "held", "successes", "success rate"],
        [[n, e["trials"], e["held"], e["successes"], e["success_rate"]] for n, e in summary["per_object"].items()]
        + [["failures", ", ".join(f"{c}: {k}" for c, k in summary["failures"].items() if k) or "none", "", "", ""]]))
