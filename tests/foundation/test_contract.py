"""The model contract: the typed bundle config, one predictor protocol, the registry.

Parametrised over the registry, so that a new architecture or a new shipped bundle is checked
without anyone writing a test for it.
"""

import json
import math
import re

import numpy as np
import pytest
import torch

import graspkit
from graspkit.io.errors import DataFormatError
from graspkit.models.registry import PREDICTORS, names, predictor_class
from graspkit.nn.bundle import EXAMPLES, architectures, build_model, load_bundle, make_config, save_bundle
from graspkit.nn.contract import SCHEMA_VERSION, BundleConfig, Engine, Predictor

# every job's network module registers its architectures when imported
for _job in PREDICTORS:
    __import__(f"graspkit.{_job}.model")

ARCHITECTURES = architectures()
V1 = {"format_version": 1, "graspkit_version": "0.1.0",
      "architecture": {"name": "verify.cnn", "module": "graspkit.verify.model", "hparams": {"in_channels": 4}},
      "preprocessing": {"kind": "x"}, "classes": ["success", "failure"], "thresholds": {"p_failure": 0.5},
      "metrics": {}, "training": {}}


def _named(out):
    if isinstance(out, dict):
        return list(out), out
    return ["out"], {"out": out}


def test_every_job_registers_architectures_with_an_example():
    assert {a.split(".")[0] for a in ARCHITECTURES if not a.startswith("test.")} == set(PREDICTORS)
    missing = [a for a in ARCHITECTURES if not a.startswith("test.") and a not in EXAMPLES]
    assert not missing, f"architectures without an example for the registry test: {missing}"


@pytest.mark.parametrize("name", [a for a in ARCHITECTURES if a in EXAMPLES])
def test_architecture_builds_saves_loads_runs_and_exports(name, tmp_path):
    hparams, shape = EXAMPLES[name]
    torch.manual_seed(0)
    model = build_model(name, **hparams).eval()
    x = torch.randn(2, *shape)
    with torch.no_grad():
        outputs, want = _named(model(x))
    save_bundle(tmp_path / "b", model, make_config(name, hparams), "# test")
    bundle = load_bundle(tmp_path / "b")  # strict: every tensor must fit
    assert bundle.spec.job == name.split(".")[0] and bundle.spec.architecture.name == name
    engine = Engine(tmp_path / "b", bundle.spec, outputs, model=bundle.model)
    got = engine.run(x.numpy())
    for k in outputs:
        assert got[k].shape[0] == 2
        np.testing.assert_array_equal(got[k], want[k].numpy())  # the loaded weights are the saved ones
    path = engine.export_onnx(tmp_path / "m.onnx", shape)  # raises when onnxruntime differs from torch
    onnx = Engine(tmp_path / "b", bundle.spec, outputs, onnx=__import__("graspkit.nn.export").nn.export.OnnxModel(path))
    x3 = np.random.default_rng(1).standard_normal((3, *shape)).astype(np.float32)  # another batch size
    ref, out = engine.run(x3), onnx.run(x3)
    for k in outputs:
        np.testing.assert_allclose(out[k], ref[k], rtol=1e-4, atol=1e-4)


def _job_input(job, predictor):
    """One input of the job's kind, made the way a user's data arrives."""
    rng = np.random.default_rng(0)
    if job == "verify":
        from graspkit.sim.container import SimConfig, simulate_sequence

        scans, _ = simulate_sequence(0, 7, SimConfig(picks=(1, 1)))
        return scans[0], scans[1]
    if job == "grasp":
        from graspkit.sim.tabletop import render_scene

        view = render_scene(0, 0)
        return view.rgb, view.stereo_depth
    if job == "points":
        c = predictor.transform.n_channels
        return rng.integers(0, 255, size=(200, 240, 3) if c == 3 else (200, 240), dtype=np.uint8)
    return rng.integers(0, 255, size=(120, 160, 3), dtype=np.uint8)


@pytest.mark.slow
@pytest.mark.parametrize("name", names())
def test_every_shipped_bundle_loads_and_predicts_through_the_protocol(name):
    p = graspkit.load(name, device="cpu")
    assert isinstance(p, Predictor) and isinstance(p, predictor_class(p.config.job))
    assert p.backend == "torch" and p.config.format_version == SCHEMA_VERSION
    inputs = _job_input(p.config.job, p)
    result = p.predict(inputs)
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert doc
    # the same bundle in onnxruntime (exported and checked at load) answers the same
    q = graspkit.load(name, device="cpu", backend="onnx")
    assert q.backend == "onnx"
    again = q.predict(inputs).to_dict()
    _close(again, doc)


def _close(a, b, path="result"):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            if not k.startswith("ms"):
                _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert math.isclose(a, b, rel_tol=1e-3, abs_tol=2e-3), (path, a, b)
    else:
        assert a == b, path


def test_models_list_reads_every_shipped_bundle():
    listed = {m.name: m for m in graspkit.models.list()}
    assert set(listed) == set(names()) >= {"verify-default", "grasp-default", "points-conveyor", "points-supports",
                                           "material-default"}
    for m in listed.values():
        config = json.loads((m.path / "config.json").read_text())
        assert m.job == config["job"] and m.architecture == config["architecture"]["name"]
        model = load_bundle(m.path).model
        assert m.parameters == sum(t.numel() for t in model.state_dict().values())  # weights file vs torch
        assert m.input_shape == predictor_class(m.job).input_shape_of(BundleConfig.from_dict(config))


