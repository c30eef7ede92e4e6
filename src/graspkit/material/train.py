"""Training of the material classifier (paper 001: SGD, learning rate 0.01, batch 16, 60/20/20 split).

Batches of the training split are augmented (rotation, illumination: :mod:`.augment`); validation
picks the best epoch on un-augmented images; the test split is scored once at the end and stored
in the bundle's metrics and model card.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from graspkit.material.augment import Augmentation
from graspkit.material.data import SPLIT_FRACTIONS, MaterialDataset, load_image_folder, split_indices
from graspkit.material.evaluate import evaluate_classifier
from graspkit.material.model import build_lenet
from graspkit.material.transform import MaterialTransform
from graspkit.nn import distributed as dist
from graspkit.io.jsonfile import read_json_file
from graspkit.nn.bundle import make_config, save_bundle
from graspkit.nn.contract import check_number, provenance
from graspkit.nn.train import fit
from graspkit.runtime import seed_everything

log = logging.getLogger(__name__)

ARCHITECTURE = "material.lenet"


@dataclass
class TrainSettings:
    epochs: int = 10
    batch_size: int = 16
    lr: float = 0.01
    # The paper uses plain SGD for 250 epochs; momentum 0.9 reaches the same plateau in ~10 epochs,
    # which fits the CPU budget of the default model (see docs/material.md).
    momentum: float = 0.9
    cosine: bool = True  # decay lr to 0 over the epochs (a short run's stand-in for the paper's 250 epochs)
    seed: int = 0
    augmentation: Augmentation = field(default_factory=Augmentation)
    fractions: tuple[float, float, float] = SPLIT_FRACTIONS


def _batches(data: MaterialDataset, transform: MaterialTransform, settings: TrainSettings,
             epoch: int) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    rng = np.random.default_rng([settings.seed, epoch])  # same order when a run is resumed
    order = rng.permutation(len(data))
    rng = dist.process_rng(rng, settings.seed, epoch)  # under torchrun each process augments its own way
    for idx in dist.shard_batches(order, settings.batch_size):  # this process's share of each batch
        images = settings.augmentation.batch(data.images[idx], rng)
        yield transform.to_tensor(images), torch.from_numpy(data.labels[idx])


def train_material(data_dir: str | Path, out_dir: str | Path, classes: list[str] | None = None,
                   settings: TrainSettings | None = None, device: str | torch.device = "cpu",
                   checkpoint_dir: str | Path | None = None, resume: bool = False,
                   command: str = "") -> dict:
    """Train on ``data_dir`` (a folder per class), save a bundle to ``out_dir``; returns its metrics."""
    s = settings or TrainSettings()
    check_number("lr", s.lr, 0, open_low=True)  # a NaN rate would only show as a NaN loss mid-epoch
    check_number("momentum", s.momentum, 0, 1)
    device = dist.process_device(device)
    dist.per_process_batch(s.batch_size)  # a batch that the processes cannot share fails before loading
    seed_everything(s.seed)
    torch.manual_seed(s.seed)
    transform = MaterialTransform()
    made_by = Path(data_dir) / "dataset.json"  # read (and checked) before any work, recorded in the config
    dataset = read_json_file(made_by, "dataset description") if made_by.is_file() else None
    data = load_image_folder(data_dir, classes, size=transform.size)
    split = split_indices(data.labels, s.seed, s.fractions)
    train, val, test = (data.subset(split[k]) for k in ("train", "val", "test"))
    log.info("split %d / %d / %d (train / val / test)", len(train), len(val), len(test))
    hparams = {"num_classes": len(data.classes), "channels": [32, 32, 64], "dense": 64, "dropout": 0.5,
               "input_size": transform.size}
    model = build_lenet(**hparams).to(device)
    optimizer = torch.optim.SGD(model.parameters(), lr=s.lr, momentum=s.momentum)

    def loss_fn(m: torch.nn.Module, batch) -> torch.Tensor:
        x, y = batch
        return torch.nn.functional.cross_entropy(m(x.to(device)), y.to(device))

    def validate(m: torch.nn.Module) -> dict[str, float]:
        r = evaluate_classifier(m, transform, val, device)
        if not np.isfinite(r["loss"]):  # the weights diverged inside the epoch: stop, no NaN in any file
            raise FloatingPointError(f"validation loss became {r['loss']}: the weights diverged; lower the "
                                     f"learning rate (lr {s.lr})")
        return {"val_accuracy": r["accuracy"], "val_loss": r["loss"]}

    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, s.epochs) if s.cosine else None
    t0 = time.perf_counter()
    result = fit(model, optimizer, lambda e: _batches(train, transform, s, e), loss_fn, validate,
                 epochs=s.epochs, monitor="val_accuracy", mode="max", checkpoint_dir=checkpoint_dir,
                 resume=resume, scheduler=scheduler, description="material")
    seconds = time.perf_counter() - t0
    test_report = evaluate_classifier(model, transform, test, device)
    metrics = {"val_accuracy": result.best_metrics["val_accuracy"], "test_accuracy": test_report["accuracy"],
               "test_per_class": test_report["per_class"], "best_epoch": result.best_epoch,
               "train_seconds": round(seconds, 1)}
    training = {"data": str(data_dir), "dataset": dataset, "n_images": len(data), "split_seed": s.seed,
                "split_fractions": list(s.fractions), "split_sizes": [len(train), len(val), len(test)],
                "epochs": s.epochs, "batch_size": s.batch_size, "optimizer": "SGD", "lr": s.lr,
                "momentum": s.momentum, "lr_schedule": "cosine" if s.cosine else "constant", "augmentation": asdict(s.augmentation), "torch_threads": torch.get_num_threads(),
                "history": result.history, **provenance(command)}
    config = make_config(ARCHITECTURE, hparams, preprocessing=transform.to_config(), classes=data.classes,
                         outputs={"logits": "(N, C); softmax gives class probabilities"},
                         metrics=metrics, training=training)
    if dist.is_main():  # under torchrun every process holds the same weights; one writes them
        save_bundle(out_dir, model.cpu(), config, model_card(config, test_report))
    dist.barrier()
    return metrics


def model_card(config: dict, test_report: dict) -> str:
    t, m = config["training"], config["metrics"]
    rows = "\n".join(f"| {c} | {_f(v['recall'])} | {_f(v['precision'])} | {v['support']} |"
                     for c, v in test_report["per_class"].items())
    return f"""# Material classifier ({', '.join(config['classes'])})

