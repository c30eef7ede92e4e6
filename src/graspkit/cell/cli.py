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
    scenario: str = typer.Option("tabletop", "--scenario", help="tabletop (paper 004's protocol); bin, container "
                                 "and conveyor are not built yet."),
    trials: int = typer.Option(5, "--trials", help="Trials per object (tabletop)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of the run (default: graspkit --seed)."),
    objects: Optional[list[str]] = typer.Option(None, "--objects", help="Objects, comma-separated or repeated: YCB "
                                                "names (e.g. 005_tomato_soup_can) or carton / bottle; default: "
                                                "22 YCB objects."),
    out: Path = typer.Option(..., "--out", help="Folder for trials.jsonl, summary.json and the HTML report."),
    model: Optional[str] = common.model_option(),
    image_size: int = typer.Option(320, "--image-size", help="Camera image side in pixels."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option("Print the summary as JSON."),
) -> None:
    """Run a scenario's trials in the simulated cell and write per-trial lines, a summary and a report."""
    common.check_out_dir(out)
    common.check_range(trials, "--trials", low=1)
    common.check_range(image_size, "--image-size", low=64, high=1024)
    with common.user_errors():
        from graspkit.cell.run import check_scenario

        check_scenario(scenario)
        names = [n.strip() for o in (objects or []) for n in o.split(",") if n.strip()] or None
        if objects is not None and not names:
            raise ValueError("--objects: no object given")
        from graspkit.cell.objects import check_object_names

        if names:
            check_object_names(names)
    from graspkit.runtime import track

    with common.user_errors(), common.progress():
        from graspkit.cell.run import run_tabletop

        summary = run_tabletop(out, trials, common.settings().seed if seed is None else seed, names, model=model,
                               device=common.device(device), image_size=image_size,
                               progress=lambda it, what, n: track(it, what, total=n), command=common.command_line())
    common.emit(summary, as_json, lambda: common.make_table(
        f"cell {scenario}: {summary['successes']}/{summary['trials']} picks ({summary['success_rate']:.1%}) -> "
        f"{summary['report']}", ["object", "trials", "held", "successes", "success rate"],
        [[n, e["trials"], e["held"], e["successes"], e["success_rate"]] for n, e in summary["per_object"].items()]
        + [["failures", ", ".join(f"{c}: {k}" for c, k in summary["failures"].items() if k) or "none", "", "", ""]]))
