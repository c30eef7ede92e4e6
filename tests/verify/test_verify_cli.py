"""End to end through the CLI on a tiny simulated set: check, train, eval, predict, convert."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.io.container_scans import read_state_table, write_scan_file

runner = CliRunner()


def run(*args):
    res = runner.invoke(app, ["--quiet", *map(str, args)])
    return res


def test_train_eval_predict(tiny_data, tmp_path):
    model = tmp_path / "model"
    res = run("verify", "train", tiny_data, "--out", model, "--epochs", "2", "--batch-size", "8", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["split"]["leakage_free"] and set(out["test"]) >= {"fn_rate", "fp_rate", "roc_auc", "confusion"}
    cfg = json.loads((model / "config.json").read_text())
    assert cfg["preprocessing"]["g_std_mm"] > 0 and 0 <= cfg["thresholds"]["p_failure"] <= 1
    assert f"verify train {tiny_data} --out {model} --epochs 2 --batch-size 8" in (model / "card.md").read_text()

    ev = tmp_path / "eval"
    res = run("verify", "eval", tiny_data, "--model", model, "--out", ev, "--json")
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)
    assert (ev / "roc.png").stat().st_size > 1000 and (ev / "confusion.png").is_file()
    assert m["pairs"] == sum(map(sum, m["confusion"]["matrix"])) and "criteria_statement" in m
    res = run("verify", "eval", tiny_data, "--model", model, "--out", tmp_path / "eval-onnx", "--backend", "onnx",
              "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["confusion"] == m["confusion"]
    res = run("verify", "export", "--model", model, "--out", tmp_path / "v.onnx", "--json")
    assert res.exit_code == 0, res.output and (tmp_path / "v.onnx").stat().st_size > 1000

    table = sorted(tiny_data.glob("sequences/*.tsv"))[0]
    res = run("verify", "predict", table, "--model", model, "--json")
    assert res.exit_code == 0, res.output
    rows = [json.loads(line) for line in res.stdout.splitlines()]
    scans = read_state_table(table)
    assert [r["before_seq"] for r in rows] == [s.seq_num for s in scans[:-1]]
    assert all(r["outcome"] == ("failure" if r["p_failure"] >= cfg["thresholds"]["p_failure"] else "success")
               for r in rows)

    # the same pair from two scan files gives the same answer, also through onnxruntime
    write_scan_file(tmp_path / "b.scan", scans[0])
    write_scan_file(tmp_path / "a.scan", scans[1])
    for extra in ([], ["--backend", "onnx"]):
        res = run("verify", "predict", tmp_path / "b.scan", tmp_path / "a.scan", "--model", model, "--json", *extra)
        assert res.exit_code == 0, res.output
        one = json.loads(res.stdout)
        assert np.isclose(one["p_failure"], rows[0]["p_failure"], atol=1e-5)


def test_context_model_trains_and_predicts_through_torch_and_onnx(tiny_data, tmp_path):
    model = tmp_path / "ctx"
    res = run("verify", "train", tiny_data, "--out", model, "--epochs", "1", "--batch-size", "8",
              "--context", "--json")
    assert res.exit_code == 0, res.output
    cfg = json.loads((model / "config.json").read_text())
    assert cfg["preprocessing"]["input_shape"][0] == 4 and cfg["architecture"]["hparams"]["in_channels"] == 4
    assert cfg["preprocessing"]["r_std_mm"] > 0 and "--context" in (model / "card.md").read_text()
    scans = read_state_table(sorted(tiny_data.glob("sequences/*.tsv"))[0])
    write_scan_file(tmp_path / "b.scan", scans[0])
    write_scan_file(tmp_path / "a.scan", scans[1])
    p = []
    for extra in ([], ["--onnx"]):  # --onnx: the old spelling of --backend onnx, still accepted
        res = run("verify", "predict", tmp_path / "b.scan", tmp_path / "a.scan", "--model", model, "--json", *extra)
        assert res.exit_code == 0, res.output
        p.append(json.loads(res.stdout)["p_failure"])
    assert np.isclose(p[0], p[1], atol=1e-5)


def test_check_reports_bad_files_only_with_skip_bad(tiny_data, tmp_path):
    table = sorted(tiny_data.glob("sequences/*.tsv"))[0]
    folder = tmp_path / "scans"
    res = run("verify", "convert", table, folder, "--json")
    assert res.exit_code == 0, res.output
    files = sorted(folder.glob("*.scan"))
    text = files[1].read_text()
    n_points = sum(1 for line in text.splitlines() if not line.startswith("#"))
    files[1].write_text(text.replace("# n_rows:", "# n_rows: 3\n# x:", 1))
    res = run("verify", "check", folder)
    flat = res.output.replace("\n", "")  # the console wraps long lines
    assert res.exit_code != 0 and files[1].name in flat and "field 'n_rows'" in flat and f"found {n_points}" in flat
    res = run("verify", "check", folder, "--skip-bad", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["skipped"] == 1 and out["states"] == len(files) - 1 and out["counts"]["kept"] == len(files) - 1
    back = tmp_path / "back.tsv"
    assert run("verify", "convert", folder, back, "--skip-bad").exit_code == 0
    orig = {s.seq_num: s for s in read_state_table(table)}
    assert all(s.equals(orig[s.seq_num]) for s in read_state_table(back))


def test_simulate_p_arm_sets_the_arm_nuisance_rate(tmp_path):
    from graspkit.io.container_scans import read_pick_labels

    out = tmp_path / "arm"
    res = run("verify", "simulate", "--n", 1, "--picks-min", 2, "--picks-max", 2, "--p-arm", 1.0,
              "--out", out, "--json")
    assert res.exit_code == 0, res.output
    labels = read_pick_labels(out / "labels.csv")
    assert len(labels) == 2 and all({"arm_before", "arm_after"} <= set(lab.mode.split("+")) for lab in labels)
    assert json.loads(res.stdout)["config"]["p_arm"] == 1.0
    res = run("verify", "simulate", "--sequences", 1, "--p-arm", 1.5, "--out", tmp_path / "bad")
    assert res.exit_code != 0 and "--p-arm" in res.output.replace("\n", "")


def test_simulate_p_pushed_gives_pushed_its_share_and_keeps_the_others_mix(tmp_path):
    out = tmp_path / "pushed"
    res = run("verify", "simulate", "--n", 1, "--picks-min", 3, "--picks-max", 3, "--p-pushed", 0.4,
              "--out", out, "--json")
    assert res.exit_code == 0, res.output
    mix = json.loads(res.stdout)["config"]["p_outcome"]
    base = [0.60, 0.15, 0.10, 0.07, 0.08]  # SimConfig's mix of the five other outcomes
    assert mix == pytest.approx([0.6 * p for p in base] + [0.4])
    for bad in (1.0, -0.1):
        res = run("verify", "simulate", "--sequences", 1, "--p-pushed", bad, "--out", tmp_path / f"bad{bad}")
        assert res.exit_code != 0 and "--p-pushed" in res.output.replace("\n", "") and "Traceback" not in res.output


def test_simulate_shift_min_sets_the_shortest_pull_and_the_default_is_the_old_data(tmp_path):
    from graspkit.io.container_scans import read_pick_labels, read_state_table

    a, b = tmp_path / "a", tmp_path / "b"
    assert run("--seed", "5", "verify", "simulate", "--n", 1, "--picks-min", 3, "--picks-max", 3, "--out", a).exit_code == 0
    assert run("--seed", "5", "verify", "simulate", "--n", 1, "--picks-min", 3, "--picks-max", 3, "--shift-min", 0.03,
               "--out", b).exit_code == 0
    assert read_pick_labels(a / "labels.csv") == read_pick_labels(b / "labels.csv")
    assert all(x.equals(y) for x, y in zip(read_state_table(a / "sequences" / "seq_00000.tsv"),
                                           read_state_table(b / "sequences" / "seq_00000.tsv")))
    res = run("verify", "simulate", "--n", 1, "--shift-min", 0.01, "--out", tmp_path / "c", "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["config"]["shift_m"] == [0.01, 0.25]
    res = run("verify", "simulate", "--n", 1, "--shift-min", 0.01, "--cells", "randomised", "--out", tmp_path / "r")
    assert res.exit_code != 0 and "randomised" in res.output.replace("\n", "") and "Traceback" not in res.output
    for bad in (0.0, 0.3):
        res = run("verify", "simulate", "--n", 1, "--shift-min", bad, "--out", tmp_path / f"bad{bad}")
        assert res.exit_code != 0 and "--shift-min" in res.output.replace("\n", "") and "Traceback" not in res.output


def test_eval_of_one_class_reports_undefined_rates_as_null(tmp_path):
    from graspkit.io.container_scans import PickLabel, read_pick_labels, write_pick_labels

    data = tmp_path / "successes"
    assert run("--seed", "2", "verify", "simulate", "--n", 1, "--picks-min", 4, "--picks-max", 4,
               "--out", data).exit_code == 0
    labels = read_pick_labels(data / "labels.csv")  # keep the successes alone, as a cell's good day records
    write_pick_labels(data / "labels.csv", [PickLabel(x.before_seq, x.after_seq, x.label if x.label == 0 else None,
                                                      x.mode) for x in labels])
    n0 = sum(x.label == 0 for x in labels)
    assert n0 > 0
    res = run("verify", "eval", data, "--out", tmp_path / "ev", "--json")
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)
    assert m["failures"] == 0 and m["successes"] == n0
    assert m["fn_rate"] is None and m["roc_auc"] is None and m["accuracy_failure"] is None
    assert m["criteria_met"] is False and "FN n/a" in m["criteria_statement"]
    assert json.loads((tmp_path / "ev" / "metrics.json").read_text())["fn_rate"] is None


def test_init_fine_tunes_from_a_bundle_keeping_its_transform(tiny_data, tmp_path):
    from safetensors.numpy import load_file

    base, tuned, fresh = tmp_path / "base", tmp_path / "tuned", tmp_path / "fresh"
    assert run("verify", "train", tiny_data, "--out", base, "--epochs", "1", "--batch-size", "8",
               "--width", "40", "--height", "24").exit_code == 0
    # another split seed gives another fit part: a fresh model refits the standardisation ...
    assert run("--seed", "1", "verify", "train", tiny_data, "--out", fresh, "--epochs", "1",
               "--batch-size", "8", "--width", "40", "--height", "24").exit_code == 0
    # ... a warm start keeps the bundle's, and with lr 0 Adam leaves every weight where it was
    res = run("--seed", "1", "verify", "train", tiny_data, "--out", tuned, "--epochs", "1",
              "--batch-size", "8", "--init", base, "--lr", "0")
    assert res.exit_code == 0, res.output
    cfg = {k: json.loads((m / "config.json").read_text()) for k, m in (("base", base), ("tuned", tuned), ("fresh", fresh))}
    assert cfg["fresh"]["preprocessing"]["g_mean_mm"] != cfg["base"]["preprocessing"]["g_mean_mm"]
    assert cfg["tuned"]["preprocessing"] == cfg["base"]["preprocessing"]
    assert cfg["tuned"]["architecture"] == cfg["base"]["architecture"]
    assert cfg["tuned"]["training"]["init"] == str(base) and "Warm start" in (tuned / "card.md").read_text()
    # the provenance record (nn.contract.provenance): the canonical command and what ran it
    made = cfg["fresh"]["training"]
    assert made["command"].startswith("graspkit --seed 1 verify train ") and made["command"].endswith("--height 24")
    assert made["graspkit_version"] == cfg["fresh"]["graspkit_version"] and made["torch_version"] == torch.__version__
    assert len(made["date"]) == 10 and "CPU" in made["machine"]
    w0, w1 = load_file(str(base / "model.safetensors")), load_file(str(tuned / "model.safetensors"))
    learnt = [k for k in w0 if not k.endswith(("running_mean", "running_var", "num_batches_tracked"))]
    assert learnt and all(np.array_equal(w0[k], w1[k]) for k in learnt)

    # options that contradict the bundle are refused, naming what clashes
    res = run("verify", "train", tiny_data, "--out", tmp_path / "x", "--init", base, "--width", "64")
    assert res.exit_code != 0 and "grid" in res.output and not (tmp_path / "x").exists()
    res = run("verify", "train", tiny_data, "--out", tmp_path / "x", "--init", base, "--context")
    assert res.exit_code != 0 and "--context" in res.output


def test_init_takes_a_shipped_models_name(tiny_data, tmp_path):
    # a new cell starts from the shipped default by its name, as --model takes it
    from graspkit.nn.bundle import packaged_model

    res = run("verify", "train", tiny_data, "--out", tmp_path / "t", "--epochs", "1", "--batch-size", "8",
              "--init", "verify-default", "--lr", "0")
    assert res.exit_code == 0, res.output
    shipped = json.loads((packaged_model("verify-default") / "config.json").read_text())
    tuned = json.loads((tmp_path / "t" / "config.json").read_text())
    assert tuned["preprocessing"]["grid"] == shipped["preprocessing"]["grid"]  # its 80 x 96 grid, kept
    assert tuned["architecture"] == shipped["architecture"]
    res = run("verify", "train", tiny_data, "--out", tmp_path / "u", "--init", "no-such-model")
    assert res.exit_code != 0 and "no-such-model" in res.output and "Traceback" not in res.output


def test_init_refuses_a_bundle_that_is_no_verifier(tiny_data, tmp_path):
    from graspkit.nn.bundle import packaged_model

    # --data: the old spelling of the DATA argument, still accepted (model cards record it)
    res = run("verify", "train", "--data", tiny_data, "--out", tmp_path / "x", "--init", packaged_model("grasp-default"))
    assert res.exit_code != 0 and "architecture.name" in res.output and "verify.cnn" in res.output
    assert not (tmp_path / "x").exists()


def test_train_refuses_a_test_fraction_outside_0_1_by_name(tiny_data, tmp_path):
    res = run("verify", "train", tiny_data, "--out", tmp_path / "m", "--test-fraction", "1.5")
    assert res.exit_code != 0 and "--test-fraction" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "m").exists()
