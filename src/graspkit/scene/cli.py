"""`graspkit scene ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False)

CLOUD_HELP = "Point cloud (.pcd, .ply) or depth image (.png mm, .tiff/.npy m; needs --intrinsics), camera frame."


@app.callback()
def scene() -> None:
    """Objects in a point cloud, the next target and the tool (paper 001)."""


def _load(cloud: Path, intrinsics: Path | None, depth_scale: float | None, pose: Path | None, config: Path | None):
    from graspkit.io.pointcloud import DEPTH_SUFFIXES, check_depth_scale, read_cloud
    from graspkit.scene.config import load_config
    from graspkit.scene.pose import load_pose

    check_depth_scale(depth_scale)  # options first, before any file is read
    if depth_scale is not None and cloud.suffix.lower() not in DEPTH_SUFFIXES:
        raise ValueError(f"--depth-scale applies to depth images ({', '.join(DEPTH_SUFFIXES)}), not to {cloud.name}")
    cfg = load_config(config)
    T = load_pose(pose) if pose else None
    return read_cloud(cloud, intrinsics, depth_scale), cfg, T


_pose_opt = typer.Option(None, "--pose", help="JSON with a 4x4 'T_world_camera' (e.g. a simulated scene.json); "
                                              "default: estimated from the floor/table plane.")
_config_opt = typer.Option(None, "--config", help="Scene config JSON (workspace, support, cluster, plane, tool); "
                                                  "partial files are fine.")
_intr_opt = typer.Option(None, "--intrinsics", help="Camera intrinsics JSON, for a depth-image CLOUD.")
_scale_opt = typer.Option(None, "--depth-scale", help="Metres per depth unit (default: PNG = mm, float = m).")


@app.command()
def segment(
    cloud: Path = typer.Argument(..., help=CLOUD_HELP),
    pose: Optional[Path] = _pose_opt,
    config: Optional[Path] = _config_opt,
    intrinsics: Optional[Path] = _intr_opt,
    depth_scale: Optional[float] = _scale_opt,
    labels: Optional[Path] = typer.Option(None, help="Write per-point labels (-1 = none) as .npy here."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Workspace filter, support-plane removal and clustering: the objects of CLOUD on its support, and
    the clusters outside it (label -2, -3, ...), each with why."""
    import numpy as np

    from graspkit.console import emit, make_table, settings, user_errors
    from graspkit.io.atomic import atomic_path
    from graspkit.scene.pipeline import segment_cloud

    common.check_out_file(labels, "--labels")
    with user_errors():
        pc, cfg, T = _load(cloud, intrinsics, depth_scale, pose, config)
        seg = segment_cloud(pc, cfg, T, settings().seed)
        if labels:
            with atomic_path(labels) as tmp, open(tmp, "wb") as f:  # a file object: np.save adds no .npy
                np.save(f, seg.labels.reshape(pc.grid) if pc.organised else seg.labels)
    objs = []
    for k, vox in enumerate(seg.objects):
        lo, hi = vox.min(axis=0), vox.max(axis=0)
        objs.append({"cluster": k, "n_points": int((seg.labels == k).sum()), "n_voxels": len(vox),
                     "centroid": np.round(vox.mean(axis=0), 4).tolist(), "bbox_min": np.round(lo, 4).tolist(),
                     "bbox_max": np.round(hi, 4).tolist()})
    result = {"cloud": str(cloud), "frame": "world", "pose": seg.pose_source,
              "T_world_camera": np.round(seg.T_world_camera, 5).tolist(),
              "support_plane": np.round(seg.support_plane, 5).tolist(), "n_points": seg.n_points,
              "n_workspace": seg.n_workspace, "objects": objs, **seg.extent_record(),
              "timings_ms": {k: round(v, 2) for k, v in seg.timings_ms.items()}}
    emit(result, as_json, lambda: make_table(
        f"{cloud.name}: {len(objs)} objects, {len(result['outside'])} outside the support (pose {seg.pose_source})",
        ["cluster", "points", "centroid (m)", "outside: why"],
        [[o["cluster"], o["n_points"], ", ".join(f"{v:.3f}" for v in o["centroid"]), ""] for o in objs]
        + [[o["label"], o["n_points"], ", ".join(f"{v:.3f}" for v in o["position"]), o["reason"]]
           for o in result["outside"]]))


