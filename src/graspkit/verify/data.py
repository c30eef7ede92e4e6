"""Labelled scan pairs: read state tables + pick labels, filter bad states, project, split by sequence.

A data folder holds state tables (``*.tsv``, anywhere below it; one file = one unloading sequence)
and one ``labels.csv`` (``before_seq,after_seq,label,mode``), as ``graspkit verify simulate`` writes.
Pairs are grouped by the file their states come from, so a 70/30 split by sequence never puts
states of one unloading sequence on both sides.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.io.container_scans import ContainerScan, ReadReport, read_pick_labels, read_state_table
from graspkit.io.errors import DataFormatError
from graspkit.runtime import track
from graspkit.verify.difference import RAW_CHANNELS, raw_pair
from graspkit.verify.filtering import FilterConfig, rejection_reason
from graspkit.verify.range_image import RangeGrid, project_scan

log = logging.getLogger(__name__)


@dataclass
class PairSet:
    """``raw`` ``(N, 4, H, W)`` float32 (G in mm, valid before, valid after, before range in mm), ``labels`` ``(N,)``
    int (0 success, 1 failure), ``modes`` (simulated outcome + nuisances), ``groups`` (sequence)."""

    raw: np.ndarray
    labels: np.ndarray
    modes: list[str]
    groups: np.ndarray
    before_seq: np.ndarray
    after_seq: np.ndarray

    def __len__(self) -> int:
        return len(self.labels)

    def subset(self, idx: np.ndarray) -> PairSet:
        idx = np.asarray(idx, dtype=np.int64)
        return PairSet(self.raw[idx], self.labels[idx], [self.modes[i] for i in idx], self.groups[idx],
                       self.before_seq[idx], self.after_seq[idx])


@dataclass
class LoadInfo:
    """What loading kept and dropped, with counts by reason."""

    states: int = 0
    rejected_states: dict[str, int] = field(default_factory=dict)
    skipped_lines: int = 0
    pairs_total: int = 0
    pairs_kept: int = 0
    pairs_dropped: dict[str, int] = field(default_factory=dict)
    #: labels naming a sequence number no state table holds: ``{"path", "reason"}`` each (reported, not hidden)
    skipped_labels: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"states": self.states, "rejected_states": self.rejected_states, "skipped_lines": self.skipped_lines,
                "pairs_total": self.pairs_total, "pairs_kept": self.pairs_kept, "pairs_dropped": self.pairs_dropped,
                "skipped_labels": self.skipped_labels}


def find_tables(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.tsv") if p.is_file())


def load_pairs(folder: str | Path, grid: RangeGrid, *, skip_bad: bool = False,
               filter_cfg: FilterConfig | None = FilterConfig(), labels_file: str | Path | None = None,
               ) -> tuple[PairSet, LoadInfo]:
    """Every evaluable, usable labelled pair of a data folder, projected on ``grid``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such data folder")
    labels_path = Path(labels_file) if labels_file else folder / "labels.csv"
    if not labels_path.is_file():
        raise FileNotFoundError(f"{labels_path}: no pick-label file (expected before_seq,after_seq,label,mode)")
    tables = find_tables(folder)
    if not tables:
        raise FileNotFoundError(f"{folder}: no state tables (*.tsv) found")
    labels = read_pick_labels(labels_path)
    info = LoadInfo()
    report = ReadReport()
    states: dict[int, tuple[ContainerScan, str]] = {}
    reasons: Counter[str] = Counter()
    rejected: dict[int, str] = {}
    for path in track(tables, "reading state tables"):
        for scan in read_state_table(path, skip_bad=skip_bad, report=report):
            if scan.seq_num in states:
                raise DataFormatError(f"seq_num {scan.seq_num} appears twice (also in {states[scan.seq_num][1]})",
                                      path=path, field="seq_num")
            info.states += 1
            reason = rejection_reason(scan, filter_cfg) if filter_cfg is not None else None
            if reason:
                reasons[reason] += 1
                rejected[scan.seq_num] = reason
            states[scan.seq_num] = (scan, str(path.relative_to(folder)))
    info.skipped_lines = report.n_skipped
    info.rejected_states = dict(reasons)
    dropped: Counter[str] = Counter()
    keep = []
    for lab in labels:
        info.pairs_total += 1
        if lab.label is None:
            dropped["not_evaluable"] += 1
        elif lab.before_seq not in states or lab.after_seq not in states:
            dropped["state_missing"] += 1
            ghost = [f"{k} {q}" for k, q in (("before_seq", lab.before_seq), ("after_seq", lab.after_seq))
                     if q not in states]
            info.skipped_labels.append({"path": str(labels_path), "reason": f"label {lab.before_seq} -> "
                                        f"{lab.after_seq}: no state table holds {' or '.join(ghost)}"})
        elif lab.before_seq in rejected or lab.after_seq in rejected:
            dropped["state_" + (rejected.get(lab.before_seq) or rejected[lab.after_seq])] += 1
        elif states[lab.before_seq][1] != states[lab.after_seq][1]:
            dropped["across_sequences"] += 1
        else:
            keep.append(lab)
    info.pairs_dropped = dict(dropped)
    info.pairs_kept = len(keep)
    if info.skipped_labels:
        log.warning("%s: %d label(s) name sequences that no state table holds (first: %s); skipped", labels_path,
                    len(info.skipped_labels), info.skipped_labels[0]["reason"])
    images = {}
    needed = sorted({s for lab in keep for s in (lab.before_seq, lab.after_seq)})
    for seq in track(needed, "projecting scans"):
        images[seq] = project_scan(states[seq][0], grid)
    h, w = grid.shape
    raw = np.empty((len(keep), len(RAW_CHANNELS), h, w), np.float32)
    for i, lab in enumerate(keep):
        raw[i] = raw_pair(images[lab.before_seq], images[lab.after_seq])
    pairs = PairSet(raw=raw, labels=np.array([lab.label for lab in keep], np.int64),
                    modes=[lab.mode for lab in keep], groups=np.array([states[lab.before_seq][1] for lab in keep]),
                    before_seq=np.array([lab.before_seq for lab in keep], np.int64),
                    after_seq=np.array([lab.after_seq for lab in keep], np.int64))
    log.info("loaded %d pairs from %d states (%s)", len(pairs), info.states, info.to_dict())
    return pairs, info


