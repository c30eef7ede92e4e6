"""The one sample type of the grasp job (defined in :mod:`graspkit.io.grasp_sample`, beside its
readers), and loading a dataset folder by format name."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from graspkit.io.grasp_sample import GraspSample

__all__ = ["FORMATS", "GraspSample", "SampleRef", "find_samples", "find_unlabelled", "split_folders", "split_record",
           "bundle_seen_objects", "seen_objects", "read_split_record", "kept_split", "SPLIT_FILE"]

FORMATS = ("cornell", "jacquard")


@dataclass(frozen=True)
class SampleRef:
    """A sample on disk, loadable on demand (datasets are too big to hold in memory)."""

    format: str
    files: object  # CornellFiles | JacquardFiles
    name: str
    object_id: str
    depth: str = "perfect"

    def load(self) -> GraspSample:
        if self.format == "cornell":
            from graspkit.io.cornell import read_cornell

            return read_cornell(self.files)  # type: ignore[arg-type]
        from graspkit.io.jacquard import read_jacquard

        return read_jacquard(self.files, depth=self.depth)  # type: ignore[arg-type]


def find_samples(root: str | Path, format: str, depth: str = "perfect") -> list[SampleRef]:
    """All samples of a dataset folder (flat or nested) in a stable order.

    Cornell has no object ids in its image files, so each image is its own object there (an
    object-wise split of Cornell then equals an image-wise one; the log says so).
    """
    if format == "cornell":
        from graspkit.io.cornell import find_cornell

        refs = [SampleRef("cornell", f, f.name, f.name) for f in find_cornell(root)]
    elif format == "jacquard":
        from graspkit.io.jacquard import find_jacquard

        refs = [SampleRef("jacquard", f, f.name, f.object_id, depth) for f in find_jacquard(root)]
    else:
        raise ValueError(f"format must be one of {FORMATS}, got {format!r}")
    if not refs:
        raise FileNotFoundError(f"{root}: no {format} samples found (looked in sub-folders too)")
    return refs


def find_unlabelled(root: str | Path, format: str) -> list[dict]:
    """Images of a dataset folder that :func:`find_samples` leaves out because their label file is
    missing: ``{"path", "reason"}`` each, for evaluations to count and report."""
    if format == "cornell":
        from graspkit.io.cornell import find_unlabelled_cornell as find
    else:
        from graspkit.io.jacquard import find_unlabelled_jacquard as find
    return [{"path": str(p), "reason": reason} for p, reason in find(root)]


def split_folders(folders, format: str, depth: str = "perfect", kind: str = "object",
                  seed: int = 0, keep: dict[str, str] | None = None) -> dict[str, list[SampleRef]]:
    """The ``train``/``val``/``test`` split of the samples of several folders, made over their union:
    the split ``grasp train`` trains on, for benchmarks that must recompute it. ``keep``: object ids
    that stay in a given part (a fine-tuned model's base split, :func:`kept_split`)."""
    from graspkit.grasp.splits import split

    return split([r for d in folders for r in find_samples(d, format, depth=depth)], kind, seed, keep=keep)


SPLIT_FILE = "split.json"  # in a bundle trained by `grasp train`: the object ids of each part


def split_record(parts: dict[str, list[SampleRef]], kind: str, seed: int, folders,
                 seen_before: set[str] | None = None) -> dict:
    """What a split held, to store with the model it trained: per part the number of samples and
    the sorted object ids, so that "unseen by this model" needs neither the data nor the code that
    made it (an object-wise split shuffles the sorted ids: one changed id moves every assignment).
    ``seen_before``: the objects the model had seen before this training (a fine-tuned model's base:
    its train and val objects, its own ``seen_before`` included), which stay seen."""
    record = {"kind": kind, "seed": seed, "folders": [str(d) for d in folders],
              "samples": {k: len(v) for k, v in parts.items()},
              "objects": {k: sorted({r.object_id for r in v}) for k, v in parts.items()}}
    if seen_before:
        record["seen_before"] = sorted(seen_before)
    return record


def read_split_record(bundle: str | Path) -> dict | None:
    """A bundle's ``split.json`` checked (``kind``, ``objects`` per part, optional ``seen_before``), or
    ``None`` when the bundle has none (bundles from before it)."""
    import json

    from graspkit.io.errors import DataFormatError

    path = Path(bundle) / SPLIT_FILE
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        kind, objects = record["kind"], record["objects"]
        ids = {part: [str(o) for o in objects[part]] for part in ("train", "val", "test")}
        before = [str(o) for o in record.get("seen_before", [])]
    except (ValueError, KeyError, TypeError) as exc:
        raise DataFormatError(f"expected {{kind, objects: {{train, val, test}}}} ({exc})", path=path) from None
    return {**record, "kind": kind, "objects": ids, "seen_before": before}


def kept_split(bundle: str | Path) -> tuple[dict[str, str], set[str]]:
    """For fine-tuning from ``bundle``: the part each object of its object-wise split must stay in, and
    every object it has seen (train and val, with what it had seen before). Empty for a bundle
    without a stored split or with an image-wise one (nothing to keep)."""
    record = read_split_record(bundle)
    if record is None or record["kind"] != "object":
        return {}, set()
    keep = {o: part for part, ids in record["objects"].items() for o in ids}
    return keep, _seen_in(record)


def _seen_in(record: dict) -> set[str]:
    """What a checked split record's model has seen: its train and val objects and ``seen_before``."""
    return {o for part in ("train", "val") for o in record["objects"][part]} | set(record["seen_before"])


def bundle_seen_objects(bundle: str | Path) -> set[str]:
    """Object ids in the ``train`` and ``val`` parts of the object-wise split a bundle was trained
    on: from its ``split.json``, else recomputed from the folders its config names."""
    from graspkit.nn.bundle import read_config

    def object_wise(kind) -> None:
        if kind != "object":
            raise ValueError(f"{bundle}: trained with an {kind}-wise split, so it has no unseen objects; "
                             "object-wise models only")

    record = read_split_record(bundle)
    if record is None:
        t = read_config(bundle)["training"]
        object_wise(t.get("split_by"))
        return seen_objects(t["data"], t["format"], t["depth"], t["seed"])
    object_wise(record["kind"])
    return _seen_in(record)


def seen_objects(folders, format: str = "jacquard", depth: str = "stereo", seed: int = 0) -> set[str]:
    """Object ids in the ``train`` and ``val`` parts of the object-wise :func:`split_folders`: what a
    model trained on ``folders`` has seen. Benchmarks keep only views whose object is not in it."""
    parts = split_folders(folders, format, depth, "object", seed)
    return {r.object_id for part in ("train", "val") for r in parts[part]}
