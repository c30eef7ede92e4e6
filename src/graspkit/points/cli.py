"""`graspkit points ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False)

KIND_HELP = "conveyor (paper 002: four object types, RGB) or supports (paper 003: triangular supports, grey)."
# options shared by eval and predict
MODEL_KIND = typer.Option("conveyor", help="Which default model when --model is not given. " + KIND_HELP)
MODEL_DIR = typer.Option(None, help="Model bundle folder (default: the shipped model of --kind).")
PEAK_THRESHOLD = typer.Option(None, help="Peak threshold of the locator (default: the model's).")
VIEWS = typer.Option(None, help="Test-time views averaged: 1 (the image), 4 (its quarter turns) or 8 (and their "
                                "mirror images); default: the model's (inference.views).")


@app.callback()
def points() -> None:
    """Grasp points of known object types as heatmaps (papers 002, 003)."""


def _split(value: str | None) -> list[str] | None:
    return [v.strip() for v in value.split(",") if v.strip()] if value else None


def _check_kind(kind: str) -> None:
    from graspkit.console import fail

    if kind not in ("conveyor", "supports"):
        fail(f"--kind must be 'conveyor' or 'supports', got {kind!r}")


def _predictor(model: Path | None, kind: str, threshold: float | None, views: int | None = None):
    """The model of ``--model`` (or the shipped one of ``--kind``) on the CLI's device."""
    from graspkit.console import settings
    from graspkit.points.predict import Predictor

    pred = Predictor.load(model, kind, device=settings().device, views=views)
    if threshold is not None:
        pred.threshold = threshold
    return pred


