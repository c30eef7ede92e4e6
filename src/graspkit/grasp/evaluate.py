"""The rectangle metric over a dataset, read as it is (no augmentation, labels unseen before predicting).

Protocols:

- ``fixed`` (default): the bundle's centred crop; the labels are used only to score.
- ``label-centred``: GR-ConvNet's Cornell protocol, a crop of ``input_size`` pixels at the image's
  own scale (unless ``crop_fraction`` is given) centred on the mean of the ground-truth grasp
  centres, i.e. the labels choose the crop. Offered only to compare with
  published numbers; it is not a test of a grasp detector.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.geometry import top_grasp_correct
from graspkit.grasp.inference import GraspPredictor
from graspkit.io.errors import DataFormatError
from graspkit.nn.contract import InputError
from graspkit.runtime import track

log = logging.getLogger(__name__)

PROTOCOLS = ("fixed", "label-centred")


@dataclass
class EvalResult:
    accuracy: float
    n: int
    ms_per_image: float  # preprocessing + forward + extraction, mean
    ms_forward: float
    protocol: str
    per_image: list[dict] = field(default_factory=list)
    holds: float | None = None  # share of top grasps that pass the scene's checks (simulated folders, holds=True)
    skipped: list[dict] = field(default_factory=list)  # {"path", "reason"} of every sample not scored
    # share of top grasps off the fitted support (outside its extent, below it, in the dark; images
    # where no table was found are left out of it and counted in no_support)
    off_support: float | None = None
    no_support: int = 0
    # share of top grasps whose centre is farther from every labelled grasp centre than the widest
    # labelled opening: off the object by the labels, a check that does not use the table fit
    off_labels: float | None = None

    def to_dict(self) -> dict:
        d = {"accuracy": self.accuracy, "n": self.n, "ms_per_image": self.ms_per_image,
             "ms_forward": self.ms_forward, "protocol": self.protocol, "per_image": self.per_image,
             "skipped": self.skipped, "off_support": self.off_support, "no_support": self.no_support,
             "off_labels": self.off_labels}
        return d if self.holds is None else {**d, "holds": self.holds}


def evaluate(predictor: GraspPredictor, refs, protocol: str = "fixed", crop_fraction: float | None = None,
             vis_dir: str | Path | None = None, holds: bool = False) -> EvalResult:
    """Top-1 rectangle-metric accuracy of ``predictor`` over sample references (or samples).

    ``holds``: also ask each view's geometry whether the top grasp holds
    (:func:`graspkit.sim.tabletop.grasps_hold`); only for Jacquard-format references into a folder
    written by ``graspkit grasp simulate``, whose scenes are rendered again for it."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    results, t_total, t_fwd, skipped = [], [], [], []
    warmed = False
    for ref in track(refs, "evaluate"):
        sample = ref.load() if hasattr(ref, "load") else ref
        if len(sample.grasps) == 0:  # counted and reported: an image is never dropped without a word
            log.warning("%s has no valid ground-truth grasp; skipped", sample.name)
            skipped.append({"path": sample_path(ref, sample), "reason": "no valid ground-truth grasp"})
            continue
        H, W = sample.depth.shape
        far = _far_outside(sample.grasps, W, H)
        if far:  # labels of another image (or garbage): no score can be read against them
            log.warning("%s: %s; skipped", sample.name, far)
            skipped.append({"path": sample_path(ref, sample), "reason": far})
            continue
        centre, crop = None, crop_fraction
        if protocol == "label-centred":
            centre = (float(sample.grasps.x.mean()), float(sample.grasps.y.mean()))
            if crop is None:
                crop = predictor.transform.input_size / min(H, W)
        frame = predictor.transform.frame(H, W, centre=centre, crop_fraction=crop)
        try:
            predictor.check_inputs(sample.rgb, sample.depth)
        except InputError as exc:  # name the sample's file, not just "depth"
            raise DataFormatError(exc.reason, path=input_path(ref, exc.field)) from None
        if not warmed:  # the first calls pay for allocator and kernel set-up: keep them out of the mean
            predictor.predict(sample.rgb, sample.depth, frame)
            warmed = True
        pred = predictor.predict(sample.rgb, sample.depth, frame)
        ok = top_grasp_correct(pred.grasps, sample.grasps)
        t_total.append(pred.ms_total)
        t_fwd.append(pred.ms_forward)
        best = pred.grasps[0] if len(pred.grasps) else None
        results.append({"name": sample.name, "object_id": sample.object_id, "correct": ok,
                        "grasp": None if best is None else {k: float(getattr(best, k)[0]) for k in
                                                            ("x", "y", "angle", "opening", "jaw", "quality")},
                        "off_support": pred.off_support(), "off_labels": off_labels(best, sample.grasps)})
        if holds:
            results[-1]["holds"] = _holds(ref, sample, best)
        if vis_dir is not None:
            from graspkit.grasp.visualise import save_prediction_figure

            save_prediction_figure(Path(vis_dir) / f"{sample.name}.png", sample, pred, ok)
    n = len(results)
    acc = float(np.mean([r["correct"] for r in results])) if n else 0.0
    share = (float(np.mean([r["holds"] for r in results])) if n else 0.0) if holds else None
    known = [r["off_support"] for r in results if r["off_support"] is not None]
    labelled = [r["off_labels"] for r in results if r["off_labels"] is not None]
    return EvalResult(accuracy=acc, n=n, ms_per_image=float(np.mean(t_total)) if n else 0.0,
                      ms_forward=float(np.mean(t_fwd)) if n else 0.0, protocol=protocol, per_image=results,
                      holds=share, skipped=skipped, off_support=float(np.mean(known)) if known else None,
                      no_support=sum(r["off_support"] is None and r["grasp"] is not None for r in results),
                      off_labels=float(np.mean(labelled)) if labelled else None)


