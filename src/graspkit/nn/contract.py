"""The model contract: one typed bundle config and one predictor protocol for every job.

Every job's predictor (``verify``, ``grasp``, ``points``, ``material``) is a :class:`Predictor`:

>>> p = GraspPredictor.load("grasp-default", device="auto", backend="onnx")
>>> result = p.predict((rgb, depth))     # a typed result (dataclass) with ``to_dict()`` for JSON
>>> p.export_onnx("grasp.onnx")          # exported, then checked against torch (parity)

What is written here once, for all jobs:

- :class:`BundleConfig`: the typed, validated ``config.json`` (schema version, job, architecture,
  sections); older schemas are migrated (tested), malformed ones refused with the field named, and
  a threshold is read with :meth:`BundleConfig.threshold`, which never falls back silently;
- :class:`Engine`: the network behind a predictor, torch (on the resolved device) or onnxruntime,
  one call ``run(batch) -> {output name: array}``, with thread limits, warm-up and ONNX export with
  a parity check;
- :func:`blas_single_thread`: NumPy's BLAS limited to one thread around a predictor's own
  pre-processing, so that its spinning threads do not steal the cores the network needs next
  (measured on the grasp job: ~100 ms forwards instead of ~20 ms);
- :func:`provenance`: what a model card and a config record of how a model was made.
"""

from __future__ import annotations

import abc
import logging
import math
import platform
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from graspkit.io.errors import DataFormatError

if TYPE_CHECKING:
    import torch

#: The config schema written by this graspkit. 1: no ``job`` key (it is derived from the
#: architecture's registered name on load); 2: ``job`` is explicit.
SCHEMA_VERSION = 2
JOBS = ("verify", "grasp", "points", "material")
BACKENDS = ("torch", "onnx")
ONNX_FILE = "model.onnx"
#: Sections a config may carry besides the typed ones; anything else is refused as a typo.
KNOWN_SECTIONS = ("preprocessing", "outputs", "classes", "thresholds", "metrics", "training", "extraction",
                  "inference")

P = TypeVar("P", bound="Predictor")
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ArchitectureSpec:
    """A registered architecture: ``build_model(name, module, **hparams)``."""

    name: str
    module: str | None
    hparams: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "module": self.module, "hparams": dict(self.hparams)}


