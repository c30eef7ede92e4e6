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
import inspect
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from graspkit.io.atomic import MANIFEST, atomic_folder, read_manifest, recover_folder, sha256_file, verify_manifest, write_manifest
from graspkit.io.errors import DataFormatError
from graspkit.io.jsonfile import read_json_file
from graspkit.io.textfile import read_text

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
    builder = _ARCHITECTURES[name]
    params = inspect.signature(builder).parameters
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        unknown = sorted(set(hparams) - set(params))
        if unknown:  # e.g. a LeNet's hyper-parameters in a config that names the residual net
            raise ValueError(f"architecture.hparams.{unknown[0]}: not a hyper-parameter of {name} "
                             f"(it takes {', '.join(params) or 'none'})")
    return builder(**hparams)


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


#: files made from the weights: dropped when a bundle is written again, checked against the
#: weights they came from (the manifest's ``from_weights``) when used
DERIVED = ("model.onnx",)


def save_bundle(path: str | Path, model: "torch.nn.Module", config: dict[str, Any], card: str,
                extras: dict[str, Any] | None = None) -> Path:
    """Write a bundle folder as a whole: weights, config, card, ``extras`` (file name -> JSON data or
    bytes) and ``manifest.json`` (SHA-256 of each) go into a temporary folder that then replaces
    ``path`` (:func:`graspkit.io.atomic.atomic_folder`). Other things already in ``path`` (a
    checkpoints folder, notes) are kept, except files derived from the old weights (``model.onnx``)."""
    from safetensors.torch import save_model

    path = Path(path)
    config = _check_config(config, path / CONFIG)
    files = {CONFIG: config, CARD: card if card.endswith("\n") else card + "\n", **(extras or {})}

    def write(tmp: Path) -> None:
        save_model(model, str(tmp / WEIGHTS), metadata={"format": "pt", "architecture": config["architecture"]["name"]})
        for name, data in files.items():
            _write_file(tmp / name, data)

    _replace_bundle(path, write, drop=(*DERIVED, WEIGHTS, *files))
    log.info("saved model bundle %s", path)
    return path


def update_bundle(path: str | Path, files: dict[str, Any], derived: dict[str, dict[str, str]] | None = None) -> Path:
    """Replace some files of an existing bundle (name -> JSON data, text or bytes) as a whole, with a
    new manifest; the other files are kept (hard links where possible). ``derived`` records what a
    derived file was made from (see :data:`DERIVED`)."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such model bundle folder")
    if CONFIG in files:
        files = {**files, CONFIG: _check_config(files[CONFIG], path / CONFIG)}
    old = read_manifest(path) or {}
    keep = {n: {k: v for k, v in info.items() if k == "from_weights"} for n, info in old.items()
            if n not in files and "from_weights" in info}
    _replace_bundle(path, lambda tmp: [_write_file(tmp / n, d) for n, d in files.items()], drop=tuple(files),
                    derived={**keep, **(derived or {})})
    return path


def _write_file(path: Path, data: Any) -> None:
    if isinstance(data, bytes):
        path.write_bytes(data)
    elif isinstance(data, str):
        path.write_text(data)
    else:
        import json

        path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")


def _replace_bundle(path: Path, write, drop: tuple[str, ...], derived: dict[str, dict[str, str]] | None = None) -> None:
    import os
    import shutil

    with atomic_folder(path) as tmp:
        write(tmp)
        if path.is_dir():  # keep what the new write does not replace (hard links: no copy, no risk to the old)
            for entry in path.iterdir():
                if entry.name in drop or entry.name == MANIFEST or (tmp / entry.name).exists():
                    continue
                if entry.is_dir():
                    shutil.copytree(entry, tmp / entry.name, copy_function=_link_or_copy)
                else:
                    _link_or_copy(entry, tmp / entry.name)
        derived = {n: d for n, d in (derived or {}).items() if (tmp / n).exists()}
        weights_sha = sha256_file(tmp / WEIGHTS) if (tmp / WEIGHTS).exists() else None
        for name, info in derived.items():
            if info.get("from_weights") not in (None, weights_sha):
                log.warning("%s: %s was made from other weights", path, name)
        write_manifest(tmp, derived)


def _link_or_copy(src, dst) -> None:
    import os
    import shutil

    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def derived_file_is_current(path: str | Path, name: str) -> bool:
    """Whether the bundle's derived file ``name`` (e.g. ``model.onnx``) was made from its current
    weights, by the manifest (which :func:`load_bundle` and :func:`read_config` have verified)."""
    files = read_manifest(path) or {}
    info, weights = files.get(name), files.get(WEIGHTS)
    return bool(info and weights and info.get("from_weights") == weights["sha256"])


def load_bundle(path: str | Path, device: str | "torch.device" = "cpu") -> Bundle:
    """Load a bundle folder, rebuild its architecture, load the weights strictly, set eval mode."""
    from safetensors import SafetensorError
    from safetensors.torch import load_model

    path = Path(path)
    _recover(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such model bundle folder")
    for name in (WEIGHTS, CONFIG):
        if not (path / name).is_file():
            raise DataFormatError(f"missing {name}; a bundle holds {WEIGHTS}, {CONFIG} and {CARD}", path=path)
    config = read_config(path)  # verifies the manifest too
    arch = config["architecture"]
    try:
        model = build_model(arch["name"], arch.get("module"), **arch.get("hparams", {}))
    except ValueError as exc:  # a hyper-parameter the architecture does not take, or a bad value
        field, _, reason = str(exc).partition(": ")
        if not field.startswith("architecture."):
            field, reason = "architecture.hparams", str(exc)
        raise DataFormatError(reason, path=path / CONFIG, field=field) from None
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
    card = read_text(path / CARD) if (path / CARD).is_file() else ""
    return Bundle(model=model, config=config, path=path, card=card)


def read_config(path: str | Path) -> dict[str, Any]:
    """The validated ``config.json`` of a bundle folder, migrated to the current schema, without
    loading weights (e.g. for ONNX runs). :class:`graspkit.nn.contract.BundleConfig` is its typed form.

    Every file that the bundle's ``manifest.json`` lists is checked against its SHA-256 first, so a
    damaged, truncated or half-replaced bundle is refused naming the file.
    """
    folder = Path(path)
    _recover(folder)
    where = folder / CONFIG
    if not where.is_file():
        raise DataFormatError(f"missing {CONFIG}; a bundle holds {WEIGHTS}, {CONFIG} and {CARD}", path=path)
    if verify_manifest(folder, required=(WEIGHTS, CONFIG)) is None:
        log.debug("%s: no %s (a bundle written before graspkit 0.1 manifests); its files are not checked",
                  folder, MANIFEST)
    return _check_config(read_json_file(where, "model config"), where)


def _recover(folder: Path) -> None:
    """Undo a bundle swap that a crash interrupted (best effort: a read-only place is left alone)."""
    try:
        recover_folder(folder)
    except OSError:
        pass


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