def load_many(folders, grid: RangeGrid, **kwargs) -> tuple[PairSet, LoadInfo]:
    """:func:`load_pairs` over several folders; sequence names are prefixed by their folder."""
    sets, infos = [], []
    for folder in folders:
        ps, info = load_pairs(folder, grid, **kwargs)
        if len(folders) > 1:
            ps.groups = np.array([f"{folder}/{g}" for g in ps.groups])
        sets.append(ps)
        infos.append(info)
    if len(sets) == 1:
        return sets[0], infos[0]
    before = np.concatenate([p.before_seq for p in sets])
    after = np.concatenate([p.after_seq for p in sets])
    # The same pair numbers in two folders are fine when the folders hold different recordings (a
    # cell's own sequences beside simulated ones); the same pair with the same scans is one data set
    # given twice, which would put copies on both sides of the split.
    first: dict[tuple[int, int], tuple[int, int]] = {}
    for k, ps in enumerate(sets):
        for i, (b, a) in enumerate(zip(ps.before_seq.tolist(), ps.after_seq.tolist())):
            seen = first.setdefault((b, a), (k, i))
            if seen[0] != k and np.array_equal(sets[seen[0]].raw[seen[1]], ps.raw[i]):
                raise ValueError(f"pair {b} -> {a} appears with the same scans in {folders[seen[0]]} and {folders[k]}: "
                                 f"the same data given twice?")
    pairs = PairSet(np.concatenate([p.raw for p in sets]), np.concatenate([p.labels for p in sets]),
                    [m for p in sets for m in p.modes], np.concatenate([p.groups for p in sets]), before, after)
    total = LoadInfo()
    for info in infos:
        total.states += info.states
        total.skipped_lines += info.skipped_lines
        total.pairs_total += info.pairs_total
        total.pairs_kept += info.pairs_kept
        for k, v in info.rejected_states.items():
            total.rejected_states[k] = total.rejected_states.get(k, 0) + v
        for k, v in info.pairs_dropped.items():
            total.pairs_dropped[k] = total.pairs_dropped.get(k, 0) + v
        total.skipped_labels += info.skipped_labels
    return pairs, total


def split_by_sequence(groups: np.ndarray, test_fraction: float = 0.3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(train, test)``: whole sequences go to one side; ``test_fraction`` of the sequences test."""
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    names = np.unique(groups)
    if len(names) < 2:
        raise ValueError(f"a split by sequence needs at least 2 sequences, found {len(names)}")
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(names))
    n_test = min(max(1, int(round(test_fraction * len(names)))), len(names) - 1)
    test_names = set(names[order[:n_test]].tolist())
    is_test = np.array([g in test_names for g in groups])
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


__all__ = ["LoadInfo", "PairSet", "load_many", "load_pairs", "split_by_sequence"]
