"""Verifying picks with a trained bundle, from Python or the CLI.

>>> v = Verifier.load()                       # the shipped default model
>>> v.verify(before_scan, after_scan)         # {"before_seq": .., "after_seq": .., "p_failure": .., "outcome": ..}
>>> v.verify_table("run3.tsv")                # every consecutive pair of a state table
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.io.container_scans import ContainerScan, iter_table_pairs, read_state_table
from graspkit.verify.difference import PairTransform

log = logging.getLogger(__name__)

DEFAULT_MODEL = "verify-default"


@dataclass
class Verifier:
    """A loaded model, its transform and its decision threshold on ``p_failure``."""

    model: object
    transform: PairTransform
    threshold: float
    device: str = "cpu"
    path: Path | None = None
    onnx: object | None = None

    @classmethod
    def load(cls, path: str | Path | None = None, device: str = "cpu", onnx: bool = False) -> Verifier:
        """Load a bundle folder (default: the packaged ``verify-default``); ``onnx`` runs it in onnxruntime."""
        from graspkit.nn.bundle import load_bundle, packaged_model

        import graspkit.verify.model  # noqa: F401  (registers the architecture)

        folder = Path(path) if path else packaged_model(DEFAULT_MODEL)
        bundle = load_bundle(folder, device=device)
        transform = PairTransform.from_config(bundle.preprocessing)
        v = cls(model=bundle.model, transform=transform, threshold=float(bundle.thresholds.get("p_failure", 0.5)),
                device=str(device), path=folder)
        if onnx:
            v.enable_onnx()
        return v

    def enable_onnx(self, path: str | Path | None = None, threads: int | None = None) -> None:
        """Export the network to ONNX (a temporary file unless ``path``) and run it in onnxruntime."""
        import tempfile

        import torch

        from graspkit.nn.export import OnnxModel, export_onnx

        target = Path(path) if path else Path(tempfile.mkdtemp(prefix="graspkit-verify-")) / "verify.onnx"
        c, h, w = self.transform.to_config()["input_shape"]
        export_onnx(self.model.cpu().eval(), torch.zeros(1, c, h, w), target, output_names=["logit"])
        self.onnx = OnnxModel(target, threads=threads)

    def p_failure(self, x: np.ndarray) -> np.ndarray:
        """Standardised inputs ``(N, 3, H, W)`` -> ``p_failure`` ``(N,)``."""
        if self.onnx is not None:
            logit = self.onnx(x.astype(np.float32))["logit"].reshape(-1)
            return 1.0 / (1.0 + np.exp(-logit.astype(np.float64)))
        from graspkit.verify.train import predict_scores

        return predict_scores(self.model, x, device=self.device).astype(np.float64)

    def verify_pairs(self, pairs: Sequence[tuple[ContainerScan, ContainerScan]]) -> list[dict]:
        """One result per ``(before, after)`` pair: ``before_seq``, ``after_seq``, ``p_failure``, ``outcome``."""
        if not pairs:
            return []
        x = np.stack([self.transform(b, a) for b, a in pairs])
        p = self.p_failure(x)
        return [{"before_seq": int(b.seq_num), "after_seq": int(a.seq_num), "p_failure": float(pi),
                 "outcome": "failure" if pi >= self.threshold else "success"} for (b, a), pi in zip(pairs, p)]

    def verify(self, before: ContainerScan, after: ContainerScan) -> dict:
        return self.verify_pairs([(before, after)])[0]

    def verify_table(self, path: str | Path, skip_bad: bool = False) -> list[dict]:
        """Every consecutive pair (``seq_num`` differing by 1) of a state table."""
        return self.verify_pairs(list(iter_table_pairs(read_state_table(path, skip_bad=skip_bad))))


__all__ = ["DEFAULT_MODEL", "Verifier"]
