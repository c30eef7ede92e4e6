"""Scene figure: what is found on the real Kinect clouds of ../shared/realdata/pcl, with no options
(pose estimated from the floor, default workspace and tools): the objects planned and the clusters
outside the support, with why. Writes a PNG per cloud.
Run: OMP_NUM_THREADS=1 .venv/bin/python benchmarks/scene_real.py [--png-dir /tmp/scene-data/real]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from graspkit.io.pointcloud import read_cloud
from graspkit.report.html import save_figure
from graspkit.scene.figure import plan_figure
from graspkit.scene.pipeline import plan_picks

REAL = Path("/work/shared/realdata/pcl")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--png-dir", default="/tmp/scene-data/real")
    args = ap.parse_args()
    results = {}
    for f in sorted(REAL.glob("*.pcd")):
        cloud = read_cloud(f)
        try:
            plan = plan_picks(cloud)
        except ValueError as exc:
            results[f.name] = {"error": str(exc)}
            continue
        save_figure(plan_figure(cloud, plan, f.name), Path(args.png_dir) / f"{f.stem}.png")
        d = plan.to_dict()
        results[f.name] = {"grid": cloud.grid, "finite_points": d["n_points"], "in_workspace": d["n_workspace"],
                           "camera_height_m": round(plan.segmentation.T_world_camera[2, 3], 3),
                           "objects": [{k: o[k] for k in ("tool", "position", "dimensions", "n_points", "reason")}
                                       for o in d["objects"]],
                           "outside": [{k: o[k] for k in ("position", "dimensions", "n_points", "reason")}
                                       for o in d["outside"]]}
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
