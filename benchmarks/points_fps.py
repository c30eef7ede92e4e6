"""Frames per second of the full points detector (network + locator) on 288 x 288 images.

Usage: .venv/bin/python benchmarks/points_fps.py [--kind conveyor|supports] [--model DIR] [--views N]
       [--frames 200] [--json]
Times eager torch and onnxruntime (1 and 2 threads) on simulated images of the kind, by wall clock
and by the process's CPU time (the machine is shared, so wall clock is noisy); the locator (scipy
maximum filter) and the model's test-time views (inference.views, or --views) are included in every
frame. Target (paper 002's conveyor detector): >= 40 FPS on this CPU.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--kind", default="conveyor", choices=["conveyor", "supports"])
    ap.add_argument("--model", default=None, help="bundle folder (default: the shipped model of --kind)")
    ap.add_argument("--views", type=int, default=None, help="test-time views (default: the model's)")
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import torch

    from graspkit.points.predict import Predictor, export_points_onnx
    from graspkit.sim import conveyor, supports

    rng = np.random.default_rng(123)
    if args.kind == "conveyor":
        images = [conveyor.render_scene(rng, conveyor.SURFACES[i % 5])[0] for i in range(16)]
    else:
        images = [supports.render_supports(rng)[0] for _ in range(16)]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = Predictor.load(args.model, args.kind, device="cpu", views=args.views)
        onnx_path = Path(tmp) / "points.onnx"
        export_points_onnx(base.model, base.transform.normalise(images[0][None]), onnx_path)
        for name, threads, onnx in [("torch, 1 thread", 1, None), ("torch, 2 threads", 2, None),
                                    ("onnxruntime, 1 thread", 1, onnx_path), ("onnxruntime, 2 threads", 2, onnx_path)]:
            torch.set_num_threads(threads)
            pred = Predictor.load(base.path, device="cpu", threads=threads, views=base.views,
                                  backend="onnx" if onnx else "torch", onnx_path=onnx)
            for img in images[:5]:
                pred.predict(img)  # warm up
            t0, c0 = time.perf_counter(), time.process_time()
            n_points = 0
            for i in range(args.frames):
                n_points += len(pred.predict(images[i % len(images)]).points)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            # CPU seconds per frame: on a machine shared with other jobs, frames / CPU time is what this
            # process would reach alone (exact for one thread, a lower bound with more)
            results[name] = {"fps": args.frames / dt, "ms_per_frame": 1000 * dt / args.frames,
                             "cpu_ms_per_frame": 1000 * cpu / args.frames, "fps_from_cpu_time": args.frames / cpu,
                             "points_per_frame": n_points / args.frames}
        params = sum(p.numel() for p in base.model.parameters())
    doc = {"benchmark": "points detector FPS (288x288, network + locator)", "frames": args.frames,
           "parameters": params, "model": str(base.path), "kind": args.kind, "views": base.views,
           "results": results, "target_fps": 40,
           "best_fps": max(r["fps"] for r in results.values())}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        for k, v in results.items():
            print(f"{k:24s} {v['fps']:7.1f} FPS  ({v['ms_per_frame']:.1f} ms/frame; "
                  f"{v['fps_from_cpu_time']:.1f} FPS from CPU time)")


if __name__ == "__main__":
    main()
