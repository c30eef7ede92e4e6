"""Training a grasp network (``graspkit grasp train``) with the shared loop :func:`graspkit.nn.train.fit`.

Defaults follow paper 004: Smooth L1 (beta 1) on the four maps, RAdam, lr 1e-3, batch 8.
Validation is the rectangle metric on the un-augmented validation part of the split; the best
epoch's weights are kept and written as a model bundle whose config holds the preprocessing.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from graspkit.grasp.augment import Augmentation, augmented_input
from graspkit.grasp.extract import ExtractionSettings
from graspkit.grasp.model import ARCHITECTURE, OUTPUTS, count_parameters, preset
from graspkit.grasp.sample import SPLIT_FILE, split_folders, split_record
from graspkit.grasp.targets import QUALITY_PROFILES, grasp_maps
from graspkit.grasp.transform import GraspTransform
from graspkit.nn.contract import provenance

log = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    data: list[str]
    format: str = "jacquard"
    depth: str = "stereo"  # Jacquard depth used for training (sim writes both)
    split_by: str = "object"
    seed: int = 0
    variant: str = "lean"
    channels: int | None = None
    epochs: int = 10
    batch_size: int = 8
    lr: float = 1e-3
    schedule: str = "cosine"  # cosine | none: learning rate over the epochs
    input_size: int = 224
    crop_fraction: float = 1.0
    max_train: int | None = None
    max_val: int | None = None
    quality_jaw: float = 1.0  # fraction of each grasp's jaw painted across the closing line (targets)
    quality_profile: str = "flat"  # flat | gaussian: the quality inside each painted strip (targets)
    augmentation: Augmentation = field(default_factory=lambda: Augmentation(train_size=128))
    device: str = "cpu"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["augmentation"] = {k: list(v) if isinstance(v, tuple) else v for k, v in d["augmentation"].items()}
        return d


@dataclass
class TrainResult:
    bundle: Path
    best_epoch: int
    metrics: dict[str, float]
    parameters: int
    seconds: float
    history: list[dict]


def make_batch(transform: GraspTransform, aug: Augmentation | None, samples, rng: np.random.Generator,
               quality_jaw: float = 1.0, quality_profile: str = "flat"):
    """Inputs ``(B, C, S, S)`` and target maps ``(B, 4, S, S)`` (augmented when ``aug`` is given)."""
    xs, ys = [], []
    for s in samples:
        if aug is None:
            x, frame = transform.prepare(s.rgb, s.depth)
            g, size = frame.map_grasps(s.grasps), frame.size
        else:
            x, g, size = augmented_input(transform, aug, s, rng)
        xs.append(x)
        ys.append(grasp_maps(g, size, transform.width_scale, quality_jaw, quality_profile))
    return np.stack(xs), np.stack(ys)


def train(cfg: TrainConfig, out: str | Path, checkpoint_dir: str | Path | None = None, resume: bool = False,
          command: str = "") -> TrainResult:
    import torch

    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.losses import grasp_loss
    from graspkit.nn import distributed as dist
    from graspkit.nn.bundle import build_model, make_config, save_bundle
    from graspkit.nn.train import fit
    from graspkit.runtime import resolve_device, seed_everything

    t0 = time.perf_counter()
    # settings checked before the (slow) loading of every training sample
    if cfg.schedule not in ("cosine", "none"):
        raise ValueError(f"schedule must be cosine or none, got {cfg.schedule!r}")
    if not 0.0 < cfg.quality_jaw <= 1.0:
        raise ValueError(f"quality_jaw must be in (0, 1], got {cfg.quality_jaw}")
    if cfg.quality_profile not in QUALITY_PROFILES:
        raise ValueError(f"quality_profile must be one of {QUALITY_PROFILES}, got {cfg.quality_profile!r}")
    dist.per_process_batch(cfg.batch_size)  # under torchrun the batch is shared by the processes
    seed_everything(cfg.seed)
    device = dist.process_device(resolve_device(cfg.device))
    parts = split_folders(cfg.data, cfg.format, cfg.depth, cfg.split_by, cfg.seed)
    train_refs, val_refs = parts["train"], parts["val"]
    if cfg.max_train:
        train_refs = train_refs[:cfg.max_train]
    if cfg.max_val:
        val_refs = val_refs[:cfg.max_val]
    if not train_refs or not val_refs:
        raise ValueError(f"need training and validation samples, got {len(train_refs)} and {len(val_refs)} "
                         f"from {sum(map(len, parts.values()))} (split by {cfg.split_by})")
    log.info("training on %d samples, validating on %d (%s-wise split, seed %d)", len(train_refs), len(val_refs),
             cfg.split_by, cfg.seed)
    train_samples = [r.load() for r in train_refs]
    train_samples = [s for s in train_samples if len(s.grasps)]
    val_samples = [r.load() for r in val_refs]

    transform = GraspTransform(input_size=cfg.input_size, crop_fraction=cfg.crop_fraction,
                               width_scale=cfg.input_size / 2)
    extraction = ExtractionSettings()
    overrides = {} if cfg.channels is None else {"channels": cfg.channels}
    hparams = {"in_channels": len(transform.channels), **preset(cfg.variant, **overrides)}
    model = build_model(ARCHITECTURE, **hparams).to(device)
    optimizer = torch.optim.RAdam(model.parameters(), lr=cfg.lr)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, cfg.epochs) if cfg.schedule == "cosine" else None

    def train_batches(epoch: int):
        rng = np.random.default_rng([cfg.seed, epoch])
        order = rng.permutation(len(train_samples))
        rng = dist.process_rng(rng, cfg.seed, epoch)  # under torchrun each process augments its own way
        for idx in dist.shard_batches(order, cfg.batch_size, drop_last=True):  # this process's share
            x, y = make_batch(transform, cfg.augmentation, [train_samples[j] for j in idx], rng,
                              cfg.quality_jaw, cfg.quality_profile)
            yield torch.from_numpy(x).to(device), torch.from_numpy(y).to(device)

    def loss_fn(net, batch):
        x, y = batch
        return grasp_loss(net(x), y)["loss"]

    def validate(net) -> dict[str, float]:
        def run(x):
            out = net(torch.from_numpy(x).to(device))
            return {k: v.cpu().numpy() for k, v in out.items()}

        predictor = GraspPredictor(transform=transform, extraction=extraction, run=run)
        res = evaluate(predictor, val_samples)
        return {"val_accuracy": res.accuracy}

    result = fit(model, optimizer, train_batches, loss_fn, validate, epochs=cfg.epochs, monitor="val_accuracy",
                 mode="max", checkpoint_dir=checkpoint_dir, resume=resume, scheduler=scheduler,
                 description="grasp train")
    seconds = time.perf_counter() - t0
    n_params = count_parameters(model)
    metrics = {**result.best_metrics, "best_epoch": result.best_epoch}
    config = make_config(ARCHITECTURE, hparams, preprocessing=transform.to_dict(), extraction=extraction.to_dict(),
                         outputs=list(OUTPUTS), thresholds={"quality": extraction.threshold}, metrics=metrics,
                         training={**cfg.to_dict(), "n_train": len(train_samples), "n_val": len(val_samples),
                                   "parameters": n_params, "seconds": round(seconds, 1), **provenance(command),
                                   "history": result.history})
    card = model_card(cfg, hparams, n_params, metrics, len(train_samples), len(val_samples), seconds, command)
    model.cpu()
    bundle = Path(out)
    if dist.is_main():  # under torchrun every process holds the same weights; one writes them
        bundle = save_bundle(out, model, config, card,
                             extras={SPLIT_FILE: split_record(parts, cfg.split_by, cfg.seed, cfg.data)})
    dist.barrier()
    return TrainResult(bundle=bundle, best_epoch=result.best_epoch, metrics=metrics, parameters=n_params,
                       seconds=seconds, history=result.history)


def _data_provenance(folders: list[str]) -> str:
    """How the training data was made, when a simulator left its ``simulation.json`` there."""
    from graspkit.io.jsonfile import read_json_file

    lines = []
    for d in folders:
        p = Path(d) / "simulation.json"
        if p.is_file():
            lines.append(f"`{d}` was made by `{read_json_file(p, 'simulation record').get('command', '?')}`.")
    return " ".join(lines)


def model_card(cfg: TrainConfig, hparams: dict, n_params: int, metrics: dict, n_train: int, n_val: int,
               seconds: float, command: str) -> str:
    return f"""# grasp model ({cfg.variant})

Architecture `{ARCHITECTURE}`: {', '.join(f'{k}={v}' for k, v in hparams.items())};
{n_params:,} parameters. Input: {cfg.input_size}x{cfg.input_size}, channels depth (height above the
table plane), R, G, B (see config.json "preprocessing").

Trained on {n_train} samples from {', '.join(cfg.data)} ({cfg.format} format, {cfg.depth} depth),
{cfg.split_by}-wise split with seed {cfg.seed}; validated on {n_val} un-augmented samples.
{_data_provenance(cfg.data)}
{cfg.epochs} epochs, batch {cfg.batch_size}, RAdam lr {cfg.lr} ({cfg.schedule} schedule), Smooth L1 (beta 1) on quality, cos 2θ,
sin 2θ, width. Wall time {seconds / 60:.1f} min.

Best validation accuracy (rectangle metric, IoU > 0.25 and angle < 30°): {metrics.get('val_accuracy', float('nan')):.3f}
at epoch {metrics.get('best_epoch')}.

Command: `{command}`
"""
