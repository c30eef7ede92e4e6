"""Did the pick take the object away? The overhead camera's depth before and after a pick, compared
on the target's pixels: paper 000's idea (the difference of the states before and after a pick)
applied to the bin cell's RGB-D camera.

A pick that took its target leaves the target's pixels **farther** from the camera (the table or
what lay below shows through), and no new volume **nearer** elsewhere in view. A miss leaves them as
they were; an object that fell back onto the pile leaves the pixels it vacated farther *and* makes
as much nearer where it landed. A neighbour that rolls, slides or topples when the target leaves
makes the depth nearer where it arrives and farther where it was, by about the same volume, so what
arrived is counted as **volume**, net of what left outside the target (a bottle that falls over
covers three times the pixels it stood on, but not more volume). The verdict:

- ``removed_share``: of the target's pixels with depth in both pictures, the share now at least
  :data:`CHANGE_M` farther;
- ``appeared_share``: outside the target, inside the watched region, the volume under the depth
  image that became nearer (pixels at least :data:`CHANGE_M` nearer, times how much), less the
  volume that became farther (at least :data:`CHANGE_M`), as a share of the volume that left the
  target's pixels (0 when negative; pixel areas taken as equal, the table being flat and the view
  straight down);
- **picked** when ``removed_share >= REMOVED_SHARE`` and ``appeared_share < APPEARED_SHARE``;
  not evaluable (``None``) when fewer than :data:`MIN_PIXELS` of the target's pixels have depth in
  both pictures.

The camera sees the pile, not the bins: a pick that lifts its object and then drops it outside the
view, or into the wrong bin, looks like a success here. The scenario scores the verdicts against
both truths (the object left the pile; the pick succeeded) so that this blind spot is counted, not
hidden.

The thresholds are fixed from the sensor and the objects, not fitted: 10 mm is ten of the stereo
model's 1 mm depth steps and about eight times its axial noise at 0.6 m (1.3 mm), and below the
height of every object of the bin scenario (the flattest, the gelatin box lying flat, stands
2.8 cm); half of the target's pixels allows for the holes and edges the stereo model leaves.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

CHANGE_M = 0.010
REMOVED_SHARE = 0.5
APPEARED_SHARE = 0.5
MIN_PIXELS = 20


@dataclass
class PickVerdict:
    picked: bool | None  # None: not evaluable
    removed_share: float
    appeared_share: float
    target_px: int  # target pixels with depth in both pictures
    reason: str

    def to_dict(self) -> dict:
        d = asdict(self)
        d["removed_share"] = round(d["removed_share"], 4)
        d["appeared_share"] = round(d["appeared_share"], 4)
        return d


def judge_removal(before: np.ndarray, after: np.ndarray, target: np.ndarray,
                  watched: np.ndarray | None = None) -> PickVerdict:
    """The verdict on one pick from the depth ``before`` and ``after`` it (``(H, W)`` metres along the
    optical axis, 0 = no data), the target's pixels ``target`` (``(H, W)`` bool, the scene job's
    cluster in the picture before) and the region watched for new objects (``watched``, default the
    whole picture)."""
    before, after = np.asarray(before, float), np.asarray(after, float)
    target = np.asarray(target, bool)
    if before.shape != after.shape or target.shape != before.shape:
        raise ValueError(f"judge_removal: depth before {before.shape}, after {after.shape} and target "
                         f"{target.shape} must have one shape")
    watched = np.ones_like(target) if watched is None else np.asarray(watched, bool)
    both = (before > 0) & (after > 0)
    seen = target & both
    n = int(seen.sum())
    if n < MIN_PIXELS:
        return PickVerdict(None, 0.0, 0.0, n, f"only {n} of the target's {int(target.sum())} pixels have depth "
                                              f"before and after (need {MIN_PIXELS})")
    diff = after - before
    removed = float((diff[seen] >= CHANGE_M).sum()) / n
    outside = both & watched & ~target
    came = float(np.where(outside & (diff <= -CHANGE_M), -diff, 0.0).sum())
    went = float(np.where(outside & (diff >= CHANGE_M), diff, 0.0).sum())
    left = float(np.where(seen & (diff >= CHANGE_M), diff, 0.0).sum())
    appeared = max(0.0, came - went) / left if left > 0 else 0.0
    if removed < REMOVED_SHARE:
        return PickVerdict(False, removed, appeared, n, f"{removed:.0%} of the target's pixels farther "
                                                        f"(needs {REMOVED_SHARE:.0%}): it is still there")
    if appeared >= APPEARED_SHARE:
        return PickVerdict(False, removed, appeared, n, f"the target left, but {appeared:.0%} of its volume "
                                                        f"appeared elsewhere: it fell back in view")
    return PickVerdict(True, removed, appeared, n, f"{removed:.0%} of the target's pixels farther, "
                                                   f"{appeared:.0%} new elsewhere")


def difference_picture(before: np.ndarray, after: np.ndarray, target: np.ndarray) -> np.ndarray:
    """An RGB picture of the change: grey where nothing changed, red where the depth grew by
    :data:`CHANGE_M` or more (something left), blue where it shrank (something arrived), black
    without depth; the target's outline in yellow."""
    from scipy import ndimage

    before, after = np.asarray(before, float), np.asarray(after, float)
    both = (before > 0) & (after > 0)
    diff = np.where(both, after - before, 0.0)
    img = np.full(before.shape + (3,), 110, np.uint8)
    img[~both] = 0
    img[diff >= CHANGE_M] = (220, 40, 40)
    img[diff <= -CHANGE_M] = (40, 90, 230)
    target = np.asarray(target, bool)
    edge = target & ~ndimage.binary_erosion(target, iterations=2)
    img[edge] = (240, 220, 40)
    return img


def median_max(values, digits: int = 1, empty=None) -> dict | None:
    """``{"median": ..., "max": ...}`` of ``values``, rounded to ``digits``; ``empty`` when there are
    none (the scenarios' timings and distances)."""
    v = np.asarray(list(values), float)
    if not v.size:
        return empty
    return {"median": round(float(np.median(v)), digits), "max": round(float(v.max()), digits)}


def failure_confusion(verdicts: list[bool | None], truths: list[bool]) -> dict:
    """Paper 000's convention: a **failure** is the positive class. ``fn``: failures judged picked,
    ``fp``: picks judged failures; ``fn_rate`` = fn / failures, ``fp_rate`` = fp / successes (``None``
    when there is none); verdicts ``None`` (not evaluable) are counted apart."""
    judged = [(v, t) for v, t in zip(verdicts, truths) if v is not None]
    tp = sum(not v and not t for v, t in judged)
    fn = sum(v and not t for v, t in judged)
    fp = sum(not v and t for v, t in judged)
    tn = sum(v and t for v, t in judged)
    return {"judged": len(judged), "not_evaluable": len(verdicts) - len(judged), "tp": tp, "fn": fn, "fp": fp,
            "tn": tn, "fn_rate": round(fn / (tp + fn), 4) if tp + fn else None,
            "fp_rate": round(fp / (fp + tn), 4) if fp + tn else None,
            "agreement": round((tp + tn) / len(judged), 4) if judged else None}
