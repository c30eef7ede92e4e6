"""Issue 15 for the material job: broken data or options refused with exit 2 and one line naming
the file / option, nothing written; the valid data still evaluates."""

import shutil

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app

from faultcheck import flat

runner = CliRunner()



@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("material-faults") / "data"
    r = runner.invoke(app, ["--seed", "2", "material", "simulate", "--n", "8", "--out", str(root), "--json"])
    assert r.exit_code == 0, r.output
    return root


def variant(data, tmp_path, edit) -> "Path":
    d = tmp_path / "variant"
    shutil.copytree(data, d)
    edit(d)
    return d


def first(folder, cls="carton"):
    return sorted((folder / cls).glob("*.png"))[0]


def test_valid_data_evaluates(data):
    r = runner.invoke(app, ["material", "eval", str(data), "--json"])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("edit, says", [
    (lambda d: cv2.imwrite(str(first(d)), np.full((1, 1, 3), 90, np.uint8)), "is 1 x 1 px"),
    (lambda d: cv2.imwrite(str(first(d)), np.zeros((150, 150, 3), np.uint8)), "is constant"),
])
def test_eval_and_train_name_a_tiny_or_constant_image(data, tmp_path, edit, says):
    d = variant(data, tmp_path, edit)
    name = first(d).name
    out = tmp_path / "report.json"
    r = runner.invoke(app, ["material", "eval", str(d), "--json", "--out", str(out)])
    assert r.exit_code == 2 and name in flat(r.output) and says in flat(r.output), r.output
    assert "Traceback" not in r.output and not out.exists() and not r.stdout.strip()
    model = tmp_path / "model"
    r = runner.invoke(app, ["material", "train", str(d), "--out", str(model), "--epochs", "1"])
    assert r.exit_code == 2 and name in flat(r.output), r.output
    assert not model.exists()


def test_eval_refuses_a_class_folder_the_model_does_not_know(data, tmp_path):
    d = variant(data, tmp_path, lambda d: (d / "metal").mkdir())
    cv2.imwrite(str(d / "metal" / "m.png"), np.random.default_rng(0).integers(0, 255, (60, 60, 3), dtype=np.uint8))
    out = tmp_path / "report.json"
    r = runner.invoke(app, ["material", "eval", str(d), "--json", "--out", str(out)])
    assert r.exit_code == 2 and "metal" in flat(r.output) and "not one of the model's classes" in flat(r.output)
    assert not out.exists()


@pytest.mark.parametrize("option, value", [("--lr", "nan"), ("--lr", "0"), ("--momentum", "nan"),
                                           ("--momentum", "1"), ("--classes", ""), ("--classes", "carton")])
def test_train_refuses_bad_options_before_reading(data, tmp_path, option, value):
    out = tmp_path / "model"
    r = runner.invoke(app, ["material", "train", str(data), "--out", str(out), "--epochs", "1", option, value])
    assert r.exit_code == 2 and option in r.output and "Traceback" not in r.output, r.output
    assert not out.exists()


def test_a_diverging_training_is_one_line_not_a_traceback(data, tmp_path):
    out = tmp_path / "model"
    r = runner.invoke(app, ["material", "train", str(data), "--out", str(out), "--epochs", "1", "--lr", "1e30"])
    assert r.exit_code == 2 and "loss became" in r.output and "learning rate" in r.output, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    assert not out.exists()


def test_config_mismatch_names_the_hparam(tmp_path):
    import json

    from graspkit.nn.bundle import packaged_model

    model = tmp_path / "m"
    shutil.copytree(packaged_model("material-default"), model)
    cfg = json.loads((model / "config.json").read_text())
    cfg["architecture"]["hparams"]["num_classes"] = 3
    (model / "config.json").write_text(json.dumps(cfg))
    (model / "manifest.json").unlink(missing_ok=True)
    img = tmp_path / "x.png"
    cv2.imwrite(str(img), np.random.default_rng(1).integers(0, 255, (60, 60, 3), dtype=np.uint8))
    r = runner.invoke(app, ["material", "predict", str(img), "--model", str(model), "--json"])
    assert r.exit_code == 2 and "architecture.hparams.num_classes" in flat(r.output), r.output


def test_a_hyper_parameter_the_architecture_does_not_take_is_named(tmp_path):
    """A config naming the residual net with the LeNet's ``channels`` (an edited or mixed-up
    bundle) is refused naming that field, not with a TypeError from the constructor."""
    import json
    import shutil

    from typer.testing import CliRunner

    from graspkit.cli.main import app
    from graspkit.nn.bundle import packaged_model
    from graspkit.sim.material_images import material_samples

    model = tmp_path / "m"
    shutil.copytree(packaged_model("material-default"), model)
    cfg = json.loads((model / "config.json").read_text())
    assert cfg["architecture"]["name"] == "material.resnet"
    cfg["architecture"]["hparams"]["channels"] = [16, 16, 16]
    (model / "config.json").write_text(json.dumps(cfg))
    (model / "manifest.json").unlink()  # a bundle from before manifests: its files are not checked
    import cv2

    cv2.imwrite(str(tmp_path / "x.png"), next(material_samples(1, seed=3)).image[..., ::-1])
    r = CliRunner().invoke(app, ["material", "predict", str(tmp_path / "x.png"), "--model", str(model)])
    assert r.exit_code == 2 and "architecture.hparams.channels" in r.output and "not a hyper-parameter" in r.output
    assert "Traceback" not in r.output
