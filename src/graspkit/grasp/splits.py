"""Image-wise and object-wise splits, chosen by name and reproducible by seed.

Image-wise (``image``): views are shuffled individually, so test images show objects seen in
training (in other poses). Object-wise (``object``): whole objects are held out, so every view
of a test object is unseen. The paper splits Jacquard 8:1:1 both ways.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import TypeVar

import numpy as np

log = logging.getLogger(__name__)

SPLIT_KINDS = ("image", "object")
PARTS = ("train", "val", "test")
DEFAULT_FRACTIONS = (0.8, 0.1, 0.1)
T = TypeVar("T")


def _cut(n: int, fractions: Sequence[float]) -> list[int]:
    """Boundaries of ``len(fractions)`` consecutive parts of ``n`` items (every part gets >= 1 when n allows)."""
    f = np.asarray(fractions, dtype=np.float64)
    if f.ndim != 1 or len(f) != 3 or np.any(f < 0) or not np.isclose(f.sum(), 1.0):
        raise ValueError(f"fractions must be 3 non-negative numbers summing to 1, got {list(fractions)}")
    counts = np.floor(f * n).astype(int)
    for i in np.argsort(-(f * n - counts)):  # largest remainders first
        if counts.sum() >= n:
            break
        counts[i] += 1
    if n >= 3:  # never leave a non-empty fraction without items
        for i in range(3):
            if f[i] > 0 and counts[i] == 0:
                counts[int(np.argmax(counts))] -= 1
                counts[i] = 1
    return np.cumsum(counts).tolist()


def split(items: Sequence[T], kind: str, seed: int = 0, fractions: Sequence[float] = DEFAULT_FRACTIONS,
          key=lambda item: item.object_id, keep: Mapping[str, str] | None = None) -> dict[str, list[T]]:
    """Split ``items`` into ``train``/``val``/``test`` by ``kind`` (``image`` or ``object``).

    ``key(item)`` gives the object id for object-wise splits. Items keep their input order inside
    each part; the same ``(items, kind, seed, fractions)`` always gives the same split.

    ``keep`` (object-wise only) maps object ids to the part they must stay in: the split of a model
    being fine-tuned, so that none of its test objects reaches training. The objects it does not
    name are split among themselves by the rule above; with every object named, the result is that
    split itself.
    """
    if kind not in SPLIT_KINDS:
        raise ValueError(f"split kind must be one of {SPLIT_KINDS}, got {kind!r}")
    if keep:
        if kind != "object":
            raise ValueError("a kept split (keep=...) is object-wise only")
        bad = sorted({p for p in keep.values() if p not in PARTS})
        if bad:
            raise ValueError(f"kept split: parts must be {', '.join(PARTS)}, got {bad}")
        new = [it for it in items if key(it) not in keep]
        parts = split(new, kind, seed, fractions, key) if new else {name: [] for name in PARTS}
        part_of = {id(it): name for name, members in parts.items() for it in members}
        return {name: [it for it in items if keep.get(key(it), part_of.get(id(it))) == name] for name in PARTS}
    rng = np.random.default_rng(seed)
    if kind == "image":
        order = rng.permutation(len(items))
        b = _cut(len(items), fractions)
        part_of = np.empty(len(items), dtype=int)
        part_of[order[:b[0]]], part_of[order[b[0]:b[1]]], part_of[order[b[1]:]] = 0, 1, 2
    else:
        objects = sorted({key(it) for it in items})
        if len(objects) < 3:
            log.warning("object-wise split of only %d objects", len(objects))
        order = rng.permutation(len(objects))
        b = _cut(len(objects), fractions)
        obj_part = {}
        for rank, idx in enumerate(order):
            obj_part[objects[idx]] = 0 if rank < b[0] else 1 if rank < b[1] else 2
        part_of = np.array([obj_part[key(it)] for it in items], dtype=int)
    return {name: [it for it, p in zip(items, part_of) if p == i] for i, name in enumerate(PARTS)}


def select(items: Sequence[T], part: str, kind: str = "object", seed: int = 0,
           fractions: Sequence[float] = DEFAULT_FRACTIONS) -> list[T]:
    """One part (``train``/``val``/``test``) of :func:`split`, or everything for ``all``."""
    if part == "all":
        return list(items)
    if part not in PARTS:
        raise ValueError(f"split must be one of all, {', '.join(PARTS)}; got {part!r}")
    return split(items, kind, seed, fractions)[part]
