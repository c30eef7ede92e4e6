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
from graspkit.io.errors import DataFormatError
from graspkit.nn.contract import BundleConfig, Engine, Predictor, config_error
from graspkit.verify.difference import PairTransform

log = logging.getLogger(__name__)

DEFAULT_MODEL = "verify-default"


@dataclass(frozen=True)
class VerifyResult:
    """The verdict on one pick, from the scans before and after it."""

    before_seq: int            # seq_num of the scan before the pick
    after_seq: int             # seq_num of the scan after it
    p_failure: float | None    # probability that the pick failed, in [0, 1]; None when "unknown"
    outcome: str               # "failure" (p_failure >= threshold), "success", or "unknown"
    threshold: float           # the bundle's calibrated decision threshold on p_failure
    reason: str | None = None  # why the outcome is "unknown" (a scan `verify check` rejects, ...)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: the verifier's classes, in label order: one logit, p_failure = sigmoid(logit)
CLASSES = ("success", "failure")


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
        return tuple(_transform_of(config).to_config()["input_shape"])

    @classmethod
    def check_config(cls, config: BundleConfig) -> None:
        c, h, w = cls.input_shape_of(config)
        hp = config.architecture.hparams
        for name, want in (("in_channels", c), ("height", h), ("width", w)):
            cls.require(config, hp.get(name, want) == want, "preprocessing",
                        f"the transform gives {name} {want} but the network takes {hp.get(name)} "
                        f"(architecture.hparams.{name})")
        cls.require(config, not config.classes or config.classes == list(CLASSES), "classes",
                    f"expected {list(CLASSES)} (the network's one logit: label 1 = failure), got {config.classes}")

    @classmethod
    def from_engine(cls, engine: Engine) -> "Verifier":
        return cls(engine, _transform_of(engine.config), engine.config.threshold("p_failure", 0.0, 1.0))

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
        seen: dict[int, str | None] = {}  # a table's states are each the after of one pair and the before of the next
        unusable = [self.unusable(b, a, seen) for b, a in pairs]
        ok = [i for i, why in enumerate(unusable) if why is None]
        p = np.full(len(pairs), np.nan)
        if ok:
            p[ok] = self.p_failure(np.stack([self.transform(*pairs[i]) for i in ok]))
        out = []
        for (b, a), pi, why in zip(pairs, p, unusable):
            if why is None and not np.isfinite(pi):
                why = "the network gave no number (NaN): a damaged model?"
            if why is not None:
                out.append(VerifyResult(int(b.seq_num), int(a.seq_num), None, "unknown", self.threshold, why))
            else:
                out.append(VerifyResult(int(b.seq_num), int(a.seq_num), float(pi),
                                        "failure" if pi >= self.threshold else "success", self.threshold))
        return out

    @staticmethod
    def unusable(before: ContainerScan, after: ContainerScan, seen: dict[int, str | None] | None = None) -> str | None:
        """Why a pair cannot be judged: a scan that the data filter (`verify check`, paper 000
        section 4.3) rejects as empty, saturated, corrupted or a calibration state; else ``None``.
        ``seen`` (``id(scan)`` -> reason) keeps the filter's answers across the pairs of one call."""
        from graspkit.verify.filtering import rejection_reason

        seen = {} if seen is None else seen
        for name, scan in (("before", before), ("after", after)):
            if id(scan) not in seen:
                seen[id(scan)] = rejection_reason(scan)
            reason = seen[id(scan)]
            if reason is not None:
                return f"the {name} scan (seq {int(scan.seq_num)}) is {reason} (`verify check` rejects it)"
        return None

    def verify_pairs(self, pairs: Sequence[tuple[ContainerScan, ContainerScan]]) -> list[dict]:
        """:meth:`predict_pairs` as JSON-able dicts."""
        return [r.to_dict() for r in self.predict_pairs(pairs)]

    def verify(self, before: ContainerScan, after: ContainerScan) -> dict:
        return self.predict((before, after)).to_dict()

    def verify_table(self, path: str | Path, skip_bad: bool = False) -> list[dict]:
        """Every consecutive pair (``seq_num`` differing by 1) of a state table."""
        states = read_state_table(path, skip_bad=skip_bad)
        if not states:
            raise DataFormatError("holds no states (a header only?): nothing to verify", path=path)
        pairs = list(iter_table_pairs(states))
        if not pairs:
            raise DataFormatError(f"{len(states)} state(s) but no consecutive pair (seq_num n, n + 1) to verify",
                                  path=path, field="seq_num")
        return self.verify_pairs(pairs)


def _transform_of(config: BundleConfig) -> PairTransform:
    try:
        return PairTransform.from_config(config.preprocessing)
    except (KeyError, TypeError, ValueError) as exc:
        raise config_error(config, exc) from None


__all__ = ["DEFAULT_MODEL", "VerifyResult", "Verifier"]
