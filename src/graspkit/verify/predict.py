"""Verifying picks with a trained bundle, from Python or the CLI: the verify job's :class:`Predictor`.

>>> v = Verifier.load()                       # the shipped default model (or a name / bundle folder)
>>> v.predict((before_scan, after_scan))      # VerifyResult(before_seq, after_seq, p_failure, outcome, threshold)
>>> v.verify_table("run3.tsv")                # every consecutive pair of a state table, as dicts
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.io.container_scans import ContainerScan, iter_table_pairs, read_state_table
from graspkit.nn.contract import BundleConfig, Engine, Predictor
from graspkit.verify.difference import PairTransform

log = logging.getLogger(__name__)

DEFAULT_MODEL = "verify-default"


@dataclass(frozen=True)
class VerifyResult:
    """The verdict on one pick, from the scans before and after it."""

    before_seq: int      # seq_num of the scan before the pick
    after_seq: int       # seq_num of the scan after it
    p_failure: float     # probability that the pick failed, in [0, 1]
    outcome: str         # "failure" (p_failure >= threshold) or "success"
    threshold: float     # the bundle's calibrated decision threshold on p_failure

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class Verifier(Predictor):
    """A loaded verify bundle: its network (torch or onnxruntime), transform and threshold."""

    job = "verify"
    default_model = DEFAULT_MODEL
    output_names = ("logit",)
    batch_size = 256

    def __init__(self, engine: Engine, transform: PairTransform, threshold: float) -> None:
        self.engine, self.transform, self.threshold = engine, transform, threshold

    @classmethod
    def input_shape_of(cls, config: BundleConfig) -> tuple[int, ...]:
        return tuple(PairTransform.from_config(config.preprocessing).to_config()["input_shape"])

    @classmethod
    def from_engine(cls, engine: Engine) -> "Verifier":
        transform = PairTransform.from_config(engine.config.preprocessing)
        return cls(engine, transform, engine.config.threshold("p_failure", 0.0, 1.0))

    @property
    def path(self) -> Path | None:
        return self.engine.folder

    def p_failure(self, x: np.ndarray) -> np.ndarray:
        """Standardised inputs ``(N, C, H, W)`` -> ``p_failure`` ``(N,)`` (float64)."""
        logit = self.engine.run(x, self.batch_size)["logit"].reshape(-1).astype(np.float64)
        return 1.0 / (1.0 + np.exp(-logit))

    def predict(self, inputs: tuple[ContainerScan, ContainerScan]) -> VerifyResult:
        """The verdict on one ``(before, after)`` pair of scans."""
        return self.predict_pairs([inputs])[0]

    def predict_pairs(self, pairs: Sequence[tuple[ContainerScan, ContainerScan]]) -> list[VerifyResult]:
        """One :class:`VerifyResult` per ``(before, after)`` pair, run as one batch."""
        if not pairs:
            return []
        x = np.stack([self.transform(b, a) for b, a in pairs])
        p = self.p_failure(x)
        return [VerifyResult(int(b.seq_num), int(a.seq_num), float(pi), "failure" if pi >= self.threshold else "success",
                             self.threshold) for (b, a), pi in zip(pairs, p)]

    def verify_pairs(self, pairs: Sequence[tuple[ContainerScan, ContainerScan]]) -> list[dict]:
        """:meth:`predict_pairs` as JSON-able dicts."""
        return [r.to_dict() for r in self.predict_pairs(pairs)]

    def verify(self, before: ContainerScan, after: ContainerScan) -> dict:
        return self.predict((before, after)).to_dict()

    def verify_table(self, path: str | Path, skip_bad: bool = False) -> list[dict]:
        """Every consecutive pair (``seq_num`` differing by 1) of a state table."""
        return self.verify_pairs(list(iter_table_pairs(read_state_table(path, skip_bad=skip_bad))))


__all__ = ["DEFAULT_MODEL", "VerifyResult", "Verifier"]
