"""Bundles are written as a whole and checked on load: a manifest of SHA-256s, no stale ONNX, and
a kill -9 in the middle of a save leaves the old bundle or the new one, never a mix."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import torch
from torch import nn

from graspkit.io.atomic import MANIFEST, sha256_file
from graspkit.io.errors import DataFormatError
from graspkit.nn.bundle import (CONFIG, WEIGHTS, derived_file_is_current, load_bundle, make_config,
                                register_architecture, save_bundle, update_bundle)


@register_architecture("test.integrity_net")
class Net(nn.Module):
    def __init__(self, width: int = 4) -> None:
        super().__init__()
        self.lin = nn.Linear(3, width)

    def forward(self, x):
        return self.lin(x)


def _net(value: float, width: int = 4) -> Net:
    m = Net(width)
    with torch.no_grad():
        for p in m.parameters():
            p.fill_(value)
    return m


def _save(path, value, **kw):
    return save_bundle(path, _net(value), make_config("test.integrity_net", {"width": 4},
                                                      metrics={"value": value}), f"# {value}", **kw)


def test_manifest_lists_every_file_with_its_sha256(tmp_path):
    _save(tmp_path / "b", 1.0, extras={"split.json": {"train": [1, 2]}})
    files = json.loads((tmp_path / "b" / MANIFEST).read_text())["files"]
    assert set(files) == {WEIGHTS, CONFIG, "card.md", "split.json"}
    for name, info in files.items():
        assert info["sha256"] == sha256_file(tmp_path / "b" / name)  # a second hashing, independently
        assert info["bytes"] == (tmp_path / "b" / name).stat().st_size


@pytest.mark.parametrize("damage", ["flip", "truncate", "edit_config", "remove"])
def test_a_damaged_bundle_is_refused_naming_the_file(tmp_path, damage):
    _save(tmp_path / "b", 1.0)
    w, c = tmp_path / "b" / WEIGHTS, tmp_path / "b" / CONFIG
    if damage == "flip":  # one bit in the weights' data: safetensors itself would load it
        data = bytearray(w.read_bytes())
        data[-3] ^= 0x10
        w.write_bytes(bytes(data))
        bad = WEIGHTS
    elif damage == "truncate":
        w.write_bytes(w.read_bytes()[:-8])
        bad = WEIGHTS
    elif damage == "edit_config":
        cfg = json.loads(c.read_text())
        cfg["metrics"]["value"] = 2.0
        c.write_text(json.dumps(cfg))
        bad = CONFIG
    else:
        (tmp_path / "b" / "card.md").unlink()
        bad = "card.md"
    with pytest.raises(DataFormatError, match=bad):
        load_bundle(tmp_path / "b")


def test_retraining_drops_the_old_onnx_and_keeps_other_things(tmp_path):
    _save(tmp_path / "b", 1.0)
    update_bundle(tmp_path / "b", {"model.onnx": b"old export"},
                  derived={"model.onnx": {"from_weights": sha256_file(tmp_path / "b" / WEIGHTS)}})
    assert derived_file_is_current(tmp_path / "b", "model.onnx")
    (tmp_path / "b" / "checkpoints").mkdir()
    (tmp_path / "b" / "checkpoints" / "last.txt").write_text("resume state")
    _save(tmp_path / "b", 2.0)  # retrained into the same folder
    assert not (tmp_path / "b" / "model.onnx").exists()  # the old network's export is gone
    assert (tmp_path / "b" / "checkpoints" / "last.txt").read_text() == "resume state"
    assert load_bundle(tmp_path / "b").config["metrics"]["value"] == 2.0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_an_export_from_other_weights_is_not_current(tmp_path):
    _save(tmp_path / "b", 1.0)
    update_bundle(tmp_path / "b", {"model.onnx": b"export of other weights"},
                  derived={"model.onnx": {"from_weights": "0" * 64}})
    assert not derived_file_is_current(tmp_path / "b", "model.onnx")
    update_bundle(tmp_path / "b", {"notes.txt": "kept"})  # an update keeps the record of what it was made from
    assert not derived_file_is_current(tmp_path / "b", "model.onnx")
    assert load_bundle(tmp_path / "b").model.lin.weight[0, 0].item() == 1.0


def test_the_grasp_default_onnx_is_recorded_as_made_from_its_weights():
    from graspkit.nn.bundle import packaged_model

    assert derived_file_is_current(packaged_model("grasp-default"), "model.onnx")


WRITER = textwrap.dedent("""
    import sys, torch
    sys.path.insert(0, {tests!r})
    from test_bundle_integrity import _save
    i = 0
    print("ready", flush=True)
    while True:
        i += 1
        _save({path!r}, float(i % 2 + 1))
