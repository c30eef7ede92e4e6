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
from graspkit.grasp.transform import CHANNELS, GraspTransform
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
    # the network's input channels (transform.CHANNELS): all four, "depth" alone or "r", "g", "b";
    # None: all four, or with ``init`` the bundle's own
    inputs: tuple[str, ...] | None = None
    # fine-tuning: a bundle folder or a shipped model's name whose weights, preprocessing and
    # extraction start the training (variant, channels and input size then come from it)
    init: str | None = None
    # with ``init``: its objects stay in the parts of its stored object-wise split (sample.kept_split)
    keep_split: bool = True

    def to_dict(self) -> dict:
        d = asdict(self)
        d["augmentation"] = {k: list(v) if isinstance(v, tuple) else v for k, v in d["augmentation"].items()}
        d["inputs"] = None if self.inputs is None else list(self.inputs)
        return d


def parse_inputs(spec: str) -> tuple[str, ...]:
    """``rgbd`` (all four), ``depth``, ``rgb`` or a comma list of channel names (transform.CHANNELS)."""
    aliases = {"rgbd": CHANNELS, "depth": ("depth",), "rgb": ("r", "g", "b")}
    names = aliases.get(spec.strip().lower()) or tuple(c.strip() for c in spec.split(",") if c.strip())
    bad = [c for c in names if c not in CHANNELS]
    if not names or bad or len(set(names)) != len(names):
        raise ValueError(f"--inputs {spec!r}: expected rgbd, depth, rgb or distinct names from {', '.join(CHANNELS)}")
    return tuple(names)


def warm_start(init: str | Path, inputs: tuple[str, ...] | None = None):
    """The network, preprocessing, extraction and hyper-parameters of the grasp bundle ``init`` (a
    folder or a shipped model's name), its first layer cut to ``inputs``: each kept channel keeps its
    weights, a channel the bundle did not read is refused."""
    from dataclasses import replace

    import torch

    from graspkit.grasp.inference import GraspPredictor
    from graspkit.nn.bundle import build_model

    pred = GraspPredictor.load(init, device="cpu", backend="torch")
    net, transform = pred.engine.model, pred.transform
    hparams = dict(pred.config.architecture.hparams)
    if inputs is None or tuple(inputs) == tuple(transform.channels):
        return net, transform, pred.extraction, hparams
    missing = [c for c in inputs if c not in transform.channels]
    if missing:
        raise ValueError(f"--inputs: the bundle to fine-tune ({init}) reads {', '.join(transform.channels)}, not "
                         f"{', '.join(missing)}; a warm start can drop channels, not add them")
    keep = [transform.channels.index(c) for c in inputs]
    hparams["in_channels"] = len(inputs)
    cut = build_model(ARCHITECTURE, **hparams)
    state = net.state_dict()
    first = next(k for k, v in state.items() if v.ndim == 4)  # the stem's convolution, (out, in, k, k)
    state[first] = state[first][:, keep].clone()
    with torch.no_grad():
        cut.load_state_dict(state)
    return cut, replace(transform, channels=tuple(inputs)), pred.extraction, hparams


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


def usable_samples(samples, part: str, channels: tuple[str, ...] = CHANNELS) -> tuple[list, list[dict]]:
    """The samples a grasp predictor would take (``GraspPredictor.check_inputs``: enough valid depth,
    sizes that agree) that have a labelled grasp, and ``{"name", "part", "reason"}`` of the others,
    which training and validation leave out and the bundle's config records (a simulated view whose
    sensor lost most of its depth, a view without a grasp)."""
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.nn.contract import InputError

    check = GraspPredictor(GraspTransform(channels=tuple(channels)), ExtractionSettings())
    kept, out = [], []
    for s in samples:
        try:
            check.check_inputs(s.rgb, s.depth)
        except InputError as exc:
            out.append({"name": s.name, "part": part, "reason": f"{exc.field}: {exc.reason}"})
            continue
        if len(s.grasps) == 0:
            out.append({"name": s.name, "part": part, "reason": "no labelled grasp"})
            continue
        kept.append(s)
    return kept, out


