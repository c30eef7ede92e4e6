"""One training loop for every graspkit model: epochs, validation, best checkpoint, resume.

Jobs supply what differs (their batches, their loss, their validation metric); this loop owns the
rest, so that "best checkpoint kept" and "resume after interruption" mean the same thing
everywhere. Validation must run on un-augmented data: the ``evaluate`` callback is given the model
in eval mode under ``torch.no_grad``.

Under ``torchrun`` (see :mod:`graspkit.nn.distributed`) the same loop trains with
DistributedDataParallel: ``loss_fn`` is given the wrapped model (gradients averaged over the
processes), ``train_batches`` must yield this process's share (:func:`~graspkit.nn.distributed.shard_batches`),
and rank 0 alone validates, logs and writes checkpoints; the others receive its metrics, so every
process keeps the same best epoch and ends with the same weights. Every process reads the checkpoint
to resume, so ``checkpoint_dir`` must be visible to all of them (a shared folder across machines).
"""

from __future__ import annotations

import copy
import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from graspkit.nn import distributed as dist
from graspkit.nn.checkpoint import load_checkpoint, save_checkpoint
from graspkit.runtime import track

log = logging.getLogger(__name__)


@dataclass
class FitResult:
    best_metrics: dict[str, float]
    best_epoch: int
    history: list[dict[str, float]] = field(default_factory=list)


def fit(
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    train_batches: Callable[[int], Iterable[Any]],
    loss_fn: Callable[[torch.nn.Module, Any], torch.Tensor],
    evaluate: Callable[[torch.nn.Module], dict[str, float]],
    *,
    epochs: int,
    monitor: str,
    mode: str = "max",
    checkpoint_dir: str | Path | None = None,
    resume: bool = False,
    scheduler: Any = None,
    description: str = "train",
) -> FitResult:
    """Train ``model`` for ``epochs``, keep the weights with the best ``evaluate()[monitor]``.

    ``train_batches(epoch)`` yields batches for one epoch (seed your shuffling with the epoch, so a
    resumed run sees the same order); ``loss_fn(model, batch)`` returns a scalar loss. With
    ``checkpoint_dir`` the state after every epoch goes to ``<dir>/last`` and ``resume=True``
    continues from it. On return the model holds the best weights.
    """
    if mode not in ("max", "min"):
        raise ValueError(f"mode must be 'max' or 'min', got {mode!r}")
    sign = 1.0 if mode == "max" else -1.0
    best_score, best_epoch, best_metrics = -math.inf, -1, {}
    best_state = copy.deepcopy(model.state_dict())
    history: list[dict[str, float]] = []
    start = 0
    last = Path(checkpoint_dir) / "last" if checkpoint_dir else None
    best_ckpt = Path(checkpoint_dir) / "best" if checkpoint_dir else None
    main = dist.is_main()
    if resume and last is not None and (last / "state.json").is_file():
        meta = load_checkpoint(last, model, optimizer)
        start, history = meta["epoch"] + 1, meta["history"]
        best_epoch, best_metrics = meta["best_epoch"], meta["best_metrics"]
        best_score = sign * best_metrics[monitor] if best_metrics else -math.inf
        if scheduler is not None and "scheduler" in meta:
            scheduler.load_state_dict(meta["scheduler"])
        best_holder = copy.deepcopy(model)
        load_checkpoint(best_ckpt, best_holder)
        best_state = copy.deepcopy(best_holder.state_dict())
        if main:
            log.info("resumed at epoch %d (best %s = %s at epoch %d)", start, monitor,
                     best_metrics.get(monitor), best_epoch)
    net = _wrap(model)  # the model itself, or DistributedDataParallel around it under torchrun
    if net is not model and dist.broadcast_object(start) != start:
        raise RuntimeError(f"rank {dist.rank()} would resume at epoch {start + 1}, rank 0 elsewhere: "
                           f"{checkpoint_dir} must be one folder that every process sees")

    for epoch in range(start, epochs):
        net.train()
        total, count = 0.0, 0
        for batch in track(train_batches(epoch), f"{description} epoch {epoch + 1}/{epochs}"):
            optimizer.zero_grad(set_to_none=True)
            loss = loss_fn(net, batch)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"loss became {loss.item()} at epoch {epoch + 1}; lower the learning rate")
            loss.backward()
            optimizer.step()
            total += float(loss.detach())
            count += 1
        if scheduler is not None:
            scheduler.step()
        model.eval()
        if net is not model:
            total, count = _sync_epoch(model, total, count)
        metrics: dict[str, float] = {}
        if main:
            with torch.no_grad():
                metrics = {k: float(v) for k, v in evaluate(model).items()}
        metrics = dist.broadcast_object(metrics)
        if monitor not in metrics:
            raise KeyError(f"evaluate() returned {sorted(metrics)}, but monitor is {monitor!r}")
        broken = sorted(k for k, v in metrics.items() if not math.isfinite(v))
        if broken:  # NaN weights would otherwise be kept, or compared as never better, silently
            raise FloatingPointError(f"validation {', '.join(broken)} became {metrics[broken[0]]} at epoch "
                                     f"{epoch + 1}: the weights diverged; lower the learning rate")
        record = {"epoch": epoch + 1, "loss": total / max(count, 1), **metrics}
        history.append(record)
        if main:
            log.info("epoch %d/%d: loss %.4f, %s", epoch + 1, epochs, record["loss"],
                     ", ".join(f"{k} {v:.4f}" for k, v in metrics.items()))
        if sign * metrics[monitor] > best_score:
            best_score, best_epoch, best_metrics = sign * metrics[monitor], epoch + 1, metrics
            best_state = copy.deepcopy(model.state_dict())
            if best_ckpt is not None and main:
                save_checkpoint(best_ckpt, model, None, {"epoch": epoch})
        if last is not None and main:
            meta = {"epoch": epoch, "history": history, "best_epoch": best_epoch, "best_metrics": best_metrics}
            if scheduler is not None:
                meta["scheduler"] = scheduler.state_dict()
            save_checkpoint(last, model, optimizer, meta)
    dist.barrier()  # the checkpoints are complete wherever fit returns
    model.load_state_dict(best_state)
    model.eval()
    return FitResult(best_metrics=best_metrics, best_epoch=best_epoch, history=history)


