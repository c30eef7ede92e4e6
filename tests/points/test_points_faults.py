"""Issue 15 for the points job: broken data, configs and options refused with exit 2 and one line
naming the file / field / option, nothing written; valid inputs still answer."""

import json
import shutil

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.nn.bundle import packaged_model

from faultcheck import flat, refused as _refused


def refused_any(res, *names):
    _refused(res, *names, any_of=True)

runner = CliRunner()



@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("points-faults") / "pc"
    r = runner.invoke(app, ["--seed", "5", "points", "simulate", "--kind", "conveyor", "--n", "2", "--out", str(root)])
    assert r.exit_code == 0, r.output
    return root



def test_valid_predict_and_eval(data, tmp_path):
    image = str(data / "images" / "000000.png")
    r = runner.invoke(app, ["points", "predict", image, "--json", "--threshold", "0.4"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["points", "eval", str(data), "--json", "--threshold", "0.5", "--out", str(tmp_path / "e.json")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "e.json").is_file()


@pytest.mark.parametrize("value", ["nan", "2", "-1", "0", "1"])
def test_predict_and_eval_threshold_out_of_range(data, tmp_path, value):
    out = tmp_path / "pred"
    refused_any(runner.invoke(app, ["points", "predict", str(data / "images" / "000000.png"), "--json",
                                "--threshold", value, "--out", str(out)]), "--threshold")
    assert not out.exists()
    refused_any(runner.invoke(app, ["points", "eval", str(data), "--json", "--threshold", value,
                                "--out", str(tmp_path / "e.json")]), "--threshold")
    assert not (tmp_path / "e.json").exists()


@pytest.mark.parametrize("value", ["nan", "0", "-1"])
def test_eval_tolerance(data, value):
    refused_any(runner.invoke(app, ["points", "eval", str(data), "--json", "--tolerance", value]), "--tolerance")


def _labels(folder):
    return json.loads((folder / "labels.json").read_text())


def test_eval_names_a_tiny_labelled_image_and_an_empty_set(data, tmp_path):
    d = tmp_path / "tiny"
    shutil.copytree(data, d)
    cv2.imwrite(str(d / "images" / "000000.png"), np.full((1, 1, 3), 80, np.uint8))
    refused_any(runner.invoke(app, ["points", "eval", str(d), "--json", "--out", str(tmp_path / "e.json")]), "000000.png")
    assert not (tmp_path / "e.json").exists()
    e = tmp_path / "empty"
    shutil.copytree(data, e)
    doc = _labels(e)
    doc["images"] = []
    (e / "labels.json").write_text(json.dumps(doc))
    refused_any(runner.invoke(app, ["points", "eval", str(e), "--json"]), "labels.json")


@pytest.mark.parametrize("extra, option", [
    (["--depth", "12"], "--depth"), (["--depth", "7"], "--depth"), (["--output-stride", "3"], "--output-stride"),
    (["--output-stride", "32"], "--output-stride"), (["--peak-threshold", "2"], "--peak-threshold"),
    (["--peak-threshold", "nan"], "--peak-threshold"), (["--crop", "60"], "--crop"),
])
def test_train_refuses_bad_network_options_before_allocating(data, tmp_path, extra, option):
    out = tmp_path / "model"
    res = runner.invoke(app, ["points", "train", str(data), "--val", str(data), "--out", str(out), "--kind", "conveyor",
                              "--epochs", "1", "--steps", "1", "--batch-size", "1", "--crop", "64", *extra])
    refused_any(res, option)
    assert not out.exists()


def _legacy_model(tmp_path, edit):
    model = tmp_path / "model"
    shutil.copytree(packaged_model("points-conveyor"), model)
    cfg = json.loads((model / "config.json").read_text())
    edit(cfg)
    (model / "config.json").write_text(json.dumps(cfg))
    (model / "manifest.json").unlink(missing_ok=True)
    return model


@pytest.mark.parametrize("edit, field", [
    (lambda c: c.update(classes=["flange", "bracket", "plate", "clip", "gear"]), "'classes'"),
    (lambda c: c["thresholds"].update(peak=0.0), "thresholds.peak"),
    (lambda c: c["thresholds"].update(peak=1.0), "thresholds.peak"),
    (lambda c: c["architecture"]["hparams"].update(out_channels=7), "architecture.hparams.out_channels"),
])
def test_config_contradictions_are_named(data, tmp_path, edit, field):
    model = _legacy_model(tmp_path, edit)
    refused_any(runner.invoke(app, ["points", "predict", str(data / "images" / "000000.png"), "--json",
                                "--model", str(model)]), field)
