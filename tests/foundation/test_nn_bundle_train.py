"""Model bundles, checkpoints, the shared training loop and ONNX export."""

import json

import numpy as np
import pytest
import torch
from torch import nn

from graspkit.io import DataFormatError
from graspkit.nn.bundle import (CARD, CONFIG, WEIGHTS, build_model, load_bundle, make_config,
                                register_architecture, save_bundle, update_bundle)
from graspkit.nn.export import OnnxModel, export_onnx
from graspkit.nn.train import fit


@register_architecture("test.tiny_net")
class TinyNet(nn.Module):
    def __init__(self, channels: int = 4, classes: int = 2) -> None:
        super().__init__()
        self.conv = nn.Conv2d(1, channels, 3, padding=1)
        self.bn = nn.BatchNorm2d(channels)
        self.head = nn.Linear(channels, classes)

    def forward(self, x):
        h = torch.relu(self.bn(self.conv(x))).mean(dim=(2, 3))
        return {"logits": self.head(h), "features": h}


def trained_tiny(seed=0):
    torch.manual_seed(seed)
    m = TinyNet(channels=3)
    m.train()
    m(torch.randn(8, 1, 6, 6))  # move the batch-norm running statistics off their defaults
    return m.eval()


def test_bundle_round_trip(tmp_path):
    m = trained_tiny()
    cfg = make_config("test.tiny_net", {"channels": 3}, preprocessing={"mean": 0.5, "std": 2.0},
                      classes=["a", "b"], thresholds={"p": 0.3})
    save_bundle(tmp_path / "b", m, cfg, "# tiny\ntrained by a test")
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == sorted([WEIGHTS, CONFIG, CARD, "manifest.json"])
    b = load_bundle(tmp_path / "b")
    x = torch.randn(2, 1, 6, 6)
    torch.testing.assert_close(b.model(x)["logits"], m(x)["logits"], rtol=0, atol=0)
    assert b.preprocessing == {"mean": 0.5, "std": 2.0}
    assert b.classes == ["a", "b"] and b.thresholds == {"p": 0.3}
    assert b.config["architecture"]["module"] == __name__
    assert "graspkit_version" in b.config and not b.model.training
    assert b.card.startswith("# tiny")


def test_bundle_errors(tmp_path):
    m = trained_tiny()
    save_bundle(tmp_path / "b", m, make_config("test.tiny_net", {"channels": 3}), "card")
    # weights that do not fit the architecture in the config
    cfg = json.loads((tmp_path / "b" / CONFIG).read_text())
    cfg["architecture"]["hparams"]["channels"] = 5
    update_bundle(tmp_path / "b", {CONFIG: cfg})  # a consistent manifest: the weights are what does not fit
    with pytest.raises(DataFormatError, match="do not fit architecture 'test.tiny_net'"):
        load_bundle(tmp_path / "b")
    (tmp_path / "b" / "manifest.json").unlink()  # a bundle from before manifests: its files are read as they are
    (tmp_path / "b" / CONFIG).write_text("{not json")
    with pytest.raises(DataFormatError, match=r"config.json, line 1: invalid JSON"):
        load_bundle(tmp_path / "b")
    (tmp_path / "b" / CONFIG).unlink()
    with pytest.raises(DataFormatError, match="missing config.json"):
        load_bundle(tmp_path / "b")
    with pytest.raises(FileNotFoundError, match="no such model bundle"):
        load_bundle(tmp_path / "nothing")
    with pytest.raises(ValueError, match="refusing to import 'os'"):
        build_model("test.not_registered", "os")
    with pytest.raises(KeyError, match="unknown architecture"):
        make_config("test.not_registered", {})


def test_bundle_rejects_corrupt_weights(tmp_path):
    save_bundle(tmp_path / "b", trained_tiny(), make_config("test.tiny_net", {"channels": 3}), "card")
    (tmp_path / "b" / WEIGHTS).write_bytes(b"\x00" * 64)
    with pytest.raises(DataFormatError, match="model.safetensors"):
        load_bundle(tmp_path / "b")


# --- the training loop: a linear regression with a known answer -------------------------------

@register_architecture("test.linear")
def linear(n_in: int = 3) -> nn.Module:
    return nn.Linear(n_in, 1)


W_TRUE = torch.tensor([[1.5, -2.0, 0.5]])
X = torch.randn(64, 3, generator=torch.Generator().manual_seed(0))
Y = X @ W_TRUE.T + 0.25


def batches(epoch):
    g = torch.Generator().manual_seed(epoch)
    order = torch.randperm(64, generator=g)
    return [order[i:i + 16] for i in range(0, 64, 16)]


def loss_fn(model, idx):
    return nn.functional.mse_loss(model(X[idx]), Y[idx])


def evaluate(model):
    return {"mse": nn.functional.mse_loss(model(X), Y).item()}


def run_fit(epochs, ckpt=None, resume=False, model=None):
    torch.manual_seed(1)
    model = model or linear()
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    return model, fit(model, opt, batches, loss_fn, evaluate, epochs=epochs, monitor="mse", mode="min",
                      checkpoint_dir=ckpt, resume=resume)


def test_fit_learns_and_keeps_best():
    model, res = run_fit(60)
    np.testing.assert_allclose(model.weight.detach(), W_TRUE, atol=0.05)
    assert res.best_metrics["mse"] == min(h["mse"] for h in res.history)
    assert res.best_metrics["mse"] == pytest.approx(evaluate(model)["mse"])  # model holds the best weights


def test_fit_resume_equals_uninterrupted(tmp_path):
    straight, _ = run_fit(6)
    run_fit(3, ckpt=tmp_path)  # "interrupted" after 3 epochs
    torch.manual_seed(123)  # whatever happened in between
    resumed, res = run_fit(6, ckpt=tmp_path, resume=True, model=linear())
    assert [h["epoch"] for h in res.history] == [1, 2, 3, 4, 5, 6]
    torch.testing.assert_close(resumed.weight, straight.weight, rtol=0, atol=0)


def test_fit_rejects_unknown_monitor():
    with pytest.raises(KeyError, match="monitor is 'accuracy'"):
        fit(linear(), torch.optim.SGD(linear().parameters(), lr=0.1), batches, loss_fn, evaluate,
            epochs=1, monitor="accuracy")


def test_onnx_export_matches_torch(tmp_path):
    m = trained_tiny()
    x = torch.randn(3, 1, 6, 6)
    export_onnx(m, x[:1], tmp_path / "m.onnx", output_names=["logits", "features"])
    out = OnnxModel(tmp_path / "m.onnx", threads=1)(x.numpy())
    np.testing.assert_allclose(out["logits"], m(x)["logits"].detach().numpy(), atol=1e-5)
    assert out["features"].shape == (3, 3)  # dynamic batch


def test_fit_stops_when_a_validation_figure_is_not_finite():
    """A metric that turns NaN must stop training (one clear error), never be kept as 'best'."""
    calls = []

    def nan_after_two(model):
        calls.append(1)
        return {"mse": float("nan") if len(calls) > 2 else 1.0 / len(calls)}

    model = linear()
    with pytest.raises(FloatingPointError, match="validation mse became nan at epoch 3"):
        fit(model, torch.optim.SGD(model.parameters(), lr=0.01), batches, loss_fn, nan_after_two,
            epochs=5, monitor="mse", mode="min")
