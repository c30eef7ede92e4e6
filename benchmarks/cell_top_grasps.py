"""Which YCB objects a top grasp of the 2F-85 can take at all: for every object the cell knows
(``graspkit.cell.objects.YCB_MASS_G``), resting at the pick centre as a tabletop trial lets it
rest, the grasp simulator's labeller (:func:`graspkit.sim.tabletop.antipodal_grasps`: friction
cone, jaws and palm clear) with the 2F-85's stroke and pads (:func:`graspkit.cell.rectcheck.cell_gripper`)
counts the antipodal top grasps it finds (:func:`graspkit.cell.rectcheck.top_grasps_of`). An object
with none cannot be picked from above by this gripper whatever a grasp model proposes; the
tabletop's default set is the first 22 less those (docs/cell.md, "Scenario tabletop").

Usage: ``PYTHONPATH=src MUJOCO_GL=egl .venv/bin/python benchmarks/cell_top_grasps.py [--json OUT]``
(about 30 s).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", type=Path, help="write the counts here")
    ap.add_argument("--centres", type=int, default=2000, help="sampled centres per object (x 12 angles)")
    args = ap.parse_args()
    from rich.console import Console
    from rich.progress import track
    from rich.table import Table

    from graspkit.cell.objects import DEFAULT_TABLETOP, FIRST_TABLETOP, YCB_MASS_G
    from graspkit.cell.rectcheck import cell_gripper, top_grasps_of
    from graspkit.io import write_text

    rows = [top_grasps_of(name, n_centres=args.centres) for name in track(sorted(YCB_MASS_G), description="objects")]
    table = Table("object", "top grasps", "narrowest opening (mm)", "first 22", "default")
    for r in rows:
        table.add_row(r["object"], str(r["labels"]), "" if r["opening"] is None else f"{1e3 * r['opening']:.1f}",
                      "yes" if r["object"] in FIRST_TABLETOP else "", "yes" if r["object"] in DEFAULT_TABLETOP else "")
    Console().print(table)
    if args.json:
        from dataclasses import asdict

        write_text(args.json, json.dumps({"gripper": asdict(cell_gripper()), "centres": args.centres, "objects": rows},
                                         indent=1))


if __name__ == "__main__":
    main()
