"""Issue 15 for the grasp job: broken intrinsics, labels, depth, configs and options refused with
exit 2 and one line naming the file / field / option (or counted as skipped), nothing written."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.nn.bundle import packaged_model

from faultcheck import flat, refused

runner = CliRunner()




@pytest.fixture(scope="module")
def views(tmp_path_factory):
    """Two simulated 96 x 96 Jacquard views."""
    from graspkit.sim.tabletop import SceneConfig, write_scenes

    out = tmp_path_factory.mktemp("grasp-faults") / "g"
    write_scenes(out, 2, seed=3, config=SceneConfig(size=96))
    return out


def files(folder, suffix):
    return sorted(folder.rglob(f"*_{suffix}"))


@pytest.fixture
def copy(views, tmp_path):
    d = tmp_path / "g"
    shutil.copytree(views, d)
    return d


def camera(views):
    cam = json.loads(files(views, "camera.json")[0].read_text())
    return {k: cam[k] for k in ("fx", "fy", "cx", "cy", "width", "height")}


def predict(views, tmp_path, intrinsics):
    path = tmp_path / "K.json"
    path.write_text(intrinsics if isinstance(intrinsics, str) else json.dumps(intrinsics))
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"T_robot_camera": np.eye(4).tolist()}))
    return runner.invoke(app, ["grasp", "predict", str(files(views, "RGB.png")[0]),
                               str(files(views, "perfect_depth.tiff")[0]), "--json",
                               "--intrinsics", str(path), "--camera-pose", str(pose)])


def test_valid_intrinsics_predict(views, tmp_path):
    r = predict(views, tmp_path, camera(views))
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("edit, field", [
    (dict(cx=1e12), "'cx'"), (dict(cy=-1e5), "'cy'"), (dict(fx="abc"), "'fx'"), (dict(fy=0), "'fy'"),
    (dict(width=-5), "'width'"), (dict(height=1.5), "'height'"),
])
def test_intrinsics_fields_are_checked_and_named(views, tmp_path, edit, field):
    refused(predict(views, tmp_path, {**camera(views), **edit}), "K.json", field)


def test_intrinsics_not_json_or_not_an_object(views, tmp_path):
    refused(predict(views, tmp_path, "{fx: 1"), "K.json", "not valid JSON")
    refused(predict(views, tmp_path, "[1, 2]"), "K.json", "JSON object")


def test_eval_names_the_depth_file_of_a_sample_without_depth(copy, tmp_path):
    depth = files(copy, "perfect_depth.tiff")[0]
    cv2.imwrite(str(depth), np.full((96, 96), np.nan, np.float32))
    out = tmp_path / "e.json"
    refused(runner.invoke(app, ["grasp", "eval", str(copy), "--format", "jacquard", "--json", "--out", str(out)]),
            depth.name)
    assert not out.exists()


def test_eval_skips_and_reports_labels_far_outside_the_image(copy):
    labels = files(copy, "grasps.txt")[0]
    labels.write_text("5000;5000;0;30;10\n")
    r = runner.invoke(app, ["grasp", "eval", str(copy), "--format", "jacquard", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["n"] == 1 and len(doc["skipped"]) == 1
    assert doc["skipped"][0]["path"] == str(labels) and "outside" in doc["skipped"][0]["reason"]


@pytest.mark.parametrize("value", ["3", "0", "nan", "-0.5"])
def test_eval_crop_is_a_fraction_of_the_shorter_side(views, value):
    refused(runner.invoke(app, ["grasp", "eval", str(views), "--format", "jacquard", "--json", "--crop", value]),
            "--crop")


def _model(tmp_path, edit=None):
    model = tmp_path / "model"
    shutil.copytree(packaged_model("grasp-default"), model)
    if edit is not None:
        cfg = json.loads((model / "config.json").read_text())
        edit(cfg)
        (model / "config.json").write_text(json.dumps(cfg))
        (model / "manifest.json").unlink(missing_ok=True)
    return model


def test_configure_checks_the_value_and_the_folder(tmp_path):
    model = _model(tmp_path)
    before = (model / "config.json").read_bytes()
    refused(runner.invoke(app, ["grasp", "configure", str(model), "--threshold", "-5"]), "extraction.threshold")
    refused(runner.invoke(app, ["grasp", "configure", str(model), "--sigma", "nan"]), "--sigma")
    assert (model / "config.json").read_bytes() == before
    refused(runner.invoke(app, ["grasp", "configure", str(tmp_path / "no-model")]), "no-model", "no such model folder")
    r = runner.invoke(app, ["grasp", "configure", str(model), "--threshold", "0.3", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["threshold"] == 0.3, r.output


@pytest.mark.parametrize("edit, field", [
    (lambda c: c["extraction"].update(top_k=0), "extraction.top_k"),
    (lambda c: c["extraction"].update(sigma=float("nan")), "extraction.sigma"),
    (lambda c: c["extraction"].update(min_distance=-3), "extraction.min_distance"),
    (lambda c: c["extraction"].update(threshold=7), "extraction.threshold"),
    (lambda c: c["extraction"].update(bogus=1), "extraction.bogus"),
    (lambda c: c.update(outputs=["quality", "cos"]), "'outputs'"),
    (lambda c: c["architecture"]["hparams"].update(in_channels=3), "architecture.hparams.in_channels"),
])
def test_legacy_config_contradictions_are_named(views, tmp_path, edit, field):
    model = _model(tmp_path, edit)
    r = runner.invoke(app, ["grasp", "predict", str(files(views, "RGB.png")[0]), str(files(views, "perfect_depth.tiff")[0]),
                            "--json", "--model", str(model)])
    refused(r, "config.json", field)
