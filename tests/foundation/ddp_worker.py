"""A tiny training run for test_distributed.py: launched by torchrun (2 processes) or called once.

``python -m torch.distributed.run --nproc-per-node 2 ddp_worker.py OUT EPOCHS [--ckpt DIR] [--resume]``
trains a small MLP with SGD on a synthetic regression set through :func:`graspkit.nn.train.fit`,
sharding each epoch with :func:`graspkit.nn.distributed.shard_batches`, and writes
``OUT/weights-rank<R>.pt`` and ``OUT/seen-rank<R>.json`` (its batches; every rank), ``OUT/history.json`` and a marker per rank that wrote a
checkpoint (``OUT/saved-by-rank<R>``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from graspkit.nn import distributed as dist
from graspkit.nn import train as train_module

N, GLOBAL_BATCH = 32, 8
X = torch.randn(N, 5, generator=torch.Generator().manual_seed(0))
Y = torch.sin(X @ torch.tensor([[1.0], [-2.0], [0.5], [0.0], [1.5]])) + 0.1


SEEN: dict[int, list[list[int]]] = {}  # epoch -> the index batches this process trained on


def batches(epoch: int):
    order = np.random.default_rng([7, epoch]).permutation(N)  # the same on every process
    mine = dist.shard_batches(order, GLOBAL_BATCH)
    SEEN[epoch] = [b.tolist() for b in mine]
    return [torch.from_numpy(idx) for idx in mine]


def loss_fn(model, idx):
    return nn.functional.mse_loss(model(X[idx]), Y[idx])


def evaluate(model):
    return {"mse": nn.functional.mse_loss(model(X), Y).item()}


def run(out: Path, epochs: int, ckpt: Path | None = None, resume: bool = False) -> nn.Module:
    out.mkdir(parents=True, exist_ok=True)
    real_save = train_module.save_checkpoint

    def recording_save(*args, **kwargs):
        (out / f"saved-by-rank{dist.rank()}").touch()
        return real_save(*args, **kwargs)

    train_module.save_checkpoint = recording_save
    torch.manual_seed(dist.rank() + 3)  # a different init on each rank: DDP must broadcast rank 0's
    if dist.rank() == 0:
        torch.manual_seed(3)
    model = nn.Sequential(nn.Linear(5, 8), nn.Tanh(), nn.Linear(8, 1))
    opt = torch.optim.SGD(model.parameters(), lr=0.1, momentum=0.9)
    try:
        res = train_module.fit(model, opt, batches, loss_fn, evaluate, epochs=epochs, monitor="mse", mode="min",
                               checkpoint_dir=ckpt, resume=resume)
    finally:
        train_module.save_checkpoint = real_save
    torch.save({k: v.clone() for k, v in model.state_dict().items()}, out / f"weights-rank{dist.rank()}.pt")
    (out / f"seen-rank{dist.rank()}.json").write_text(json.dumps(SEEN))
    if dist.is_main():
        (out / "history.json").write_text(json.dumps(res.history))
    return model


if __name__ == "__main__":
    torch.set_num_threads(1)
    args = sys.argv[1:]
    ckpt = Path(args[args.index("--ckpt") + 1]) if "--ckpt" in args else None
    run(Path(args[0]), int(args[1]), ckpt, "--resume" in args)