def _batches(transform: GraspTransform, cfg: TrainConfig, samples, epoch: int, device):
    """One epoch of augmented training batches (torch tensors on ``device``), shuffled by ``(seed, epoch)``;
    under torchrun, this process's share."""
    import torch

    from graspkit.nn import distributed as dist

    rng = np.random.default_rng([cfg.seed, epoch])
    order = rng.permutation(len(samples))
    rng = dist.process_rng(rng, cfg.seed, epoch)  # under torchrun each process augments its own way
    for idx in dist.shard_batches(order, cfg.batch_size, drop_last=len(samples) >= cfg.batch_size):
        x, y = make_batch(transform, cfg.augmentation, [samples[j] for j in idx], rng,
                          cfg.quality_jaw, cfg.quality_profile)
        yield torch.from_numpy(x).to(device), torch.from_numpy(y).to(device)


def _loss(net, batch):
    from graspkit.grasp.losses import grasp_loss

    x, y = batch
    return grasp_loss(net(x), y)["loss"]


def fine_tune_samples(model, transform: GraspTransform, samples, cfg: TrainConfig, device: str = "cpu"):
    """Fine-tune ``model`` in place on a few labelled samples held in memory, for ``cfg.epochs`` with
    no validation split: what a k-fold measurement of "how many labelled images buy how many points"
    needs (``graspkit grasp train --init`` on a folder keeps its split and validation). The same
    batches, loss, optimiser and schedule as :func:`train`; the last epoch is kept."""
    import torch

    from graspkit.nn.train import fit
    from graspkit.runtime import seed_everything

    seed_everything(cfg.seed)
    samples, left_out = usable_samples(samples, "fine-tune", transform.channels)
    if left_out:
        log.warning("%d samples left out of fine-tuning: %s", len(left_out),
                    "; ".join(f"{o['name']}: {o['reason']}" for o in left_out[:5]))
    if not samples:
        raise ValueError("fine-tuning needs samples with at least one labelled grasp")
    model = model.to(device)
    optimizer = torch.optim.RAdam(model.parameters(), lr=cfg.lr)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, cfg.epochs) if cfg.schedule == "cosine" else None
    done = iter(range(1, cfg.epochs + 1))
    fit(model, optimizer, lambda e: _batches(transform, cfg, samples, e, device), _loss, lambda m: {"epoch": next(done)},
        epochs=cfg.epochs, monitor="epoch", mode="max", scheduler=scheduler, description="grasp fine-tune")
    return model.eval()


