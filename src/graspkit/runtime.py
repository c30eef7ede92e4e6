"""Run-time choices shared by every job: device, seeds, progress reporting.

Library code calls :func:`track` around long loops; it shows a progress bar only once the CLI has
called :func:`enable_progress`, so that importing or calling graspkit from Python stays silent.
"""

from __future__ import annotations

import logging
import os as _os
import random
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

if TYPE_CHECKING:
    import torch

log = logging.getLogger(__name__)
T = TypeVar("T")

DEVICES = ("auto", "cpu", "cuda")
_progress_enabled = False
_progress: Any = None  # the rich Progress of the CLI, when enabled


def resolve_device(device: str = "auto") -> "torch.device":
    """Map ``auto|cpu|cuda[:N]`` to a torch device; ``auto`` takes CUDA when present."""
    import torch

    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cpu" or device.startswith("cuda"):
        if device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError(f"device {device!r} was asked for, but CUDA is not available here")
        return torch.device(device)
    raise ValueError(f"device must be one of {DEVICES} (or cuda:N), got {device!r}")


# ---- who this process is under torchrun (environment only: no torch import) ---------------------

def world_size() -> int:
    """Processes taking part (``WORLD_SIZE``; 1 when not launched by ``torchrun``)."""
    return int(_os.environ.get("WORLD_SIZE", "1") or 1)


def rank() -> int:
    """This process's global rank (``RANK``; 0 when not launched by ``torchrun``)."""
    return int(_os.environ.get("RANK", "0") or 0)


def local_rank() -> int:
    """This process's rank on its machine (``LOCAL_RANK``): the CUDA device it uses."""
    return int(_os.environ.get("LOCAL_RANK", "0") or 0)


def is_distributed() -> bool:
    """True when launched by ``torchrun`` with more than one process."""
    return world_size() > 1


def is_main() -> bool:
    """True on the process that writes files, logs and prints (rank 0, or the only process)."""
    return rank() == 0



def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python, NumPy and (when imported) torch; return a NumPy generator for the caller."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    import sys

    if "torch" in sys.modules:
        import torch

        torch.manual_seed(seed)
    return np.random.default_rng(seed)


def enable_progress(progress: Any) -> None:
    """Route :func:`track` to ``progress`` (a started ``rich.progress.Progress``)."""
    global _progress_enabled, _progress
    _progress_enabled, _progress = progress is not None, progress


def track(items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
    """Iterate over ``items``, advancing a progress bar when the CLI enabled one."""
    if not _progress_enabled:
        yield from items
        return
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    task = _progress.add_task(description, total=total)
    try:
        for item in items:
            yield item
            _progress.advance(task)
    finally:
        _progress.remove_task(task)


@contextmanager
def torch_threads(n: int | None):
    """Temporarily set torch's intra-op thread count (``None`` keeps it)."""
    import torch

    old = torch.get_num_threads()
    if n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)
