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
    n: int = typer.Option(..., "--n", "--sequences", min=1, help="Unloading sequences to simulate."),
    out: Path = typer.Option(..., "--out", help="Folder for sequences/*.tsv, labels.csv and manifest.json."),
    first_index: int = typer.Option(0, min=0, help="Index of the first sequence (sequence k draws from seed and k)."),
    picks_min: int = typer.Option(16, help="Fewest picks per sequence."),
    picks_max: int = typer.Option(26, help="Most picks per sequence."),
    p_arm: float = typer.Option(0.06, "--p-arm", help="Probability that a state shows the robot arm "
                                                      "(--cells randomised: each cell draws it from a third to 3 times this)."),
    p_pushed: float = typer.Option(0.0, "--p-pushed", help="Share of picks whose parcel the pad pushes back "
                                   "and tips without pulling it out (a failure the cell's physics shows; "
                                   "graspkit.sim.container); the other outcomes keep their mix. 0: the data of "
                                   "every earlier command, unchanged."),
    shift_min: float = typer.Option(0.03, "--shift-min", help="Shortest pull (m) of a 'shifted' parcel (the "
                                    "longest is 25 cm). The cell's physics missed pulls of 1.3-2.2 cm; 0.03: the "
                                    "data of every earlier command."),
    cells: str = typer.Option("one", "--cells",
                              help="one: graspkit's cell for every sequence; randomised: a new cell per sequence "
                                   "(container, scanner mount and pattern, noise, parcels, outcome mix; "
                                   "graspkit.sim.container_cells), for a verifier that transfers."),
    as_json: bool = common.json_option("Print the manifest as JSON."),
) -> None:
    """Simulate container-unloading sequences: state tables plus the pick-label CSV."""
    from graspkit.sim.container import SimConfig, simulate_dataset
    from graspkit.sim.container_cells import CellRanges

    s = common.settings()
    common.check_out_dir(out)
    with common.user_errors(), common.progress():
        if picks_min < 1 or picks_max < picks_min:
            raise ValueError(f"--picks-min/--picks-max: expected 1 <= min <= max, got {picks_min}, {picks_max}")
        if not 0.0 <= p_arm <= 1.0:
            raise ValueError(f"--p-arm: expected a probability in [0, 1], got {p_arm}")
        if cells not in ("one", "randomised"):
            raise ValueError(f"--cells: expected one or randomised, got {cells!r}")
        if not 0.0 <= p_pushed < 1.0:
            raise ValueError(f"--p-pushed: expected a share in [0, 1), got {p_pushed}")
        default = SimConfig()
        base = default.p_outcome
        mix = tuple(p * (1 - p_pushed) / sum(base[:-1]) for p in base[:-1]) + (p_pushed,) if p_pushed else base
        if not 0.0 < shift_min <= default.shift_m[1]:
            raise ValueError(f"--shift-min: expected a pull in (0, {default.shift_m[1]}] m, got {shift_min}")
        if cells == "randomised" and shift_min != default.shift_m[0]:
            raise ValueError("--shift-min: --cells randomised draws each cell's shortest pull from its own ranges "
                             "(graspkit.sim.container_cells.CellRanges.shift_low)")
        cfg = SimConfig(picks=(picks_min, picks_max), p_arm=p_arm, p_outcome=mix,
                        shift_m=(shift_min, default.shift_m[1]))
        # a randomised cell draws its arm probability between a third of --p-arm and three times it
        ranges = CellRanges(p_arm=(p_arm / 3, min(3 * p_arm, 1.0))) if cells == "randomised" else None
        manifest = simulate_dataset(out, n, seed=s.seed, cfg=cfg, first_index=first_index, cells=ranges)
    common.emit(manifest, as_json, lambda: common.make_table(
        f"simulated {manifest['sequences']} sequences, {manifest['pairs']} pairs -> {out}", ["outcome", "pairs"],
        [[k, v] for k, v in sorted(manifest["outcomes"].items())]))