def test_a_schema_1_config_migrates_and_round_trips():
    c = BundleConfig.from_dict(V1)
    assert c.job == "verify" and c.format_version == SCHEMA_VERSION
    d = c.to_dict()
    assert d["job"] == "verify" and d["format_version"] == SCHEMA_VERSION
    assert {k: v for k, v in d.items() if k not in ("job", "format_version")} == \
        {k: v for k, v in V1.items() if k != "format_version"}
    assert BundleConfig.from_dict(d) == c


@pytest.mark.parametrize("change, field", [
    (lambda d: d.update(format_version=SCHEMA_VERSION + 1), "format_version"),
    (lambda d: d.update(format_version="2"), "format_version"),
    (lambda d: d.pop("architecture"), "architecture"),
    (lambda d: d["architecture"].update(hparams=[1]), "architecture.hparams"),
    (lambda d: d.update(thresholds={"p_failure": float("nan")}), "thresholds.p_failure"),
    (lambda d: d.update(thresholds={"p_failure": "0.5"}), "thresholds.p_failure"),
    (lambda d: d.update(classes=["a", "a"]), "classes"),
    (lambda d: d.update(preprocessing=[]), "preprocessing"),
    (lambda d: d.update(tresholds={}), "tresholds"),
    (lambda d: d.update(format_version=2, job="not a job"), "job"),
])
def test_a_malformed_config_names_its_field(change, field):
    d = json.loads(json.dumps(V1))
    change(d)
    with pytest.raises(DataFormatError, match=f"field '{field}'"):
        BundleConfig.from_dict(d, "x/config.json")


def test_thresholds_are_never_defaulted():
    c = BundleConfig.from_dict({**V1, "thresholds": {}}, "m/config.json")
    with pytest.raises(DataFormatError, match=r"m/config.json, field 'thresholds.p_failure': missing"):
        c.threshold("p_failure")
    c = BundleConfig.from_dict({**V1, "thresholds": {"p_failure": 1.5}})
    with pytest.raises(DataFormatError, match="thresholds.p_failure"):
        c.threshold("p_failure", 0.0, 1.0)
    assert BundleConfig.from_dict(V1).threshold("p_failure", 0.0, 1.0) == 0.5


def test_loading_a_bundle_of_another_job_is_refused():
    from graspkit.material.predict import MaterialClassifier

    with pytest.raises(DataFormatError, match="a verify model, not a material model"):
        MaterialClassifier.load("verify-default", device="cpu")
    with pytest.raises(FileNotFoundError, match="no such model bundle folder"):
        graspkit.load("no-such-model")


def test_parity_failure_removes_the_export(tmp_path, monkeypatch):
    """An export whose onnxruntime answers differ from torch is refused and not left behind."""
    from graspkit.nn import export

    hparams, shape = EXAMPLES["points.unet"]
    model = build_model("points.unet", **hparams).eval()
    engine = Engine(None, BundleConfig.from_dict(make_config("points.unet", hparams)), ["heatmap"], model=model)

    class Off(export.OnnxModel):
        def __call__(self, x):
            return {k: v + 0.01 for k, v in super().__call__(x).items()}

    monkeypatch.setattr(export, "OnnxModel", Off)
    with pytest.raises(RuntimeError, match="differs from torch"):
        engine.export_onnx(tmp_path / "m.onnx", shape)
    assert not (tmp_path / "m.onnx").exists()


@pytest.mark.parametrize("name, edit, field", [
    ("grasp-default", lambda c: c["preprocessing"].update(crop_fraction=0), "preprocessing.crop_fraction"),
    ("grasp-default", lambda c: c["preprocessing"].update(channels=["depth", "r", "g", "infrared"]),
     "preprocessing.channels"),
    ("grasp-default", lambda c: c["preprocessing"].update(channels=["depth", "r", "g"]), "preprocessing.channels"),
    ("material-default", lambda c: c.update(classes=["carton", "plastic", "glass"]), "classes"),
    ("material-default", lambda c: c["preprocessing"].update(std=[1.0, 0.0, 1.0]), "preprocessing.std[1]"),
    ("material-default", lambda c: c["preprocessing"].pop("mean"), "preprocessing.mean"),
    ("points-conveyor", lambda c: c["preprocessing"].update(classes=["flange", "bracket", "plate"]),
     "preprocessing.classes"),
    ("points-conveyor", lambda c: c["preprocessing"].update(stride=0), "preprocessing.stride"),
    ("points-supports", lambda c: c["thresholds"].update(peak=float("nan")), "thresholds.peak"),
    ("verify-default", lambda c: c["preprocessing"].update(g_std_mm=0.0), "preprocessing.g_std_mm"),
    ("verify-default", lambda c: c["thresholds"].pop("p_failure"), "thresholds.p_failure"),
])
def test_a_bundle_whose_config_contradicts_itself_is_refused_naming_the_field(tmp_path, name, edit, field):
    """Edited through update_bundle (a consistent manifest), so the config itself is what is wrong;
    each of these crashed deep inside a job (ZeroDivisionError, KeyError, IndexError) or answered."""
    import shutil

    from graspkit.nn.bundle import packaged_model, update_bundle

    folder = tmp_path / name
    shutil.copytree(packaged_model(name), folder)
    config = json.loads((folder / "config.json").read_text())
    edit(config)
    (folder / "config.json").write_text(json.dumps(config))  # as a user's editor would
    (folder / "manifest.json").unlink()  # ... on a bundle without a manifest (with one, any edit is refused)
    with pytest.raises(DataFormatError, match=f"field '{re.escape(field)}'"):
        graspkit.load(folder, device="cpu")
