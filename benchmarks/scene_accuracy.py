"""Scene figure: on simulated scenes >= 98 % of objects found (point-set IoU >= 0.5) and the right
tool chosen. Simulates N scenes (bin and floor alternating) and runs `graspkit scene eval` on them.
Run: OMP_NUM_THREADS=1 .venv/bin/python benchmarks/scene_accuracy.py [--n 60] [--seed 100]
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from graspkit.scene.evaluate import evaluate_scene_dir, summarise
from graspkit.scene.simulate import write_scene_set


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--out", default="/tmp/scene-data/bench")
    args = ap.parse_args()
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    dirs = write_scene_set(out, args.n, args.seed, "mixed")
    scores = [evaluate_scene_dir(d) for d in dirs]
    summary = summarise(scores)
    misses = [{"scene": d.name, "found": s.found, "objects": s.n_truth, "wrong_tools": [m for m in s.matches if not m["tool_right"]]}
              for d, s in zip(dirs, scores) if s.found < s.n_truth or s.tool_right < s.found]
    print(json.dumps({"summary": summary, "misses": misses}, indent=2))


if __name__ == "__main__":
    main()