@dataclass
class BundleConfig:
    """The typed ``config.json`` of a model bundle (see :mod:`graspkit.nn.bundle`)."""

    job: str
    architecture: ArchitectureSpec
    preprocessing: dict[str, Any]
    graspkit_version: str = "unknown"
    format_version: int = SCHEMA_VERSION
    classes: list[str] = field(default_factory=list)
    thresholds: dict[str, float] = field(default_factory=dict)
    outputs: Any = None
    metrics: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
    extraction: dict[str, Any] | None = None
    inference: dict[str, Any] | None = None
    where: Path | None = field(default=None, compare=False, repr=False)

    @classmethod
    def from_dict(cls, data: Any, where: str | Path | None = None) -> "BundleConfig":
        """Validate ``data`` field by field (migrating schema 1), or raise :class:`DataFormatError`."""
        where = Path(where) if where is not None else None

        def bad(msg: str, name: str) -> DataFormatError:
            return DataFormatError(msg, path=where, field=name)

        if not isinstance(data, dict):
            raise bad(f"expected a JSON object, got {type(data).__name__}", "config")
        version = data.get("format_version", 1)
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise bad(f"expected a positive integer, got {version!r}", "format_version")
        if version > SCHEMA_VERSION:
            raise bad(f"bundle format {version} is newer than this graspkit understands ({SCHEMA_VERSION})",
                      "format_version")
        arch = data.get("architecture")
        if not isinstance(arch, dict) or not isinstance(arch.get("name"), str) or not arch["name"]:
            raise bad("expected an 'architecture' object with a 'name'", "architecture")
        module = arch.get("module")  # build_model refuses to import one outside graspkit
        if module is not None and not isinstance(module, str):
            raise bad(f"expected a module name, got {module!r}", "architecture.module")
        hparams = arch.get("hparams", {})
        if not isinstance(hparams, dict):
            raise bad("expected an object of hyper-parameters", "architecture.hparams")
        job = data.get("job") if version >= 2 else arch["name"].split(".", 1)[0]  # schema 1 -> 2
        if not isinstance(job, str) or not job.isidentifier():
            raise bad(f"expected a job name such as {list(JOBS)}, got {job!r}", "job")
        unknown = sorted(set(data) - {"format_version", "graspkit_version", "job", "architecture", *KNOWN_SECTIONS})
        if unknown:
            raise bad(f"unknown section(s) {unknown}; a config holds {list(KNOWN_SECTIONS)}", unknown[0])
        pre = data.get("preprocessing", {})  # each job's transform checks its own fields
        if not isinstance(pre, dict):
            raise bad("expected an object (the job's transform)", "preprocessing")
        classes = data.get("classes", [])
        if not isinstance(classes, list) or not all(isinstance(c, str) and c for c in classes):
            raise bad("expected a list of class names", "classes")
        if len(set(classes)) != len(classes):
            raise bad(f"class names repeat: {classes}", "classes")
        thresholds = data.get("thresholds", {})
        if not isinstance(thresholds, dict):
            raise bad("expected an object of named numbers", "thresholds")
        for name, value in thresholds.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise bad(f"expected a finite number, got {value!r}", f"thresholds.{name}")
        for name in ("metrics", "training", "extraction", "inference"):
            if name in data and not isinstance(data[name], dict):
                raise bad("expected an object", name)
        return cls(job=job, architecture=ArchitectureSpec(arch["name"], module, dict(hparams)), preprocessing=pre,
                   graspkit_version=str(data.get("graspkit_version", "unknown")), format_version=SCHEMA_VERSION,
                   classes=list(classes), thresholds={k: float(v) for k, v in thresholds.items()},
                   outputs=data.get("outputs"), metrics=data.get("metrics", {}), training=data.get("training", {}),
                   extraction=data.get("extraction"), inference=data.get("inference"), where=where)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form, in schema :data:`SCHEMA_VERSION` (optional sections only when set)."""
        out: dict[str, Any] = {"format_version": SCHEMA_VERSION, "graspkit_version": self.graspkit_version,
                               "job": self.job, "architecture": self.architecture.to_dict(),
                               "preprocessing": self.preprocessing}
        if self.classes:
            out["classes"] = list(self.classes)
        if self.thresholds:
            out["thresholds"] = dict(self.thresholds)
        for name in ("outputs", "extraction", "inference"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        out["metrics"], out["training"] = self.metrics, self.training
        return out

    def threshold(self, name: str, low: float = -math.inf, high: float = math.inf) -> float:
        """A decision threshold the job needs: missing or out of ``[low, high]`` is an error, never a default."""
        if name not in self.thresholds:
            raise DataFormatError(f"missing threshold {name!r}; the bundle must store it", path=self.where,
                                  field=f"thresholds.{name}")
        value = self.thresholds[name]
        if not low <= value <= high:
            raise DataFormatError(f"expected a value in [{low}, {high}], got {value}", path=self.where,
                                  field=f"thresholds.{name}")
        return value


class InputError(ValueError):
    """An input that cannot give a trustworthy answer (empty, constant, too small, mostly invalid).

    ``field`` names the input (``depth``, ``image``, ``after``...), so a CLI prints one line and a
    service answers 4xx naming it. A ``ValueError``: the CLI's user-error handling catches it.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.reason = message


def check_image(image: Any, field: str = "image", min_size: int = 8) -> np.ndarray:
    """An ``(H, W)`` or ``(H, W, C)`` image with both sides >= ``min_size``, finite, not constant."""
    a = np.asarray(image)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        raise InputError(field, f"expected an (H, W) or (H, W, 3) image, got shape {tuple(a.shape)}")
    h, w = a.shape[:2]
    if min(h, w) < min_size:
        raise InputError(field, f"is {w} x {h} px, smaller than the {min_size} x {min_size} px this model needs")
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise InputError(field, "holds NaN or infinite values")
    if a.dtype.kind not in "uif":
        raise InputError(field, f"expected numbers, got {a.dtype}")
    if a.size and a.min() == a.max():
        raise InputError(field, f"is constant (every value {a.flat[0]}): nothing to see")
    return a


def check_depth(depth: Any, field: str = "depth", min_valid: float = 0.5, min_size: int = 8) -> np.ndarray:
    """A depth image in metres (0 / NaN = no data): enough valid pixels, and not one flat value."""
    d = np.asarray(depth)
    if d.ndim != 2:
        raise InputError(field, f"expected an (H, W) depth image, got shape {tuple(d.shape)}")
    if min(d.shape) < min_size:
        raise InputError(field, f"is {d.shape[1]} x {d.shape[0]} px, smaller than the {min_size} x {min_size} px "
                                f"this model needs")
    if d.dtype.kind not in "uif":
        raise InputError(field, f"expected numbers, got {d.dtype}")
    valid = np.isfinite(d) & (d > 0)
    share = float(valid.mean()) if d.size else 0.0
    if share < min_valid:
        raise InputError(field, f"only {share:.1%} of its pixels hold a depth (at least {min_valid:.0%} needed)")
    v = d[valid]
    if float(v.max() - v.min()) <= 1e-6:
        raise InputError(field, f"is one flat value ({float(v[0]):.4g} m) wherever it is valid: nothing to grasp")
    return d


