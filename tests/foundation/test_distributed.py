"""Training under torchrun: 2 CPU processes (gloo) give the weights of one process with the same
global batch, shard every epoch without overlap, resume, and only rank 0 writes checkpoints."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import graspkit

WORKER = Path(__file__).with_name("ddp_worker.py")
pytestmark = pytest.mark.slow


def _torchrun(*args) -> None:
    src = str(Path(graspkit.__file__).resolve().parents[1])
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK", "MASTER_ADDR",
                                                              "MASTER_PORT")}
    env.update(OMP_NUM_THREADS="1", PYTHONPATH=os.pathsep.join([src, env.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2", str(WORKER),
           *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]


def _single(out: Path, epochs: int) -> dict:
    spec = importlib.util.spec_from_file_location("ddp_worker", WORKER)
    worker = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(worker)
    worker.run(out, epochs)
    return torch.load(out / "weights-rank0.pt")


def _weights(out: Path, rank: int) -> dict:
    return torch.load(out / f"weights-rank{rank}.pt")


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> Path:
    """4 epochs on 2 processes, uninterrupted."""
    out = tmp_path_factory.mktemp("ddp") / "straight"
    _torchrun(out, 4)
    return out


def test_two_processes_match_one_with_the_same_global_batch(tmp_path, straight):
    single = _single(tmp_path / "single", 4)
    w0, w1 = _weights(straight, 0), _weights(straight, 1)
    for k, v in single.items():
        torch.testing.assert_close(w0[k], w1[k], rtol=0, atol=0)  # every process ends with the same weights
        torch.testing.assert_close(w0[k], v, rtol=0, atol=1e-5)   # and they are those of one process
        assert not torch.equal(v, _initial(k))  # (it did train)
    # each epoch is dealt out without overlap: step k of both ranks = the single run's batch k
    seen = [json.loads((straight / f"seen-rank{r}.json").read_text()) for r in (0, 1)]
    one = json.loads((tmp_path / "single" / "seen-rank0.json").read_text())
    for epoch in one:
        assert len(seen[0][epoch]) == len(seen[1][epoch]) == len(one[epoch]) == 4
        for a, b, whole in zip(seen[0][epoch], seen[1][epoch], one[epoch]):
            assert len(a) == len(b) == 4 and not set(a) & set(b) and sorted(a + b) == sorted(whole)
    h_ddp = json.loads((straight / "history.json").read_text())
    h_one = json.loads((tmp_path / "single" / "history.json").read_text())
    np.testing.assert_allclose([h["loss"] for h in h_ddp], [h["loss"] for h in h_one], rtol=1e-5)


def _initial(key: str) -> torch.Tensor:
    torch.manual_seed(3)
    m = torch.nn.Sequential(torch.nn.Linear(5, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))
    return m.state_dict()[key]


def test_resume_under_ddp_and_only_rank_0_writes(tmp_path, straight):
    ckpt = tmp_path / "ckpt"
    _torchrun(tmp_path / "first", 2, "--ckpt", ckpt)  # "interrupted" after 2 epochs
    assert (ckpt / "last" / "state.json").is_file()
    assert json.loads((ckpt / "last" / "state.json").read_text())["meta"]["epoch"] == 1
    _torchrun(tmp_path / "resumed", 4, "--ckpt", ckpt, "--resume")
    for run in ("first", "resumed"):
        assert sorted(p.name for p in (tmp_path / run).glob("saved-by-rank*")) == ["saved-by-rank0"]
    history = json.loads((tmp_path / "resumed" / "history.json").read_text())
    assert [h["epoch"] for h in history] == [1, 2, 3, 4]
    resumed_epochs = json.loads((tmp_path / "resumed" / "seen-rank1.json").read_text())
    assert sorted(resumed_epochs) == ["2", "3"]  # it trained only the epochs that were left
    uninterrupted = _weights(straight, 0)
    for r in (0, 1):
        for k, v in _weights(tmp_path / "resumed", r).items():
            torch.testing.assert_close(v, uninterrupted[k], rtol=0, atol=1e-6)
