"""Atomic file writes: write a temporary file beside the target, then rename it into place.

A reader never sees a half-written file, and an interrupted run leaves the old file intact.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    For writers that insist on a file name (``cv2.imwrite``, ``safetensors.save_file``, ...). The
    temporary name keeps the target's suffix, since some writers choose the format by it.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or target.suffix or ".tmp",
                               dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; a written file gets the usual mode
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n")


# ---- folders written as a whole, with a manifest --------------------------------------------------

MANIFEST = "manifest.json"


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def sha256_file(path: str | os.PathLike) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_manifest(folder: str | os.PathLike, derived: dict[str, dict[str, str]] | None = None) -> Path:
    """``manifest.json``: the SHA-256 and size of every file in ``folder`` (and, for derived files
    such as an ONNX export, what they were made from). Written atomically, after the files."""
    folder = Path(folder)
    files = {p.name: {"sha256": sha256_file(p), "bytes": p.stat().st_size}
             for p in sorted(folder.iterdir()) if p.is_file() and p.name != MANIFEST and not p.name.startswith(".")}
    for name, info in (derived or {}).items():
        if name in files:
            files[name].update(info)
    return write_json(folder / MANIFEST, {"manifest_version": 1, "files": files})


def read_manifest(folder: str | os.PathLike) -> dict[str, dict[str, Any]] | None:
    """The ``files`` of ``folder``'s manifest, or ``None`` when it has none (a legacy folder)."""
    from graspkit.io.errors import DataFormatError
    from graspkit.io.jsonfile import read_json_file

    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    doc = read_json_file(path, "manifest")
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, dict) or not all(isinstance(v, dict) and isinstance(v.get("sha256"), str)
                                              for v in files.values()):
        raise DataFormatError("expected {'files': {name: {'sha256': ..., 'bytes': ...}}}", path=path, field="files")
    return files


def verify_manifest(folder: str | os.PathLike, required: tuple[str, ...] = ()) -> dict[str, dict[str, Any]] | None:
    """Check every file the manifest lists against its SHA-256 (and that ``required`` ones are listed);
    a missing, changed or truncated file is a :class:`DataFormatError` naming it."""
    from graspkit.io.errors import DataFormatError

    folder = Path(folder)
    files = read_manifest(folder)
    if files is None:
        return None
    for name in required:
        if name not in files:
            raise DataFormatError(f"{name} is not in the manifest", path=folder / MANIFEST, field=name)
    for name, info in files.items():
        path = folder / name
        if not path.is_file():
            raise DataFormatError("listed in manifest.json but missing", path=path)
        if path.stat().st_size != info.get("bytes", path.stat().st_size) or sha256_file(path) != info["sha256"]:
            raise DataFormatError("changed since it was written (SHA-256 differs from manifest.json): "
                                  "a damaged or edited file", path=path)
    return files


def recover_folder(path: str | os.PathLike, clean: bool = False) -> None:
    """Undo an :func:`atomic_folder` swap that a crash interrupted: a missing ``path`` with its
    previous version set aside gets that version back. ``clean`` (what a writer does) also removes
    what crashed writers left: set-aside versions and temporary folders over an hour old (younger
    ones may belong to a writer still at work)."""
    import shutil

    target = Path(path)
    if not target.parent.is_dir():
        return
    old = sorted(target.parent.glob(f".{target.name}.old-*"))
    if not target.exists() and old:
        os.replace(old.pop(), target)
    if clean:
        cutoff = time.time() - 3600
        stale = [*old, *(p for p in target.parent.glob(f".{target.name}.new-*") if p.stat().st_mtime < cutoff)]
        for p in stale:
            shutil.rmtree(p, ignore_errors=True)


@contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``path``; on success it replaces ``path`` as a whole.

    Files are fsynced, the folder renamed into place and the parent fsynced, so after a crash a
    reader finds either the old folder or the new one, never a mix (:func:`recover_folder` puts
    the old one back if the crash fell between the two renames).
    """
    import shutil

    target = Path(path)
    if target.exists() and not target.is_dir():
        raise FileExistsError(f"{target}: exists and is not a folder")
    target.parent.mkdir(parents=True, exist_ok=True)
    recover_folder(target, clean=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    try:
        yield tmp
        for p in tmp.iterdir():
            if p.is_file():  # sub-folders are kept hard links of files already on disk
                with open(p, "rb") as f:
                    os.fsync(f.fileno())
        os.chmod(tmp, 0o777 & ~_umask())
        _fsync_dir(tmp)
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
            old.rmdir()  # a unique name for the old folder (one folder cannot replace a non-empty one)
            os.replace(target, old)
            os.replace(tmp, target)
            _fsync_dir(target.parent)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
            _fsync_dir(target.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
