"""Issue 15 for the verify job: broken tables, labels, configs and --hparams refused with exit 2 and
one line naming the file / field / option (or counted and reported), nothing written."""

from __future__ import annotations

import json
import shutil

import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.nn.bundle import packaged_model

from faultcheck import flat, refused

runner = CliRunner()

HPARAMS = {"filters": [32, 32, 64, 32, 96], "pooling": ["avg", "max", "none", "avg", "max"], "dense_units": 190,
           "dropout": 0.3}




def first_table(folder):
    return sorted((folder / "sequences").glob("*.tsv"))[0]


def test_predict_refuses_a_table_without_states(tiny_data, tmp_path):
    header = first_table(tiny_data).read_text(encoding="utf-8").splitlines()[0]
    table = tmp_path / "header_only.tsv"
    table.write_text(header + "\n", encoding="utf-8")
    refused(runner.invoke(app, ["verify", "predict", str(table), "--json"]), "header_only.tsv", "no states")
    r = runner.invoke(app, ["verify", "predict", str(first_table(tiny_data)), "--json"])
    assert r.exit_code == 0 and r.stdout.strip(), r.output


def test_eval_reports_labels_of_sequences_that_do_not_exist(tiny_data, tmp_path):
    d = tmp_path / "data"
    shutil.copytree(tiny_data, d)
    with open(d / "labels.csv", "a", encoding="utf-8") as f:
        f.write("90000,90001,0,success\n")
    r = runner.invoke(app, ["verify", "eval", str(d), "--out", str(tmp_path / "out"), "--json"])
    assert r.exit_code == 0, r.output
    assert "labels.csv" in flat(r) and "90000" in flat(r)  # the warning names the file and the sequence
    doc = json.loads(r.stdout)
    skipped = doc["load"]["skipped_labels"]
    assert len(skipped) == 1 and "90000" in skipped[0]["reason"]


def test_config_classes_must_be_success_and_failure(tiny_data, tmp_path):
    model = tmp_path / "model"
    shutil.copytree(packaged_model("verify-default"), model)
    cfg = json.loads((model / "config.json").read_text())
    cfg["classes"] = ["success", "failure", "maybe"]
    (model / "config.json").write_text(json.dumps(cfg))
    (model / "manifest.json").unlink(missing_ok=True)
    refused(runner.invoke(app, ["verify", "predict", str(first_table(tiny_data)), "--json", "--model", str(model)]),
            "config.json", "'classes'")


@pytest.mark.parametrize("value, names", [
    (json.dumps({**HPARAMS, "bogus_key": 3}), ("--hparams", "bogus_key")),
    ("{not json", ("--hparams", "invalid JSON")),
    ("nohp.json", ("--hparams", "nohp.json", "no such")),
])
def test_train_hparams_are_named(tiny_data, tmp_path, value, names):
    out = tmp_path / "model"
    r = runner.invoke(app, ["verify", "train", str(tiny_data), "--out", str(out), "--epochs", "1",
                            "--batch-size", "4", "--hparams", value if value != "nohp.json" else str(tmp_path / value)])
    refused(r, *names)
    assert not out.exists()


def test_train_hparams_file_with_an_unknown_key_names_the_file(tiny_data, tmp_path):
    path = tmp_path / "hp.json"
    path.write_text(json.dumps({**HPARAMS, "filtres": [32]}))
    out = tmp_path / "model"
    refused(runner.invoke(app, ["verify", "train", str(tiny_data), "--out", str(out), "--hparams", str(path)]),
            "hp.json", "filtres")
    assert not out.exists()
