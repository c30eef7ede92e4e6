"""``graspkit label export``: the labels of a database written in a format graspkit trains on.

Each export is a folder that graspkit's own reader takes as it is, written as a whole
(:func:`graspkit.io.atomic.atomic_folder`: a crash leaves the old folder or the new one):

- ``verify-labels``: ``labels.csv`` (``before_seq,after_seq,label,mode``) beside the state tables
  (hard links, or copies across file systems), i.e. a verify data folder (``verify train OUT``);
- ``cornell``: per labelled image ``pcdXXXXr.png``, its depth (``d.tiff`` or the ``.txt`` cloud),
  ``cpos.txt`` and ``cneg.txt``, in the sub-folders DATA has;
- ``jacquard``: per labelled view its files (RGB, depths, mask, camera) and a new ``_grasps.txt``
  (positive rectangles only: Jacquard has no negatives; their count is reported);
- ``points``: ``labels.json`` (graspkit-points v1: the classes, centre classes and each labelled
  image's record with its metadata) and the images under the same relative paths.

Only labelled items are written (not skipped or open ones); the files they need are read from the
DATA folder the database was made for.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from graspkit.label.store import Store, StoreError
from graspkit.label.tasks import PAIR_LABELS, PairsTask, PointsTask, RectanglesTask, Task, open_task

FORMATS = ("verify-labels", "cornell", "jacquard", "points")


def _link(src: Path, dst: Path) -> None:
    """``dst`` as a hard link of ``src`` (a copy where links cannot be made)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def export_labels(db: str | Path, fmt: str, out: str | Path) -> dict[str, Any]:
    """Write the database's labels as ``fmt`` into the folder ``out`` (replaced as a whole)."""
    from graspkit.io.atomic import atomic_folder

    if fmt not in FORMATS:
        raise ValueError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    db = Path(db)
    if not db.is_file():
        raise FileNotFoundError(f"--db: {db}: no such label database")
    store = Store(db)
    try:
        data = store.meta("data")
        if data is None:
            raise StoreError(f"--db: {db} holds no labels yet (start `graspkit label serve DATA --db {db}` first)")
        options = store.options()
        task = open_task(data, options.get("classes"), options.get("centre_classes"))
        if fmt not in task.formats:
            raise ValueError(f"--format {fmt}: {data} is {task.kind} data ({getattr(task, 'source', task.kind)}), "
                             f"which exports as {', '.join(task.formats)}")
        labels = store.labels()
        if Path(out).resolve() == task.root or task.root.is_relative_to(Path(out).resolve()):
            raise ValueError(f"--out: {out} would replace the DATA folder {task.root}; give another folder")
        with atomic_folder(out) as tmp:
            summary = WRITERS[fmt](task, labels, tmp)
    finally:
        store.close()
    return {"format": fmt, "out": str(out), "data": data, **summary}


def _ordered(task: Task, labels: dict[str, Any]) -> list[tuple[str, Any]]:
    return [(k, labels[k]) for k in task.keys() if k in labels]


def _verify_labels(task: PairsTask, labels: dict[str, Any], out: Path) -> dict[str, Any]:
    from graspkit.io.container_scans import PickLabel, write_pick_labels

    rows = []
    for key, value in _ordered(task, labels):
        _, b, a = task.parse(key)
        rows.append(PickLabel(b, a, PAIR_LABELS[value["label"]], value.get("mode", "")))
    write_pick_labels(out / "labels.csv", rows)
    for table in task.tables:
        _link(table, out / table.relative_to(task.root))
    counts = {name: sum(r.label == code for r in rows) for name, code in PAIR_LABELS.items()}
    return {"items": len(rows), "labels": counts, "tables": len(task.tables)}


def _cornell(task: RectanglesTask, labels: dict[str, Any], out: Path) -> dict[str, Any]:
    from graspkit.io.atomic import write_text
    from graspkit.io.cornell import format_rectangles

    n_pos = n_neg = 0
    for key, value in _ordered(task, labels):
        stem = task.stem(key)
        dst = out / key
        for suffix in ("r.png", "d.tiff", ".txt"):
            src = Path(f"{stem}{suffix}")
            if src.is_file():
                _link(src, Path(f"{dst}{suffix}"))
        pos = _grasps([r for r in value["rects"] if r["positive"]])
        neg = _grasps([r for r in value["rects"] if not r["positive"]])
        write_text(f"{dst}cpos.txt", format_rectangles(pos))
        write_text(f"{dst}cneg.txt", format_rectangles(neg))
        n_pos, n_neg = n_pos + len(pos), n_neg + len(neg)
    return {"items": len(_ordered(task, labels)), "positives": n_pos, "negatives": n_neg}


def _jacquard(task: RectanglesTask, labels: dict[str, Any], out: Path) -> dict[str, Any]:
    from graspkit.io.atomic import write_text
    from graspkit.io.jacquard import format_grasps_txt

    n_pos = n_dropped = 0
    for key, value in _ordered(task, labels):
        stem = task.stem(key)
        for src in sorted(stem.parent.glob(f"{stem.name}_*")):
            if src.is_file() and src.name != f"{stem.name}_grasps.txt":
                _link(src, out / Path(key).parent / src.name)
        pos = _grasps([r for r in value["rects"] if r["positive"]])
        n_pos += len(pos)
        n_dropped += sum(not r["positive"] for r in value["rects"])
        write_text(out / f"{key}_grasps.txt", format_grasps_txt(pos))
    return {"items": len(_ordered(task, labels)), "positives": n_pos, "negatives_left_out": n_dropped}


def _points(task: PointsTask, labels: dict[str, Any], out: Path) -> dict[str, Any]:
    from graspkit.io.point_labels import ImageLabels, LabelledPoint, write_point_labels

    images = []
    for key, value in _ordered(task, labels):
        rec = task.records[key]
        pts = [LabelledPoint(p["x"], p["y"], p["type"], p.get("radius")) for p in value["points"]]
        cen = [LabelledPoint(p["x"], p["y"], p["type"], p.get("radius")) for p in value.get("centres", [])]
        images.append(ImageLabels(rec.file, rec.width, rec.height, pts, cen, dict(rec.meta)))
        _link(task._file(key), out / key)
    write_point_labels(out, task.dataset.classes, images, task.dataset.centre_classes or None)
    return {"items": len(images), "points": sum(len(i.points) for i in images),
            "centres": sum(len(i.centres) for i in images)}


def _grasps(rects: list[dict[str, Any]]):
    from graspkit.geometry import Grasps

    if not rects:
        return Grasps.empty()
    return Grasps.from_arrays(*([r[k] for r in rects] for k in ("x", "y", "angle", "opening", "jaw")))


WRITERS = {"verify-labels": _verify_labels, "cornell": _cornell, "jacquard": _jacquard, "points": _points}