def check_number(name: str, value: Any, low: float | None = None, high: float | None = None, *,
                 integer: bool = False, open_low: bool = False) -> None:
    """A config number: finite, an int where ``integer``, within ``[low, high]`` (``(low, high]``
    with ``open_low``); else ``ValueError`` naming ``name`` (e.g. ``preprocessing.crop_fraction``)."""
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite {'integer' if integer else 'number'}, got {value!r}")
    if low is not None and (value <= low if open_low else value < low):
        raise ValueError(f"{name}: expected {'>' if open_low else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name}: expected <= {high}, got {value!r}")


def config_error(config: "BundleConfig", exc: Exception, section: str = "preprocessing") -> DataFormatError:
    """A job's parsing error of a config section as a :class:`DataFormatError` naming the file and
    the field: ``"preprocessing.crop_fraction: expected > 0"`` names ``preprocessing.crop_fraction``."""
    if isinstance(exc, KeyError):
        return DataFormatError("missing", path=config.where, field=f"{section}.{exc.args[0]}")
    text = str(exc)
    name, _, message = text.partition(": ")
    if not (name.startswith(section) and message and " " not in name):
        name, message = section, text
    return DataFormatError(message, path=config.where, field=name)


def resolve_bundle(name_or_path: str | Path | None, default: str) -> Path:
    """A bundle folder from a shipped model's name (``grasp-default``), a path, or ``None`` (``default``)."""
    from graspkit.nn.bundle import packaged_model

    if name_or_path is None:
        return packaged_model(default)
    path = Path(name_or_path)
    if path.is_dir():
        return path
    text = str(name_or_path)
    if path.exists():
        raise DataFormatError("is a file, not a model bundle folder (model.safetensors, config.json, ...)",
                              path=path)
    if "/" not in text and "\\" not in text and not text.startswith("."):
        try:
            return packaged_model(text)  # a shipped model's name
        except FileNotFoundError:
            pass
    raise FileNotFoundError(f"{path}: no such model bundle folder (nor a shipped model's name; "
                            f"`graspkit models list` shows them)")


@contextmanager
def blas_single_thread() -> Iterator[None]:
    """NumPy's BLAS on one thread inside (the pre-processing of one input is small)."""
    with _blas_controller().limit(limits=1, user_api="blas"):
        yield


