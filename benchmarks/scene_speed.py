"""Scene figure: segmentation + pick plan of one 640x480 cloud (target < 100 ms on this CPU).

Times `plan_picks` (pose given, as a mounted camera has it) on simulated Kinect clouds and on the
real PCL Kinect frame (pose estimated from the floor), per step, median over runs.
Run: OMP_NUM_THREADS=1 .venv/bin/python benchmarks/scene_speed.py [--runs 20]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from graspkit.io.pointcloud import read_cloud
from graspkit.scene.config import SceneConfig
from graspkit.scene.pipeline import plan_picks
from graspkit.scene.simulate import scene_config_for, sim_config_for
from graspkit.sim.bin_scene import simulate_bin_scene

REAL = Path("/work/shared/realdata/pcl/frame_20121214T142255.814212.pcd")


def bench(cloud, cfg, T, runs: int) -> dict:
    plan_picks(cloud, cfg, T)  # warm-up (imports, caches)
    walls, steps = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        p = plan_picks(cloud, cfg, T)
        walls.append(1000 * (time.perf_counter() - t0))
        steps.append(p.timings_ms)
    keys = steps[0].keys()
    return {"objects": len(p.objects), "wall_ms_median": round(statistics.median(walls), 1),
            "wall_ms_min": round(min(walls), 1), "wall_ms_max": round(max(walls), 1),
            "steps_ms_median": {k: round(statistics.median(s[k] for s in steps), 1) for k in keys}}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--scenes", type=int, default=3)
    args = ap.parse_args()
    out = {"machine": f"{os.cpu_count()}-core CPU, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}",
           "load_average": os.getloadavg(), "simulated": []}
    base = SceneConfig()
    for seed in range(args.scenes):
        s = simulate_bin_scene(seed, sim_config_for(base, ("bin", "floor")[seed % 2]))
        c = s.cloud()
        r = bench(c, scene_config_for(s, base), s.T_world_camera, args.runs)
        r["finite_points"] = int(np.isfinite(c.points[..., 2]).sum())
        out["simulated"].append({"seed": seed, "container": s.container, **r})
    if REAL.is_file():
        out["real_kinect_frame"] = bench(read_cloud(REAL), base, None, args.runs)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
