"""Speed of the verify job: projection of one 12,000-point scan, verification of one pair.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/verify_speed.py [--model DIR] [--repeat 200]

Targets (issue 3): projection < 1 ms; one pair (projection of both scans, difference, CNN) < 5 ms.
Prints JSON. The machine is shared, so medians over many repeats are reported with the 10th/90th
percentiles.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def timed(fn, repeat: int) -> dict:
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    ms = np.array(ts) * 1000
    return {"median_ms": float(np.median(ms)), "p10_ms": float(np.percentile(ms, 10)),
            "p90_ms": float(np.percentile(ms, 90)), "repeat": repeat}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    from graspkit.sim.container import ScannerModel, SimConfig, simulate_sequence
    from graspkit.verify.difference import raw_pair
    from graspkit.verify.predict import Verifier
    from graspkit.verify.range_image import project_scan

    cfg = SimConfig(picks=(1, 1), scanner=ScannerModel(rows=(150, 150)))  # 150 rows x 80 yaws = 12,000 points
    scans, _ = simulate_sequence(0, 123, cfg)
    before, after = scans
    assert before.n_points == 12_000
    v = Verifier.load(args.model, device="cpu")
    v_onnx = Verifier.load(args.model, backend="onnx", threads=args.threads)
    grid = v.transform.grid
    out = {"points_per_scan": before.n_points, "grid": [grid.height, grid.width], "threads": args.threads}
    out["projection_cold"] = timed(lambda: project_scan(before, grid, cache=False), max(args.repeat // 4, 20))
    out["projection_cached_pattern"] = timed(lambda: project_scan(before, grid), args.repeat * 5)

    def pair(verifier=v):
        return verifier.p_failure(verifier.transform.standardise(raw_pair(project_scan(before, grid),
                                                                          project_scan(after, grid)))[None])

    out["pair_torch"] = timed(pair, args.repeat)
    out["pair_onnxruntime"] = timed(lambda: pair(v_onnx), args.repeat)
    out["onnx_matches_torch"] = abs(float(pair(v_onnx)[0]) - float(pair()[0])) < 1e-5

    def pair_cold():
        return v.p_failure(v.transform.standardise(raw_pair(project_scan(before, grid, cache=False),
                                                            project_scan(after, grid, cache=False)))[None])

    out["pair_torch_uncached_projection"] = timed(pair_cold, max(args.repeat // 4, 20))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
