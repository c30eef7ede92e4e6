"""Issue 16, bin cell: why full bins get swapped. Runs ``benchmarks/cell_bench.py --scenario bin`` with
its own arguments and logs every place choice to a JSON-lines file: the bin, the held object, its
disc radius about the TCP (its farthest point), the surface the bin's camera reads under its
footprint (noise-free, before any swap, and as the run chose), the turn chosen, whether the bin was
swapped, and what lay in it then (name, top height in m).

The wrapper renders one more noise-free picture per place choice and draws no random numbers.

Run: PYTHONPATH=src MUJOCO_GL=egl .venv/bin/python benchmarks/cell_bin_swaps.py LOG.jsonl --scenario bin \\
         --trials 5 --pile 8 --seed S --out DIR
"""
from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import numpy as np

import graspkit.cell  # noqa: F401  (MUJOCO_GL before MuJoCo)
from graspkit.cell import bincell, binpick


def _height(x: float) -> float | None:
    return round(float(x), 3) if np.isfinite(x) else None


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1].startswith("-"):
        sys.exit("usage: cell_bin_swaps.py LOG.jsonl [cell_bench.py arguments]")
    log_path = Path(sys.argv.pop(1))
    chosen = binpick.choose_place

    with open(log_path, "w") as log:
        def logged(br, data, name, held, shapes, sent=0, rng=None):
            (bx, by), inner = bincell.ALL_BINS[name]
            seen = binpick.bin_view(br.cell, br.bin_rigs[name], data, None, held)
            perfect = min(bincell.lowest_spot((bx, by), inner, shape, seen)[2] for shape in shapes)
            inside = [k for k in range(len(br.cell.objects)) if k != held and bincell.in_bin(br.cell, data, k) == name]
            tops = [[br.cell.objects[k].name, _height(bincell.object_points(br.cell, data, k)[:, 2].max())]
                    for k in inside]
            tcp = data.site_xpos[br.cell.tcp_site]
            radius = float(np.linalg.norm(bincell.object_points(br.cell, data, held)[:, :2] - tcp[:2], axis=1).max())
            out = chosen(br, data, name, held, shapes, sent, rng)
            log.write(json.dumps({"bin": name, "held": None if held is None else br.cell.objects[held].name,
                                  "radius": round(radius, 3), "surface_perfect": _height(perfect),
                                  "surface": _height(out[2]), "swapped": out[3], "turn": out[4],
                                  "inside": tops}) + "\n")
            log.flush()
            return out

        binpick.choose_place = logged
        sys.argv[0] = str(Path(__file__).with_name("cell_bench.py"))
        runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