def _wrap(model: torch.nn.Module) -> torch.nn.Module:
    """``model`` wrapped in DistributedDataParallel under torchrun (``model`` itself otherwise).

    DDP broadcasts rank 0's parameters and buffers, so every process starts from the same weights
    (those of rank 0's checkpoint when resuming). Processes other than 0 then re-seed torch (dropout)
    from its stream and their rank, so that their random masks differ from rank 0's.
    """
    param = next(iter(model.parameters()), None)
    device = param.device if param is not None else torch.device("cpu")
    if not dist.setup(device):
        return model
    from torch.nn.parallel import DistributedDataParallel

    wrapped = DistributedDataParallel(model, device_ids=[device] if device.type == "cuda" else None)
    if dist.rank():
        torch.manual_seed(int(torch.randint(2**62, (1,))) + dist.rank())
    return wrapped


def _sync_epoch(model: torch.nn.Module, total: float, count: int) -> tuple[float, int]:
    """End of a distributed epoch: rank 0's buffers (batch-norm statistics) everywhere, and the
    loss summed over every process's batches (so the recorded loss is the global mean)."""
    import torch.distributed as tdist

    for buf in model.buffers():
        tdist.broadcast(buf, src=0)
    param = next(iter(model.parameters()), None)
    t = torch.tensor([total, float(count)], dtype=torch.float64,
                     device=param.device if param is not None else "cpu")
    tdist.all_reduce(t)
    return float(t[0]), int(t[1])
