"""The tabletop scenario end to end: a carton picked by the default grasp model through physics,
the same trial repeated gives the same result, and the CLI's outputs and refusals."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

import graspkit.cell  # noqa: F401

pytest.importorskip("mujoco")

from faultcheck import refused  # noqa: E402
from graspkit.cli.main import app  # noqa: E402

runner = CliRunner()


@pytest.mark.slow
def test_carton_is_picked_held_and_placed_and_the_trial_repeats():
    from graspkit.cell.tabletop import HELD_RISE, TabletopCell, run_trial
    from graspkit.models.registry import load

    predictor = load("grasp-default", device="cpu")
    tc = TabletopCell("carton", 0, seed=3)
    try:
        a = run_trial(tc, predictor, 3, 0, 0)
        b = run_trial(tc, predictor, 3, 0, 0)
    finally:
        tc.close()
    assert a.success and a.held and a.cause is None, a.to_dict()
    assert a.rise_m >= HELD_RISE
    assert a.grasp == b.grasp and a.rise_m == b.rise_m and a.execution_s == b.execution_s
    assert a.perception_ms > 0 and a.planning_ms > 0 and a.execution_s > 3.0  # the 3 s hold is inside


@pytest.mark.slow
def test_an_object_the_jaws_do_not_let_go_over_the_bin_is_not_released_not_dropped(monkeypatch):
    """The release's own check: jaws that stay shut over the bin (the release's OPEN made CLOSED)
    carry the carton up again as the gripper backs off; the trial says so, not "dropped"."""
    import graspkit.cell.tabletop as tabletop
    from graspkit.models.registry import load

    predictor = load("grasp-default", device="cpu")
    tc = tabletop.TabletopCell("carton", 0, seed=3)
    monkeypatch.setattr(tabletop, "OPEN", tabletop.CLOSED)  # the release reads it (and _retreat, not reached)
    try:
        r = tabletop.run_trial(tc, predictor, 3, 0, 0)
    finally:
        tc.close()
    assert r.held and not r.success and r.cause == "not released", r.to_dict()


@pytest.mark.slow
def test_cli_run_writes_trials_summary_and_report(tmp_path):
    out = tmp_path / "run"
    r = runner.invoke(app, ["cell", "run", "--scenario", "tabletop", "--trials", "1", "--seed", "3",
                            "--objects", "carton", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    for key in ("scenario", "trials", "success_rate", "per_object", "picks_per_hour_sim", "perception_ms", "failures"):
        assert key in summary
    assert summary["scenario"] == "tabletop" and summary["trials"] == 1
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["object"] == "carton"
    assert json.loads((out / "summary.json").read_text())["trials"] == 1
    html = (out / "index.html").read_text()
    assert "Key frames" in html and list((out / "images").glob("*camera.png"))


@pytest.mark.parametrize("args,names", [
    (["--trials", "0"], ["--trials"]),
    (["--objects", "carton,no_such_object"], ["--objects", "no_such_object"]),
    (["--scenario", "container", "--objects", "carton"], ["--objects", "parcel wall"]),
    (["--scenario", "kitchen"], ["--scenario", "kitchen"]),
    # a model of another job is refused before the cell is built, naming both jobs
    (["--model", "material-default"], ["--model", "material model", "grasp model"]),
    (["--scenario", "container", "--model", "grasp-default"], ["--model", "grasp model", "verify model"]),
    (["--scenario", "conveyor", "--model", "verify-default"], ["--model", "verify model", "points model"]),
    (["--scenario", "container", "--station"], ["--station", "bin"]),
    (["--scenario", "bin", "--as-predicted"], ["--as-predicted", "tabletop"]),
])
def test_cli_refuses_bad_input_naming_the_option(tmp_path, args, names):
    r = runner.invoke(app, ["cell", "run", "--out", str(tmp_path / "o"), *args])
    refused(r, *names)
    assert not (tmp_path / "o" / "summary.json").exists()
