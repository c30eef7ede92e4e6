"""Training on several processes (one machine or many) under ``torchrun``: the one place that knows.

``torchrun`` starts one process per device and tells each who it is through the environment
(``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``/``MASTER_PORT``); this module reads those
variables and nothing else decides whether a run is distributed. Without them (a plain ``python``
or ``graspkit`` process) every function here is a no-op and training is exactly single-process.

Under ``torchrun`` :func:`graspkit.nn.train.fit` joins the process group (gloo on CPU, nccl on CUDA),
wraps the model in :class:`torch.nn.parallel.DistributedDataParallel` (gradients averaged over the
processes) and keeps checkpoints, validation and logging on rank 0. Jobs shard their epoch with
:func:`shard_batches`: the batch size a job is given stays the *global* batch (samples per optimiser
step), split evenly over the processes, so the same command with the same options optimises the same
way on one process or eight, only faster.

The functions that only read the environment import neither torch nor torch.distributed, so the CLI
can ask :func:`is_main` without paying for torch.
"""

from __future__ import annotations

import atexit
import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np
    import torch


# who this process is: read from torchrun's environment by graspkit.runtime (the bottom layer, so
# that the console can ask too), re-exported here beside the collective operations
from graspkit.runtime import is_distributed, is_main, local_rank, rank, world_size  # noqa: E402,F401


def setup(device: "torch.device | str | None" = None) -> bool:
    """Join the process group once (idempotent); True when distributed.

    The backend follows the device the model lives on: nccl for CUDA, gloo otherwise.
    """
    if not is_distributed():
        return False
    import torch
    import torch.distributed as dist

    if dist.is_initialized():
        return True
    cuda = device is not None and torch.device(device).type == "cuda"
    if cuda:
        torch.cuda.set_device(torch.device(device).index if torch.device(device).index is not None else local_rank())
    dist.init_process_group(backend="nccl" if cuda else "gloo")
    atexit.register(_teardown)
    return True


def _teardown() -> None:
    import torch.distributed as dist

    if dist.is_initialized():
        dist.destroy_process_group()


def active() -> bool:
    """True once :func:`setup` joined a process group of more than one process."""
    if not is_distributed():
        return False
    import torch.distributed as dist

    return dist.is_available() and dist.is_initialized()


def barrier() -> None:
    """Wait for every process (no-op when not distributed)."""
    if active():
        import torch.distributed as dist

        dist.barrier()


def broadcast_object(obj: Any, src: int = 0) -> Any:
    """``obj`` of rank ``src`` on every process (returned unchanged when not distributed)."""
    if not active():
        return obj
    import torch.distributed as dist

    box = [obj]
    dist.broadcast_object_list(box, src=src)
    return box[0]


def shard_batches(order: "np.ndarray", batch_size: int, drop_last: bool = False) -> "list[np.ndarray]":
    """This process's batches of sample indices for one epoch whose global order is ``order``.

    ``batch_size`` is the global batch. Single-process: ``order`` cut into consecutive batches (the
    last one shorter unless ``drop_last``). Distributed: :class:`torch.utils.data.DistributedSampler`
    (no shuffling of its own, ``order`` is already the epoch's permutation) deals ``order`` out
    round-robin, padding by repetition so that every process has as many samples; each process then
    cuts its share into batches of ``batch_size / world_size``. Step ``k`` of all processes together
    thus covers exactly the samples of the single-process batch ``k`` (``order[k*B:(k+1)*B]``) when
    ``len(order)`` is a multiple of ``B``; every process takes the same number of steps, as the
    gradient all-reduce of DistributedDataParallel needs.
    """
    import numpy as np

    order = np.asarray(order)
    if drop_last:
        order = order[:len(order) // batch_size * batch_size]
    if not is_distributed():
        return [order[i:i + batch_size] for i in range(0, len(order), batch_size)]
    from torch.utils.data import DistributedSampler

    w = world_size()
    if batch_size % w:
        raise ValueError(f"batch size {batch_size} must be a multiple of the {w} processes (it is the global batch)")
    per = batch_size // w
    mine = order[list(DistributedSampler(range(len(order)), num_replicas=w, rank=rank(), shuffle=False))]
    return [mine[i:i + per] for i in range(0, len(mine), per)]


def per_process_batch(batch_size: int) -> int:
    """The share of a global ``batch_size`` that this process draws (``batch_size`` when single)."""
    w = world_size()
    if batch_size % w:
        raise ValueError(f"batch size {batch_size} must be a multiple of the {w} processes (it is the global batch)")
    return batch_size // w


def process_rng(rng: "np.random.Generator", *seed: int) -> "np.random.Generator":
    """The generator for draws that must differ between processes (augmentation).

    Single-process: ``rng`` itself, so the draws are those of a plain run. Distributed: a generator
    seeded with ``seed`` and the rank (otherwise every process would augment its share alike).
    """
    if not is_distributed():
        return rng
    import numpy as np

    return np.random.default_rng([*seed, rank()])


def process_device(device: "torch.device | str") -> "torch.device":
    """``device`` for this process: a bare ``cuda`` becomes ``cuda:LOCAL_RANK`` under torchrun."""
    import torch

    device = torch.device(device)
    if is_distributed() and device.type == "cuda" and device.index is None:
        return torch.device("cuda", local_rank())
    return device


__all__ = ["active", "barrier", "broadcast_object", "is_distributed", "is_main", "local_rank", "per_process_batch",
           "process_device", "process_rng", "rank", "setup", "shard_batches", "world_size"]