@app.command()
def check(
    path: Path = typer.Argument(..., help="A state table (.tsv), a scan file, or a folder of scan files."),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="Report bad files/lines and go on (counted)."),
    as_json: bool = common.json_option(),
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
    common.emit(data, as_json, lambda: common.make_table(
        f"{path}: {len(scans)} states read, {report.n_skipped} skipped as unreadable", ["reason", "states"],
        [[k, v] for k, v in res.counts.items()]))


@app.command()
def convert(
    src: Path = typer.Argument(..., help="A state table (.tsv), scan file or folder of scan files."),
    dst: Path = typer.Argument(..., help="A .tsv (one state table) or a folder (one scan file per state)."),
    skip_bad: bool = typer.Option(False, "--skip-bad"),
    as_json: bool = common.json_option(),
) -> None:
    """Convert between the two container-scan forms (lossless both ways)."""
    from graspkit.io.container_scans import ReadReport, read_scans, write_scan_file, write_state_table

    if dst.suffix.lower() == ".tsv":
        common.check_out_file(dst, "DST")
    else:
        common.check_out_dir(dst, "DST")
    with common.user_errors():
        report = ReadReport()
        scans = read_scans(src, skip_bad=skip_bad, report=report)
        if dst.suffix.lower() == ".tsv":
            write_state_table(dst, scans)
        else:
            for s in scans:
                write_scan_file(dst / f"state_{s.seq_num:08d}.scan", s)
    common.emit({"states": len(scans), "skipped": report.n_skipped, "out": str(dst)}, as_json,
                lambda: f"wrote {len(scans)} states to {dst} ({report.n_skipped} skipped)")


@app.command()
def search(
    data: Optional[list[Path]] = typer.Argument(None, help="Data folder(s) (sequences/*.tsv + labels.csv)."),
    data_alias: Optional[list[Path]] = common.data_alias_option(),
    storage: str = typer.Option("sqlite:///verify-search.db", "--storage",
                                help="Where the study lives: sqlite:///FILE (embedded, one machine), "
                                     "postgresql://USER[:PASSWORD]@HOST[:PORT]/DB (workers on several machines), "
                                     "journal:PATH or FILE.log."),
    study_name: str = typer.Option("verify-cnn", "--study-name",
                                   help="Study to create or join: workers with the same --storage and --study-name "
                                        "share one search."),
    n_trials: int = typer.Option(10, "--n-trials", min=1, help="Trials this worker runs (each worker its own)."),
    total_trials: Optional[int] = typer.Option(None, "--total-trials", min=1, help="Stop when the study has this many finished."),
    max_epochs: int = typer.Option(9, "--max-epochs", min=1, help="Hyperband's maximum resource (epochs)."),
    max_params: int = typer.Option(5_000_000, "--max-params", min=1, help="Prune members with more parameters."),
    max_macs: Optional[int] = typer.Option(None, "--max-macs", min=1, help="Prune members costing more MACs per pair."),
    max_pairs: Optional[int] = typer.Option(None, "--max-pairs", min=1, help="Use at most this many training pairs."),
    worker_id: int = typer.Option(0, "--worker-id", min=0, help="Distinguishes the sampler seeds of parallel workers."),
    sampler: str = typer.Option("random", "--sampler", help="random (within the budgets) | tpe."),
    width: int = typer.Option(64, min=1, help="Range-image width (yaw cells)."),
    height: int = typer.Option(48, min=1, help="Range-image height (pitch cells)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the best hyper-parameters as JSON here."),
    as_json: bool = common.json_option(),
) -> None:
    """Hyperband search of the paper's CNN space (Optuna); resumable, several workers per study."""
    from graspkit.runtime import resolve_device
    from graspkit.verify.data import load_many
    from graspkit.verify.search import SearchSettings, open_storage, run_search, write_best

    s = common.settings()
    data = common.data_paths(data, data_alias)
    common.check_out_file(out, "--out")
    if storage.startswith("sqlite:///"):
        common.check_out_file(Path(storage[len("sqlite:///"):]), "--storage")
    elif storage.startswith("journal:") or storage.endswith((".log", ".journal")) and "://" not in storage:
        common.check_out_file(Path(storage[len("journal:"):] if storage.startswith("journal:") else storage),
                              "--storage")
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
    common.emit(summary, as_json, lambda: common.make_table(
        f"study {summary['study']}: {summary['trials']} trials", ["item", "value"],
        [[k, v] for k, v in summary["states"].items()] + [["best", str(summary.get("best"))]]))


