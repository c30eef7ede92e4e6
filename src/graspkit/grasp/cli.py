"""`graspkit grasp ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False)
VIEWS = typer.Option(None, help="Test-time views averaged: 1, 4 (quarter turns) or 8 (and mirror images); "
                                "default: the model's (inference.views).")


@app.callback()
def grasp() -> None:
    """Where should a parallel gripper grasp? Antipodal grasps from RGB-D (paper 004)."""


@app.command()
def simulate(
    n: int = typer.Option(100, "--n", "--scenes", min=1, help="Number of tabletop scenes to render."),
    out: Path = typer.Option(..., "--out", help="Folder to write the Jacquard-format files to."),
    start: int = typer.Option(0, min=0, help="Index of the first scene (scene i depends only on the seed and i)."),
    size: int = typer.Option(320, min=1, help="Image width and height in pixels."),
    dressing: bool = typer.Option(True, help="Facing boards, table edges, clutter, thin objects, exposure "
                                  "(--no-dressing: the first simulator's scenes)."),
    shapes: str = typer.Option("classic", help="Procedural shapes drawn from: classic (the first eight), all "
                               "(+ bottle, lid, mug, lattice, blob, tool) or a comma list."),
    sensor: str = typer.Option("stereo", help="Depth written as the sensor depth (stereo_depth.tiff): stereo (the "
                               "first simulator's) or structured-light (Kinect-class: projector shadows, holes on "
                               "dark, shiny and see-through surfaces, disparity steps, Cornell's inpainting)."),
    rgb: str = typer.Option("plain", help="Colour camera: plain (the first simulator's) or varied (printed "
                            "textures, coloured and second lights, vignetting, shot and read noise)."),
    max_opening: Optional[float] = typer.Option(None, "--max-opening", help="Stroke of the labelled gripper in "
                                                "metres (default 0.12): only grasps whose opening fits it are "
                                                "labels, e.g. 0.085 for a Robotiq 2F-85."),
    as_json: bool = common.json_option("Print a JSON summary."),
) -> None:
    """Render RGB-D tabletop scenes (YCB + procedural objects) with antipodal ground-truth grasps."""
    from graspkit.sim.tabletop import SIMULATION_FILE, scene_config, shape_set, write_scenes

    s = common.settings()
    common.check_out_dir(out)
    if max_opening is not None:
        common.check_range(max_opening, "--max-opening", low=0.02, high=0.3)
    with common.user_errors(), common.progress():
        config = scene_config(size, dressing, shape_set(shapes), sensor=sensor, rgb=rgb, max_opening=max_opening)
        files = write_scenes(out, n, seed=s.seed, config=config, start=start)
        from graspkit.io.atomic import write_json

        write_json(out / SIMULATION_FILE, {"command": common.command_line(), "seed": s.seed, "scenes": n,
                                           "start": start, "size": size, "dressing": dressing,
                                           "shapes": list(config.shapes), "sensor": sensor, "rgb": rgb,
                                           **({} if max_opening is None else {"max_opening": max_opening})})
    summary = {"scenes": len(files), "out": str(out), "seed": s.seed, "format": "jacquard"}
    common.emit(summary, as_json, lambda: common.make_table("simulated scenes", ["key", "value"],
                                                             [[k, v] for k, v in summary.items()]))


@app.command()
def train(
    data: Optional[list[Path]] = typer.Argument(None, help="Dataset folder(s).", metavar="DATA",
                                                show_default=False),
    out: Path = typer.Option(..., "--out", help="Folder for the trained model bundle."),
    format: str = typer.Option("jacquard", "--format", help="cornell | jacquard"),
    depth: str = typer.Option("stereo", help="Jacquard depth to train on: perfect | stereo."),
    split_by: str = typer.Option("object", help="image | object: how the 8:1:1 split is made."),
    variant: Optional[str] = typer.Option(None, help="grconvnet | improved | lean (default lean; with --init the bundle's)."),
    channels: Optional[int] = typer.Option(None, min=1, help="Override the variant's base channel count."),
    epochs: int = typer.Option(10, min=1),
    batch_size: int = typer.Option(8, "--batch-size", min=1),
    lr: float = typer.Option(1e-3),
    schedule: str = typer.Option("cosine", help="cosine | none: learning-rate schedule over the epochs."),
    input_size: Optional[int] = typer.Option(None, min=1, help="Network input side (default 224; with --init the bundle's)."),
    train_size: int = typer.Option(128, min=1, help="Side of the augmented training windows (input scale)."),
    quality_jaw: float = typer.Option(1.0, help="Fraction of each grasp's jaw size painted in the quality "
                                      "target across the closing line (1: GR-ConvNet's whole jaw)."),
    quality_profile: str = typer.Option("flat", help="flat | gaussian: quality inside each painted strip "
                                        "(flat: GR-ConvNet; gaussian: peaks at the grasp centre)."),
    max_train: Optional[int] = typer.Option(None, min=1, help="Use at most this many training samples."),
    inputs: Optional[str] = typer.Option(None, help="Network input: rgbd, depth, rgb or a comma list of depth, r, g, "
                                         "b (default rgbd; with --init the bundle's)."),
    init: Optional[str] = typer.Option(None, "--init", help="Fine-tune: start from this bundle (folder or shipped "
                                       "model name), keeping its network, preprocessing and extraction; --inputs "
                                       "may drop channels it reads."),
    keep_split: bool = typer.Option(True, "--keep-split/--new-split",
                                    help="With --init: the bundle's objects stay in the parts of its stored split "
                                    "(none of its test objects reaches training; new objects are split by the "
                                    "seed); --new-split splits everything afresh, as before the option."),
    checkpoints: Optional[Path] = typer.Option(None, help="Checkpoint folder (default: OUT/checkpoints)."),
    resume: bool = typer.Option(False, help="Continue from the last checkpoint."),
    threads: Optional[int] = typer.Option(None, min=1, help="Torch CPU threads."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option(),
    data_alias: Optional[list[Path]] = common.data_alias_option(),
) -> None:
    """Train a grasp network (Smooth L1, RAdam) keeping the best epoch by validation accuracy."""
    from graspkit.grasp.augment import Augmentation
    from graspkit.grasp.train import TrainConfig, parse_inputs
    from graspkit.grasp.train import train as run_train
    from graspkit.runtime import torch_threads

    data = common.data_paths(data, data_alias)
    s = common.settings()
    common.check_out_dir(out, replaced=True)
    common.check_resume(checkpoints or out / "checkpoints", resume, "--checkpoints")
    common.check_positive(lr, "--lr", allow_zero=True)
    common.check_positive(quality_jaw, "--quality-jaw")
    with common.user_errors():
        cfg = TrainConfig(data=[str(d) for d in data], format=format, depth=depth, split_by=split_by, seed=s.seed,
                          variant=variant or "lean", channels=channels, epochs=epochs, batch_size=batch_size, lr=lr,
                          schedule=schedule, input_size=input_size or 224, max_train=max_train, quality_jaw=quality_jaw,
                          quality_profile=quality_profile, device=common.device(device),
                          augmentation=Augmentation(train_size=train_size), inputs=None if inputs is None else parse_inputs(inputs), init=init,
                          keep_split=keep_split)
    if init is not None:
        given = [name for name, v in (("--variant", variant), ("--channels", channels), ("--input-size", input_size))
                 if v is not None]
        if given:
            common.fail(f"{', '.join(given)}: a fine-tuned model keeps the network and input size of --init {init} "
                        "(leave them out)")
    with common.user_errors(), common.progress(), torch_threads(threads):
        res = run_train(cfg, out, checkpoint_dir=checkpoints or out / "checkpoints", resume=resume,
                        command=common.command_line())
    summary = {"bundle": str(res.bundle), "best_epoch": res.best_epoch, **res.metrics,
               "parameters": res.parameters, "minutes": round(res.seconds / 60, 2)}
    common.emit(summary, as_json, lambda: common.make_table("grasp training", ["key", "value"],
                                                             [[k, v] for k, v in summary.items()]))


@app.command("eval")
def eval_cmd(
    data: Path = typer.Argument(..., help="Dataset folder, laid out as the dataset is (flat or nested).",
                                metavar="DATA"),
    format: str = typer.Option(..., "--format", help="cornell | jacquard"),
    split: str = typer.Option("all", "--split", help="all | train | val | test"),
    split_by: str = typer.Option("object", help="image | object (for --split other than all)."),
    model: Optional[str] = common.model_option(),
    depth: str = typer.Option("perfect", help="Jacquard depth: perfect | stereo."),
    protocol: str = typer.Option("fixed", help="fixed (labels unseen) | label-centred (GR-ConvNet's Cornell crop)."),
    crop: Optional[float] = typer.Option(None, help="Override the bundle's crop (fraction of the shorter side)."),
    backend: str = common.backend_option(),
    device: Optional[str] = common.device_option(),
    views: Optional[int] = VIEWS,
    vis: Optional[Path] = typer.Option(None, "--vis", help="Save a PNG per image (maps and rectangles) here."),
    per_image: bool = typer.Option(False, help="Include per-image results in the JSON."),
    holds: bool = typer.Option(False, "--holds", help="Folders from `grasp simulate` only: also the share of "
                               "top grasps that hold by the scene's geometry (re-renders each scene)."),
    out_file: Optional[Path] = typer.Option(None, "--out", help="Also write the result (as --json prints it) here."),
    as_json: bool = common.json_option(),
) -> None:
    """Rectangle-metric accuracy (IoU > 0.25, angle < 30°) of the top grasp per image."""
    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import find_samples, find_unlabelled
    from graspkit.grasp.splits import select

    s = common.settings()
    if holds and format != "jacquard":
        common.fail("--holds checks simulated scenes, which are written in the jacquard format")
    common.check_range(crop, "--crop", 0, 1, open_low=True)  # a fraction of the shorter side
    common.check_out_dir(vis, "--vis")
    common.check_out_file(out_file, "--out")
    with common.user_errors(), common.progress():
        refs = select(find_samples(data, format, depth=depth), split, split_by, s.seed)
        predictor = GraspPredictor.load(model, backend=common.backend(backend), device=common.device(device),
                                        views=views)
        res = evaluate(predictor, refs, protocol=protocol, crop_fraction=crop, vis_dir=vis, holds=holds)
        res.skipped = find_unlabelled(data, format) + res.skipped
    common.warn_skipped(res.skipped, "images")
    out = res.to_dict()
    if not per_image:
        out.pop("per_image")
    out.update(format=format, split=split, split_by=split_by, backend=backend, views=predictor.views)
    if out_file is not None:
        from graspkit.io.atomic import write_json

        with common.user_errors():
            write_json(out_file, out)
    common.emit(out, as_json, lambda: common.make_table(
        f"grasp eval ({format}, {split}, protocol {protocol})", ["metric", "value"],
        [["accuracy", res.accuracy], ["images", res.n], ["skipped", len(res.skipped)],
         ["ms per image", res.ms_per_image],
         ["ms forward", res.ms_forward],
         ["top grasps off the support", "no table found" if res.off_support is None else res.off_support],
         ["top grasps away from every label", "-" if res.off_labels is None else res.off_labels]]
        + ([] if res.holds is None else [["top grasp holds", res.holds]])))


@app.command()
def predict(
    rgb: Path = typer.Argument(..., help="RGB image (PNG/JPEG)."),
    depth: Path = typer.Argument(..., help="Depth: float tiff (m), 16-bit PNG (mm) or .npy (m)."),
    intrinsics: Optional[Path] = typer.Option(None, help="Camera intrinsics JSON (fx, fy, cx, cy, width, height)."),
    camera_pose: Optional[Path] = typer.Option(None, help="T_robot_camera JSON (4x4)."),
    model: Optional[str] = common.model_option(),
    top_k: int = typer.Option(5, min=1),
    backend: str = common.backend_option(),
    device: Optional[str] = common.device_option(),
    views: Optional[int] = VIEWS,
    as_json: bool = common.json_option(),
) -> None:
    """The best grasps of one RGB-D image (pixels; robot frame with --intrinsics and --camera-pose)."""
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.predict import predict_files

    with common.user_errors():
        predictor = GraspPredictor.load(model, backend=common.backend(backend), device=common.device(device),
                                        views=views)
        out = predict_files(predictor, rgb, depth, intrinsics, camera_pose, top_k=top_k)
    common.emit(out, as_json, lambda: common.make_table(
        "grasps (image pixels)", ["#", "x", "y", "angle (deg)", "opening", "quality"],
        [[i, g["x"], g["y"], float(__import__("math").degrees(g["angle"])), g["opening"], g["quality"]]
         for i, g in enumerate(out["image"])]))


@app.command()
def export(
    model: Optional[str] = common.model_option(),
    out: Optional[Path] = typer.Option(None, "--out", help="ONNX file (default: model.onnx in the bundle)."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option(),
    onnx: bool = typer.Option(False, "--onnx", hidden=True, help="Accepted for compatibility (ONNX is the format)."),
) -> None:
    """Export a grasp bundle to ONNX (checked against torch) for ``--backend onnx`` in eval and predict."""
    from graspkit.grasp.export import export_bundle_onnx

    common.check_out_file(out, "--out")
    with common.user_errors():
        if out is None:  # written into the bundle itself (update_bundle): the bundle must be writable
            from graspkit.grasp.inference import resolve_model_dir

            common.check_model_dir(resolve_model_dir(model), "--model")
        path = export_bundle_onnx(model, out, device=common.device(device))
    common.emit({"onnx": str(path)}, as_json)


@app.command()
def configure(
    model: Path = typer.Argument(..., help="Grasp model bundle folder to change."),
    centre_fraction: Optional[str] = typer.Option(
        None, help="Grasp at the centroid of the quality plateau reaching this fraction of the peak (0-1), "
                   "or 'off' for the peak pixel."),
    opening_gain: Optional[float] = typer.Option(None, help="Opening sent = the network's times this (0.5-3)."),
    sigma: Optional[float] = typer.Option(None, min=0.0, help="Gaussian sigma on the quality map."),
    width_sigma: Optional[float] = typer.Option(None, min=0.0, help="Gaussian sigma on the width map."),
    min_distance: Optional[int] = typer.Option(None, min=1, help="Least distance between peaks (input pixels)."),
    threshold: Optional[float] = typer.Option(None, help="Least smoothed quality of a peak."),
    top_k: Optional[int] = typer.Option(None, min=1, help="Most grasps returned."),
    workspace: Optional[bool] = typer.Option(None, "--workspace/--no-workspace", help="Peaks only on the table."),
    as_json: bool = common.json_option(),
) -> None:
    """Change a bundle's stored grasp extraction (the weights stay): eval, predict and demo then use it."""
    from graspkit.grasp.extract import set_extraction

    given = dict(opening_gain=opening_gain, sigma=sigma, width_sigma=width_sigma, min_distance=min_distance,
                 threshold=threshold, top_k=top_k, workspace=workspace)
    changes = {k: v for k, v in given.items() if v is not None}
    if centre_fraction is not None:
        if centre_fraction.lower() in ("off", "none", "null"):
            changes["centre_fraction"] = None
        else:
            try:
                changes["centre_fraction"] = float(centre_fraction)
            except ValueError:
                common.fail(f"--centre-fraction: expected a number in (0, 1) or 'off', got {centre_fraction!r}")
    common.check_model_dir(model)  # first: a missing folder is the error to report
    if not changes:
        common.fail("nothing to change: give at least one setting (see --help)")
    with common.user_errors():
        new = set_extraction(model, changes, common.command_line())
    common.emit(new.to_dict(), as_json, lambda: common.make_table(
        "extraction settings", ["setting", "value"], [[k, v] for k, v in new.to_dict().items()]))


@app.command()
def info(as_json: bool = common.json_option()) -> None:
    """Parameter counts and hyper-parameters of the model variants."""
    from graspkit.grasp.model import PRESETS, build_grasp_net, count_parameters

    rows = [{"variant": name, "parameters": count_parameters(build_grasp_net(**p)), **p} for name, p in PRESETS.items()]
    common.emit(rows, as_json, lambda: common.make_table("grasp model variants", ["variant", "parameters", "channels",
                                                                                  "blocks", "stem_stride"],
                                                          [[r["variant"], r["parameters"], r["channels"], r["blocks"],
                                                            r["stem_stride"]] for r in rows]))