@app.command()
def plan(
    cloud: Path = typer.Argument(..., help=CLOUD_HELP),
    pose: Optional[Path] = _pose_opt,
    config: Optional[Path] = _config_opt,
    intrinsics: Optional[Path] = _intr_opt,
    depth_scale: Optional[float] = _scale_opt,
    png: Optional[Path] = typer.Option(None, help="Write a picture of clusters, grasp points and normals here."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan as JSON (keys 'objects' and 'outside')."),
) -> None:
    """Pick plan: per object (highest first) the tool, grasp position, normal, dimensions and reason;
    then the clusters outside the support, each with why."""
    from graspkit.console import emit, make_table, settings, user_errors
    from graspkit.report.html import save_figure
    from graspkit.scene.figure import plan_figure
    from graspkit.scene.pipeline import plan_picks

    common.check_out_file(png, "--png")
    with user_errors():
        pc, cfg, T = _load(cloud, intrinsics, depth_scale, pose, config)
        p = plan_picks(pc, cfg, T, settings().seed)
        result = {"cloud": str(cloud), **p.to_dict()}
        if png:
            save_figure(plan_figure(pc, p, cloud.name), png)
            result["png"] = str(png)
    emit(result, as_json, lambda: make_table(
        f"{cloud.name}: pick plan ({len(p.objects)} objects, {len(result['outside'])} outside the support, "
        f"{p.timings_ms['total']:.0f} ms)",
        ["rank", "tool", "position (m)", "dimensions (m)", "reason"],
        [[o["rank"], o["tool"], ", ".join(f"{v:.3f}" for v in o["position"]),
          " x ".join(f"{v:.3f}" for v in o["dimensions"]), o["reason"]] for o in result["objects"]]
        + [["outside", "-", ", ".join(f"{v:.3f}" for v in o["position"]),
            " x ".join(f"{v:.3f}" for v in o["dimensions"]), f"{o['n_points']} points; {o['reason']}"]
           for o in result["outside"]]))


@app.command()
def simulate(
    out: Path = typer.Option(..., "--out", help="Folder for scene_<i>/ sub-folders."),
    n: int = typer.Option(20, "--n", min=1, help="Number of scenes."),
    container: str = typer.Option("mixed", help="bin | floor | mixed (alternating)."),
    config: Optional[Path] = _config_opt,
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Simulate RGB-D scenes of boxes, cartons, bottles and bags with ground truth per point."""
    from graspkit.console import emit, progress, settings, user_errors
    from graspkit.runtime import track
    from graspkit.scene.config import load_config
    from graspkit.scene.simulate import write_scene_set

    common.check_out_dir(out)
    with user_errors(), progress():
        paths = write_scene_set(out, n, settings().seed, container, load_config(config),
                                progress=lambda it: track(it, "scenes", total=n))
    emit({"out": str(out), "scenes": len(paths), "container": container, "seed": settings().seed}, as_json)


@app.command("eval")
def evaluate(
    data: Path = typer.Argument(..., help="Folder of simulated scenes (scene_<i>/ with cloud.pcd, scene.json).",
                                metavar="DATA"),
    config: Optional[Path] = typer.Option(None, "--config", help="Scene config for every scene (default: each "
                                                                 "scene's own config.json)."),
    out: Optional[Path] = typer.Option(None, help="Write the full report (per scene, per object) as JSON here."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Objects found (point-set IoU >= 0.5), right tool, time per step, over simulated scenes."""
    from graspkit.console import emit, fail, make_table, progress, settings, user_errors
    from graspkit.io.atomic import write_json
    from graspkit.runtime import track
    from graspkit.scene.config import load_config
    from graspkit.scene.evaluate import evaluate_scene_dir, summarise

    common.check_out_file(out, "--out")
    if not data.is_dir():
        fail(f"{data}: no such folder" if not data.exists() else f"{data}: not a folder of scenes")
    subs = sorted(p for p in data.glob("*") if p.is_dir() and not p.name.startswith("."))
    dirs = [p for p in subs if (p / "scene.json").is_file()]
    if not dirs:
        fail(f"{data}: no scene folders (sub-folders with scene.json) found")
    skipped = [{"path": str(p), "reason": "no scene.json"} for p in subs if p not in dirs]
    common.warn_skipped(skipped, "sub-folders")
    with user_errors(), progress():
        cfg = load_config(config) if config else None
        scores = [evaluate_scene_dir(d, cfg, settings().seed) for d in track(dirs, "scenes")]
    summary = summarise(scores)
    summary["skipped"] = skipped
    if out:
        with user_errors():
            write_json(out, {"summary": summary, "scenes": [
                {"scene": str(d), "objects": s.n_truth, "found": s.found, "tool_right": s.tool_right,
                 "false_clusters": s.false_clusters, "matches": s.matches} for d, s in zip(dirs, scores)]})
    emit(summary, as_json, lambda: make_table(
        f"scene eval: {summary['scenes']} scenes, {summary['objects']} objects", ["figure", "value"],
        [["objects found (IoU >= 0.5)", f"{summary['found']} ({100 * (summary['found_rate'] or 0):.1f} %)"],
         ["right tool", f"{summary['tool_right']} ({100 * (summary['tool_rate'] or 0):.1f} %)"],
         ["false clusters", summary["false_clusters"]]]
        + [[f"time {k} (ms, mean / p95)", f"{v['mean']:.1f} / {v['p95']:.1f}"] for k, v in summary["timings_ms"].items()]))