@app.command()
def train(
    data: Optional[list[Path]] = typer.Argument(None, help="Data folder(s) (sequences/*.tsv + labels.csv).",
                                                metavar="DATA", show_default=False),
    out: Path = typer.Option(..., "--out", help="Model bundle folder to write."),
    hparams: Optional[str] = typer.Option(None, "--hparams", help="JSON file (search --out) or inline JSON."),
    epochs: int = typer.Option(12, min=1),
    batch_size: int = typer.Option(64, "--batch-size", min=2),
    lr: float = typer.Option(1e-3, "--lr", help="Adam's learning rate (1e-3 = Adam's default, as in the paper)."),
    cosine: bool = typer.Option(True, "--cosine/--constant-lr", help="Cosine-anneal Adam's learning rate."),
    width: Optional[int] = typer.Option(None, min=1, help="Range-image width (yaw cells) [default: 64, or --init's]."),
    height: Optional[int] = typer.Option(None, min=1, help="Range-image height (pitch cells) [default: 48, or --init's]."),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="Skip unreadable table lines (counted)."),
    context: Optional[bool] = typer.Option(None, "--context/--no-context",
                                           help="Also feed the before range image (4 channels; the paper uses G "
                                                "only) [default: no-context, or --init's]."),
    init: Optional[str] = typer.Option(None, "--init", help="Fine-tune this bundle (a folder or a shipped model's name, e.g. verify-default): start from its weights and keep "
                                        "its architecture, grid and standardisation."),
    test_fraction: float = typer.Option(0.3, "--test-fraction",
                                        help="Share of the sequences held out as the test part (0.3; a smaller "
                                             "share when a separate test folder is kept, e.g. 0.05)."),
    augment: bool = typer.Option(True, "--augment/--no-augment", help="Mirror half of the training pairs left-right."),
    balance: bool = typer.Option(False, "--balance/--no-balance",
                                 help="Weigh failures by successes / failures in the loss (for cells with rare failures)."),
    checkpoint_dir: Optional[Path] = typer.Option(None, help="Keep resumable checkpoints here."),
    resume: bool = typer.Option(False, "--resume", help="Continue from --checkpoint-dir."),
    device: Optional[str] = common.device_option(),
    as_json: bool = common.json_option(),
    data_alias: Optional[list[Path]] = common.data_alias_option(),
) -> None:
    """Train a verifier (70/30 split by sequence), calibrate its threshold, write a bundle."""
    from graspkit.runtime import resolve_device
    from graspkit.verify.card import model_card
    from graspkit.verify.data import load_many
    from graspkit.verify.search import read_hparams
    from graspkit.nn.contract import provenance
    from graspkit.verify.train import TrainSettings, plan_training, save_verifier, train_verifier

    data = common.data_paths(data, data_alias)
    common.check_out_dir(out, replaced=True)
    common.check_resume(checkpoint_dir, resume)
    common.check_positive(lr, "--lr", allow_zero=True)
    if not 0.0 < test_fraction < 1.0:
        common.fail(f"--test-fraction: expected a share between 0 and 1, got {test_fraction}")
    s = common.settings()
    command = common.command_line()
    with common.user_errors(), common.progress():
        plan = plan_training(init, read_hparams(hparams) if hparams else None, width, height, context)
        settings = TrainSettings(epochs=epochs, batch_size=batch_size, lr=lr, seed=s.seed, cosine=cosine,
                                 context=plan.context, init=str(init) if init else None, augment=augment, test_fraction=test_fraction,
                                 balance=balance)
        pairs, info = load_many(data, plan.grid, skip_bad=skip_bad)
        common.warn_skipped(info.skipped_labels, "labels")
        outcome = train_verifier(pairs, plan.grid, plan.hparams, settings, device=resolve_device(common.device(device)),
                                 checkpoint_dir=checkpoint_dir, resume=resume, init=plan.warm)
        card = model_card(outcome, plan.hparams, settings, info.to_dict(), command, ", ".join(map(str, data)))
        save_verifier(out, outcome, plan.hparams, settings, card, {"data": [str(d) for d in data],
                                                                   "load": info.to_dict(), **provenance(command)})
    m = outcome.test_metrics
    summary = {"model": str(out), "threshold": outcome.threshold, "calibration": outcome.calibration,
               "split": outcome.split, "load": info.to_dict(), "test": m}
    common.emit(summary, as_json, lambda: _metrics_table(f"held-out test ({m['pairs']} pairs) -> {out}", m))


