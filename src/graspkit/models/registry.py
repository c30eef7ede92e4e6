"""The model registry: every shipped bundle and every job's predictor, behind one ``load``.

>>> import graspkit
>>> [m.name for m in graspkit.models.list()]      # the shipped bundles
>>> p = graspkit.load("grasp-default")            # or a bundle folder; the job comes from its config
>>> p.predict((rgb, depth)).to_dict()

This module stands at the top of the package (above the jobs): it is the one place that knows
which predictor class serves which job.
"""

from __future__ import annotations

import importlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: job -> "module:Predictor class" (imported only when a model of that job is loaded)
PREDICTORS: dict[str, str] = {
    "verify": "graspkit.verify.predict:Verifier",
    "grasp": "graspkit.grasp.inference:GraspPredictor",
    "points": "graspkit.points.predict:Predictor",
    "material": "graspkit.material.predict:MaterialClassifier",
}

#: the figures a job's bundle reports first (from its config's ``metrics``), in this order
HEADLINE_METRICS: dict[str, tuple[str, ...]] = {
    "verify": ("test.roc_auc", "test.fn_rate", "test.fp_rate", "test.accuracy"),
    "grasp": ("val_accuracy",),
    "points": ("accuracy", "iou", "centre_iou"),
    "material": ("test_accuracy", "val_accuracy"),
}


@dataclass(frozen=True)
class ModelInfo:
    """One shipped (or given) model bundle, read from its files without loading a network."""

    name: str
    job: str
    architecture: str
    input_shape: tuple[int, ...]   # one network input (C, H, W)
    parameters: int                # numbers stored in its weights file (BatchNorm statistics included)
    metrics: dict[str, Any]        # the headline figures its config records
    path: Path

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["input_shape"], d["path"] = list(self.input_shape), str(self.path)
        return d


def predictor_class(job: str):
    """The :class:`graspkit.nn.contract.Predictor` subclass of ``job``."""
    if job not in PREDICTORS:
        raise ValueError(f"no predictor for job {job!r}; jobs with models: {sorted(PREDICTORS)}")
    module, name = PREDICTORS[job].split(":")
    return getattr(importlib.import_module(module), name)


def shipped_folder() -> Path:
    from importlib.resources import files

    return Path(str(files("graspkit") / "models"))


def names() -> list[str]:
    """Names of the bundles shipped in this installation."""
    return sorted(p.name for p in shipped_folder().iterdir() if (p / "config.json").is_file())


def info(name_or_path: str | Path) -> ModelInfo:
    """What a bundle is (job, architecture, input, parameters, headline metrics), without torch."""
    from safetensors import safe_open

    from graspkit.nn.bundle import WEIGHTS, read_config
    from graspkit.nn.contract import BundleConfig, resolve_bundle

    folder = resolve_bundle(name_or_path, "")
    config = BundleConfig.from_dict(read_config(folder), folder / "config.json")
    with safe_open(str(folder / WEIGHTS), framework="numpy") as f:
        params = sum(int(_numel(f.get_slice(k).get_shape())) for k in f.keys())
    cls = predictor_class(config.job)
    return ModelInfo(name=folder.name, job=config.job, architecture=config.architecture.name,
                     input_shape=tuple(cls.input_shape_of(config)), parameters=params,
                     metrics=_headline(config.metrics, HEADLINE_METRICS.get(config.job, ())), path=folder)


def list_models() -> list[ModelInfo]:
    """Every shipped bundle, by name."""
    return [info(shipped_folder() / n) for n in names()]


def load(name_or_path: str | Path, **options: Any):
    """A ready predictor for a shipped model's name or a bundle folder; ``options`` go to the job's
    ``Predictor.load`` (``device``, ``backend``, ``threads``, ``warmup``, ...)."""
    from graspkit.nn.bundle import read_config
    from graspkit.nn.contract import resolve_bundle

    folder = resolve_bundle(name_or_path, "")
    return predictor_class(read_config(folder)["job"]).load(folder, **options)


def _numel(shape) -> int:
    n = 1
    for s in shape:
        n *= int(s)
    return n


def _headline(metrics: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    out = {}
    for key in keys:
        value: Any = metrics
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = value
    return out
