"""Running a grasp model bundle on images: the same preprocessing and extraction everywhere.

:class:`GraspPredictor` wraps a bundle (torch) or its ONNX export (onnxruntime) behind one call,
``predict(rgb, depth) -> Grasps`` in the original image's pixels.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.geometry import Grasps
from graspkit.grasp.extract import ExtractionSettings, extract_grasps
from graspkit.grasp.model import OUTPUTS
from graspkit.grasp.transform import Frame, GraspTransform, workspace_mask
from graspkit.nn.views import check_views, config_views, view_average

log = logging.getLogger(__name__)

DEFAULT_MODEL = "grasp-default"
ONNX_FILE = "model.onnx"
BACKENDS = ("torch", "onnx")


def resolve_model_dir(model: str | Path | None) -> Path:
    """``--model DIR`` or the default model shipped in the package."""
    from graspkit.nn.bundle import packaged_model

    return Path(model) if model else packaged_model(DEFAULT_MODEL)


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
    grasps: Grasps  # original image pixels, best first
    maps: dict[str, np.ndarray]  # (S, S) each, network-input pixels
    frame: Frame
    ms_forward: float
    ms_total: float
    workspace: np.ndarray | None = None  # (S, S) bool: where peaks were allowed (None: everywhere)


@dataclass
class GraspPredictor:
    """A loaded grasp model: ``backend`` ``torch`` (the bundle) or ``onnx`` (``model.onnx`` beside it)."""

    transform: GraspTransform
    extraction: ExtractionSettings
    run: object  # callable: (B, C, S, S) float32 array -> dict of (B, 1, S, S) arrays
    config: dict = field(default_factory=dict)
    backend: str = "torch"
    views: int = 1  # test-time views averaged (nn.views; inference.views in the config)

    @classmethod
    def load(cls, model: str | Path | None = None, backend: str = "torch", device: str = "cpu",
             onnx_path: str | Path | None = None, threads: int | None = None,
             views: int | None = None) -> "GraspPredictor":
        from graspkit.io.errors import DataFormatError

        folder = resolve_model_dir(model)
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend == "torch":
            import torch

            from graspkit.nn.bundle import load_bundle

            bundle = load_bundle(folder, device)
            config, net = bundle.config, bundle.model
            dev = next(net.parameters()).device

            def run(x: np.ndarray) -> dict[str, np.ndarray]:
                with torch.no_grad():
                    out = net(torch.from_numpy(x).to(dev))
                return {k: v.cpu().numpy() for k, v in out.items()}
        else:
            from graspkit.nn.bundle import read_config
            from graspkit.nn.export import OnnxModel

            config = read_config(folder)
            path = Path(onnx_path) if onnx_path else folder / ONNX_FILE
            if not path.is_file():
                raise FileNotFoundError(f"{path}: no ONNX export; run `graspkit grasp export --onnx --model {folder}`")
            run = OnnxModel(path, threads=threads)
        try:
            transform = GraspTransform.from_dict(config["preprocessing"])
            extraction = ExtractionSettings.from_dict(config.get("extraction", {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise DataFormatError(f"not a grasp model config ({exc})", path=folder / "config.json",
                                  field="preprocessing") from None
        views = config_views(config, folder / "config.json") if views is None else check_views(views)
        return cls(transform=transform, extraction=extraction, run=run, config=config, backend=backend, views=views)

    def predict(self, rgb: np.ndarray, depth: np.ndarray, frame: Frame | None = None,
                top_k: int | None = None) -> Prediction:
        """Best grasps of one RGB ``(H, W, 3)`` uint8 + depth ``(H, W)`` metres image."""
        from dataclasses import replace

        from threadpoolctl import threadpool_limits

        t0 = time.perf_counter()
        # NumPy's BLAS threads keep spinning after the table fit and steal the cores the network
        # needs next (measured: ~100 ms forwards instead of ~20 ms); the fit is small, one thread is enough
        with threadpool_limits(limits=1, user_api="blas"):
            x, frame, table = self.transform.prepare_with_table(rgb, depth, frame)
            workspace = workspace_mask(table.support) if self.extraction.workspace else None
        t1 = time.perf_counter()
        out = view_average(self.run, x[None], self.views, fix=turn_back_angle)
        t2 = time.perf_counter()
        maps = {k: np.asarray(out[k])[0, 0] for k in OUTPUTS}
        settings = self.extraction if top_k is None else replace(self.extraction, top_k=top_k)
        g_in = extract_grasps(maps, self.transform.width_scale, self.transform.jaw_ratio, settings, workspace)
        grasps = frame.inverse().map_grasps(g_in)
        t3 = time.perf_counter()
        return Prediction(grasps=grasps, maps=maps, frame=frame, ms_forward=(t2 - t1) * 1e3, ms_total=(t3 - t0) * 1e3,
                          workspace=workspace)
