"""`graspkit points ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False)

KIND_HELP = "conveyor (paper 002: four object types, RGB) or supports (paper 003: triangular supports, grey)."
# options shared by eval and predict
MODEL_KIND = typer.Option("conveyor", help="Which default model when --model is not given. " + KIND_HELP)
MODEL_DIR = common.model_option("A shipped model's name (`graspkit models list`) or a bundle folder "
                                 "(default: the shipped model of --kind).")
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


def _predictor(model: str | None, kind: str, threshold: float | None, views: int | None = None,
               device: str | None = None, backend: str = "torch"):
    """The model of ``--model`` (or the shipped one of ``--kind``) on the command's device."""
    from graspkit.points.predict import Predictor

    common.check_range(threshold, "--threshold", 0, 1, open_low=True, open_high=True)
    pred = Predictor.load(model, kind, device=common.device(device), backend=common.backend(backend), views=views)
    if threshold is not None:
        pred.threshold = threshold
    return pred


def _check_network(depth: int, option: str, crop: int, output_stride: int) -> None:
    """Refuse, before any allocation, a U-Net that the training crops cannot feed: ``2**depth``
    poolings must fit the crop (and the input), and the output stride must be a power of two
    <= ``2**depth`` that divides the crop."""
    from graspkit.console import fail
    from graspkit.points.dataset import PointTransform

    size = PointTransform.__dataclass_fields__["input_size"].default
    if depth > 30 or 2 ** depth > min(crop, size) or size % 2 ** depth:
        fail(f"{option}: {depth} poolings need crops and images that are multiples of 2**{depth}, but --crop is "
             f"{crop} and the input {size} px; use --depth <= {_max_depth(min(crop, size), size)}")
    if output_stride & (output_stride - 1) or output_stride > 2 ** depth:
        fail(f"--output-stride: expected a power of two <= 2**{option[2:]} = {2 ** depth}, got {output_stride}")
    if crop % 2 ** depth or crop % output_stride or crop > size:
        fail(f"--crop: expected a multiple of 2**{option[2:]} = {2 ** depth} and of --output-stride "
             f"{output_stride}, <= {size}, got {crop}")


def _max_depth(crop: int, size: int) -> int:
    d = 0
    while 2 ** (d + 1) <= crop and size % 2 ** (d + 1) == 0:
        d += 1
    return d


@app.command()
def simulate(
    kind: str = typer.Option(..., help=KIND_HELP),
    n: int = typer.Option(100, "--n", "--images", min=1, help="Number of scenes to simulate."),
    out: Path = typer.Option(..., help="Output folder (images/ + labels.json)."),
    surfaces: Optional[str] = typer.Option(None, help="conveyor: comma-separated surfaces (default: the five "
                                                      "training ones; 'cork' is the unseen one)."),
    backgrounds: Optional[str] = typer.Option(None, help="supports: also write each scene with these replaced "
                                                         "backgrounds (comma-separated: light,dark,black)."),
    cog_method: str = typer.Option("analytic", help="supports: centre-of-gravity labels, analytic or processed."),
    as_json: bool = common.json_option(),
) -> None:
    """Simulate a labelled dataset (deterministic for a given --seed)."""
    from graspkit.console import emit, progress, settings, user_errors
    from graspkit.points.simulate import simulate as run

    _check_kind(kind)
    common.check_out_dir(out)
    with user_errors(), progress():
        path = run(kind, n, out, seed=settings().seed, surfaces=_split(surfaces),
                   backgrounds=_split(backgrounds), cog_method=cog_method)
    emit({"labels": str(path), "images": n, "kind": kind}, as_json)