@lru_cache(maxsize=1)
def _blas_controller():
    """threadpoolctl's view of the loaded BLAS libraries, made once: finding them costs about 4 ms,
    which ``threadpool_limits`` would pay on every call (numpy's BLAS is loaded by the time we get here)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def provenance(command: str, **extra: Any) -> dict[str, Any]:
    """How a model was made: the command line, graspkit / torch versions, machine, date (UTC)."""
    import datetime

    from graspkit._version import __version__

    try:
        import torch

        torch_version = torch.__version__
    except ImportError:  # pragma: no cover - torch is a dependency
        torch_version = None
    return {"command": command, "graspkit_version": __version__, "torch_version": torch_version,
            "machine": f"{platform.system()} {platform.machine()}, {_cpu_count()} CPU",
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"), **extra}


def _cpu_count() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _as_named(out: Any, names: Sequence[str]) -> dict[str, Any]:
    if isinstance(out, dict):
        return {n: out[n] for n in names}
    if isinstance(out, (tuple, list)):
        return dict(zip(names, out))
    return {names[0]: out}


class Engine:
    """The network of a bundle behind one call, torch or onnxruntime: ``run(x) -> {name: array}``.

    ``x`` is a float32 batch in the network's input layout; the outputs are ``output_names``
    (NumPy arrays, batch first) whichever backend runs.
    """

    def __init__(self, folder: Path | None, config: BundleConfig, output_names: Sequence[str], *,
                 model: "torch.nn.Module | None" = None, onnx: Any = None, device: Any = "cpu",
                 threads: int | None = None) -> None:
        self.folder, self.config, self.output_names = folder, config, tuple(output_names)
        self.model, self.onnx, self.device, self.threads = model, onnx, device, threads
        self.backend = "onnx" if onnx is not None else "torch"

    @classmethod
    def open(cls, folder: Path, output_names: Sequence[str], device: str = "auto", backend: str = "torch",
             threads: int | None = None, onnx_path: str | Path | None = None,
             input_shape: Sequence[int] | None = None) -> "Engine":
        """Load ``folder`` for ``backend``. ONNX runs ``onnx_path``, else the bundle's own
        ``model.onnx``, else a fresh export of its weights made in a temporary folder that is removed."""
        from graspkit.nn.bundle import load_bundle, read_config
        from graspkit.runtime import resolve_device

        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
        if threads is not None and threads < 0:
            raise ValueError(f"threads must be >= 0, got {threads}")
        if backend == "onnx":
            from graspkit.nn.bundle import derived_file_is_current

            path = Path(onnx_path) if onnx_path else folder / ONNX_FILE
            if onnx_path and not path.is_file():
                raise FileNotFoundError(f"{path}: no such ONNX file")
            if not onnx_path and path.is_file() and not derived_file_is_current(folder, ONNX_FILE):
                log.warning("%s: %s is not recorded as made from these weights; exporting them afresh "
                            "(`graspkit <job> export` writes a current one)", folder, ONNX_FILE)
            elif path.is_file():
                from graspkit.nn.export import OnnxModel

                config = BundleConfig.from_dict(read_config(folder), folder / "config.json")
                return cls(folder, config, output_names, onnx=OnnxModel(path, threads=threads or None),
                           threads=threads)
            torch_engine = cls.open(folder, output_names, "cpu", "torch", threads)
            if input_shape is None:
                raise ValueError(f"{folder}: no {ONNX_FILE} and no input shape to export one")
            return torch_engine.to_onnx(input_shape)
        bundle = load_bundle(folder, resolve_device(device))
        return cls(folder, bundle.spec, output_names, model=bundle.model, device=bundle.model_device, threads=threads)

    def run(self, x: np.ndarray, batch_size: int | None = None) -> dict[str, np.ndarray]:
        """Outputs on the batch ``x``, ``batch_size`` inputs at a time (all at once when ``None``)."""
        if batch_size and len(x) > batch_size:
            parts = [self._run(x[i:i + batch_size]) for i in range(0, len(x), batch_size)]
            return {n: np.concatenate([p[n] for p in parts]) for n in self.output_names}
        return self._run(x)

    def _run(self, x: np.ndarray) -> dict[str, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float32)
        if self.onnx is not None:
            out = self.onnx(x)
            return {n: out[n] for n in self.output_names}
        import torch

        from graspkit.runtime import torch_threads

        with torch_threads(self.threads), torch.no_grad():
            out = _as_named(self.model(torch.from_numpy(x).to(self.device)), self.output_names)
        return {k: v.detach().cpu().numpy() for k, v in out.items()}

    def export_onnx(self, path: str | Path, input_shape: Sequence[int], atol: float = 1e-4) -> Path:
        """Export the torch network to ``path`` (batch axis dynamic) and check onnxruntime against
        torch on a random batch of 2: a max. difference over ``atol`` (relative to the output's
        scale) removes the file and raises."""
        from graspkit.nn.export import OnnxModel, export_onnx

        if self.model is None:
            raise ValueError("this model runs in onnxruntime already; load it with backend='torch' to export")
        if self.folder is not None and Path(path).resolve() == (Path(self.folder) / ONNX_FILE).resolve():
            return self._export_into_bundle(input_shape, atol)
        import torch

        example = torch.zeros(1, *input_shape)
        cpu_model = self.model.to("cpu")
        try:
            path = export_onnx(cpu_model, example, path, output_names=self.output_names)
            probe = np.random.default_rng(0).standard_normal((2, *input_shape)).astype(np.float32)
            exported = OnnxModel(path)(probe)
            with torch.no_grad():
                ref = _as_named(cpu_model(torch.from_numpy(probe)), self.output_names)
            for name in self.output_names:
                a, b = ref[name].numpy(), np.asarray(exported[name])
                scale = max(1.0, float(np.abs(a).max()))
                err = float(np.abs(a - b).max()) / scale
                if a.shape != b.shape or not err <= atol:
                    Path(path).unlink(missing_ok=True)
                    raise RuntimeError(f"ONNX export of {name!r} differs from torch by {err:.3g} (> {atol})")
        finally:
            self.model.to(self.device)
        return Path(path)

    def _export_into_bundle(self, input_shape: Sequence[int], atol: float) -> Path:
        """``model.onnx`` inside the bundle, written with a new manifest that records the weights it
        came from (so a later retraining cannot leave a stale export that onnx runs silently)."""
        from graspkit.nn.bundle import WEIGHTS, update_bundle
        from graspkit.io.atomic import sha256_file

        folder = Path(self.folder)
        with tempfile.TemporaryDirectory(prefix="graspkit-onnx-") as tmp:
            exported = self.export_onnx(Path(tmp) / ONNX_FILE, input_shape, atol)
            update_bundle(folder, {ONNX_FILE: exported.read_bytes()},
                          derived={ONNX_FILE: {"from_weights": sha256_file(folder / WEIGHTS)}})
        return folder / ONNX_FILE

    def to_onnx(self, input_shape: Sequence[int]) -> "Engine":
        """An onnxruntime engine of this torch network, exported (and checked) in a temporary folder."""
        from graspkit.nn.export import OnnxModel

        with tempfile.TemporaryDirectory(prefix="graspkit-onnx-") as tmp:
            path = self.export_onnx(Path(tmp) / ONNX_FILE, input_shape)
            session = OnnxModel(path, threads=self.threads or None)  # the session holds the graph in memory
        return Engine(self.folder, self.config, self.output_names, onnx=session, threads=self.threads)


class Predictor(abc.ABC):
    """The protocol of every job's predictor: ``load``, ``predict``, ``export_onnx``, ``warmup``.

    A subclass sets :attr:`job`, :attr:`default_model` and :attr:`output_names`, builds itself from
    an :class:`Engine` in :meth:`from_engine`, and declares :meth:`input_shape` (one network input,
    without the batch axis).
    """

    job: ClassVar[str]
    default_model: ClassVar[str]
    output_names: ClassVar[tuple[str, ...]]

    engine: Engine

    @classmethod
    def load(cls: type[P], name_or_path: str | Path | None = None, *, device: str = "auto",
             backend: str = "torch", threads: int | None = None, onnx_path: str | Path | None = None,
             warmup: bool = False, **options: Any) -> P:
        """A shipped model by name, a bundle folder, or ``None`` (the job's default), ready to predict."""
        folder = resolve_bundle(name_or_path, cls.default_model)
        from graspkit.nn.bundle import read_config

        config = BundleConfig.from_dict(read_config(folder), folder / "config.json")
        if config.job != cls.job:
            raise DataFormatError(f"this is a {config.job} model, not a {cls.job} model", path=folder / "config.json",
                                  field="job")
        try:
            cls.input_shape_of(config)  # the job's transform parses (a bad field is named)
            cls.check_config(config)
        except DataFormatError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise config_error(config, exc) from None
        names = cls.outputs_of(config)
        engine = Engine.open(folder, names, device, backend, threads, onnx_path,
                             input_shape=cls.input_shape_of(config) if backend == "onnx" else None)
        predictor = cls.from_engine(engine, **options)
        if warmup:
            predictor.warmup()
        return predictor

    @classmethod
    def check_config(cls, config: BundleConfig) -> None:
        """Refuse a config whose sections contradict each other or the architecture (e.g. class
        names against the network's outputs), naming the field; each job adds its own checks."""

    @staticmethod
    def require(config: BundleConfig, ok: bool, field: str, message: str) -> None:
        if not ok:
            raise DataFormatError(message, path=config.where, field=field)

    @classmethod
    def outputs_of(cls, config: BundleConfig) -> tuple[str, ...]:
        """The network outputs a predictor uses (some jobs' outputs depend on the architecture)."""
        return cls.output_names

    @classmethod
    @abc.abstractmethod
    def input_shape_of(cls, config: BundleConfig) -> tuple[int, ...]:
        """One network input's shape ``(C, H, W)`` as the bundle's preprocessing declares it."""

    @classmethod
    @abc.abstractmethod
    def from_engine(cls: type[P], engine: Engine, **options: Any) -> P:
        """Build the predictor around a loaded engine (the job's transform comes from its config)."""

    @abc.abstractmethod
    def predict(self, inputs: Any) -> Any:
        """One job input -> the job's typed result (a dataclass with ``to_dict()``)."""

    @property
    def config(self) -> BundleConfig:
        return self.engine.config

    @property
    def backend(self) -> str:
        return self.engine.backend

    @property
    def input_shape(self) -> tuple[int, ...]:
        return self.input_shape_of(self.engine.config)

    def export_onnx(self, path: str | Path) -> Path:
        """Write the network as ONNX to ``path``, checked against torch."""
        return self.engine.export_onnx(path, self.input_shape)

    def warmup(self, runs: int = 2) -> None:
        """Run the network on zeros so that the first real call does not pay for allocation."""
        x = np.zeros((1, *self.input_shape), np.float32)
        for _ in range(runs):
            self.engine.run(x)
