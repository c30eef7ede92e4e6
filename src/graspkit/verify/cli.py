"""`graspkit verify ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def verify() -> None:
    """Did the grasp succeed? Before/after laser scans of a container (paper 000)."""


def _grid(width: int, height: int):
    from graspkit.verify.range_image import RangeGrid

    return RangeGrid(width=width, height=height)


@app.command()
def simulate(
    sequences: int = typer.Option(..., "--sequences", min=1, help="Unloading sequences to simulate."),
    out: Path = typer.Option(..., "--out", help="Folder for sequences/*.tsv, labels.csv and manifest.json."),
    first_index: int = typer.Option(0, help="Index of the first sequence (sequence k draws from seed and k)."),
    picks_min: int = typer.Option(16, help="Fewest picks per sequence."),
    picks_max: int = typer.Option(26, help="Most picks per sequence."),
    p_arm: float = typer.Option(0.06, "--p-arm", help="Probability that a state shows the robot arm."),
    json_out: bool = typer.Option(False, "--json", help="Print the manifest as JSON."),
) -> None:
    """Simulate container-unloading sequences: state tables plus the pick-label CSV."""
    from graspkit.sim.container import SimConfig, simulate_dataset

    s = common.settings()
    with common.user_errors(), common.progress():
        if picks_min < 1 or picks_max < picks_min:
            raise ValueError(f"--picks-min/--picks-max: expected 1 <= min <= max, got {picks_min}, {picks_max}")
        if not 0.0 <= p_arm <= 1.0:
            raise ValueError(f"--p-arm: expected a probability in [0, 1], got {p_arm}")
        cfg = SimConfig(picks=(picks_min, picks_max), p_arm=p_arm)
        manifest = simulate_dataset(out, sequences, seed=s.seed, cfg=cfg,
                                    first_index=first_index)
    common.emit(manifest, json_out, lambda: common.make_table(
        f"simulated {manifest['sequences']} sequences, {manifest['pairs']} pairs -> {out}", ["outcome", "pairs"],
        [[k, v] for k, v in sorted(manifest["outcomes"].items())]))


@app.command()
def check(
    path: Path = typer.Argument(..., help="A state table (.tsv), a scan file, or a folder of scan files."),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="Report bad files/lines and go on (counted)."),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Read container scans and report unusable states by reason (data filtering, section 4.3)."""
    from graspkit.io.container_scans import ReadReport, read_scans
    from graspkit.verify.filtering import filter_scans

    with common.user_errors():
        report = ReadReport()
        scans = read_scans(path, skip_bad=skip_bad, report=report)
        res = filter_scans(scans)
    data = {"path": str(path), "states": len(scans), "skipped": report.n_skipped,
            "skipped_items": [{"path": p, "line": ln, "error": e} for p, ln, e in report.skipped],
            "counts": res.counts, "rejected": {str(k): v for k, v in res.rejected.items()}}
    common.emit(data, json_out, lambda: common.make_table(
        f"{path}: {len(scans)} states read, {report.n_skipped} skipped as unreadable", ["reason", "states"],
        [[k, v] for k, v in res.counts.items()]))


