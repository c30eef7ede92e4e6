"""Training of the points networks with graspkit's one training loop (:func:`graspkit.nn.train.fit`).

One-stage: image -> grasp-point schematic. Two-stage (paper 003): stage 1 image -> centre-of-gravity
schematic, trained first; then stage 2 (image + stage-1 output, stage 1 frozen) -> grasp-point
schematic. Training sees random crops (a multiple of the output stride, so targets stay aligned),
quarter turns, brightness/contrast/colour jitter and, for monochrome data, paper 003's background
replacement; validation reads whole images un-augmented.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.nn.contract import provenance
from graspkit.nn.views import check_views, view_average
from graspkit.points.dataset import LoadedSet, PointTransform, load_set
from graspkit.points.evaluate import evaluate_maps
from graspkit.points.predict import network_maps

log = logging.getLogger(__name__)

PIPELINES = ("one-stage", "two-stage")


@dataclass
class TrainSettings:
    """Hyper-parameters of one training run (all JSON-able; saved in the bundle's config)."""

    pipeline: str = "one-stage"
    depth: int = 4
    filters: int = 8
    stage1_depth: int = 4
    stage1_filters: int = 8
    epochs: int = 12
    stage1_epochs: int = 6
    steps: int = 100           # batches per epoch
    batch: int = 12
    crop: int = 128            # training crop (input px), multiple of 2**depth and of the stride
    lr: float = 3e-3
    seed: int = 0
    positive_weight: float = 4.0
    background_prob: float = 0.6
    peak_threshold: float = 0.5  # locator threshold stored in the bundle (validation uses it too)
    output_stride: int = 4     # input px per output px: 4 = paper 002's reduced U-Net, 1 = paper 003's full one
    views: int = 1             # test-time views stored in the bundle (1, 4 or 8; nn.views); the
                               # final metrics use them, the per-epoch model selection uses one view


def default_transform(kind: str, stride: int = 4) -> PointTransform:
    """The transform of each scenario (classes, channels, radii) from its simulator, with the
    network's output ``stride``."""
    if kind == "conveyor":
        from graspkit.sim import conveyor

        return PointTransform(classes=list(conveyor.OBJECT_TYPES), channels="rgb", mean=[0.45, 0.42, 0.38],
                              std=[0.25, 0.25, 0.25], radius=conveyor.GRASP_RADIUS, stride=stride)
    if kind == "supports":
        from graspkit.sim import supports

        return PointTransform(classes=list(supports.SIZE_NAMES), channels="gray", mean=[0.35], std=[0.25],
                              radius=supports.grasp_radius("medium"), centre_classes=list(supports.SIZE_NAMES),
                              centre_radius=supports.cog_radius(3500.0), stride=stride)
    raise ValueError(f"kind must be 'conveyor' or 'supports', got {kind!r}")


class Augmenter:
    """Random training views of a :class:`LoadedSet` (augmentation happens only here)."""

    def __init__(self, data: LoadedSet, transform: PointTransform, settings: TrainSettings) -> None:
        self.data, self.t, self.s = data, transform, settings
        if settings.crop % transform.stride or settings.crop > transform.input_size:
            raise ValueError(f"crop {settings.crop} must be a multiple of {transform.stride} and <= {transform.input_size}")
        self.masks = None
        if transform.channels == "gray" and settings.background_prob > 0:
            from graspkit.points.cog import object_mask

            self.masks = np.stack([object_mask(im) for im in data.images]).astype(np.float32)

    def batch(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        from graspkit.nn.distributed import per_process_batch

        s, st = self.s.crop, self.t.stride
        n = len(self.data.images)
        idx = rng.integers(0, n, per_process_batch(self.s.batch))  # under torchrun: this process's share
        grid = (self.t.input_size - s) // st
        imgs, grasp, cog = [], [], []
        for i in idx:
            a, b = (int(v) * st for v in rng.integers(0, grid + 1, 2))
            img = self.data.images[i][a:a + s, b:b + s].astype(np.float32) / 255.0
            g = self.data.grasp[i][:, a // st:(a + s) // st, b // st:(b + s) // st]
            c = None if self.data.centres is None else self.data.centres[i][:, a // st:(a + s) // st, b // st:(b + s) // st]
            if self.masks is not None and rng.random() < self.s.background_prob:
                from graspkit.sim.supports import BACKGROUNDS

                m = self.masks[i][a:a + s, b:b + s]
                level = list(BACKGROUNDS.values())[int(rng.integers(len(BACKGROUNDS)))]
                img = img * m + (level + rng.normal(0, 0.01, img.shape)) * (1 - m)
            img = self._photometric(img, rng)
            k = int(rng.integers(4))
            img = np.rot90(img, k, axes=(0, 1))
            g = np.rot90(g, k, axes=(1, 2))
            imgs.append(np.clip(img, 0, 1))
            grasp.append(g)
            if c is not None:
                cog.append(np.rot90(c, k, axes=(1, 2)))
        x = self.t.normalise((np.stack(imgs) * 255.0).astype(np.float32))
        out = {"x": x.astype(np.float32), "grasp": np.ascontiguousarray(np.stack(grasp), dtype=np.float32)}
        if cog:
            out["cog"] = np.ascontiguousarray(np.stack(cog), dtype=np.float32)
        return out

    def _photometric(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        gain, bias = rng.uniform(0.75, 1.25), rng.uniform(-0.08, 0.08)
        img = img * gain + bias
        if img.ndim == 3:
            img = img * rng.uniform(0.85, 1.15, 3).astype(np.float32)
        return np.clip(img, 0.0, 1.0) ** rng.uniform(0.8, 1.25)


def heatmap_loss(logits, target, positive_weight: float):
    """Binary cross-entropy against the soft schematic, circles weighted ``1 + positive_weight``."""
    from torch.nn import functional as F

    weight = 1.0 + positive_weight * (target > 0).float()
    return F.binary_cross_entropy_with_logits(logits, target, weight=weight)


def _score(ev) -> float:
    """Model selection: points found with the right type, minus false peaks, plus a little IoU."""
    fp = ev.confusion[-1, :-1].sum() / max(ev.n_points, 1)
    return ev.accuracy - fp + 0.1 * ev.iou


def train(kind: str, train_dir: str | Path, val_dir: str | Path, out_dir: str | Path,
          settings: TrainSettings | None = None, checkpoint_dir: str | Path | None = None,
          resume: bool = False, command: str = "") -> dict[str, Any]:
    """Train a points model on a simulated (or any points-format) set, save a bundle to ``out_dir``."""
    import torch

    from graspkit.nn import distributed as dist
    from graspkit.nn.bundle import make_config, save_bundle
    from graspkit.nn.train import fit
    from graspkit.points.model import ScalableUNet, TwoStage, count_parameters
    from graspkit.runtime import seed_everything

    s = settings or TrainSettings()
    if s.pipeline not in PIPELINES:
        raise ValueError(f"pipeline must be one of {PIPELINES}, got {s.pipeline!r}")
    check_views(s.views)
    from graspkit.points.predict import Predictor

    Predictor.check_threshold(s.peak_threshold, "peak_threshold")
    for name in ("depth", "stage1_depth") if s.pipeline == "two-stage" else ("depth",):
        if not 1 <= getattr(s, name) <= 30 or 2 ** getattr(s, name) > s.crop or s.crop % 2 ** getattr(s, name):
            raise ValueError(f"{name}: {getattr(s, name)} poolings need a crop that is a multiple of "
                             f"2**{getattr(s, name)}, got crop {s.crop}")
    dist.per_process_batch(s.batch)  # under torchrun the batch is shared by the processes
    seed_everything(s.seed)
    t = default_transform(kind, s.output_stride)
    t0 = time.perf_counter()
    train_set, val_set = load_set(train_dir, t), load_set(val_dir, t)
    if s.pipeline == "two-stage" and (train_set.centres is None or val_set.centres is None):
        raise ValueError("the two-stage pipeline needs centres of gravity in the labels (simulate --kind supports)")
    aug = Augmenter(train_set, t, s)
    val_x = t.normalise(val_set.images)
    k = len(t.classes)
    net = dict(in_channels=t.n_channels, out_channels=k, depth=s.depth, filters=s.filters, output_stride=t.stride)
    ckpt = Path(checkpoint_dir) if checkpoint_dir else None

    def batches_for(key: int):
        def batches(epoch: int):
            # draws with replacement: under torchrun each process draws its own share of each batch
            rng = dist.process_rng(np.random.default_rng([s.seed, key, epoch]), s.seed, key, epoch)
            for _ in range(s.steps):
                yield aug.batch(rng)
        return batches

    radius = t.radius / t.stride
    history: dict[str, Any] = {}
    if s.pipeline == "one-stage":
        model = ScalableUNet(**net)
        arch, hparams = "points.unet", net

        def loss_fn(m, b):
            return heatmap_loss(m(torch.from_numpy(b["x"]))["logits"], torch.from_numpy(b["grasp"]), s.positive_weight)

        def evaluate(m):
            ev = evaluate_maps(network_maps(m, val_x)["heatmap"], val_set.grasp, val_set.points, t.classes, t.stride, radius,
                               s.peak_threshold)
            return {"score": _score(ev), "accuracy": ev.accuracy, "iou": ev.iou}

        opt = torch.optim.Adam(model.parameters(), lr=s.lr)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=s.epochs)
        res = fit(model, opt, batches_for(0), loss_fn, evaluate, epochs=s.epochs, monitor="score",
                  checkpoint_dir=ckpt, resume=resume, scheduler=sched, description="one-stage")
        history["grasp"] = res.history
    else:
        k2 = len(t.centre_classes)
        stage1 = dict(in_channels=t.n_channels, out_channels=k2, depth=s.stage1_depth, filters=s.stage1_filters,
                      output_stride=t.stride)
        model = TwoStage(stage1, net)
        arch, hparams = "points.two_stage", {"stage1": stage1, "stage2": net}
        c_radius = t.centre_radius / t.stride

        def loss1(m, b):
            return heatmap_loss(m(torch.from_numpy(b["x"]))["logits"], torch.from_numpy(b["cog"]), s.positive_weight)

        def eval1(m):
            ev = evaluate_maps(network_maps(m, val_x)["heatmap"], val_set.centres, val_set.centre_points, t.centre_classes,
                               t.stride, c_radius)
            return {"score": _score(ev), "accuracy": ev.accuracy, "iou": ev.iou}

        opt1 = torch.optim.Adam(model.stage1.parameters(), lr=s.lr)
        sched1 = torch.optim.lr_scheduler.CosineAnnealingLR(opt1, T_max=s.stage1_epochs)
        r1 = fit(model.stage1, opt1, batches_for(1), loss1, eval1, epochs=s.stage1_epochs, monitor="score",
                 checkpoint_dir=ckpt / "stage1" if ckpt else None, resume=resume, scheduler=sched1,
                 description="stage 1 (centres)")
        history["cog"] = r1.history
        model.stage1.eval()
        for p in model.stage1.parameters():
            p.requires_grad_(False)

        def loss2(m, b):
            x = torch.from_numpy(b["x"])
            with torch.no_grad():
                sup = model.support(x)
            return heatmap_loss(m(torch.cat([x, sup], 1))["logits"], torch.from_numpy(b["grasp"]), s.positive_weight)

        def eval2(m):
            out = network_maps(model, val_x)  # fit set stage 2 to eval mode; stage 1 stays frozen in eval mode
            ev = evaluate_maps(out["heatmap"], val_set.grasp, val_set.points, t.classes, t.stride, radius, s.peak_threshold)
            return {"score": _score(ev), "accuracy": ev.accuracy, "iou": ev.iou}

        class _Stage2View(torch.nn.Module):
            """fit() trains this: stage 2 only, keeping stage 1 in eval mode."""

            def __init__(self, two):
                super().__init__()
                self.stage2 = two.stage2

            def forward(self, x):
                return self.stage2(x)

        view = _Stage2View(model)
        opt2 = torch.optim.Adam(model.stage2.parameters(), lr=s.lr)
        sched2 = torch.optim.lr_scheduler.CosineAnnealingLR(opt2, T_max=s.epochs)
        res = fit(view, opt2, batches_for(2), loss2, eval2, epochs=s.epochs, monitor="score",
                  checkpoint_dir=ckpt / "stage2" if ckpt else None, resume=resume, scheduler=sched2,
                  description="stage 2 (grasp points)")
        history["grasp"] = res.history
    model.eval()
    minutes = (time.perf_counter() - t0) / 60
    ev = evaluate_full(model, t, val_set, s.peak_threshold, s.views)
    metrics = {**{k_: v for k_, v in ev.items() if not isinstance(v, dict)}, "train_minutes": round(minutes, 2)}
    config = make_config(arch, hparams, preprocessing=t.to_config(), classes=t.classes, inference={"views": s.views},
                         thresholds={"peak": s.peak_threshold, "locator_radius": radius, "centre_locator_radius": t.centre_radius / t.stride},
                         metrics=metrics, training={"kind": kind, "settings": asdict(s), "train_dir": str(train_dir),
                                                    "val_dir": str(val_dir), "n_train": len(train_set.images),
                                                    "n_val": len(val_set.images), "history": history,
                                                    "parameters": count_parameters(model), **provenance(command)})
    card = model_card(kind, s, metrics, len(train_set.images), len(val_set.images), count_parameters(model), command)
    if dist.is_main():  # under torchrun every process holds the same weights; one writes them
        save_bundle(out_dir, model, config, card)
        log.info("trained %s %s in %.1f min: %s", kind, s.pipeline, minutes, metrics)
    dist.barrier()
    return {"model": str(out_dir), "minutes": minutes, **ev}


def evaluate_full(model, t: PointTransform, data: LoadedSet, threshold: float = 0.5, views: int = 1) -> dict[str, Any]:
    """Metrics of ``model`` on a whole set, averaged over ``views`` test-time views as prediction does."""
    maps = view_average(lambda x: network_maps(model, x), t.normalise(data.images), views)
    ev = evaluate_maps(maps["heatmap"], data.grasp, data.points, t.classes, t.stride, t.radius / t.stride, threshold,
                       centre_pred=maps.get("cog"), centre_targets=data.centres)
    return ev.to_json()


def _stride_words(stride: int) -> str:
    return "at the input's resolution" if stride == 1 else f"1/{stride} of the input per side"


def model_card(kind: str, s: TrainSettings, metrics: dict[str, Any], n_train: int, n_val: int, params: int,
               command: str) -> str:
    lines = [f"# points-{kind}: {s.pipeline} grasp-point detector", "",
             f"Scalable U-Net (papers 002/003), output {_stride_words(s.output_stride)}, {params:,} parameters, "
             f"depth {s.depth}, {s.filters} initial filters"
             + (f"; stage 1 (centres of gravity) depth {s.stage1_depth}, {s.stage1_filters} filters." if s.pipeline == "two-stage" else "."),
             "", "## Data", "",
             f"Simulated `{kind}` images (graspkit.sim), {n_train} for training, {n_val} for validation; "
             "never real data.", "", "## Made by", "", "```", command or "(see docs/points.md)", "```", "",
             "## Validation metrics (un-augmented validation set)", ""]
    lines += [f"- {k}: {v:.4f}" if isinstance(v, float) else f"- {k}: {v}" for k, v in metrics.items()]
    lines += ["", "## Settings", "", "```", *(f"{k} = {v}" for k, v in asdict(s).items()), "```"]
    return "\n".join(lines) + "\n"
