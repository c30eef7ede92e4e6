"""Training checkpoints for resuming after an interruption, without pickle.

A checkpoint is a folder with ``state.safetensors`` (model weights, optimizer tensors, RNG states)
and ``state.json`` (epoch, step, best metric, optimizer hyper-parameters, anything JSON-able the
trainer wants back). Both are written atomically, weights first, so a crash mid-write leaves the
previous checkpoint readable.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from graspkit.io.atomic import atomic_path, write_json
from graspkit.io.errors import DataFormatError

TENSORS = "state.safetensors"
META = "state.json"


def save_checkpoint(path: str | Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer | None,
                    meta: dict[str, Any]) -> Path:
    from safetensors.torch import save_file

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    tensors = {f"model/{k}": v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    tensors["rng/torch"] = torch.get_rng_state()
    opt_meta: dict[str, Any] = {}
    if optimizer is not None:
        sd = optimizer.state_dict()
        scalars: dict[str, dict[str, Any]] = {}
        for pid, st in sd["state"].items():
            for name, value in st.items():
                if torch.is_tensor(value):
                    tensors[f"optim/{pid}/{name}"] = value.detach().cpu().contiguous()
                else:
                    scalars.setdefault(str(pid), {})[name] = value
        opt_meta = {"param_groups": sd["param_groups"], "scalars": scalars}
    with atomic_path(path / TENSORS) as tmp:
        save_file(tensors, str(tmp))
    write_json(path / META, {"meta": meta, "optimizer": opt_meta})
    return path


def load_checkpoint(path: str | Path, model: torch.nn.Module,
                    optimizer: torch.optim.Optimizer | None = None) -> dict[str, Any]:
    """Restore ``model`` (and ``optimizer``) in place; return the saved ``meta``."""
    from safetensors.torch import load_file

    path = Path(path)
    if not (path / TENSORS).is_file() or not (path / META).is_file():
        raise DataFormatError(f"not a checkpoint (expected {TENSORS} and {META})", path=path)
    tensors = load_file(str(path / TENSORS))
    from graspkit.io.jsonfile import read_json_file

    saved = read_json_file(path / META, "checkpoint state")
    device = next(iter(model.state_dict().values())).device if model.state_dict() else "cpu"
    model.load_state_dict({k[6:]: v.to(device) for k, v in tensors.items() if k.startswith("model/")})
    torch.set_rng_state(tensors["rng/torch"])
    if optimizer is not None and saved["optimizer"]:
        state: dict[int, dict[str, Any]] = {}
        for key, value in tensors.items():
            if key.startswith("optim/"):
                _, pid, name = key.split("/", 2)
                state.setdefault(int(pid), {})[name] = value.to(device)
        for pid, scal in saved["optimizer"]["scalars"].items():
            state.setdefault(int(pid), {}).update(scal)
        optimizer.load_state_dict({"state": state, "param_groups": saved["optimizer"]["param_groups"]})
    return saved["meta"]
