"""material simulate -> train -> eval -> predict end to end, and the shipped default model."""

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.material.predict import MaterialClassifier
from graspkit.nn.bundle import packaged_model
from graspkit.sim.material_images import material_samples

runner = CliRunner()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("material")
    r = runner.invoke(app, ["--seed", "1", "material", "simulate", "--n", "20", "--out", str(root / "data"), "--json"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["--seed", "1", "material", "train", str(root / "data"), "--out", str(root / "model"),
                            "--epochs", "1", "--threads", "1", "--json"])
    assert r.exit_code == 0, r.output
    return root, json.loads(r.stdout)


def test_train_writes_a_bundle_with_its_split_metrics_and_command(trained):
    root, metrics = trained
    cfg = json.loads((root / "model" / "config.json").read_text())
    assert cfg["architecture"]["name"] == "material.lenet" and cfg["classes"] == ["carton", "plastic"]
    assert cfg["training"]["split_sizes"] == [12, 4, 4] and cfg["training"]["batch_size"] == 16
    assert cfg["training"]["lr"] == 0.01 and cfg["preprocessing"]["size"] == 150
    card = (root / "model" / "card.md").read_text()
    assert "material simulate --style photo --n 20" in card and "material train" in card
    assert set(metrics["test_per_class"]) == {"carton", "plastic"}


def test_eval_reports_per_class_confusion_json_and_png(trained, tmp_path):
    root, metrics = trained
    r = runner.invoke(app, ["material", "eval", str(root / "data"), "--model", str(root / "model"), "--split", "test",
                            "--png", str(tmp_path / "cm.png"), "--out", str(tmp_path / "r.json"), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["n"] == 4 and np.asarray(rep["confusion"]).sum() == 4
    assert rep["accuracy"] == pytest.approx(metrics["test_accuracy"])  # the same split as training used
    assert (tmp_path / "cm.png").stat().st_size > 5000
    assert len(json.loads((tmp_path / "r.json").read_text())["errors"]) == rep["n_errors"]


def test_eval_reports_calibration_and_the_unsure_threshold(trained, tmp_path):
    """The eval report's ECE and "unsure" figures equal those recomputed from predict's own answers."""
    root, _ = trained
    r = runner.invoke(app, ["material", "eval", str(root / "data"), "--model", str(root / "model"),
                            "--reliability", str(tmp_path / "rel.png"), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    files = sorted((root / "data").glob("*/*.png"))
    r = runner.invoke(app, ["material", "predict", *map(str, files), "--model", str(root / "model"), "--json"])
    answers = json.loads(r.stdout)["results"]
    conf = np.array([a["confidence"] for a in answers])
    right = np.array([a["material"] == f.parent.name for a, f in zip(answers, files)])
    sure = ~np.array([a["unsure"] for a in answers])
    assert rep["unsure"]["unsure_below"] == 0.8 and rep["unsure"]["answered"] == pytest.approx(sure.mean())
    if sure.any():
        assert rep["unsure"]["answered_accuracy"] == pytest.approx(right[sure].mean())
    assert sum(b["n"] for b in rep["calibration"]["bins"]) == len(files)
    ece = sum(b["n"] / len(files) * abs(b["confidence"] - b["accuracy"]) for b in rep["calibration"]["bins"])
    assert rep["calibration"]["ece"] == pytest.approx(ece, abs=1e-6) and 0 <= ece <= 1
    assert abs(np.mean(conf) - np.mean([b["confidence"] for b in rep["calibration"]["bins"]
                                        for _ in range(b["n"])])) < 1e-4
    assert (tmp_path / "rel.png").stat().st_size > 5000


def test_calibration_by_hand():
    from graspkit.material.evaluate import calibration, confidence_report

    # bins of 0.05 from 0.5: 0.55 -> [0.55, 0.6), 0.65 -> [0.65, 0.7), 0.95 -> [0.95, 1]
    cal = calibration(np.array([0.55, 0.65, 0.95, 0.95]), np.array([1, 0, 1, 0]))
    # ECE = 1/4 |0.55 - 1| + 1/4 |0.65 - 0| + 2/4 |0.95 - 0.5| = 0.1125 + 0.1625 + 0.225
    assert cal["ece"] == pytest.approx(0.5)
    assert [b["n"] for b in cal["bins"]] == [1, 1, 2] and cal["bins"][2]["accuracy"] == 0.5
    p = np.array([[0.9, 0.1], [0.3, 0.7], [0.85, 0.15], [0.4, 0.6]])
    rep = confidence_report(p, np.array([0, 0, 0, 1]), unsure_below=0.8)
    # sure: rows 0 and 2 (0.9, 0.85), both right; unsure: rows 1 (0.7, wrong) and 3 (0.6, right)
    assert rep["unsure"] == {"unsure_below": 0.8, "answered": 0.5, "answered_accuracy": 1.0}
    assert confidence_report(p, np.array([0, 0, 0, 1]), None)["unsure"] is None


def test_predict_any_size_image(trained, tmp_path):
    root, _ = trained
    cv2.imwrite(str(tmp_path / "x.png"), np.random.default_rng(0).integers(0, 255, (90, 120, 3), dtype=np.uint8))
    r = runner.invoke(app, ["material", "predict", str(tmp_path / "x.png"), "--model", str(root / "model"), "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)["results"][0]
    assert res["material"] in ("carton", "plastic") and sum(res["probabilities"].values()) == pytest.approx(1.0)
    # a picture of one colour (a covered lens, a blank frame) shows no material: refused, naming it
    cv2.imwrite(str(tmp_path / "grey.png"), np.full((90, 120, 3), 128, np.uint8))
    r = runner.invoke(app, ["material", "predict", str(tmp_path / "x.png"), str(tmp_path / "grey.png"),
                            "--model", str(root / "model"), "--json"])
    assert r.exit_code == 2 and "grey.png" in r.output and "constant" in r.output and not r.stdout.strip()


def test_onnx_backend_gives_the_torch_probabilities():
    images = [s.image for s in material_samples(4, seed=3)]
    torch_p = MaterialClassifier.load().probabilities(images)
    onnx_p = MaterialClassifier.load(backend="onnx", threads=1).probabilities(images)
    np.testing.assert_allclose(onnx_p, torch_p, atol=1e-4)


def test_bad_inputs(tmp_path):
    r = runner.invoke(app, ["material", "predict", str(tmp_path / "missing.png")])
    assert r.exit_code == 2 and "no such image file" in " ".join(r.output.split())
    r = runner.invoke(app, ["material", "eval", str(tmp_path), "--split", "holdout"])
    assert r.exit_code == 2 and "--split must be" in r.output


def test_shipped_default_model_sorts_fresh_simulated_images():
    clf = MaterialClassifier.load(packaged_model("material-default"))
    assert clf.classes == ["carton", "plastic"]
    samples = list(material_samples(60, seed=987_654, style="photo"))  # a seed the training set did not use
    pred = [r["material"] for r in clf.classify([s.image for s in samples])]
    assert np.mean([p == s.material for p, s in zip(pred, samples)]) >= 0.85  # 0.977 on 1,000 (RESULTS.md)


def test_eval_on_onnxruntime_gives_the_same_report_and_export_writes_onnx(trained, tmp_path):
    root, _ = trained
    reports = []
    for backend in ("torch", "onnx"):
        r = runner.invoke(app, ["material", "eval", str(root / "data"), "--model", str(root / "model"),
                                "--backend", backend, "--json"])
        assert r.exit_code == 0, r.output
        reports.append(json.loads(r.stdout))
    assert reports[0]["confusion"] == reports[1]["confusion"]
    assert reports[0]["loss"] == pytest.approx(reports[1]["loss"], abs=1e-4)
    r = runner.invoke(app, ["material", "export", "--model", str(root / "model"), "--out", str(tmp_path / "m.onnx"),
                            "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["onnx"] == str(tmp_path / "m.onnx") and (tmp_path / "m.onnx").stat().st_size > 1000


def test_fine_tuning_starts_from_the_bundle_and_keeps_its_contract(trained, tmp_path):
    """--init: with a vanishing learning rate the fine-tuned weights are the bundle's (they started
    there, not from a new initialisation); architecture, preprocessing and classes are kept."""
    import torch
    from safetensors.torch import load_file

    root, _ = trained
    r = runner.invoke(app, ["material", "train", str(root / "data"), "--init", str(root / "model"), "--out",
                            str(tmp_path / "tuned"), "--epochs", "1", "--lr", "1e-12", "--threads", "1", "--json"])
    assert r.exit_code == 0, r.output
    a, b = load_file(root / "model" / "model.safetensors"), load_file(tmp_path / "tuned" / "model.safetensors")
    assert a.keys() == b.keys() and all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)
    cfg = json.loads((tmp_path / "tuned" / "config.json").read_text())
    base = json.loads((root / "model" / "config.json").read_text())
    assert cfg["architecture"] == base["architecture"] and cfg["preprocessing"] == base["preprocessing"]
    assert cfg["training"]["init"] == str(root / "model") and "Fine-tuned from" in (tmp_path / "tuned" / "card.md").read_text()
    for option, value, says in (("--arch", "resnet", "keeps its architecture"), ("--size", "96", "keeps its preprocessing"),
                                ("--classes", "plastic,carton", "keeps its classes")):
        r = runner.invoke(app, ["material", "train", str(root / "data"), "--init", str(root / "model"), "--out",
                                str(tmp_path / "bad"), "--epochs", "1", option, value])
        assert r.exit_code == 2 and says in " ".join(r.output.split()), r.output
        assert not (tmp_path / "bad").exists()


def test_resnet_variant_trains_and_describes_itself(trained, tmp_path):
    root, _ = trained
    r = runner.invoke(app, ["--seed", "1", "material", "train", str(root / "data"), "--arch", "resnet", "--size", "64",
                            "--out", str(tmp_path / "res"), "--epochs", "1", "--threads", "1", "--json"])
    assert r.exit_code == 0, r.output
    cfg = json.loads((tmp_path / "res" / "config.json").read_text())
    assert cfg["architecture"]["name"] == "material.resnet" and cfg["preprocessing"]["size"] == 64
    assert cfg["architecture"]["hparams"]["input_size"] == 64 and "residual" in (tmp_path / "res" / "card.md").read_text()
    clf = MaterialClassifier.load(tmp_path / "res")
    assert clf.predict(material_samples(1, seed=9).__next__().image).material in ("carton", "plastic")


def test_temperature_scaling_recovers_a_known_temperature():
    """Labels drawn from softmax(z / 2.5): the fitted temperature is 2.5 (within sampling error)."""
    from graspkit.material.train import calibrate_temperature

    rng = np.random.default_rng(0)
    z = rng.normal(0, 4, (20_000, 2))
    p = np.exp(z / 2.5) / np.exp(z / 2.5).sum(1, keepdims=True)
    y = (rng.random(len(z)) < p[:, 1]).astype(int)
    assert calibrate_temperature(z, y) == pytest.approx(2.5, rel=0.06)
    assert calibrate_temperature(z[:0], y[:0]) == 1.0
    # every answer right: the likelihood has no finite optimum, so nothing is fitted
    right = np.where(np.eye(2, dtype=bool)[y], 3.0, -3.0)
    assert calibrate_temperature(right, y) == 1.0
    assert calibrate_temperature(right[:, ::-1], y) != pytest.approx(1.0)  # every answer wrong: fitted


def test_stored_temperature_and_unsure_threshold_shape_the_answers(trained, tmp_path):
    """The bundle's temperature divides the logits; below its unsure_below the answer says unsure;
    --unsure-below overrides it; a bad stored value is refused naming the field."""
    import shutil

    from graspkit.nn.bundle import update_bundle

    root, _ = trained
    cfg = json.loads((root / "model" / "config.json").read_text())
    assert cfg["thresholds"]["unsure_below"] == 0.8 and cfg["inference"]["temperature"] > 0
    images = [s.image for s in material_samples(6, seed=21)]
    clf = MaterialClassifier.load(root / "model")
    logits = clf.engine.run(clf.transform.to_array(images))["logits"]
    expect = np.exp(logits / clf.temperature) / np.exp(logits / clf.temperature).sum(1, keepdims=True)
    np.testing.assert_allclose(clf.probabilities(images), expect, rtol=1e-5)
    res = clf.predict_many(images)
    assert [r.unsure for r in res] == [r.confidence < 0.8 for r in res]
    cv2.imwrite(str(tmp_path / "x.png"), cv2.cvtColor(images[0], cv2.COLOR_RGB2BGR))
    r = runner.invoke(app, ["material", "predict", str(tmp_path / "x.png"), "--model", str(root / "model"),
                            "--unsure-below", "1.0", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["results"][0]["unsure"] is True
    shutil.copytree(root / "model", tmp_path / "broken")
    cfg["inference"]["temperature"] = -1.0
    update_bundle(tmp_path / "broken", {"config.json": cfg})
    r = runner.invoke(app, ["material", "predict", str(tmp_path / "x.png"), "--model", str(tmp_path / "broken")])
    assert r.exit_code == 2 and "inference.temperature" in r.output


def test_the_card_of_a_model_trained_on_joined_sets_says_how_to_make_each():
    from graspkit.material.train import _made_by, _simulate_command

    joined = {"simulator": "graspkit.sim.material_images",
              "parts": [{"name": "R", "style": "rendered", "n": 40, "seed": 31, "classes": ["carton", "plastic"]},
                        {"name": "F", "style": "framed", "n": 20, "seed": 30, "classes": ["carton", "plastic"]}]}
    assert _made_by(joined) == " (simulated sets joined: R: rendered style, seed 31, F: framed style, seed 30)"
    lines = _simulate_command(joined, "MIX").split("\n")
    assert lines[0] == "graspkit --seed 31 material simulate --style rendered --n 40 --classes carton,plastic --out R"
    assert lines[1].strip().startswith("graspkit --seed 30 material simulate --style framed --n 20")
    assert lines[2].strip() == "benchmarks/material_mix.sh R F MIX"
