"""ONNX export of a grasp bundle (the onnxruntime path of :class:`graspkit.grasp.inference.GraspPredictor`)."""

from __future__ import annotations

from pathlib import Path

from graspkit.grasp.model import OUTPUTS


def export_bundle_onnx(model_dir: str | Path | None, out: str | Path | None = None) -> Path:
    """Write ``model.onnx`` (input ``(B, C, S, S)``, outputs quality/cos/sin/width) beside the bundle or at ``out``."""
    import warnings

    import torch

    from graspkit.grasp.inference import ONNX_FILE, resolve_model_dir
    from graspkit.grasp.transform import GraspTransform
    from graspkit.nn.bundle import load_bundle
    from graspkit.nn.export import export_onnx

    folder = resolve_model_dir(model_dir)
    bundle = load_bundle(folder, "cpu")
    t = GraspTransform.from_dict(bundle.preprocessing)
    example = torch.zeros(1, len(t.channels), t.input_size, t.input_size)
    with warnings.catch_warnings():  # torch's exporter notes it cannot fold the heads' padding slices
        warnings.filterwarnings("ignore", message="Constant folding")
        return export_onnx(bundle.model, example, Path(out) if out else folder / ONNX_FILE, list(OUTPUTS))