def off_labels(best, truth) -> bool | None:
    """Whether grasp ``best`` (one, image pixels) is centred farther from every labelled grasp centre
    than the widest labelled opening (None: no grasp)."""
    if best is None or len(best) == 0 or len(truth) == 0:
        return None
    d = np.hypot(np.asarray(truth.x) - best.x[0], np.asarray(truth.y) - best.y[0])
    return bool(d.min() > float(np.max(truth.opening)))


#: a labelled grasp centre further than this share of the image side outside it is "far outside"
OUTSIDE_MARGIN = 0.1


def _far_outside(grasps, width: int, height: int) -> str | None:
    """Why the labels cannot belong to a ``width`` x ``height`` image (centres far outside it), or ``None``."""
    x, y = np.asarray(grasps.x, float), np.asarray(grasps.y, float)
    mx, my = OUTSIDE_MARGIN * width, OUTSIDE_MARGIN * height
    out = ~((x >= -mx) & (x <= width - 1 + mx) & (y >= -my) & (y <= height - 1 + my))
    if not out.any():
        return None
    k = int(np.flatnonzero(out)[0])
    return (f"{int(out.sum())} of {len(x)} ground-truth grasp centres lie far outside the {width} x {height} image "
            f"(first at x {x[k]:.6g}, y {y[k]:.6g})")


def input_path(ref, field: str) -> str:
    """The file of a sample reference that holds the input ``field`` (``depth`` or ``rgb``)."""
    files = getattr(ref, "files", None)
    if hasattr(files, "positives"):  # Cornell: depth from the tiff, else from the point cloud
        path = files.rgb if field == "rgb" else (files.depth or files.cloud)
        return str(path)
    if hasattr(files, "path"):  # Jacquard
        return str(files.path("RGB.png" if field == "rgb" else f"{getattr(ref, 'depth', 'perfect')}_depth.tiff"))
    return f"{getattr(ref, 'name', ref)} ({field})"


def sample_path(ref, sample=None) -> str:
    """The label file of a sample reference (what a person opens to see why it was skipped)."""
    files = getattr(ref, "files", None)
    if getattr(files, "positives", None) is not None:  # Cornell
        return str(files.positives)
    if hasattr(files, "path"):  # Jacquard
        return str(files.path("grasps.txt"))
    return str(getattr(sample, "name", ref))


def _holds(ref, sample, best) -> bool:
    """Whether the top grasp ``best`` of a simulated view passes its scene's checks."""
    from graspkit.sim.tabletop import grasps_hold, view_scene

    folder = getattr(getattr(ref, "files", None), "folder", None)
    if folder is None:
        raise ValueError(f"{sample.name}: holds needs views read from a folder written by `graspkit grasp simulate`")
    scene = view_scene(folder, sample.name, sample.rgb)  # first: a foreign view is refused either way
    return best is not None and len(best) > 0 and bool(grasps_hold(scene, best)[0])
