"""How much of the frame the simulated object covers, per class and kind, under each framing
(issue 20): the scale cue that tells the simulated classes apart when a platform camera sees a
fixed width (``--style photo``), and what the object framing (``--style framed``) leaves of it.

For each class, ``--n`` objects are drawn with the style's options on a white board and measured
from their masks: the share of the frame they cover and their longer side over the frame's side.
The table gives the quartiles per class and the median per kind. Simulation only; no real photo
is read.

Run: .venv/bin/python benchmarks/material_framing.py [--n 300] [--seed 7] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from graspkit.sim import material_photos as mp

SIZE = 300  # the drawing canvas of a 150 px picture (drawn at twice the output size)


def measure(material: str, options: mp.PhotoOptions, n: int, seed: int) -> dict:
    """Frame share and extent of ``n`` objects drawn as :func:`material_photos.render_photo` draws them."""
    shares, extents, kinds = [], [], {}
    shape = (SIZE, SIZE)
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        px = SIZE / rng.uniform(*options.field_of_view_m)
        bg = mp._background(rng, shape, "white")
        _, mask, kind = mp.draw_object(material, rng, shape, px, options, bg)
        shares.append(float(mask.mean()))
        extents.append(mp.object_extent(mask))
        kinds.setdefault(kind.split("/")[0], []).append(shares[-1])
    q = lambda v: [round(float(x), 3) for x in np.percentile(v, [25, 50, 75])]  # noqa: E731
    return {"share_quartiles": q(shares), "extent_quartiles": q(extents),
            "share_median_by_kind": {k: round(float(np.median(v)), 3) for k, v in sorted(kinds.items())},
            "n_by_kind": {k: len(v) for k, v in sorted(kinds.items())}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = {style: {m: measure(m, opts, args.n, args.seed) for m in ("carton", "plastic")}
           for style, opts in (("photo", mp.DEFAULT_OPTIONS), ("framed", mp.FRAMED_OPTIONS))}
    if args.json:
        print(json.dumps({"n": args.n, "seed": args.seed, **out}, indent=2))
        return
    print("| style | class | frame share (25 / 50 / 75 %) | longer side / frame (25 / 50 / 75 %) | median share by kind |")
    print("|---|---|---|---|---|")
    for style, per in out.items():
        for m, r in per.items():
            kinds = ", ".join(f"{k} {v}" for k, v in r["share_median_by_kind"].items())
            print(f"| {style} | {m} | {' / '.join(map(str, r['share_quartiles']))} | "
                  f"{' / '.join(map(str, r['extent_quartiles']))} | {kinds} |")


if __name__ == "__main__":
    main()
