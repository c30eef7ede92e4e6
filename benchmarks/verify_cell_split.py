"""Split a cell's verify folder into its training and test sequences as two folders.

The split is the one every cell-B figure uses: ``split_by_sequence(groups, 0.3, seed 0)`` over the
sequences that hold a usable labelled pair (``load_pairs``, the same filtering), so
``OUT/train`` holds exactly the 70 % that ``verify train``, ``verify_floor.py`` and
``verify_factors.py`` train on and ``OUT/test`` the 30 % they score. State tables are linked, not
copied; each side gets the label lines of its own tables. Train a model on ``OUT/train`` beside other
data (``verify train OUT/train SIM ...``) and its cell-B test part stays unseen.

    .venv/bin/python benchmarks/verify_cell_split.py /tmp/cellb/cell-b /tmp/cellb/split
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("out", type=Path)
    args = ap.parse_args()

    import numpy as np

    from graspkit.io.container_scans import read_pick_labels, read_state_table, write_pick_labels
    from graspkit.verify.data import find_tables, load_pairs, split_by_sequence
    from graspkit.verify.range_image import RangeGrid

    data = args.data.resolve()
    pairs, _ = load_pairs(data, RangeGrid(width=4, height=4))  # the groups only; the grid does not matter
    tr, te = split_by_sequence(pairs.groups, 0.3, 0)
    sides = {"train": set(pairs.groups[tr].tolist()), "test": set(pairs.groups[te].tolist())}
    labels = read_pick_labels(data / "labels.csv")
    for side, names in sides.items():
        folder = args.out / side
        if folder.exists():
            raise SystemExit(f"{folder}: exists; choose a new OUT")
        seqs: set[int] = set()
        for path in find_tables(data):
            rel = str(path.relative_to(data))
            if rel in names:
                link = folder / rel
                link.parent.mkdir(parents=True, exist_ok=True)
                os.symlink(path, link)
                seqs.update(s.seq_num for s in read_state_table(path))
        write_pick_labels(folder / "labels.csv", [lab for lab in labels if lab.before_seq in seqs])
        n = int(np.sum(np.isin(pairs.groups, list(names))))
        print(f"{side}: {len(names)} sequences, {n} usable labelled pairs -> {folder}")


if __name__ == "__main__":
    main()
