"""Evaluation as paper 001 measures it: objects found, tool choice, time per step.

An object counts as found when a cluster's point set overlaps its ground-truth points with an
intersection over union of at least 0.5 (one-to-one matching, highest IoU first); its tool is right
when the matched cluster's tool equals the expected one. Points without a return are in neither set.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.scene.pipeline import PickPlan

log = logging.getLogger(__name__)

IOU_FOUND = 0.5
MIN_TRUTH_POINTS = 30  #: ground-truth objects with fewer visible points are not counted


def point_set_iou(pred: np.ndarray, truth: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, list[int], list[int]]:
    """IoU matrix ``(T, P)`` between truth objects and predicted clusters, over ``valid`` points.

    ``pred`` holds cluster indices (``< 0`` = none), ``truth`` object ids (``<= 0`` = none), both per point.
    """
    pred, truth = pred[valid], truth[valid]
    t_ids = [int(t) for t, c in zip(*np.unique(truth[truth > 0], return_counts=True)) if c >= MIN_TRUTH_POINTS]
    p_ids = [int(p) for p in np.unique(pred[pred >= 0])]
    iou = np.zeros((len(t_ids), len(p_ids)))
    if not t_ids or not p_ids:
        return iou, t_ids, p_ids
    both = (truth > 0) & (pred >= 0) & np.isin(truth, t_ids)
    inter = np.zeros_like(iou)
    np.add.at(inter, (np.searchsorted(t_ids, truth[both]), np.searchsorted(p_ids, pred[both])), 1)
    t_size = np.array([(truth == t).sum() for t in t_ids])
    p_size = np.array([(pred == p).sum() for p in p_ids])
    iou = inter / (t_size[:, None] + p_size[None, :] - inter)
    return iou, t_ids, p_ids


def match(iou: np.ndarray, threshold: float = IOU_FOUND) -> list[tuple[int, int, float]]:
    """Greedy one-to-one matching, highest IoU first: ``(truth row, pred column, IoU)``."""
    pairs = []
    used_t, used_p = set(), set()
    for flat in np.argsort(-iou, axis=None):
        i, j = np.unravel_index(flat, iou.shape)
        if iou[i, j] < threshold:
            break
        if i in used_t or j in used_p:
            continue
        used_t.add(i)
        used_p.add(j)
        pairs.append((int(i), int(j), float(iou[i, j])))
    return pairs


@dataclass
class SceneScore:
    n_truth: int
    found: int
    tool_right: int
    false_clusters: int
    matches: list[dict[str, Any]] = field(default_factory=list)
    timings_ms: dict[str, float] = field(default_factory=dict)


def score_scene(plan: PickPlan, truth_labels: np.ndarray, truth_objects: list[dict], valid: np.ndarray) -> SceneScore:
    """Score one plan against per-point truth labels (flattened grid) and the truth objects."""
    iou, t_ids, p_ids = point_set_iou(plan.segmentation.labels, truth_labels, valid)
    pairs = match(iou)
    by_cluster = {o.cluster: o for o in plan.objects}
    by_id = {int(o["id"]): o for o in truth_objects}
    matches, tool_right = [], 0
    for i, j, v in pairs:
        o = by_cluster[p_ids[j]]
        t = by_id[t_ids[i]]
        ok = o.choice.tool == t["tool"]
        tool_right += ok
        matches.append({"truth_id": t_ids[i], "kind": t["kind"], "iou": round(v, 3), "tool": o.choice.tool,
                        "expected_tool": t["tool"], "tool_right": bool(ok), "reason": o.choice.reason})
    return SceneScore(len(t_ids), len(pairs), tool_right, len(p_ids) - len(pairs), matches, dict(plan.timings_ms))


def summarise(scores: list[SceneScore]) -> dict[str, Any]:
    n = sum(s.n_truth for s in scores)
    found = sum(s.found for s in scores)
    right = sum(s.tool_right for s in scores)
    steps = sorted({k for s in scores for k in s.timings_ms})
    timing = {k: {"mean": round(float(np.mean([s.timings_ms.get(k, 0.0) for s in scores])), 2),
                  "p95": round(float(np.percentile([s.timings_ms.get(k, 0.0) for s in scores], 95)), 2)}
              for k in steps}
    per_kind: dict[str, dict[str, int]] = {}
    for s in scores:
        for m in s.matches:
            d = per_kind.setdefault(m["kind"], {"found": 0, "tool_right": 0})
            d["found"] += 1
            d["tool_right"] += m["tool_right"]
    return {"scenes": len(scores), "objects": n, "found": found, "found_rate": found / n if n else None,
            "tool_right": right, "tool_rate": right / n if n else None,
            "tool_rate_of_found": right / found if found else None,
            "false_clusters": sum(s.false_clusters for s in scores), "found_per_kind": per_kind,
            "timings_ms": timing}


def evaluate_scene_dir(scene_dir: str | Path, cfg=None, seed: int = 0) -> SceneScore:
    """Plan and score one scene folder written by :func:`graspkit.sim.bin_scene.write_bin_scene`."""
    from graspkit.io.errors import DataFormatError
    from graspkit.io.pointcloud import read_cloud
    from graspkit.scene.config import load_config
    from graspkit.scene.pipeline import plan_picks
    from graspkit.sim.bin_scene import read_scene_truth

    d = Path(scene_dir)
    truth = read_scene_truth(d)
    cloud = read_cloud(d / "cloud.pcd")
    if cloud.labels is None:
        raise DataFormatError("the cloud has no 'label' field, so there is no ground truth", path=d / "cloud.pcd")
    if cfg is None:
        cfg = load_config(d / "config.json") if (d / "config.json").is_file() else None
    plan = plan_picks(cloud, cfg, np.asarray(truth["T_world_camera"]), seed)
    valid = np.isfinite(cloud.points.reshape(-1, 3)).all(axis=1)
    return score_scene(plan, cloud.labels.reshape(-1), truth["objects"], valid)