def train(cfg: TrainConfig, out: str | Path, checkpoint_dir: str | Path | None = None, resume: bool = False,
          command: str = "") -> TrainResult:
    import torch

    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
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
    keep, seen_before = {}, set()
    if cfg.init is not None and cfg.split_by == "object" and cfg.keep_split:
        from graspkit.grasp.sample import kept_split
        from graspkit.nn.contract import resolve_bundle

        # the base model's objects stay in their parts: none of its test objects reaches training,
        # and what it saw stays seen (split.json's seen_before) for every "unseen" figure after
        keep, seen_before = kept_split(resolve_bundle(cfg.init, cfg.init))
    parts = split_folders(cfg.data, cfg.format, cfg.depth, cfg.split_by, cfg.seed, keep=keep)
    if keep:
        ids = {r.object_id for refs in parts.values() for r in refs}
        log.info("split: %d objects kept in the parts of %s's split, %d new ones split by seed %d",
                 len(ids & keep.keys()), cfg.init, len(ids - keep.keys()), cfg.seed)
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
    if cfg.init is not None:
        model, transform, extraction, hparams = warm_start(cfg.init, cfg.inputs)
        model = model.to(device)
    else:
        transform = GraspTransform(input_size=cfg.input_size, crop_fraction=cfg.crop_fraction,
                                   width_scale=cfg.input_size / 2, channels=tuple(cfg.inputs or CHANNELS))
        extraction = ExtractionSettings()
        overrides = {} if cfg.channels is None else {"channels": cfg.channels}
        hparams = {"in_channels": len(transform.channels), **preset(cfg.variant, **overrides)}
        model = build_model(ARCHITECTURE, **hparams).to(device)
    train_samples, refused = usable_samples([r.load() for r in train_refs], "train", transform.channels)
    val_samples, refused_val = usable_samples([r.load() for r in val_refs], "val", transform.channels)
    refused += refused_val
    if refused:
        log.warning("%d samples left out, as a predictor would refuse them or they have no grasp: %s", len(refused),
                    "; ".join(f"{r['name']} ({r['part']}): {r['reason']}" for r in refused[:5]))

    optimizer = torch.optim.RAdam(model.parameters(), lr=cfg.lr)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, cfg.epochs) if cfg.schedule == "cosine" else None

    def train_batches(epoch: int):
        return _batches(transform, cfg, train_samples, epoch, device)

    def validate(net) -> dict[str, float]:
        def run(x):
            out = net(torch.from_numpy(x).to(device))
            return {k: v.cpu().numpy() for k, v in out.items()}

        predictor = GraspPredictor(transform=transform, extraction=extraction, run=run)
        res = evaluate(predictor, val_samples)
        return {"val_accuracy": res.accuracy}

    result = fit(model, optimizer, train_batches, _loss, validate, epochs=cfg.epochs, monitor="val_accuracy",
                 mode="max", checkpoint_dir=checkpoint_dir, resume=resume, scheduler=scheduler,
                 description="grasp train")
    seconds = time.perf_counter() - t0
    n_params = count_parameters(model)
    metrics = {**result.best_metrics, "best_epoch": result.best_epoch}
    config = make_config(ARCHITECTURE, hparams, preprocessing=transform.to_dict(), extraction=extraction.to_dict(),
                         outputs=list(OUTPUTS), thresholds={"quality": extraction.threshold}, metrics=metrics,
                         training={**cfg.to_dict(), "n_train": len(train_samples), "n_val": len(val_samples),
                                   "left_out": refused,
                                   "parameters": n_params, "seconds": round(seconds, 1), **provenance(command),
                                   "history": result.history})
    card = model_card(cfg, hparams, n_params, metrics, len(train_samples), len(val_samples), seconds, command,
                      transform.channels, transform.input_size)
    model.cpu()
    bundle = Path(out)
    if dist.is_main():  # under torchrun every process holds the same weights; one writes them
        bundle = save_bundle(out, model, config, card,
                             extras={SPLIT_FILE: split_record(parts, cfg.split_by, cfg.seed, cfg.data,
                                                               seen_before=seen_before)})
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
               seconds: float, command: str, channels: tuple[str, ...] = ("depth", "r", "g", "b"),
               size: int | None = None) -> str:
    size = cfg.input_size if size is None else size
    names = {"depth": "depth (height above the table plane)", "r": "R", "g": "G", "b": "B"}
    start = (f"Fine-tuned from `{cfg.init}` (its weights, preprocessing and extraction; the first layer cut "
             f"to the channels read).\n" if cfg.init else "")
    return f"""# grasp model ({cfg.variant if cfg.init is None else 'fine-tuned'})

{start}Architecture `{ARCHITECTURE}`: {', '.join(f'{k}={v}' for k, v in hparams.items())};
{n_params:,} parameters. Input: {size}x{size}, channels {', '.join(names[c] for c in channels)}
(see config.json "preprocessing").

Trained on {n_train} samples from {', '.join(cfg.data)} ({cfg.format} format, {cfg.depth} depth),
{cfg.split_by}-wise split with seed {cfg.seed}; validated on {n_val} un-augmented samples.
{_data_provenance(cfg.data)}
{cfg.epochs} epochs, batch {cfg.batch_size}, RAdam lr {cfg.lr} ({cfg.schedule} schedule), Smooth L1 (beta 1) on quality, cos 2θ,
sin 2θ, width. Wall time {seconds / 60:.1f} min.

Best validation accuracy (rectangle metric, IoU > 0.25 and angle < 30°): {metrics.get('val_accuracy', float('nan')):.3f}
at epoch {metrics.get('best_epoch')}.

Command: `{command}`
"""
