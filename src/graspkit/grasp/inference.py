"""Running a grasp model bundle on images: the same preprocessing and extraction everywhere.

:class:`GraspPredictor` is the grasp job's :class:`graspkit.nn.contract.Predictor`: a bundle (torch)
or its ONNX export (onnxruntime) behind one call, ``predict(rgb, depth) -> Prediction`` with the
grasps in the original image's pixels.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.geometry import Grasps
from graspkit.grasp.extract import ExtractionSettings, extract_grasps
from graspkit.grasp.model import OUTPUTS
from graspkit.grasp.transform import Frame, GraspTransform, workspace_mask
from graspkit.io.errors import DataFormatError
from graspkit.nn.contract import (ONNX_FILE, BundleConfig, Engine, InputError, Predictor, blas_single_thread,
                                   check_depth, check_image, config_error, resolve_bundle)
from graspkit.nn.views import check_views, config_views, view_average

log = logging.getLogger(__name__)

DEFAULT_MODEL = "grasp-default"


def resolve_model_dir(model: str | Path | None) -> Path:
    """``--model`` (a shipped model's name or a bundle folder) or the default model shipped in the package."""
    return resolve_bundle(model, DEFAULT_MODEL)


def turn_back_angle(name: str, m: np.ndarray, k: int, mirrored: bool) -> np.ndarray:
    """Angle maps of a test-time view in the original image's frame (:mod:`graspkit.nn.views`): a
    quarter turn adds 90 degrees to every grasp angle, so cos 2θ and sin 2θ change sign; a mirror
    negates the angle, so sin 2θ changes sign. Quality and width do not change."""
    if name in ("cos", "sin") and k % 2:
        m = -m
    if name == "sin" and mirrored:
        m = -m
    return m


@dataclass
class Prediction:
    """The grasp job's typed result: grasps of one RGB-D image, best first."""

    grasps: Grasps  # original image pixels (x column, y row, angle rad, opening / jaw px), best first
    maps: dict[str, np.ndarray]  # (S, S) each, network-input pixels
    frame: Frame
    ms_forward: float  # milliseconds in the network (all test-time views)
    ms_total: float  # milliseconds from the image to the grasps
    workspace: np.ndarray | None = None  # (S, S) bool: where peaks were allowed (None: everywhere)
    # (S, S) bool: the support workspace of this image (transform.workspace_mask), computed whether
    # or not the extraction used it, so that a grasp off the support can be reported; None: no table found
    support: np.ndarray | None = None

    def off_support(self) -> bool | None:
        """Whether the top grasp lies off the support (None: no grasp, or no table found)."""
        if self.support is None or len(self.grasps) == 0:
            return None
        x, y = self.frame.A @ np.array([self.grasps.x[0], self.grasps.y[0], 1.0])
        S = self.support.shape[0]
        r, c = int(np.clip(round(y), 0, S - 1)), int(np.clip(round(x), 0, S - 1))
        inside = 0 <= round(x) < S and 0 <= round(y) < S
        return not (inside and bool(self.support[r, c]))

    def to_dict(self) -> dict:
        """JSON-able: the grasps in image pixels (``x``, ``y``, ``opening``, ``jaw`` px; ``angle`` rad;
        ``quality`` the network's) and the timings in ms; the maps stay out."""
        g = self.grasps
        return {"grasps": [{"x": float(g.x[i]), "y": float(g.y[i]), "angle": float(g.angle[i]),
                            "opening": float(g.opening[i]), "jaw": float(g.jaw[i]), "quality": float(g.quality[i])}
                           for i in range(len(g))],
                "ms_forward": round(self.ms_forward, 3), "ms_total": round(self.ms_total, 3)}


class GraspPredictor(Predictor):
    """A loaded grasp model behind the contract: torch (the bundle) or onnx (``model.onnx`` beside it,
    else a checked export of its weights).

    ``run`` (a batch ``(B, C, S, S)`` -> dict of ``(B, 1, S, S)`` maps) may be given instead of an
    engine, so that training's validation and tests run the very same pre-processing and extraction.
    """

    job = "grasp"
    default_model = DEFAULT_MODEL
    output_names = OUTPUTS

    def __init__(self, transform: GraspTransform, extraction: ExtractionSettings, run=None, *,
                 engine: Engine | None = None, views: int = 1) -> None:
        self.transform, self.extraction, self.views = transform, extraction, check_views(views)
        self.engine = engine
        self.run = run if run is not None else (engine.run if engine is not None else None)

    @classmethod
    def input_shape_of(cls, config: BundleConfig) -> tuple[int, ...]:
        t = _transform_of(config)
        return (len(t.channels), t.input_size, t.input_size)

    @classmethod
    def check_config(cls, config: BundleConfig) -> None:
        t = _transform_of(config)
        ins = config.architecture.hparams.get("in_channels")
        cls.require(config, ins is None or ins == len(t.channels), "preprocessing.channels",
                    f"{len(t.channels)} channels {list(t.channels)} but the network reads {ins} "
                    f"(architecture.hparams.in_channels)")
        outputs = config.outputs
        cls.require(config, outputs is None or isinstance(outputs, list) and outputs == list(OUTPUTS), "outputs",
                    f"expected the grasp network's outputs {list(OUTPUTS)}, got {config.outputs!r}")
        try:
            ExtractionSettings.from_dict(config.extraction or {})
        except (KeyError, TypeError, ValueError) as exc:
            raise config_error(config, exc, "extraction") from None

    @classmethod
    def from_engine(cls, engine: Engine, views: int | None = None) -> "GraspPredictor":
        config = engine.config
        transform = _transform_of(config)
        try:
            extraction = ExtractionSettings.from_dict(config.extraction or {})
        except (KeyError, TypeError, ValueError) as exc:
            raise config_error(config, exc, "extraction") from None
        views = config_views({"inference": config.inference or {}}, config.where) if views is None else check_views(views)
        return cls(transform, extraction, engine=engine, views=views)

    @property
    def config(self) -> BundleConfig | None:
        """The bundle's typed config (``None`` for a predictor built around ``run``)."""
        return self.engine.config if self.engine is not None else None

    @property
    def backend(self) -> str:
        return self.engine.backend if self.engine is not None else "torch"

    def predict(self, rgb, depth: np.ndarray | None = None, frame: Frame | None = None,
                top_k: int | None = None) -> Prediction:
        """Best grasps of one RGB ``(H, W, 3)`` uint8 + depth ``(H, W)`` metres image (also as one
        ``(rgb, depth)`` tuple, the protocol's single input)."""
        from dataclasses import replace

        if depth is None:
            rgb, depth = rgb
        self.check_inputs(rgb, depth)
        t0 = time.perf_counter()
        with blas_single_thread():  # the table fit is small; see graspkit.nn.contract
            x, frame, table = self.transform.prepare_with_table(rgb, depth, frame)
            support = workspace_mask(table)
            workspace = support if self.extraction.workspace else None
        t1 = time.perf_counter()
        out = view_average(self.run, x[None], self.views, fix=turn_back_angle)
        t2 = time.perf_counter()
        maps = {k: np.asarray(out[k])[0, 0] for k in OUTPUTS}
        settings = self.extraction if top_k is None else replace(self.extraction, top_k=top_k)
        g_in = extract_grasps(maps, self.transform.width_scale, self.transform.jaw_ratio, settings, workspace)
        grasps = frame.inverse().map_grasps(g_in)
        t3 = time.perf_counter()
        return Prediction(grasps=grasps, maps=maps, frame=frame, ms_forward=(t2 - t1) * 1e3, ms_total=(t3 - t0) * 1e3,
                          workspace=workspace, support=support)


    #: least share of pixels with a depth, and least image side (px): below them no grasp is trustworthy
    min_valid_depth = 0.5
    min_image_side = 32

    def check_inputs(self, rgb: np.ndarray, depth: np.ndarray) -> None:
        """Refuse (:class:`InputError`, naming ``rgb`` or ``depth``) what no grasp can be read from:
        a depth image mostly without data or one flat value, an image below 32 px, an RGB image of
        one colour when the network reads colour, or the two of different sizes."""
        d = check_depth(depth, "depth", self.min_valid_depth, self.min_image_side)
        uses_rgb = bool(set(self.transform.channels) & {"r", "g", "b"})
        a = np.asarray(rgb)
        if uses_rgb:
            check_image(a, "rgb", self.min_image_side)
        if a.ndim != 3 or a.shape[2] != 3:
            raise InputError("rgb", f"expected an (H, W, 3) colour image, got shape {tuple(a.shape)}")
        if a.shape[:2] != d.shape:
            raise InputError("depth", f"is {d.shape[1]} x {d.shape[0]} px but the rgb image is {a.shape[1]} x {a.shape[0]}")


def _transform_of(config: BundleConfig) -> GraspTransform:
    try:
        return GraspTransform.from_dict(config.preprocessing)
    except (KeyError, TypeError, ValueError) as exc:
        raise config_error(config, exc) from None
