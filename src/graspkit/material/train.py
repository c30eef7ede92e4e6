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
from graspkit.material.evaluate import evaluate_classifier, predict_logits
from graspkit.material.model import ARCHITECTURES
from graspkit.material.transform import MaterialTransform
from graspkit.nn import distributed as dist
from graspkit.io.jsonfile import read_json_file
from graspkit.nn.bundle import build_model, make_config, save_bundle
from graspkit.nn.contract import check_number, provenance
from graspkit.nn.train import fit
from graspkit.runtime import seed_everything

log = logging.getLogger(__name__)

ARCHITECTURE = "material.lenet"
#: the input side of each architecture when neither ``input_size`` nor ``--init`` says otherwise
DEFAULT_SIZES = {"lenet": 150, "resnet": 128}
#: the confidence below which the classifier answers "unsure" unless training is told otherwise
UNSURE_BELOW = 0.8


@dataclass
class TrainSettings:
    epochs: int = 10
    batch_size: int = 16
    lr: float = 0.01
    arch: str = "lenet"  # a key of graspkit.material.model.ARCHITECTURES
    input_size: int | None = None  # pixels; None: DEFAULT_SIZES[arch] (or --init's)
    weight_decay: float = 0.0
    unsure_below: float = UNSURE_BELOW  # calibrated confidence below which predictions say "unsure"
    # The paper uses plain SGD for 250 epochs; momentum 0.9 reaches the same plateau in ~10 epochs,
    # which fits the CPU budget of the default model (see docs/material.md).
    momentum: float = 0.9
    cosine: bool = True  # decay lr to 0 over the epochs (a short run's stand-in for the paper's 250 epochs)
    seed: int = 0
    arch_given: bool = False  # --arch was named (a warm start then checks it against the bundle)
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


def _warm_start(init: str | Path, s: TrainSettings, classes: list[str] | None):
    """The network, transform and classes of the bundle ``init`` (a folder or a shipped model's name),
    refusing settings that contradict it (another architecture, input size or class list)."""
    from graspkit.material.predict import MaterialClassifier

    clf = MaterialClassifier.load(init, device="cpu", backend="torch")
    arch_name = clf.config.architecture.name
    wanted = ARCHITECTURES[s.arch][0]
    if s.arch_given and arch_name != wanted:
        raise ValueError(f"--arch {s.arch}: the bundle to fine-tune ({init}) is a {arch_name}; a warm start keeps "
                         f"its architecture (leave --arch out)")
    if s.input_size is not None and s.input_size != clf.transform.size:
        raise ValueError(f"--size {s.input_size}: the bundle to fine-tune takes {clf.transform.size} px images; a warm "
                         f"start keeps its preprocessing (leave --size out)")
    if classes is not None and list(classes) != list(clf.classes):
        raise ValueError(f"--classes {','.join(classes)}: the bundle to fine-tune knows {','.join(clf.classes)} "
                         f"(in that order); a warm start keeps its classes")
    return clf.model, clf.transform, list(clf.classes), arch_name, dict(clf.config.architecture.hparams)


def calibrate_temperature(logits: np.ndarray, labels: np.ndarray) -> float:
    """The softmax temperature that minimises the negative log-likelihood of ``labels`` (Guo et al.
    2017, temperature scaling), searched on log T in [-3, 3]; 1.0 when there is nothing to fit: no
    labels, one class, or every answer right (then the likelihood only grows as T shrinks, and the
    search ends at its bound, T = 0.05, which makes every answer certain and no "unsure" ever
    possible: a station model fine-tuned to a validation split without errors got just that)."""
    from scipy.optimize import minimize_scalar

    if len(labels) == 0 or len(np.unique(labels)) < 2:
        return 1.0
    z = logits.astype(np.float64)
    if np.all(z.argmax(axis=1) == labels):
        return 1.0

    def nll(log_t: float) -> float:
        a = z / np.exp(log_t)
        a = a - a.max(axis=1, keepdims=True)
        return float(np.mean(np.log(np.exp(a).sum(axis=1)) - a[np.arange(len(labels)), labels]))

    return float(np.exp(minimize_scalar(nll, bounds=(-3, 3), method="bounded").x))


