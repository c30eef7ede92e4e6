"""Training a verifier: 70/30 split by sequence, standardisation from the training part, one fit.

The training part is split once more by sequence into fit and validation sequences; validation
picks the best epoch (lowest BCE) and calibrates the decision threshold, and the 30 % test part is
touched only once, at the end, un-augmented. Augmentation (training only): a left-right mirror of
the pair (the container is symmetric about its axis; the arm and parcels appear on either side).

A warm start (:func:`load_warm_start`, ``graspkit verify train --init BUNDLE``) continues from an
existing bundle's weights and keeps its architecture, grid and standardisation: the transform is
not refitted, so the new data is scaled exactly as the data the weights first learnt from. This is
how a cell fine-tunes the shipped model on its own recordings.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from graspkit.nn import distributed as dist
from graspkit.nn.bundle import make_config, save_bundle
from graspkit.nn.train import FitResult, fit
from graspkit.verify.data import PairSet, split_by_sequence
from graspkit.verify.difference import PairTransform
from graspkit.verify.evaluate import calibrate_threshold, evaluate_scores
from graspkit.verify.model import ARCHITECTURE, build_verify_cnn
from graspkit.verify.range_image import RangeGrid

log = logging.getLogger(__name__)

DEFAULT_HPARAMS: dict[str, Any] = {"filters": [32, 64], "pooling": ["max", "max"], "dense_units": 100, "dropout": 0.2}


@dataclass
class TrainSettings:
    epochs: int = 12
    batch_size: int = 64
    lr: float = 1e-3  # Adam's default, as in the paper
    cosine: bool = True  # anneal the learning rate to 0 over the epochs (steadier batch-norm statistics)
    seed: int = 0
    test_fraction: float = 0.3
    val_fraction: float = 0.15
    augment: bool = True
    context: bool = False  # add the before range image as a fourth input channel (difference.PairTransform)
    init: str | None = None  # bundle folder the weights and transform were taken from (warm start)
    balance: bool = False  # weight failures by (successes / failures) of the fit part (BCE pos_weight)


@dataclass
class TrainOutcome:
    model: torch.nn.Module
    transform: PairTransform
    fit: FitResult
    threshold: float
    calibration: dict
    test_metrics: dict
    split: dict = field(default_factory=dict)


@dataclass
class WarmStart:
    """An existing bundle to continue training from: its network, transform and layer hparams."""

    model: torch.nn.Module
    transform: PairTransform
    hparams: dict
    path: Path


def load_warm_start(path: str | Path) -> WarmStart:
    """Load a verifier bundle (a folder, or a shipped model's name such as ``verify-default``) for
    fine-tuning (errors name the folder when it is no verifier)."""
    from graspkit.io.errors import DataFormatError
    from graspkit.nn.bundle import load_bundle
    from graspkit.nn.contract import resolve_bundle

    path = resolve_bundle(path, "verify-default")
    bundle = load_bundle(path)
    name = bundle.config["architecture"]["name"]
    if name != ARCHITECTURE:
        raise DataFormatError(f"architecture {name!r} is not a verifier ({ARCHITECTURE!r})", path=Path(path),
                              field="architecture.name")
    transform = PairTransform.from_config(bundle.preprocessing)
    hp = {k: v for k, v in bundle.config["architecture"]["hparams"].items() if k not in ("in_channels", "height", "width")}
    return WarmStart(model=bundle.model.train(), transform=transform, hparams=hp, path=Path(path))


def check_warm_start(init: WarmStart, hparams: dict | None, grid: RangeGrid, context: bool) -> None:
    """Raise ``ValueError`` unless the requested network and input are those of ``init``."""
    if hparams is not None and dict(hparams) != init.hparams:
        raise ValueError(f"a warm start keeps the architecture of {init.path} ({init.hparams}); got {hparams}")
    if grid != init.transform.grid:
        g = init.transform.grid
        raise ValueError(f"a warm start keeps the range-image grid of {init.path} ({g.width} x {g.height} cells); "
                         f"got {grid.width} x {grid.height}")
    if context != init.transform.context:
        raise ValueError(f"a warm start keeps the input channels of {init.path} "
                         f"({'with' if init.transform.context else 'without'} --context)")


@dataclass
class TrainPlan:
    """What a training run uses once the options and a warm start are reconciled."""

    hparams: dict
    grid: RangeGrid
    context: bool
    warm: WarmStart | None


def plan_training(init: str | Path | None, hparams: dict | None, width: int | None, height: int | None,
                  context: bool | None) -> TrainPlan:
    """Reconcile the training options with a warm start (``--init``).

    Without ``init``: unset options take the defaults (:data:`DEFAULT_HPARAMS`, 64 x 48 cells, no
    context). With it, unset options take the bundle's values and set ones must agree with it
    (:func:`check_warm_start`, checked before the slow projection of every scan).
    """
    warm = load_warm_start(init) if init else None
    if warm is None:
        return TrainPlan(dict(hparams) if hparams is not None else dict(DEFAULT_HPARAMS),
                         RangeGrid(width=64 if width is None else width, height=48 if height is None else height),
                         bool(context), None)
    from dataclasses import replace

    g = warm.transform.grid
    grid = replace(g, width=g.width if width is None else width, height=g.height if height is None else height)
    context = warm.transform.context if context is None else context
    check_warm_start(warm, hparams, grid, context)
    return TrainPlan(warm.hparams, grid, context, warm)


def full_hparams(hparams: dict, grid: RangeGrid, in_channels: int) -> dict:
    return {"in_channels": in_channels, "height": grid.height, "width": grid.width, **hparams}


def predict_scores(model: torch.nn.Module, x: np.ndarray, batch_size: int = 256, device="cpu") -> np.ndarray:
    """``p_failure`` ``(N,)`` for standardised inputs ``(N, C, H, W)``."""
    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(x), batch_size):
            xb = torch.from_numpy(np.ascontiguousarray(x[i:i + batch_size])).to(device)
            out.append(torch.sigmoid(model(xb)).cpu().numpy())
    return np.concatenate(out) if out else np.zeros(0, np.float32)


def fit_parts(x_fit: np.ndarray, y_fit: np.ndarray, x_val: np.ndarray, y_val: np.ndarray, *, batch_size: int,
              seed: int, augment: bool, device="cpu", on_epoch=None, balance: bool = False):
    """``train_batches(epoch)``, ``loss_fn``, ``evaluate`` for :func:`graspkit.nn.train.fit`.

    ``balance``: the loss weighs each failure by successes / failures of ``y_fit``, so both classes
    count alike (validation loss stays unweighted, so epochs are compared on the same scale).

    ``on_epoch(epoch, metrics)`` (optional) is called after each validation, e.g. to report to a
    pruner (it may raise to stop training).
    """
    pos_weight = None
    if balance:
        n_pos = int(np.sum(y_fit == 1))
        if n_pos == 0:
            raise ValueError("balance: the fit part holds no failures")
        pos_weight = torch.tensor(float(np.sum(y_fit == 0)) / n_pos, device=device)
    loss = torch.nn.BCEWithLogitsLoss(pos_weight=pos_weight)
    xf = torch.from_numpy(x_fit)
    yf = torch.from_numpy(y_fit.astype(np.float32))
    xv = np.ascontiguousarray(x_val)
    epoch_box = [0]

    def train_batches(epoch: int):
        epoch_box[0] = epoch
        rng = np.random.default_rng([seed, epoch])
        order = rng.permutation(len(xf))
        flips = rng.random(len(xf)) < 0.5 if augment else np.zeros(len(xf), bool)
        for idx in dist.shard_batches(order, batch_size):  # under torchrun: this process's share
            if len(idx) < 2:  # batch norm needs two samples
                continue
            xb = xf[idx].clone()
            f = torch.from_numpy(flips[idx])
            if f.any():
                xb[f] = torch.flip(xb[f], dims=[-1])
            yield xb.to(device), yf[idx].to(device)

    def loss_fn(model, batch):
        xb, yb = batch
        return loss(model(xb), yb)

    def evaluate(model):
        from graspkit.verify.evaluate import roc_auc

        p = predict_scores(model, xv, device=device)
        pc = np.clip(p, 1e-7, 1 - 1e-7)
        bce = float(-np.mean(y_val * np.log(pc) + (1 - y_val) * np.log(1 - pc)))
        metrics = {"val_loss": bce, "val_auc": roc_auc(p, y_val)}
        if on_epoch is not None:
            on_epoch(epoch_box[0], metrics)
        return metrics

    return train_batches, loss_fn, evaluate


def train_verifier(pairs: PairSet, grid: RangeGrid, hparams: dict | None = None,
                   settings: TrainSettings = TrainSettings(), *, device="cpu",
                   checkpoint_dir: str | Path | None = None, resume: bool = False,
                   init: WarmStart | None = None) -> TrainOutcome:
    """Split, standardise, fit, calibrate on validation, evaluate once on the held-out 30 %.

    With ``init`` the network starts from its weights and its transform is used as it is (``hparams``
    must then be None or equal to the bundle's, and ``grid`` the bundle's grid).
    """
    from graspkit.runtime import seed_everything

    device = dist.process_device(device)
    dist.per_process_batch(settings.batch_size)  # under torchrun the batch is shared by the processes
    if init is not None:
        check_warm_start(init, hparams, grid, settings.context)
        hparams = init.hparams
    hp = dict(DEFAULT_HPARAMS if hparams is None else hparams)
    train_idx, test_idx = split_by_sequence(pairs.groups, settings.test_fraction, settings.seed)
    train = pairs.subset(train_idx)
    test = pairs.subset(test_idx)
    fit_idx, val_idx = split_by_sequence(train.groups, settings.val_fraction, settings.seed + 1)
    fit_set, val_set = train.subset(fit_idx), train.subset(val_idx)
    for name, part in (("fit", fit_set), ("validation", val_set), ("test", test)):
        if len(np.unique(part.labels)) < 2:
            raise ValueError(f"the {name} part holds only one class ({len(part)} pairs); simulate more sequences")
    seed_everything(settings.seed)
    if init is None:
        transform = PairTransform(grid=grid, context=settings.context).fit(fit_set.raw)
        model = build_verify_cnn(**full_hparams(hp, grid, len(transform.channels))).to(device)
    else:
        transform, model = init.transform, init.model.to(device)
    opt = torch.optim.Adam(model.parameters(), lr=settings.lr)
    tb, lf, ev = fit_parts(transform.standardise(fit_set.raw), fit_set.labels, transform.standardise(val_set.raw),
                           val_set.labels, batch_size=settings.batch_size, seed=settings.seed,
                           augment=settings.augment, device=device, balance=settings.balance)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=settings.epochs) if settings.cosine else None
    result = fit(model, opt, tb, lf, ev, epochs=settings.epochs, monitor="val_loss", mode="min",
                 checkpoint_dir=checkpoint_dir, resume=resume, scheduler=sched, description="verify train")
    val_scores = predict_scores(model, transform.standardise(val_set.raw), device=device)
    cal = calibrate_threshold(val_scores, val_set.labels)
    test_scores = predict_scores(model, transform.standardise(test.raw), device=device)
    metrics = evaluate_scores(test_scores, test.labels, cal.threshold, test.modes)
    split = {"sequences": {"fit": int(len(np.unique(fit_set.groups))), "validation": int(len(np.unique(val_set.groups))),
                           "test": int(len(np.unique(test.groups)))},
             "pairs": {"fit": len(fit_set), "validation": len(val_set), "test": len(test)},
             "leakage_free": not (set(train.groups.tolist()) & set(test.groups.tolist()))}
    return TrainOutcome(model=model, transform=transform, fit=result, threshold=cal.threshold,
                        calibration=asdict(cal), test_metrics=metrics, split=split)


def save_verifier(path: str | Path, outcome: TrainOutcome, hparams: dict, settings: TrainSettings, card: str,
                  extra_training: dict | None = None) -> Path:
    """Write the bundle: weights, config (preprocessing, threshold, metrics, training), card."""
    grid = outcome.transform.grid
    config = make_config(
        ARCHITECTURE, full_hparams(hparams, grid, len(outcome.transform.channels)), preprocessing=outcome.transform.to_config(),
        outputs={"p_failure": "sigmoid of the logit; label 1 = failure"}, classes=["success", "failure"],
        thresholds={"p_failure": outcome.threshold},
        metrics={"test": _scalars(outcome.test_metrics), "calibration_on_validation": outcome.calibration},
        training={**asdict(settings), "best_epoch": outcome.fit.best_epoch,
                  "best_validation": {k: float(v) for k, v in outcome.fit.best_metrics.items()}, "split": outcome.split,
                  **(extra_training or {})})
    if dist.is_main():  # under torchrun every process holds the same weights; one writes them
        save_bundle(path, outcome.model.cpu(), config, card)
    dist.barrier()
    return Path(path)


def _scalars(m: dict) -> dict:
    return {k: v for k, v in m.items() if k != "per_mode"} | {"per_mode": m.get("per_mode", {})}


__all__ = ["DEFAULT_HPARAMS", "TrainOutcome", "TrainSettings", "WarmStart", "check_warm_start", "fit_parts", "load_warm_start",
           "predict_scores", "save_verifier", "train_verifier"]
