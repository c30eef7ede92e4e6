"""Does graspkit's Jacquard angle convention (angle = -radians(theta)) put the jaws across the object?

    .venv/bin/python benchmarks/grasp_jacquard_sign.py [/work/shared/realdata/jacquard]

For every ground-truth grasp of every view, with the DESIGN.md convention and with the opposite
sign: is the centre on the object mask, and are both jaws (the ends of the opening) off it? A grasp
that closes across the object has its centre on the object and both jaws beside it.
"""

from __future__ import annotations

import sys

import numpy as np

from graspkit.geometry import Grasps
from graspkit.grasp.sample import find_samples


def on_mask(mask: np.ndarray, p: np.ndarray) -> np.ndarray:
    H, W = mask.shape
    c = np.clip(np.rint(p).astype(int), 0, [W - 1, H - 1])
    return mask[c[:, 1], c[:, 0]]


def main(root: str) -> None:
    totals = {"-theta (DESIGN.md)": [], "+theta (flipped)": []}
    print("| view | grasps | convention | centre on object | both jaws off object |\n|---|---|---|---|---|")
    for ref in find_samples(root, "jacquard"):
        s = ref.load()
        rows = s.grasps.to_jacquard()
        for (name, sign) in (("-theta (DESIGN.md)", 1.0), ("+theta (flipped)", -1.0)):
            g = Grasps.from_jacquard(np.column_stack([rows[:, :2], sign * rows[:, 2], rows[:, 3:]]))
            a, b = g.jaw_points()
            centre = on_mask(s.mask, np.stack([g.x, g.y], 1))
            off = ~on_mask(s.mask, a) & ~on_mask(s.mask, b)
            totals[name].append(off)
            print(f"| {s.name[:14]} | {len(g)} | {name} | {centre.mean():.3f} | {off.mean():.3f} |")
    for name, v in totals.items():
        print(f"all views, {name}: both jaws off the object for {np.concatenate(v).mean():.3f} of the grasps")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/realdata/jacquard")