@app.command()
def train(
    data: Optional[Path] = typer.Argument(None, help="Training set folder (points label format).", metavar="DATA",
                                          show_default=False),
    kind: str = typer.Option(..., help=KIND_HELP),
    val: Path = typer.Option(..., help="Validation set folder (read un-augmented)."),
    out: Path = typer.Option(..., help="Where to write the model bundle."),
    pipeline: str = typer.Option("one-stage", help="one-stage or two-stage (paper 003; needs centres)."),
    depth: int = typer.Option(4, min=1, help="U-Net depth (poolings) of the grasp-point network."),
    filters: int = typer.Option(8, min=1, help="Initial filters of the grasp-point network."),
    stage1_depth: int = typer.Option(4, min=1, help="two-stage: depth of the centre-of-gravity network."),
    stage1_filters: int = typer.Option(8, min=1, help="two-stage: initial filters of the centre-of-gravity network."),
    epochs: int = typer.Option(12, min=1, help="Epochs of the grasp-point network."),
    stage1_epochs: int = typer.Option(6, min=1, help="two-stage: epochs of the centre-of-gravity network."),
    steps: int = typer.Option(100, min=1, help="Batches per epoch."),
    batch_size: int = typer.Option(12, "--batch-size", "--batch", min=1, help="Crops per batch."),
    crop: int = typer.Option(128, min=1, help="Training crop size in input pixels."),
    lr: float = typer.Option(3e-3, help="Adam learning rate (cosine schedule)."),
    peak_threshold: float = typer.Option(0.5, help="Locator peak threshold stored in the bundle."),
    output_stride: int = typer.Option(4, min=1, help="Input pixels per output pixel: 4 = paper 002's reduced U-Net "
                                              "(288 -> 72), 1 = paper 003's full-resolution U-Net."),
    views: int = typer.Option(1, min=1, help="Test-time views stored in the model (1, 4 quarter turns, 8 with mirror "
                                      "images); its final metrics use them."),
    threads: int = typer.Option(1, min=1, help="torch CPU threads."),
    checkpoint_dir: Optional[Path] = typer.Option(None, help="Checkpoint folder (enables --resume)."),
    resume: bool = typer.Option(False, help="Continue from --checkpoint-dir."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option(),
    data_alias: Optional[Path] = common.data_alias_option(),
) -> None:
    """Train a points model (scalable U-Net, one- or two-stage) with graspkit's training loop."""
    import torch

    from graspkit.console import emit, make_table, progress, settings, user_errors
    from graspkit.points.train import TrainSettings, train as run

    data = common.data_paths(data, data_alias, single=True)
    _check_kind(kind)
    if common.device(device).startswith("cuda"):  # auto stays: points training runs where it always has
        common.fail("points training runs on the CPU only so far; leave --device at auto or cpu")
    common.check_out_dir(out, replaced=True)
    common.check_resume(checkpoint_dir, resume,
                        layouts=("last",) if pipeline == "one-stage" else ("stage1/last", "stage2/last"))
    common.check_positive(lr, "--lr", allow_zero=True)
    common.check_range(peak_threshold, "--peak-threshold", 0, 1, open_low=True, open_high=True)
    _check_network(depth, "--depth", crop, output_stride)
    if pipeline == "two-stage":
        _check_network(stage1_depth, "--stage1-depth", crop, output_stride)
    torch.set_num_threads(threads)
    with user_errors():
        s = TrainSettings(pipeline=pipeline, depth=depth, filters=filters, stage1_depth=stage1_depth,
                          stage1_filters=stage1_filters, epochs=epochs, stage1_epochs=stage1_epochs, steps=steps,
                          batch=batch_size, crop=crop, lr=lr, seed=settings().seed,
                          peak_threshold=peak_threshold, output_stride=output_stride, views=views)
    command = common.command_line()
    with user_errors(), progress():
        res = run(kind, data, val, out, s, checkpoint_dir=checkpoint_dir, resume=resume, command=command)
    rows = [[k, v] for k, v in res.items() if not isinstance(v, dict)]
    emit(res, as_json, lambda: make_table(f"trained {kind} ({pipeline})", ["metric", "value"], rows))


@app.command("eval")
def evaluate(
    data: Optional[Path] = typer.Argument(None, help="Labelled set to evaluate on (read un-augmented).",
                                          metavar="DATA", show_default=False),
    kind: str = MODEL_KIND,
    model: Optional[str] = MODEL_DIR,
    tolerance: float = typer.Option(1.5, help="Match radius in pixels of paper 002's 72 x 72 map (4 input "
                                               "pixels each; 1.5 = the labelled pixel or its 8 neighbours)."),
    threshold: Optional[float] = PEAK_THRESHOLD,
    views: Optional[int] = VIEWS,
    png: Optional[Path] = typer.Option(None, help="Write the confusion matrix as a PNG here."),
    limit: Optional[int] = typer.Option(None, min=1, help="Evaluate only the first N images."),
    out: Optional[Path] = typer.Option(None, "--out", help="Also write the result (as --json prints it) here."),
    device: Optional[str] = common.device_option(),
    backend: str = common.backend_option(),
    as_json: bool = common.json_option(),
    data_alias: Optional[Path] = common.data_alias_option(),
) -> None:
    """Confusion matrix (paper 002) and IoU (paper 003) of a model on a labelled set."""
    from graspkit.console import emit, make_table, progress, stdout, user_errors

    data = common.data_paths(data, data_alias, single=True)
    _check_kind(kind)
    common.check_positive(tolerance, "--tolerance")
    common.check_range(threshold, "--threshold", 0, 1, open_low=True, open_high=True)
    common.check_out_file(png, "--png")
    common.check_out_file(out, "--out")
    with user_errors(), progress():
        from graspkit.io.atomic import write_json
        from graspkit.points.evaluate import confusion_figure, confusion_table, evaluate_predictor
        from graspkit.report import save_figure

        pred = _predictor(model, kind, threshold, views, device, backend)
        ev, result = evaluate_predictor(pred, data, tolerance, limit)
        if png is not None:
            save_figure(confusion_figure(ev, f"{Path(str(pred.path)).name} on {data.name}"), png)
            result["png"] = str(png)
        if out is not None:
            write_json(out, result)

    def table():
        headers, rows = confusion_table(ev)
        stdout.print(make_table("confusion matrix (rows actual, columns predicted)", headers, rows))
        summary = [["accuracy", ev.accuracy], ["grasp-point IoU", ev.iou], ["points", ev.n_points],
                   ["images", ev.n_images], ["false positives", result["false_positives"]],
                   ["test-time views", pred.views]]
        if ev.centre_iou is not None:
            summary.append(["centre-of-gravity IoU", ev.centre_iou])
        return make_table("summary", ["metric", "value"], summary)

    emit(result, as_json, table)


@app.command()
def predict(
    images: list[Path] = typer.Argument(..., help="Image file(s) to find grasp points in."),
    kind: str = MODEL_KIND,
    model: Optional[str] = MODEL_DIR,
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for points.json and <image>-overlay.png."),
    threshold: Optional[float] = PEAK_THRESHOLD,
    views: Optional[int] = VIEWS,
    device: Optional[str] = common.device_option(),
    backend: str = common.backend_option(),
    as_json: bool = common.json_option(),
) -> None:
    """Grasp points (x, y in image pixels, type, score) of each image, with an overlay PNG."""
    from graspkit.console import emit, make_table, user_errors

    _check_kind(kind)
    common.check_out_dir(out)
    with user_errors():
        from graspkit.points.predict import predict_files

        doc = predict_files(_predictor(model, kind, threshold, views, device, backend), images, out)
    results = doc["images"]
    rows = [[Path(r["image"]).name, p["type"], p["x"], p["y"], p["score"]] for r in results for p in r["points"]]
    emit(doc, as_json, lambda: make_table("grasp points", ["image", "type", "x", "y", "score"], rows))


@app.command()
def export(
    out: Path = typer.Option(..., "--out", help="ONNX file to write."),
    kind: str = MODEL_KIND,
    model: Optional[str] = MODEL_DIR,
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option(),
    onnx: bool = typer.Option(False, "--onnx", hidden=True, help="Accepted for compatibility (ONNX is the format)."),
) -> None:
    """Export a points model to ONNX (checked against torch) for ``--backend onnx`` or other runtimes."""
    from graspkit.points.predict import Predictor

    _check_kind(kind)
    common.check_out_file(out, "--out")
    with common.user_errors():
        path = Predictor.load(model, kind, device=common.device(device)).export_onnx(out)
    common.emit({"onnx": str(path)}, as_json, lambda: f"wrote {path}")
