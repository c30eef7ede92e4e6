"""End to end through the CLI on tiny simulated sets: simulate, train, eval --json, predict."""

import json

import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app

runner = CliRunner()


def _flat(res) -> str:
    """CLI output with the console's line wrapping undone."""
    return res.output.replace("\n", "")


def _ok(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return res


@pytest.mark.slow
@pytest.mark.parametrize("kind, pipeline, views", [("conveyor", "one-stage", "1"), ("supports", "two-stage", "4")])
def test_simulate_train_eval_predict(tmp_path, kind, pipeline, views):
    _ok(["--seed", "3", "points", "simulate", "--kind", kind, "--n", "4", "--out", str(tmp_path / "train")])
    _ok(["--seed", "4", "points", "simulate", "--kind", kind, "--images", "2", "--out", str(tmp_path / "val")])  # --images: the old spelling of --n
    _ok(["points", "train", str(tmp_path / "train"), "--kind", kind, "--val", str(tmp_path / "val"),
         "--out", str(tmp_path / "model"), "--pipeline", pipeline, "--depth", "2", "--filters", "2",
         "--stage1-depth", "2", "--stage1-filters", "2", "--epochs", "1", "--stage1-epochs", "1", "--steps", "2",
         "--batch-size", "2", "--crop", "64", "--views", views])
    card = (tmp_path / "model" / "card.md").read_text()
    assert "points train" in card and "--pipeline " + pipeline in card
    config = json.loads((tmp_path / "model" / "config.json").read_text())
    assert config["inference"] == {"views": int(views)} and ("--views " + views) in card
    res = _ok(["points", "eval", str(tmp_path / "val"), "--kind", kind, "--model", str(tmp_path / "model"),
               "--json", "--png", str(tmp_path / "cm.png")])
    doc = json.loads(res.stdout)
    assert 0.0 <= doc["accuracy"] <= 1.0 and doc["n_images"] == 2 and doc["views"] == int(views)
    assert len(doc["confusion"]["counts"]) == (5 if kind == "conveyor" else 4) and (tmp_path / "cm.png").stat().st_size > 1000
    if kind == "supports":
        assert "centre_iou" in doc
    image = tmp_path / "val" / "images" / "000000.png"
    res = _ok(["points", "predict", str(image), "--kind", kind, "--model", str(tmp_path / "model"),
               "--out", str(tmp_path / "pred"), "--json"])
    pred = json.loads(res.stdout)
    assert pred["images"][0]["image"] == str(image)
    assert (tmp_path / "pred" / "000000-overlay.png").is_file()
    assert json.loads((tmp_path / "pred" / "points.json").read_text()) == pred
    res = _ok(["points", "export", "--kind", kind, "--model", str(tmp_path / "model"), "--out",
               str(tmp_path / "p.onnx"), "--json"])
    assert json.loads(res.stdout)["onnx"] == str(tmp_path / "p.onnx")
    res = _ok(["points", "predict", str(image), "--kind", kind, "--model", str(tmp_path / "model"),
               "--backend", "onnx", "--json"])
    assert len(json.loads(res.stdout)["images"][0]["points"]) == len(pred["images"][0]["points"])


def test_bad_label_file_is_a_one_line_error(tmp_path):
    _ok(["points", "simulate", "--kind", "conveyor", "--n", "1", "--out", str(tmp_path / "d")])
    path = tmp_path / "d" / "labels.json"
    doc = json.loads(path.read_text())
    doc["images"][0]["points"][0]["type"] = "spanner"
    path.write_text(json.dumps(doc))
    res = runner.invoke(app, ["points", "eval", str(tmp_path / "d"), "--model", str(tmp_path / "nope")])
    assert res.exit_code == 2
    assert "nope" in _flat(res) and "no such model bundle" in _flat(res)
    (tmp_path / "m").mkdir()
    res = runner.invoke(app, ["points", "train", "--kind", "conveyor", "--data", str(tmp_path / "d"),
                              "--val", str(tmp_path / "d"), "--out", str(tmp_path / "m2")])
    assert res.exit_code == 2
    out = _flat(res)
    assert "images[0].points[0].type" in out and "spanner" in out and str(path) in out


def test_bad_views_are_refused(tmp_path):
    _ok(["points", "simulate", "--kind", "conveyor", "--images", "1", "--out", str(tmp_path / "d")])
    res = runner.invoke(app, ["points", "eval", str(tmp_path / "d"), "--views", "3"])
    assert res.exit_code == 2 and "views must be one of [1, 4, 8]" in _flat(res)


def test_unknown_kind():
    res = runner.invoke(app, ["points", "simulate", "--kind", "pallets", "--out", "/tmp/x"])
    assert res.exit_code == 2 and "conveyor" in _flat(res)