""")


@pytest.mark.slow
def test_kill_9_during_saves_leaves_the_old_or_the_new_bundle(tmp_path):
    """A process saves bundles of weights 1 and 2 in turn into one folder; kill -9 at random
    moments; each time the folder must load (recovering an interrupted swap) with weights and
    config of one and the same save."""
    path = tmp_path / "b"
    _save(path, 1.0)
    rng = np.random.default_rng(0)
    code = WRITER.format(tests=os.path.dirname(__file__), path=str(path))
    seen = set()
    for _ in range(12):
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(float(rng.uniform(0.05, 0.6)))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        b = load_bundle(path)
        value = b.config["metrics"]["value"]
        assert value in (1.0, 2.0)
        assert torch.all(b.model.lin.weight == value), "weights of one save, config of another"
        assert b.card.startswith(f"# {value}")
        seen.add(value)
    # what the killed writers left beside it is theirs: recent temporary folders stay (a writer may
    # still be at work), set-aside old versions go with the next save
    _save(path, 1.0)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".b.old-")]


TRAINER = textwrap.dedent("""
    import sys, time, torch
    sys.path.insert(0, {tests!r})
    import test_nn_bundle_train as t
    from graspkit.nn import train as train_mod
    from graspkit.nn.bundle import make_config, save_bundle
    real_save = train_mod.save_checkpoint
    def slow_save(*a, **k):  # the window a kill can fall into: a checkpoint being written
        print("saving", flush=True)  # the test counts these to kill inside training, under any load
        time.sleep(0.02)
        return real_save(*a, **k)
    train_mod.save_checkpoint = slow_save
    print("ready", flush=True)
    model, res = t.run_fit(120, ckpt={ckpt!r}, resume=True)
    save_bundle({out!r}, model, make_config("test.linear", {{}}, metrics={{"epochs": len(res.history)}}), "# fit")
""")


@pytest.mark.slow
def test_kill_9_during_training_then_resume_gives_the_uninterrupted_model(tmp_path):
    """Training is killed (-9) at random moments, then resumed from its checkpoint, until it ends:
    every checkpoint left behind loads whole, and the final weights are those of a run that was
    never interrupted (the resume is bit-for-bit)."""
    from graspkit.nn.checkpoint import load_checkpoint

    sys.path.insert(0, os.path.dirname(__file__))
    import test_nn_bundle_train as t

    straight, _ = t.run_fit(120)
    ckpt, out = tmp_path / "ckpt", tmp_path / "model"
    code = TRAINER.format(tests=os.path.dirname(__file__), ckpt=str(ckpt), out=str(out))
    rng = np.random.default_rng(1)
    resumed_from = []
    for attempt in range(4):  # three kills at random moments, then a run to the end
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        if attempt == 3:
            assert proc.wait(timeout=300) == 0
            break
        # kill after a random number of checkpoint saves have begun, a random moment later (inside
        # or just after that save): counted from the trainer's output, not timed, so that a loaded
        # machine cannot make every kill fall before training starts or after it ends
        for _ in range(int(rng.integers(2, 25))):
            assert proc.stdout.readline().strip() == "saving", "the trainer ended before the kill"
        time.sleep(float(rng.uniform(0.0, 0.04)))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if (ckpt / "last").exists():
            meta = load_checkpoint(ckpt / "last", t.linear())  # whole: its manifest holds
            resumed_from.append(meta["epoch"])
    assert resumed_from and resumed_from[-1] < 120, "no kill fell inside training: the test tested nothing"
    final = load_bundle(out)
    assert final.config["metrics"]["epochs"] == 120
    torch.testing.assert_close(final.model.weight, straight.weight, rtol=0, atol=0)
