"""ONNX export of a grasp bundle (the onnxruntime path of :class:`graspkit.grasp.inference.GraspPredictor`)."""

from __future__ import annotations

from pathlib import Path


def export_bundle_onnx(model_dir: str | Path | None, out: str | Path | None = None, device: str = "cpu") -> Path:
    """Write ``model.onnx`` (input ``(B, C, S, S)``, outputs quality/cos/sin/width) beside the bundle
    or at ``out``, checked against torch (:meth:`graspkit.nn.contract.Predictor.export_onnx`)."""
    from graspkit.grasp.inference import GraspPredictor, resolve_model_dir
    from graspkit.nn.contract import ONNX_FILE

    folder = resolve_model_dir(model_dir)
    return GraspPredictor.load(folder, device=device).export_onnx(Path(out) if out else folder / ONNX_FILE)