def train_material(data_dir: str | Path, out_dir: str | Path, classes: list[str] | None = None,
                   settings: TrainSettings | None = None, device: str | torch.device = "cpu",
                   checkpoint_dir: str | Path | None = None, resume: bool = False,
                   command: str = "", init: str | Path | None = None) -> dict:
    """Train on ``data_dir`` (a folder per class), save a bundle to ``out_dir``; returns its metrics.

    With ``init`` (a bundle folder or a shipped model's name) training starts from its weights and
    keeps its architecture, preprocessing and classes (fine-tuning to a user's camera)."""
    s = settings or TrainSettings()
    check_number("lr", s.lr, 0, open_low=True)  # a NaN rate would only show as a NaN loss mid-epoch
    check_number("momentum", s.momentum, 0, 1)
    check_number("weight_decay", s.weight_decay, 0)
    check_number("unsure_below", s.unsure_below, 0, 1)
    if s.arch not in ARCHITECTURES:
        raise ValueError(f"arch: expected one of {', '.join(ARCHITECTURES)}, got {s.arch!r}")
    device = dist.process_device(device)
    dist.per_process_batch(s.batch_size)  # a batch that the processes cannot share fails before loading
    seed_everything(s.seed)
    torch.manual_seed(s.seed)
    if init is not None:
        model, transform, classes, arch_name, hparams = _warm_start(init, s, classes)
    else:
        arch_name, defaults = ARCHITECTURES[s.arch]
        transform = MaterialTransform(size=s.input_size or DEFAULT_SIZES[s.arch])
    made_by = Path(data_dir) / "dataset.json"  # read (and checked) before any work, recorded in the config
    dataset = read_json_file(made_by, "dataset description") if made_by.is_file() else None
    data = load_image_folder(data_dir, classes, size=transform.size, exact=init is not None)
    split = split_indices(data.labels, s.seed, s.fractions)
    train, val, test = (data.subset(split[k]) for k in ("train", "val", "test"))
    log.info("split %d / %d / %d (train / val / test)", len(train), len(val), len(test))
    if init is None:
        hparams = {"num_classes": len(data.classes), **defaults, "input_size": transform.size}
        model = build_model(arch_name, **hparams)
    model = model.to(device)
    optimizer = torch.optim.SGD(model.parameters(), lr=s.lr, momentum=s.momentum, weight_decay=s.weight_decay)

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
    # temperature scaling on the validation split (un-augmented): confidences that mean what they say
    temperature = calibrate_temperature(predict_logits(model, transform, val.images, device), val.labels) if len(val) else 1.0
    test_report = evaluate_classifier(model, transform, test, device)
    metrics = {"val_accuracy": result.best_metrics["val_accuracy"], "test_accuracy": test_report["accuracy"],
               "test_per_class": test_report["per_class"], "best_epoch": result.best_epoch,
               "train_seconds": round(seconds, 1), "temperature": round(temperature, 4)}
    training = {"data": str(data_dir), "dataset": dataset, "n_images": len(data), "split_seed": s.seed,
                "init": str(init) if init is not None else None, "weight_decay": s.weight_decay,
                "split_fractions": list(s.fractions), "split_sizes": [len(train), len(val), len(test)],
                "epochs": s.epochs, "batch_size": s.batch_size, "optimizer": "SGD", "lr": s.lr,
                "momentum": s.momentum, "lr_schedule": "cosine" if s.cosine else "constant", "augmentation": asdict(s.augmentation), "torch_threads": torch.get_num_threads(),
                "history": result.history, **provenance(command)}
    config = make_config(arch_name, hparams, preprocessing=transform.to_config(), classes=data.classes,
                         outputs={"logits": "(N, C); softmax(logits / temperature) gives class probabilities"},
                         thresholds={"unsure_below": s.unsure_below}, inference={"temperature": temperature},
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

{_describe(config)}

## Data

{t['n_images']} images from `{t['data']}`{_made_by(t.get('dataset'))}, split {t['split_sizes'][0]} / {t['split_sizes'][1]} /
{t['split_sizes'][2]} (train / validation / test, stratified, seed {t['split_seed']}). Training batches
are augmented (each image with probability {t['augmentation']['p']}) by rotation (up to
{t['augmentation']['max_rotation_deg']} degrees), mirroring and illumination (gain, tint, gamma);
validation and test images are not.

## Training

{f"Fine-tuned from `{t['init']}` (its weights, preprocessing and classes). " if t.get('init') else ""}SGD, learning rate {t['lr']} ({t['lr_schedule']}), momentum {t['momentum']}, weight decay {t.get('weight_decay', 0.0)}, batch {t['batch_size']}, {t['epochs']} epochs
(best validation epoch {m['best_epoch']} kept), {t['torch_threads']} torch thread(s), {m['train_seconds']} s.

Confidence: the softmax of the logits divided by a temperature of {m.get('temperature', 1.0):.3f}, fitted on
the validation split (temperature scaling; 1 when it leaves nothing to fit: one class, or every
answer right); below a confidence of
{config.get('thresholds', {}).get('unsure_below', 'n/a')} the classifier answers "unsure" (`thresholds.unsure_below`).

## Metrics (test split, {sum(v['support'] for v in test_report['per_class'].values())} images)

Accuracy {_f(m['test_accuracy'])} (validation {_f(m['val_accuracy'])}).

| class | recall | precision | images |
|---|---|---|---|
{rows}

## Reproduce

    {_simulate_command(t.get('dataset'), t['data'])}
    OMP_NUM_THREADS=1 {t['command'] or 'graspkit material train DATA --out DIR'}
"""


def _describe(config: dict) -> str:
    arch, hp = config["architecture"]["name"], config["architecture"]["hparams"]
    size = config["preprocessing"]["size"]
    if arch == "material.lenet":
        return (f"The modified LeNet of paper 001 section 4.3: {size}x{size} RGB scaled to [0, 1] (then centred by "
                f"the stored mean), 3x3 convolutions of {', '.join(map(str, hp['channels']))} filters, each with ReLU "
                f"and 2x2 max pooling (stride 2), dense {hp['dense']} + ReLU + dropout {hp['dropout']}, one output "
                f"per class (softmax).")
    return (f"A small residual network (`material.resnet`, docs/material.md): {size}x{size} RGB scaled to [0, 1] "
            f"(then centred by the stored mean), a stride-2 stem of {hp['widths'][0]} filters, one residual block "
            f"per stage ({', '.join(map(str, hp['widths'][1:]))} filters, each halving the resolution), global "
            f"average pooling, dropout {hp['dropout']}, one output per class (softmax).")


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4f}"


def _made_by(dataset: dict | None) -> str:
    if not dataset:
        return ""
    if "parts" in dataset:  # joined by benchmarks/material_mix.sh
        return " (simulated sets joined: " + ", ".join(
            f"{p.get('name', '?')}: {p.get('style', '?')} style, seed {p.get('seed', '?')}" for p in dataset["parts"]) + ")"
    return f" (simulated by `{dataset['simulator']}`, seed {dataset['seed']})"


def _simulate_command(dataset: dict | None, data: str) -> str:
    if not dataset:
        return f"# images in {data} (not made by `graspkit material simulate`)"
    if "parts" in dataset:
        return "\n    ".join([_simulate_command(p, p.get("name", "?")) if "seed" in p else f"# {p.get('name', '?')}: not simulated"
                               for p in dataset["parts"]]
                              + [f"benchmarks/material_mix.sh {' '.join(p.get('name', '?') for p in dataset['parts'])} {data}"])
    return (f"graspkit --seed {dataset['seed']} material simulate --style {dataset.get('style', 'studio')} --n {dataset['n']} "
            f"--classes {','.join(dataset['classes'])} --out {data}")


def fine_tune_arrays(model: torch.nn.Module, transform: MaterialTransform, images: np.ndarray, labels: np.ndarray,
                     classes: list[str], settings: TrainSettings | None = None,
                     device: str | torch.device = "cpu") -> torch.nn.Module:
    """Fine-tune ``model`` in place on a few labelled pictures held in memory, for a fixed number of
    epochs with no validation split (what a k-fold measurement of "how many labels buy how much"
    needs; ``graspkit material train --init`` on a folder keeps its 60/20/20 split and validation).

    The same batches (augmented), loss, optimiser and loop as :func:`train_material`; the last
    epoch is kept."""
    s = settings or TrainSettings()
    seed_everything(s.seed)
    data = MaterialDataset(np.stack([transform.resize(im) for im in images]), np.asarray(labels, np.int64),
                           list(classes), [f"#{i}" for i in range(len(labels))])
    model = model.to(device)
    optimizer = torch.optim.SGD(model.parameters(), lr=s.lr, momentum=s.momentum, weight_decay=s.weight_decay)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, s.epochs) if s.cosine else None
    done = iter(range(1, s.epochs + 1))

    def loss_fn(m: torch.nn.Module, batch) -> torch.Tensor:
        x, y = batch
        return torch.nn.functional.cross_entropy(m(x.to(device)), y.to(device))

    fit(model, optimizer, lambda e: _batches(data, transform, s, e), loss_fn, lambda m: {"epoch": next(done)},
        epochs=s.epochs, monitor="epoch", mode="max", scheduler=scheduler, description="material fine-tune")
    return model
