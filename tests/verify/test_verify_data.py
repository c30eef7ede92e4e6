"""Loading labelled pairs: filtering counts, dropped pairs by reason, split by sequence without leakage."""

from __future__ import annotations

import shutil

import numpy as np

from graspkit.io.container_scans import read_pick_labels, read_state_table, write_state_table
from graspkit.verify.data import load_pairs, split_by_sequence
from graspkit.verify.range_image import RangeGrid


def test_rejected_states_drop_their_pairs_with_the_reason(tiny_data, tmp_path):
    shutil.copytree(tiny_data, tmp_path / "d")
    table = sorted((tmp_path / "d").glob("sequences/*.tsv"))[0]
    scans = read_state_table(table)
    scans[2].distances[:] = 8191.0  # an empty state: both pairs that touch it go
    write_state_table(table, scans)
    labels = read_pick_labels(tmp_path / "d" / "labels.csv")
    pairs, info = load_pairs(tmp_path / "d", RangeGrid(width=16, height=12))
    bad = scans[2].seq_num
    touching = [lab for lab in labels if bad in (lab.before_seq, lab.after_seq) and lab.label is not None]
    unlabelled = sum(lab.label is None for lab in labels)
    assert info.rejected_states == {"empty": 1}
    assert info.pairs_dropped.get("state_empty", 0) == len(touching) > 0
    assert info.pairs_dropped.get("not_evaluable", 0) == unlabelled
    assert len(pairs) == info.pairs_kept == len(labels) - len(touching) - unlabelled
    assert bad not in pairs.before_seq and bad not in pairs.after_seq
    assert pairs.raw.shape[1:] == (4, 12, 16) and set(np.unique(pairs.labels)) <= {0, 1}


def test_split_by_sequence_never_shares_a_sequence():
    groups = np.array([f"s{i % 17}" for i in range(400)])
    train, test = split_by_sequence(groups, 0.3, seed=2)
    assert not set(groups[train]) & set(groups[test])
    assert len(set(groups[test])) == 5 and len(train) + len(test) == 400
    again = split_by_sequence(groups, 0.3, seed=2)
    assert np.array_equal(again[0], train)