@app.command()
def convert(
    src: Path = typer.Argument(..., help="A state table (.tsv), scan file or folder of scan files."),
    dst: Path = typer.Argument(..., help="A .tsv (one state table) or a folder (one scan file per state)."),
    skip_bad: bool = typer.Option(False, "--skip-bad"),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Convert between the two container-scan forms (lossless both ways)."""
    from graspkit.io.container_scans import ReadReport, read_scans, write_scan_file, write_state_table

    with common.user_errors():
        report = ReadReport()
        scans = read_scans(src, skip_bad=skip_bad, report=report)
        if dst.suffix.lower() == ".tsv":
            write_state_table(dst, scans)
        else:
            for s in scans:
                write_scan_file(dst / f"state_{s.seq_num:08d}.scan", s)
    common.emit({"states": len(scans), "skipped": report.n_skipped, "out": str(dst)}, json_out,
                lambda: f"wrote {len(scans)} states to {dst} ({report.n_skipped} skipped)")


@app.command()
def search(
    data: list[Path] = typer.Option(..., "--data", help="Simulated data folder(s) (sequences/*.tsv + labels.csv)."),
    storage: str = typer.Option("sqlite:///verify-search.db", "--storage",
                                help="Where the study lives: sqlite:///FILE (embedded, one machine), "
                                     "postgresql://USER[:PASSWORD]@HOST[:PORT]/DB (workers on several machines), "
                                     "journal:PATH or FILE.log."),
    study_name: str = typer.Option("verify-cnn", "--study-name",
                                   help="Study to create or join: workers with the same --storage and --study-name "
                                        "share one search."),
    n_trials: int = typer.Option(10, "--n-trials", min=1, help="Trials this worker runs (each worker its own)."),
    total_trials: Optional[int] = typer.Option(None, "--total-trials", help="Stop when the study has this many finished."),
    max_epochs: int = typer.Option(9, "--max-epochs", min=1, help="Hyperband's maximum resource (epochs)."),
    max_params: int = typer.Option(5_000_000, "--max-params", help="Prune members with more parameters."),
    max_macs: Optional[int] = typer.Option(None, "--max-macs", help="Prune members costing more MACs per pair."),
    max_pairs: Optional[int] = typer.Option(None, "--max-pairs", help="Use at most this many training pairs."),
    worker_id: int = typer.Option(0, "--worker-id", help="Distinguishes the sampler seeds of parallel workers."),
    sampler: str = typer.Option("random", "--sampler", help="random (within the budgets) | tpe."),
    width: int = typer.Option(64, help="Range-image width (yaw cells)."),
    height: int = typer.Option(48, help="Range-image height (pitch cells)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the best hyper-parameters as JSON here."),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Hyperband search of the paper's CNN space (Optuna); resumable, several workers per study."""
    from graspkit.runtime import resolve_device
    from graspkit.verify.data import load_many
    from graspkit.verify.search import SearchSettings, open_storage, run_search, write_best

    s = common.settings()
    with common.user_errors(), common.progress():
        open_storage(storage)  # a wrong URL or a server that does not answer fails before the data is loaded
        grid = _grid(width, height)
        pairs, _ = load_many(data, grid)
        summary = run_search(pairs, SearchSettings(storage=storage, study_name=study_name, n_trials=n_trials,
                                                   total_trials=total_trials, max_epochs=max_epochs,
                                                   max_params=max_params, max_macs=max_macs, seed=s.seed,
                                                   worker_id=worker_id, sampler=sampler,
                                                   max_pairs=max_pairs),
                             grid, device=resolve_device(s.device))
        if out is not None and summary.get("best"):
            write_best(out, summary)
    common.emit(summary, json_out, lambda: common.make_table(
        f"study {summary['study']}: {summary['trials']} trials", ["item", "value"],
        [[k, v] for k, v in summary["states"].items()] + [["best", str(summary.get("best"))]]))


@app.command()
def train(
    data: list[Path] = typer.Option(..., "--data", help="Data folder(s) (sequences/*.tsv + labels.csv); repeatable."),
    out: Path = typer.Option(..., "--out", help="Model bundle folder to write."),
    hparams: Optional[str] = typer.Option(None, "--hparams", help="JSON file (search --out) or inline JSON."),
    epochs: int = typer.Option(12, min=1),
    batch_size: int = typer.Option(64, min=2),
    lr: float = typer.Option(1e-3, "--lr", help="Adam's learning rate (1e-3 = Adam's default, as in the paper)."),
    cosine: bool = typer.Option(True, "--cosine/--constant-lr", help="Cosine-anneal Adam's learning rate."),
    width: Optional[int] = typer.Option(None, help="Range-image width (yaw cells) [default: 64, or --init's]."),
    height: Optional[int] = typer.Option(None, help="Range-image height (pitch cells) [default: 48, or --init's]."),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="Skip unreadable table lines (counted)."),
    context: Optional[bool] = typer.Option(None, "--context/--no-context",
                                           help="Also feed the before range image (4 channels; the paper uses G "
                                                "only) [default: no-context, or --init's]."),
    init: Optional[Path] = typer.Option(None, "--init", help="Fine-tune this bundle: start from its weights and keep "
                                        "its architecture, grid and standardisation."),
    checkpoint_dir: Optional[Path] = typer.Option(None, help="Keep resumable checkpoints here."),
    resume: bool = typer.Option(False, "--resume", help="Continue from --checkpoint-dir."),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Train a verifier (70/30 split by sequence), calibrate its threshold, write a bundle."""
    import shlex
    from dataclasses import replace

    from graspkit.runtime import resolve_device
    from graspkit.verify.card import model_card
    from graspkit.verify.data import load_many
    from graspkit.verify.search import read_hparams
    from graspkit.verify.train import (DEFAULT_HPARAMS, TrainSettings, check_warm_start, load_warm_start, save_verifier,
                                       train_verifier)

    s = common.settings()
    with common.user_errors(), common.progress():
        warm = load_warm_start(init) if init else None
        if warm is not None:  # unset options take the bundle's values; set ones must agree with it
            hp = read_hparams(hparams) if hparams else None
            width = warm.transform.grid.width if width is None else width
            height = warm.transform.grid.height if height is None else height
            context = warm.transform.context if context is None else context
        else:
            hp = read_hparams(hparams) if hparams else dict(DEFAULT_HPARAMS)
            width, height = 64 if width is None else width, 48 if height is None else height
            context = bool(context)
        grid = _grid(width, height) if warm is None else replace(warm.transform.grid, width=width, height=height)
        settings = TrainSettings(epochs=epochs, batch_size=batch_size, lr=lr, seed=s.seed, cosine=cosine,
                                 context=context, init=str(init) if init else None)
        if warm is not None:  # refuse a clash before the (slow) projection of every scan
            check_warm_start(warm, hp, grid, context)
            hp = warm.hparams
        pairs, info = load_many(data, grid, skip_bad=skip_bad)
        outcome = train_verifier(pairs, grid, hp, settings, device=resolve_device(s.device),
                                 checkpoint_dir=checkpoint_dir, resume=resume, init=warm)
        args = ["graspkit", "--seed", str(s.seed), "verify", "train", *[a for d in data for a in ("--data", str(d))],
                "--out", str(out), "--epochs", str(epochs), "--batch-size", str(batch_size), "--width", str(width), "--height", str(height)]
        if init:
            args += ["--init", str(init)]
        if hparams:
            args += ["--hparams", hparams]
        if skip_bad:
            args.append("--skip-bad")
        if not cosine:
            args.append("--constant-lr")
        if lr != 1e-3:
            args += ["--lr", repr(lr)]
        if context:
            args.append("--context")
        command = " ".join(shlex.quote(a) for a in args)
        card = model_card(outcome, hp, settings, info.to_dict(), command, ", ".join(map(str, data)))
        save_verifier(out, outcome, hp, settings, card, {"data": [str(d) for d in data], "load": info.to_dict(),
                                                         "command": command})
    m = outcome.test_metrics
    summary = {"model": str(out), "threshold": outcome.threshold, "calibration": outcome.calibration,
               "split": outcome.split, "load": info.to_dict(), "test": m}
    common.emit(summary, json_out, lambda: _metrics_table(f"held-out test ({m['pairs']} pairs) -> {out}", m))


def _metrics_table(title: str, m: dict):
    rows = [[k, m[k]] for k in ("pairs", "threshold", "accuracy_success", "accuracy_failure", "fn_rate", "fp_rate",
                                "roc_auc", "criteria_met")]
    rows += [[f"mode {k}", f"{v['errors']}/{v['pairs']} wrong"] for k, v in m.get("per_mode", {}).items()]
    return common.make_table(title, ["metric", "value"], rows)


@app.command("eval")
def eval_cmd(
    data: list[Path] = typer.Option(..., "--data", help="Data folder(s) to evaluate on (e.g. unseen sequences)."),
    model: Optional[Path] = typer.Option(None, "--model", help="Bundle folder (default: the shipped model)."),
    out: Path = typer.Option(Path("verify-eval"), "--out", help="Folder for metrics.json, roc.png, confusion.png."),
    skip_bad: bool = typer.Option(False, "--skip-bad"),
    json_out: bool = typer.Option(False, "--json"),
) -> None:
    """Evaluate a verifier: accuracy per class, FN/FP, ROC AUC, confusion, errors per mode, plots."""
    from graspkit.io.atomic import write_json
    from graspkit.report import Report
    from graspkit.verify.data import load_many
    from graspkit.verify.evaluate import calibrate_threshold, evaluate_scores, plot_confusion, plot_roc
    from graspkit.verify.predict import Verifier

    s = common.settings()
    with common.user_errors(), common.progress():
        v = Verifier.load(model, device=s.device)
        pairs, info = load_many(data, v.transform.grid, skip_bad=skip_bad)
        if len(pairs) == 0:
            raise ValueError(f"{data}: no evaluable pairs")
        p = v.p_failure(v.transform.standardise(pairs.raw))
        m = evaluate_scores(p, pairs.labels, v.threshold, pairs.modes)
        best = calibrate_threshold(p, pairs.labels)
        m["model"] = str(v.path)
        m["load"] = info.to_dict()
        m["criteria_statement"] = (f"FN {m['fn_rate']:.2%} (< 5 %) and FP {m['fp_rate']:.2%} (< 1 %) at the model's "
                                   f"threshold {v.threshold:.3f}: " + ("met" if m["criteria_met"] else "NOT met"))
        m["threshold_on_this_data"] = {"threshold": best.threshold, "fn_rate": best.fn_rate, "fp_rate": best.fp_rate,
                                       "met": best.met, "note": "calibrated on the evaluated data itself (optimistic)"}
        report = Report("graspkit verify eval", out)
        sec = report.section("verification")
        sec.text(m["criteria_statement"])
        sec.image("roc", plot_roc(p, pairs.labels, v.threshold, f"ROC ({len(p)} pairs)"))
        sec.image("confusion", plot_confusion(m["confusion"]["matrix"]))
        sec.table(["mode", "pairs", "errors", "FN", "FP"],
                  [[k, d["pairs"], d["errors"], d["false_negatives"], d["false_positives"]]
                   for k, d in m["per_mode"].items()])
        from graspkit.report import save_figure

        save_figure(plot_roc(p, pairs.labels, v.threshold, f"ROC ({len(p)} pairs)"), out / "roc.png")
        save_figure(plot_confusion(m["confusion"]["matrix"]), out / "confusion.png")
        m["report"] = str(report.write())
        write_json(out / "metrics.json", m)
    common.emit(m, json_out, lambda: _metrics_table(m["criteria_statement"], m))


@app.command()
def predict(
    inputs: list[Path] = typer.Argument(..., help="TABLE.tsv (every consecutive pair) or BEFORE AFTER scan files."),
    model: Optional[Path] = typer.Option(None, "--model", help="Bundle folder (default: the shipped model)."),
    onnx: bool = typer.Option(False, "--onnx", help="Run the network in onnxruntime."),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="Skip unreadable table lines (counted in the log)."),
    json_out: bool = typer.Option(False, "--json", help="One JSON object per pair."),
) -> None:
    """Say for each pick whether it succeeded: p_failure and outcome per (before, after) pair."""
    from graspkit.io.container_scans import read_scan_file
    from graspkit.verify.predict import Verifier

    s = common.settings()
    with common.user_errors():
        v = Verifier.load(model, device=s.device, backend="onnx" if onnx else "torch")
        if len(inputs) == 1:
            results = v.verify_table(inputs[0], skip_bad=skip_bad)
        elif len(inputs) == 2:
            results = [v.verify(read_scan_file(inputs[0]), read_scan_file(inputs[1]))]
        else:
            raise ValueError(f"expected TABLE.tsv or BEFORE AFTER, got {len(inputs)} paths")
    if json_out:
        import json
        import sys

        for r in results:
            sys.stdout.write(json.dumps(r) + "\n")
        return
    common.emit(results, False, lambda: common.make_table(
        f"{len(results)} picks (threshold {v.threshold:.3f})", ["before_seq", "after_seq", "p_failure", "outcome"],
        [[r["before_seq"], r["after_seq"], r["p_failure"], r["outcome"]] for r in results]))