The modified LeNet of paper 001 section 4.3: 150x150 RGB scaled to [0, 1] (then centred by the
stored mean), 3x3 convolutions of 32, 32 and 64 filters, each with ReLU and 2x2 max pooling (stride 2), dense 64 + ReLU + dropout 0.5, one
output per class (softmax). 1.2 M parameters.

## Data

{t['n_images']} images from `{t['data']}`{_made_by(t.get('dataset'))}, split {t['split_sizes'][0]} / {t['split_sizes'][1]} /
{t['split_sizes'][2]} (train / validation / test, stratified, seed {t['split_seed']}). Training batches
are augmented (each image with probability {t['augmentation']['p']}) by rotation (up to
{t['augmentation']['max_rotation_deg']} degrees), mirroring and illumination (gain, tint, gamma);
validation and test images are not.

## Training

SGD, learning rate {t['lr']} ({t['lr_schedule']}), momentum {t['momentum']}, batch {t['batch_size']}, {t['epochs']} epochs
(best validation epoch {m['best_epoch']} kept), {t['torch_threads']} torch thread(s), {m['train_seconds']} s.

## Metrics (test split, {sum(v['support'] for v in test_report['per_class'].values())} images)

Accuracy {_f(m['test_accuracy'])} (validation {_f(m['val_accuracy'])}).

| class | recall | precision | images |
|---|---|---|---|
{rows}

## Reproduce

    {_simulate_command(t.get('dataset'), t['data'])}
    OMP_NUM_THREADS=1 {t['command'] or 'graspkit material train DATA --out DIR'}
"""


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4f}"


def _made_by(dataset: dict | None) -> str:
    if not dataset:
        return ""
    return f" (simulated by `{dataset['simulator']}`, seed {dataset['seed']})"


def _simulate_command(dataset: dict | None, data: str) -> str:
    if not dataset:
        return f"# images in {data} (not simulated by graspkit)"
    return (f"graspkit --seed {dataset['seed']} material simulate --n {dataset['n']} "
            f"--classes {','.join(dataset['classes'])} --out {data}")
