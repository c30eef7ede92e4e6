"""ONNX export and an onnxruntime inference path with the same named outputs as the torch model."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from graspkit.io.atomic import atomic_path

if TYPE_CHECKING:
    import torch

log = logging.getLogger(__name__)


def export_onnx(model, example: "torch.Tensor", path: str | Path, output_names: Sequence[str],
                input_name: str = "input", opset: int = 17) -> Path:
    """Export ``model`` (returning a tensor, a tuple, or a dict in ``output_names`` order) to ONNX.

    The batch dimension is dynamic. Uses torch's TorchScript-based exporter, which needs only the
    ``onnx`` package.
    """
    import torch

    class _Tupled(torch.nn.Module):
        def __init__(self, inner):
            super().__init__()
            self.inner = inner

        def forward(self, x):
            out = self.inner(x)
            if isinstance(out, dict):
                return tuple(out[n] for n in output_names)
            return out

    wrapped = _Tupled(model).eval()
    axes = {input_name: {0: "batch"}, **{n: {0: "batch"} for n in output_names}}
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*legacy TorchScript-based ONNX export.*")
        warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"torch\.onnx")
        warnings.filterwarnings("ignore", message=".*[Cc]onstant folding.*")
        torch.onnx.export(wrapped, (example,), str(tmp), dynamo=False, input_names=[input_name],
                          output_names=list(output_names), dynamic_axes=axes, opset_version=opset)
    log.info("exported %s", path)
    return Path(path)


#: whether onnxruntime's worker threads spin (busy-wait) between runs, its default: the lowest
#: latency for one caller, but the spinning burns CPU that others on the same cores need. Measured
#: in graspkit serve (2 cores, binary-scan verify): 22 ms of server CPU per request with spinning,
#: 10 ms without, 68 -> 92 requests/s; so the service turns it off (:func:`set_onnx_spinning`).
_SPINNING = {"on": True}


def set_onnx_spinning(on: bool) -> None:
    """Spinning of the onnxruntime sessions made from now on in this process (see ``_SPINNING``)."""
    _SPINNING["on"] = bool(on)


class OnnxModel:
    """An exported model run by onnxruntime: ``model(x) -> {output name: array}``."""

    def __init__(self, path: str | Path, threads: int | None = None) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = threads
        if not _SPINNING["on"]:
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        self.input_name = self.session.get_inputs()[0].name
        self.output_names = [o.name for o in self.session.get_outputs()]

    def __call__(self, x: np.ndarray) -> dict[str, np.ndarray]:
        outs = self.session.run(None, {self.input_name: np.ascontiguousarray(x, dtype=np.float32)})
        return dict(zip(self.output_names, outs))
