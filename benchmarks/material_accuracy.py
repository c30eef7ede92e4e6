"""Material figures: the shipped classifier on held-out simulated images (target >= 98 %, per class)
and its inference time (target < 5 ms per image); plus a colour-only baseline, to show that colour
is no shortcut in the simulated images.
Run: .venv/bin/python benchmarks/material_accuracy.py [--n 1000] [--seed 424242] [--style photo|framed|rendered|studio] [--model M] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from graspkit.material.evaluate import confusion_matrix, scores_from_confusion
from graspkit.material.predict import MaterialClassifier
from graspkit.sim.material_images import material_samples


def colour_baseline(images: np.ndarray, labels: np.ndarray) -> float:
    """Nearest class mean on mean RGB + std, fitted on the first half, scored on the second."""
    f = np.concatenate([images.reshape(len(images), -1, 3).mean(1), images.reshape(len(images), -1, 3).std(1)], 1)
    half = len(f) // 2
    mu, sd = f[:half].mean(0), f[:half].std(0) + 1e-9
    f = (f - mu) / sd
    cents = np.stack([f[:half][labels[:half] == k].mean(0) for k in np.unique(labels)])
    pred = np.argmin(((f[half:, None] - cents[None]) ** 2).sum(-1), 1)
    return float((pred == labels[half:]).mean())


def _per_image(times: list[float], batch: int) -> dict[str, float]:
    """Median and best of the timed runs, ms per image (the best shows the CPU without the other jobs)."""
    return {"median": round(1000 * statistics.median(times) / batch, 2), "min": round(1000 * min(times) / batch, 2)}


def timing(clf: MaterialClassifier, images: np.ndarray, threads: int, batch: int, reps: int = 40) -> dict:
    torch.set_num_threads(threads)
    x = clf.transform.to_tensor(images[:batch])
    with torch.no_grad():
        clf.model(x)
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            clf.model(x)
            times.append(time.perf_counter() - t0)
    return _per_image(times, batch)


def onnx_timing(model: str | None, images: np.ndarray, threads: int, batch: int, reps: int = 40) -> dict:
    onnx = MaterialClassifier.load(model, device="cpu", backend="onnx", threads=threads)
    x = onnx.transform.to_array(images[:batch])
    onnx.engine.run(x)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        onnx.engine.run(x)
        times.append(time.perf_counter() - t0)
    return _per_image(times, batch)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=424242, help="a seed the training set (seed 0) did not use")
    ap.add_argument("--model", default=None)
    ap.add_argument("--style", default="photo", help="simulator style of the held-out images (photo | framed | rendered | studio)")
    ap.add_argument("--workers", type=int, default=1, help="processes drawing the held-out images (the same images whatever their number)")
    ap.add_argument("--timing-only", action="store_true", help="skip the accuracy figures (64 images for timing)")
    args = ap.parse_args()
    if args.workers < 1:
        ap.error(f"--workers: expected at least 1, got {args.workers}")
    clf = MaterialClassifier.load(args.model, device="cpu")
    samples = list(material_samples(64 if args.timing_only else args.n, args.seed, tuple(clf.classes), style=args.style,
                                    workers=args.workers))
    images = np.stack([s.image for s in samples])
    labels = np.array([clf.classes.index(s.material) for s in samples])
    torch.set_num_threads(1)
    p = clf.probabilities(images)
    report = scores_from_confusion(confusion_matrix(labels, p.argmax(1), len(clf.classes)), clf.classes)
    kinds: dict[str, list[int]] = {}
    for s, ok in zip(samples, p.argmax(1) == labels):
        kinds.setdefault(s.kind, []).append(int(ok))
    from torch.utils.flop_counter import FlopCounterMode

    with torch.no_grad(), FlopCounterMode(display=False) as flops:
        clf.model(clf.transform.to_tensor(images[:1]))
    out = {"machine": f"{os.cpu_count()}-core CPU", "load_average": os.getloadavg(), "n": len(samples), "seed": args.seed, "style": args.style,
           "architecture": clf.config.architecture.name, "input_size": clf.transform.size,
           "parameters": int(sum(p.numel() for p in clf.model.parameters())),
           "mflops_per_image": round(flops.get_total_flops() / 1e6, 1),
           "accuracy": report["accuracy"], "per_class": report["per_class"], "confusion": report["confusion"],
           "worst_kinds": sorted(((k, round(float(np.mean(v)), 3), len(v)) for k, v in kinds.items()),
                                 key=lambda t: t[1])[:6],
           "colour_only_baseline_accuracy": colour_baseline(images, labels),
           "ms_per_image": {f"torch_{t}thr_batch{b}": timing(clf, images, t, b) for t in (1, 2) for b in (1, 16)}}
    for t in (1, 2):
        for b in (1, 16):
            out["ms_per_image"][f"onnx_{t}thr_batch{b}"] = onnx_timing(args.model, images, t, b)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