def _metrics_table(title: str, m: dict):
    rows = [[k, m[k]] for k in ("pairs", "threshold", "accuracy_success", "accuracy_failure", "fn_rate", "fp_rate",
                                "roc_auc", "criteria_met")]
    rows += [[f"mode {k}", f"{v['errors']}/{v['pairs']} wrong"] for k, v in m.get("per_mode", {}).items()]
    return common.make_table(title, ["metric", "value"], rows)


@app.command("eval")
def eval_cmd(
    data: Optional[list[Path]] = typer.Argument(None, help="Data folder(s) to evaluate on (e.g. unseen sequences).",
                                                metavar="DATA", show_default=False),
    model: Optional[str] = common.model_option(),
    out: Path = typer.Option(Path("verify-eval"), "--out", help="Folder for metrics.json, roc.png, confusion.png."),
    skip_bad: bool = typer.Option(False, "--skip-bad"),
    device: Optional[str] = common.device_option(),
    backend: str = common.backend_option(),
    as_json: bool = common.json_option(),
    data_alias: Optional[list[Path]] = common.data_alias_option(),
) -> None:
    """Evaluate a verifier: accuracy per class, FN/FP, ROC AUC, confusion, errors per mode, plots."""
    from graspkit.verify.data import load_many
    from graspkit.verify.evaluate import evaluate_verifier
    from graspkit.verify.predict import Verifier

    data = common.data_paths(data, data_alias)
    common.check_out_dir(out)
    with common.user_errors(), common.progress():
        v = Verifier.load(model, device=common.device(device), backend=common.backend(backend))
        pairs, info = load_many(data, v.transform.grid, skip_bad=skip_bad)
        if len(pairs) == 0:
            raise ValueError(f"{data}: no evaluable pairs")
        m = evaluate_verifier(v, pairs, out, info.to_dict())
    common.warn_skipped(info.skipped_labels, "labels")
    common.emit(m, as_json, lambda: _metrics_table(m["criteria_statement"], m))


@app.command()
def predict(
    inputs: list[Path] = typer.Argument(..., help="TABLE.tsv (every consecutive pair) or BEFORE AFTER scan files."),
    model: Optional[str] = common.model_option(),
    device: Optional[str] = common.device_option(),
    backend: str = common.backend_option(),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="Skip unreadable table lines (counted in the log)."),
    as_json: bool = common.json_option("One JSON object per pair."),
    onnx: bool = typer.Option(False, "--onnx", hidden=True, help="Old spelling of --backend onnx."),
) -> None:
    """Say for each pick whether it succeeded: p_failure and outcome per (before, after) pair."""
    from graspkit.io.container_scans import read_scan_file
    from graspkit.verify.predict import Verifier

    with common.user_errors():
        v = Verifier.load(model, device=common.device(device), backend="onnx" if onnx else common.backend(backend))
        if len(inputs) == 1:
            results = v.verify_table(inputs[0], skip_bad=skip_bad)
        elif len(inputs) == 2:
            results = [v.verify(read_scan_file(inputs[0]), read_scan_file(inputs[1]))]
        else:
            raise ValueError(f"expected TABLE.tsv or BEFORE AFTER, got {len(inputs)} paths")
    if as_json:
        import json
        import sys

        for r in results:
            sys.stdout.write(json.dumps(r) + "\n")
        return
    common.emit(results, False, lambda: common.make_table(
        f"{len(results)} picks (threshold {v.threshold:.3f})", ["before_seq", "after_seq", "p_failure", "outcome"],
        [[r["before_seq"], r["after_seq"], r["p_failure"], r["outcome"]] for r in results]))


common.add_export_command(app, "graspkit.verify.predict:Verifier", "a verifier")
