"""Model bundles: one save/load for every model in graspkit.

A bundle is a folder::

    model.safetensors   the weights (no pickle anywhere)
    config.json         architecture (registered name, defining module, hyper-parameters),
                        preprocessing (everything the transform needs), outputs, class names,
                        decision thresholds, metrics, graspkit version
    card.md             what data trained it, its metrics, the command that made it

Architectures register a builder under a name; the config records the module that defines it,
which :func:`load_bundle` imports (only inside ``graspkit``) before looking the name up.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from graspkit.io.atomic import atomic_path, write_json, write_text
from graspkit.io.errors import DataFormatError
from graspkit.io.jsonfile import read_json_file

if TYPE_CHECKING:
    import torch

    from graspkit.nn.contract import BundleConfig

log = logging.getLogger(__name__)

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
CARD = "card.md"
FORMAT_VERSION = 2  # the schema of config.json: graspkit.nn.contract.SCHEMA_VERSION

_ARCHITECTURES: dict[str, Callable[..., "torch.nn.Module"]] = {}
#: name -> (small hyper-parameters, one input's shape (C, H, W)): what the registry test builds and runs
EXAMPLES: dict[str, tuple[dict[str, Any], tuple[int, ...]]] = {}


def register_architecture(name: str, example: tuple[dict[str, Any], tuple[int, ...]] | None = None):
    """Decorator: register ``builder(**hparams) -> nn.Module`` under ``name`` (e.g. ``"grasp.grconvnet"``).

    ``example``: small hyper-parameters and the input shape they take, so that a test can build,
    save, load, run and export every registered architecture (tests/foundation/test_contract.py).
    """

    def deco(builder):
        if name in _ARCHITECTURES and _ARCHITECTURES[name] is not builder:
            raise ValueError(f"architecture {name!r} is registered twice")
        _ARCHITECTURES[name] = builder
        if example is not None:
            EXAMPLES[name] = (dict(example[0]), tuple(example[1]))
        return builder

    return deco


def architectures() -> list[str]:
    """The registered architecture names (of the modules imported so far)."""
    return sorted(_ARCHITECTURES)


def build_model(name: str, module: str | None = None, **hparams) -> "torch.nn.Module":
    """Build a registered architecture, importing its defining ``graspkit`` module if needed."""
    if name not in _ARCHITECTURES and module:
        if not module.startswith("graspkit."):
            raise ValueError(f"refusing to import {module!r}: architectures must live in graspkit")
        importlib.import_module(module)
    if name not in _ARCHITECTURES:
        raise KeyError(f"unknown architecture {name!r}; registered: {sorted(_ARCHITECTURES)}")
    return _ARCHITECTURES[name](**hparams)


@dataclass
class Bundle:
    """A loaded model with its config; ``preprocessing`` and friends are plain JSON data."""

    model: "torch.nn.Module"
    config: dict[str, Any]
    path: Path | None = None
    card: str = ""

    @property
    def spec(self) -> "BundleConfig":
        """The typed, validated config (:class:`graspkit.nn.contract.BundleConfig`)."""
        from graspkit.nn.contract import BundleConfig

        return BundleConfig.from_dict(self.config, (self.path / CONFIG) if self.path else None)

    @property
    def model_device(self) -> "torch.device":
        import torch

        p = next(iter(self.model.parameters()), None)
        return p.device if p is not None else torch.device("cpu")

    @property
    def preprocessing(self) -> dict[str, Any]:
        return self.config.get("preprocessing", {})

    @property
    def thresholds(self) -> dict[str, float]:
        return self.config.get("thresholds", {})

    @property
    def classes(self) -> list[str]:
        return self.config.get("classes", [])


def make_config(architecture: str, hparams: dict[str, Any], **sections: Any) -> dict[str, Any]:
    """The config of a model built as ``build_model(architecture, **hparams)``, plus named sections
    (``preprocessing``, ``outputs``, ``classes``, ``thresholds``, ``metrics``, ``training``...)."""
    from graspkit._version import __version__

    if architecture not in _ARCHITECTURES:
        raise KeyError(f"unknown architecture {architecture!r}; registered: {sorted(_ARCHITECTURES)}")
    module = _ARCHITECTURES[architecture].__module__
    return {
        "format_version": FORMAT_VERSION,
        "graspkit_version": __version__,
        "job": architecture.split(".", 1)[0],
        "architecture": {"name": architecture, "module": module, "hparams": dict(hparams)},
        **sections,
    }


def save_bundle(path: str | Path, model: "torch.nn.Module", config: dict[str, Any], card: str) -> Path:
    """Write a bundle folder; each file is written atomically."""
    from safetensors.torch import save_model

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    config = _check_config(config, path / CONFIG)
    with atomic_path(path / WEIGHTS) as tmp:
        save_model(model, str(tmp), metadata={"format": "pt", "architecture": config["architecture"]["name"]})
    write_json(path / CONFIG, config)
    write_text(path / CARD, card if card.endswith("\n") else card + "\n")
    log.info("saved model bundle %s", path)
    return path


def load_bundle(path: str | Path, device: str | "torch.device" = "cpu") -> Bundle:
    """Load a bundle folder, rebuild its architecture, load the weights strictly, set eval mode."""
    from safetensors import SafetensorError
    from safetensors.torch import load_model

    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such model bundle folder")
    for name in (WEIGHTS, CONFIG):
        if not (path / name).is_file():
            raise DataFormatError(f"missing {name}; a bundle holds {WEIGHTS}, {CONFIG} and {CARD}", path=path)
    config = read_config(path)
    arch = config["architecture"]
    model = build_model(arch["name"], arch.get("module"), **arch.get("hparams", {}))
    try:
        missing, unexpected = load_model(model, str(path / WEIGHTS), strict=False, device=str(device))
    except (SafetensorError, OSError) as exc:
        raise DataFormatError(f"cannot read weights ({exc})", path=path / WEIGHTS) from None
    except RuntimeError as exc:
        raise DataFormatError(f"weights do not fit architecture {arch['name']!r}: {exc}", path=path / WEIGHTS) from None
    if missing or unexpected:
        raise DataFormatError(f"weights do not fit architecture {arch['name']!r}: missing {sorted(missing)[:5]}, "
                              f"unexpected {sorted(unexpected)[:5]}", path=path / WEIGHTS)
    model.to(device).eval()
    card = (path / CARD).read_text() if (path / CARD).is_file() else ""
    return Bundle(model=model, config=config, path=path, card=card)


def read_config(path: str | Path) -> dict[str, Any]:
    """The validated ``config.json`` of a bundle folder, migrated to the current schema, without
    loading weights (e.g. for ONNX runs). :class:`graspkit.nn.contract.BundleConfig` is its typed form."""
    where = Path(path) / CONFIG
    if not where.is_file():
        raise DataFormatError(f"missing {CONFIG}; a bundle holds {WEIGHTS}, {CONFIG} and {CARD}", path=path)
    return _check_config(read_json_file(where, "model config"), where)


def _check_config(config: dict[str, Any], where: Path) -> dict[str, Any]:
    """``config`` validated field by field and migrated to the current schema (a new dict)."""
    from graspkit.nn.contract import BundleConfig

    return BundleConfig.from_dict(config, where).to_dict()


def packaged_model(name: str) -> Path:
    """Folder of a default model shipped inside the package (``graspkit/models/<name>``)."""
    from importlib.resources import files

    path = Path(str(files("graspkit") / "models" / name))
    if not (path / CONFIG).is_file():
        raise FileNotFoundError(f"default model {name!r} is not shipped in this installation ({path}); "
                                f"train it with the command in its model card / the job guide in docs/, or pass --model DIR")
    return path
