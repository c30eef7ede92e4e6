"""`graspkit material ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def material() -> None:
    """What is the picked object made of? Carton/plastic classifier (paper 001)."""


def _classes(text: str | None) -> list[str] | None:
    return [c.strip() for c in text.split(",") if c.strip()] if text else None


@app.command()
def simulate(
    out: Path = typer.Option(..., "--out", help="Folder to write <class>/<class>_<i>.png and index.csv into."),
    n: int = typer.Option(3000, "--n", min=1, help="Number of images (classes alternate, so balanced)."),
    classes: str = typer.Option("carton,plastic", help="Comma-separated materials to draw (simulated: carton, plastic)."),
    style: str = typer.Option("photo", help="photo: real waste under a camera above a platform (docs/material.md); "
                                            "framed: the same, each picture framed on its object; rendered: 3-D objects "
                                            "path-traced by Mitsuba 3 (0.8 s a picture on one core; use --workers); studio: the first "
                                            "simulator (one palette for both classes, dark walls)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Processes drawing the pictures (the pictures are the "
                                                           "same whatever their number)."),
    as_json: bool = common.json_option(),
) -> None:
    """Simulate images of picked objects in front of the classification camera."""
    from graspkit.console import emit, progress, settings, user_errors
    from graspkit.runtime import track
    from graspkit.sim.material_images import write_material_dataset

    from graspkit.sim.material_images import STYLES

    if style not in STYLES:
        common.fail(f"--style: expected one of {', '.join(STYLES)}, got {style!r}")
    common.check_out_dir(out)
    with user_errors(), progress():
        mats = tuple(_classes(classes) or ())
        path = write_material_dataset(out, n, settings().seed, mats,
                                      progress=lambda it: track(it, "material images", total=n), style=style,
                                      workers=workers)
    emit({"out": str(path), "n": n, "classes": list(mats), "style": style, "seed": settings().seed}, as_json)


@app.command()
def train(
    data: Optional[Path] = typer.Argument(None, help="Dataset folder: one sub-folder of images per class.",
                                          metavar="DATA", show_default=False),
    out: Path = typer.Option(..., "--out", help="Model bundle folder to write."),
    classes: Optional[str] = typer.Option(None, help="Comma-separated class folders to use (default: all)."),
    epochs: int = typer.Option(10, min=1, help="Training epochs (the best validation epoch is kept)."),
    batch_size: int = typer.Option(16, "--batch-size", min=1, help="Batch size (paper: 16)."),
    lr: float = typer.Option(0.01, help="SGD learning rate (paper: 0.01)."),
    momentum: float = typer.Option(0.9, help="SGD momentum (paper: 0, with 250 epochs; 0.9 converges in ~10)."),
    arch: Optional[str] = typer.Option(None, "--arch", help="lenet (paper 001's modified LeNet) or resnet (a small "
                                                          "residual net, docs/material.md) [default: lenet, or --init's]."),
    size: Optional[int] = typer.Option(None, "--size", min=16, help="Input side in px [default: 150 lenet, 128 resnet, "
                                                                     "or --init's]."),
    weight_decay: float = typer.Option(0.0, "--weight-decay", help="SGD weight decay (L2)."),
    unsure_below: float = typer.Option(0.8, "--unsure-below", help="Stored in the bundle: below this calibrated "
                                                                   "confidence predictions say 'unsure'."),
    init: Optional[str] = typer.Option(None, "--init", help="Fine-tune this bundle (a folder or a shipped model's "
                                                            "name, e.g. material-default): start from its weights, "
                                                            "keep its architecture, preprocessing and classes."),
    threads: int = typer.Option(0, min=0, help="Torch CPU threads (0 = torch's default)."),
    checkpoint_dir: Optional[Path] = typer.Option(None, help="Keep per-epoch checkpoints here (enables --resume)."),
    resume: bool = typer.Option(False, help="Continue from the last checkpoint in --checkpoint-dir."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option("Print the metrics as JSON."),
    data_alias: Optional[Path] = common.data_alias_option(),
) -> None:
    """Train the modified LeNet or the small residual net (SGD, batch 16, 60/20/20 split, rotation + illumination
    augmentation), or fine-tune a bundle (--init) on a few labelled pictures of your own camera."""
    import torch

    from graspkit.console import emit, make_table, progress, settings, user_errors
    from graspkit.material.train import TrainSettings, train_material
    from graspkit.runtime import resolve_device

    data = common.data_paths(data, data_alias, single=True)
    if classes is not None and len(_classes(classes) or ()) < 2:
        common.fail(f"--classes: expected at least two comma-separated class folders, got {classes!r}")
    common.check_range(lr, "--lr", 0, open_low=True)
    common.check_range(momentum, "--momentum", 0, 1, open_high=True)
    common.check_range(weight_decay, "--weight-decay", 0)
    common.check_range(unsure_below, "--unsure-below", 0, 1)
    from graspkit.material.model import ARCHITECTURES

    if arch is not None and arch not in ARCHITECTURES:
        common.fail(f"--arch: expected one of {', '.join(ARCHITECTURES)}, got {arch!r}")
    common.check_out_dir(out, replaced=True)
    common.check_resume(checkpoint_dir, resume)
    if threads:
        torch.set_num_threads(threads)
    s = settings()
    command = common.command_line()
    with user_errors(), progress():
        metrics = train_material(data, out, _classes(classes),
                                 TrainSettings(epochs=epochs, batch_size=batch_size, lr=lr, momentum=momentum,
                                               seed=s.seed, arch=arch or "lenet", arch_given=arch is not None,
                                               input_size=size, weight_decay=weight_decay, unsure_below=unsure_below),
                                 device=resolve_device(common.device(device)), checkpoint_dir=checkpoint_dir,
                                 resume=resume, command=command, init=init)
    emit(metrics, as_json, lambda: make_table(
        f"material model -> {out}", ["class", "test recall", "test precision", "images"],
        [[c, v["recall"], v["precision"], v["support"]] for c, v in metrics["test_per_class"].items()]
        + [["all (accuracy)", metrics["test_accuracy"], "", ""]]))


@app.command("eval")
def evaluate(
    data: Optional[Path] = typer.Argument(None, help="Dataset folder: one sub-folder of images per class.",
                                          metavar="DATA", show_default=False),
    model: Optional[str] = common.model_option(),
    split: str = typer.Option("all", help="all | train | val | test: the bundle's own 60/20/20 split of DATA, or all of it."),
    png: Optional[Path] = typer.Option(None, help="Write the confusion matrix as a PNG here."),
    reliability: Optional[Path] = typer.Option(None, "--reliability", help="Write the reliability diagram "
                                                                           "(confidence against accuracy) as a PNG here."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the full report (with misclassified files) as "
                                                           "JSON here."),
    device: Optional[str] = common.device_option(),
    backend: str = common.backend_option(),
    as_json: bool = common.json_option("Print the report as JSON."),
    data_alias: Optional[Path] = common.data_alias_option(),
) -> None:
    """Accuracy per class, the confusion matrix, calibration (ECE) and what the bundle's "unsure" threshold
    does, on un-augmented images."""
    from graspkit.console import emit, fail, make_table, user_errors
    from graspkit.io.atomic import write_json
    from graspkit.material.data import load_image_folder, split_indices
    from graspkit.material.evaluate import confusion_figure, evaluate_predictor, reliability_figure
    from graspkit.material.predict import MaterialClassifier
    from graspkit.report.html import save_figure

    data = common.data_paths(data, data_alias, single=True)
    if split not in ("all", "train", "val", "test"):
        fail(f"--split must be all, train, val or test, got {split!r}")
    common.check_out_file(png, "--png")
    common.check_out_file(reliability, "--reliability")
    common.check_out_file(out, "--out")
    with user_errors():
        clf = MaterialClassifier.load(model, device=common.device(device), backend=common.backend(backend))
        ds = load_image_folder(data, clf.classes, size=clf.transform.size, exact=True)
        if split != "all":  # the bundle's own split of DATA (seeded as in training)
            seed = int(clf.config.training.get("split_seed", 0))
            ds = ds.subset(split_indices(ds.labels, seed)[split])
        report = evaluate_predictor(clf, ds)
        report["split"] = split
        if png:
            save_figure(confusion_figure(report), png)
            report["png"] = str(png)
        if reliability and report["calibration"]["bins"]:
            save_figure(reliability_figure(report["calibration"], f"material eval ({split}, {report['n']} images)",
                                           low=1.0 / len(report["classes"])), reliability)
            report["reliability_png"] = str(reliability)
        if out:
            write_json(out, report)
    summary = {k: v for k, v in report.items() if k != "errors"}
    summary["n_errors"] = len(report["errors"])

    def table():
        cm = report["confusion"]
        u, ece = report["unsure"], report["calibration"]["ece"]
        sure = "" if not u or u["answered_accuracy"] is None else (
            f"; unsure below {u['unsure_below']:g}: {u['answered']:.0%} answered, {u['answered_accuracy']:.4f} of those right")
        return make_table(f"material eval ({split}, {report['n']} images, accuracy {report['accuracy']:.4f}, "
                          f"ECE {ece:.3f}{sure})",
                          ["true \\ predicted", *report["classes"], "recall", "precision"],
                          [[c, *cm[i], report["per_class"][c]["recall"], report["per_class"][c]["precision"]]
                           for i, c in enumerate(report["classes"])])

    emit(summary, as_json, table)


@app.command()
def predict(
    images: list[Path] = typer.Argument(..., help="Image files (any size; resized to the model's input size)."),
    model: Optional[str] = common.model_option(),
    device: Optional[str] = common.device_option(),
    backend: str = common.backend_option("torch | onnx (exported at start-up; ~5x faster per image on a CPU)."),
    unsure_below: Optional[float] = typer.Option(None, "--unsure-below", help="Answer 'unsure' below this calibrated "
                                                 "confidence [default: the bundle's thresholds.unsure_below]."),
    as_json: bool = common.json_option("Print the results as JSON."),
) -> None:
    """Material of each image, with its calibrated confidence ('unsure' below the bundle's threshold)."""
    from graspkit.console import emit, make_table, user_errors
    from graspkit.material.data import read_rgb
    from graspkit.io.errors import DataFormatError
    from graspkit.material.predict import MaterialClassifier
    from graspkit.nn.contract import InputError

    if unsure_below is not None:
        common.check_range(unsure_below, "--unsure-below", 0, 1)
    with user_errors():
        pictures = [read_rgb(p) for p in images]
        clf = MaterialClassifier.load(model, device=common.device(device), backend=common.backend(backend))
        if unsure_below is not None:
            clf.unsure_below = unsure_below
        for path, picture in zip(images, pictures):  # every picture checked before any answer
            try:
                clf.check_input(picture)
            except InputError as exc:
                raise DataFormatError(exc.reason, path=path) from None
        results = [{"file": str(p), **r} for p, r in zip(images, clf.classify(pictures))]
    emit({"results": results}, as_json, lambda: make_table(
        "material", ["file", "material", "confidence"],
        [[r["file"], f"unsure ({r['material']}?)" if r["unsure"] else r["material"], r["confidence"]] for r in results]))


common.add_export_command(app, "graspkit.material.predict:MaterialClassifier", "a material classifier")
