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


def test_two_folders_may_share_pair_numbers_but_not_the_same_scans(tmp_path):
    """A cell's recordings beside simulated sequences can use the same seq numbers; a folder given
    twice (same numbers, same scans) is refused, since its copies would fall on both sides of a split."""
    import pytest

    from graspkit.sim.container import SimConfig, simulate_dataset
    from graspkit.verify.data import load_many

    cfg = SimConfig(picks=(3, 3))
    a, b = tmp_path / "a", tmp_path / "b"
    simulate_dataset(a, 1, seed=1, cfg=cfg)
    simulate_dataset(b, 1, seed=2, cfg=cfg)  # the same sequence numbers, other scans
    grid = RangeGrid(width=16, height=12)
    pairs, _ = load_many([a, b], grid)
    one, _ = load_pairs(a, grid)
    assert len(pairs) == 2 * len(one) and len(set(pairs.groups.tolist())) == 2
    assert set(pairs.before_seq[: len(one)].tolist()) == set(pairs.before_seq[len(one):].tolist())
    shutil.copytree(a, tmp_path / "a2")
    with pytest.raises(ValueError, match="same scans"):
        load_many([a, tmp_path / "a2"], grid)
