"""Forward time of one 1x4x224x224 RGB-D image for the grasp network variants (CPU).

    .venv/bin/python benchmarks/grasp_forward.py [--repeats 20] [--json]

Eager torch at 1 and 2 threads and onnxruntime (2 intra-op threads) for the reference GR-ConvNet
(32 channels), the paper's improved net and the lean default. Timings are the median of
``--repeats`` runs after warm-up; the machine is shared, so expect noise.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from graspkit.grasp.model import OUTPUTS, PRESETS, build_grasp_net, count_parameters
from graspkit.nn.export import OnnxModel, export_onnx


def median_ms(fn, repeats: int) -> float:
    for _ in range(3):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--variants", nargs="*", default=list(PRESETS))
    args = ap.parse_args()
    x = torch.randn(1, 4, args.size, args.size)
    rows = []
    for name in args.variants:
        net = build_grasp_net(**PRESETS[name]).eval()
        row = {"variant": name, "parameters": count_parameters(net)}
        with torch.no_grad():
            for threads in (1, 2):
                torch.set_num_threads(threads)
                row[f"torch_{threads}t_ms"] = round(median_ms(lambda: net(x), args.repeats), 2)
        with tempfile.TemporaryDirectory() as tmp:
            path = export_onnx(net, x, Path(tmp) / "m.onnx", list(OUTPUTS))
            for threads in (1, 2):
                ort = OnnxModel(path, threads=threads)
                xn = x.numpy()
                row[f"onnx_{threads}t_ms"] = round(median_ms(lambda: ort(xn), args.repeats), 2)
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |\n|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(str(r[k]) for k in keys) + " |")


if __name__ == "__main__":
    np.random.seed(0)
    main()