@app.command()
def simulate(
    kind: str = typer.Option(..., help=KIND_HELP),
    images: int = typer.Option(100, min=1, help="Number of scenes to simulate."),
    out: Path = typer.Option(..., help="Output folder (images/ + labels.json)."),
    surfaces: Optional[str] = typer.Option(None, help="conveyor: comma-separated surfaces (default: the five "
                                                      "training ones; 'cork' is the unseen one)."),
    backgrounds: Optional[str] = typer.Option(None, help="supports: also write each scene with these replaced "
                                                         "backgrounds (comma-separated: light,dark,black)."),
    cog_method: str = typer.Option("analytic", help="supports: centre-of-gravity labels, analytic or processed."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Simulate a labelled dataset (deterministic for a given --seed)."""
    from graspkit.console import emit, progress, settings, user_errors
    from graspkit.points.simulate import simulate as run

    _check_kind(kind)
    with user_errors(), progress():
        path = run(kind, images, out, seed=settings().seed, surfaces=_split(surfaces),
                   backgrounds=_split(backgrounds), cog_method=cog_method)
    emit({"labels": str(path), "images": images, "kind": kind}, json_out)


@app.command()
def train(
    kind: str = typer.Option(..., help=KIND_HELP),
    data: Path = typer.Option(..., help="Training set folder (points label format)."),
    val: Path = typer.Option(..., help="Validation set folder (read un-augmented)."),
    out: Path = typer.Option(..., help="Where to write the model bundle."),
    pipeline: str = typer.Option("one-stage", help="one-stage or two-stage (paper 003; needs centres)."),
    depth: int = typer.Option(4, help="U-Net depth (poolings) of the grasp-point network."),
    filters: int = typer.Option(8, help="Initial filters of the grasp-point network."),
    stage1_depth: int = typer.Option(4, help="two-stage: depth of the centre-of-gravity network."),
    stage1_filters: int = typer.Option(8, help="two-stage: initial filters of the centre-of-gravity network."),
    epochs: int = typer.Option(12, help="Epochs of the grasp-point network."),
    stage1_epochs: int = typer.Option(6, help="two-stage: epochs of the centre-of-gravity network."),
    steps: int = typer.Option(100, help="Batches per epoch."),
    batch: int = typer.Option(12, help="Crops per batch."),
    crop: int = typer.Option(128, help="Training crop size in input pixels."),
    lr: float = typer.Option(3e-3, help="Adam learning rate (cosine schedule)."),
    peak_threshold: float = typer.Option(0.5, help="Locator peak threshold stored in the bundle."),
    output_stride: int = typer.Option(4, help="Input pixels per output pixel: 4 = paper 002's reduced U-Net "
                                              "(288 -> 72), 1 = paper 003's full-resolution U-Net."),
    views: int = typer.Option(1, help="Test-time views stored in the model (1, 4 quarter turns, 8 with mirror "
                                      "images); its final metrics use them."),
    threads: int = typer.Option(1, help="torch CPU threads."),
    checkpoint_dir: Optional[Path] = typer.Option(None, help="Checkpoint folder (enables --resume)."),
    resume: bool = typer.Option(False, help="Continue from --checkpoint-dir."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Train a points model (scalable U-Net, one- or two-stage) with graspkit's training loop."""
    import torch

    from graspkit.console import emit, make_table, progress, settings, user_errors
    from graspkit.points.train import TrainSettings, train as run

    _check_kind(kind)
    torch.set_num_threads(threads)
    s = TrainSettings(pipeline=pipeline, depth=depth, filters=filters, stage1_depth=stage1_depth,
                      stage1_filters=stage1_filters, epochs=epochs, stage1_epochs=stage1_epochs, steps=steps,
                      batch=batch, crop=crop, lr=lr, seed=settings().seed,
                      peak_threshold=peak_threshold, output_stride=output_stride, views=views)
    command = (f"OMP_NUM_THREADS={threads} graspkit --seed {s.seed} points train --kind {kind} --data {data} "
               f"--val {val} --out {out} --pipeline {pipeline} --depth {depth} --filters {filters} "
               + (f"--stage1-depth {stage1_depth} --stage1-filters {stage1_filters} --stage1-epochs {stage1_epochs} "
                  if pipeline == "two-stage" else "")
               + f"--epochs {epochs} --steps {steps} --batch {batch} --crop {crop} --lr {lr} --threads {threads}"
               + (f" --peak-threshold {peak_threshold}" if peak_threshold != 0.5 else "")
               + (f" --output-stride {output_stride}" if output_stride != 4 else "")
               + (f" --views {views}" if views != 1 else ""))
    with user_errors(), progress():
        res = run(kind, data, val, out, s, checkpoint_dir=checkpoint_dir, resume=resume, command=command)
    rows = [[k, v] for k, v in res.items() if not isinstance(v, dict)]
    emit(res, json_out, lambda: make_table(f"trained {kind} ({pipeline})", ["metric", "value"], rows))


@app.command("eval")
def evaluate(
    data: Path = typer.Option(..., help="Labelled set to evaluate on (read un-augmented)."),
    kind: str = MODEL_KIND,
    model: Optional[Path] = MODEL_DIR,
    tolerance: float = typer.Option(1.5, help="Match radius in pixels of paper 002's 72 x 72 map (4 input "
                                               "pixels each; 1.5 = the labelled pixel or its 8 neighbours)."),
    threshold: Optional[float] = PEAK_THRESHOLD,
    views: Optional[int] = VIEWS,
    png: Optional[Path] = typer.Option(None, help="Write the confusion matrix as a PNG here."),
    limit: Optional[int] = typer.Option(None, help="Evaluate only the first N images."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Confusion matrix (paper 002) and IoU (paper 003) of a model on a labelled set."""
    from graspkit.console import emit, make_table, progress, stdout, user_errors

    _check_kind(kind)
    with user_errors(), progress():
        from graspkit.points.dataset import load_set
        from graspkit.points.evaluate import confusion_figure, confusion_table, evaluate_maps
        from graspkit.report import save_figure

        pred = _predictor(model, kind, threshold, views)
        t = pred.transform
        data_set = load_set(data, t, limit=limit)
        maps = pred.maps(t.normalise(data_set.images))
        ev = evaluate_maps(maps["heatmap"], data_set.grasp, data_set.points, t.classes, t.stride,
                           pred.locator_radius, pred.threshold, tolerance,
                           centre_pred=maps.get("cog"), centre_targets=data_set.centres)
        result = {**ev.to_json(), "model": str(pred.path), "data": str(data), "views": pred.views}
        if png is not None:
            save_figure(confusion_figure(ev, f"{Path(str(pred.path)).name} on {data.name}"), png)
            result["png"] = str(png)

    def table():
        headers, rows = confusion_table(ev)
        stdout.print(make_table("confusion matrix (rows actual, columns predicted)", headers, rows))
        summary = [["accuracy", ev.accuracy], ["grasp-point IoU", ev.iou], ["points", ev.n_points],
                   ["images", ev.n_images], ["false positives", result["false_positives"]],
                   ["test-time views", pred.views]]
        if ev.centre_iou is not None:
            summary.append(["centre-of-gravity IoU", ev.centre_iou])
        return make_table("summary", ["metric", "value"], summary)

    emit(result, json_out, table)


@app.command()
def predict(
    images: list[Path] = typer.Argument(..., help="Image file(s) to find grasp points in."),
    kind: str = MODEL_KIND,
    model: Optional[Path] = MODEL_DIR,
    out: Optional[Path] = typer.Option(None, help="Folder for points.json and <image>-overlay.png."),
    threshold: Optional[float] = PEAK_THRESHOLD,
    views: Optional[int] = VIEWS,
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Grasp points (x, y in image pixels, type, score) of each image, with an overlay PNG."""
    from graspkit.console import emit, make_table, user_errors

    _check_kind(kind)
    with user_errors():
        from graspkit.io.atomic import write_json
        from graspkit.points.predict import overlay
        from graspkit.report import save_figure

        pred = _predictor(model, kind, threshold, views)
        results = []
        for path in images:
            img = pred.transform.read_image(path)
            res = pred.predict(img)
            entry = {"image": str(path), "points": [p.to_dict() for p in res.points]}
            if out is not None:
                png = out / f"{path.stem}-overlay.png"
                save_figure(overlay(img, res.points, pred.classes), png)
                entry["overlay"] = str(png)
            results.append(entry)
        doc = {"model": str(pred.path), "classes": pred.classes, "images": results}
        if out is not None:
            write_json(out / "points.json", doc)
    rows = [[Path(r["image"]).name, p["type"], p["x"], p["y"], p["score"]] for r in results for p in r["points"]]
    emit(doc, json_out, lambda: make_table("grasp points", ["image", "type", "x", "y", "score"], rows))
