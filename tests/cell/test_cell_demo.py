"""The cell step of `graspkit demo` (issue 16, item 6): one bin cleared end to end, each pick shown.
Checked against the scenario's own command, which the section says gives the same run."""

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from graspkit.cli.demo import STEPS, DemoContext
from graspkit.cli.main import app
from graspkit.report import Report

pytestmark = pytest.mark.slow


def test_the_demo_starts_with_the_cell():
    assert STEPS[0] == ("cell", "graspkit.cell.demo:run_demo")


def test_cell_demo_step_is_the_bin_run_of_its_seed(tmp_path, monkeypatch):
    from graspkit.cell import demo

    monkeypatch.setattr(demo, "DEMO_PILE", 2)  # a smaller pile than the demo's, to keep the suite short
    report = Report("t", tmp_path / "demo")
    section = report.section("cell")
    result = demo.run_demo(section, DemoContext(out_dir=Path(tmp_path / "demo"), seed=3, device="cpu"))
    m = re.match(r"bin cell: (\d+)/(\d+) objects in a bin, (\d+) in the right one, (\d+) set aside, (\d+) picks, "
                 r"camera check FN (\d+) FP (\d+)", result)
    assert m, result
    placed, total, right, aside, picks, fn, fp = map(int, m.groups())
    html = report.write().read_text()
    assert "--pile 2 --seed 3" in html

    out = tmp_path / "cli"
    r = CliRunner().invoke(app, ["--quiet", "cell", "run", "--scenario", "bin", "--trials", "1", "--pile", "2",
                                 "--seed", "3", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert total == s["objects"] == 2 and picks == s["picks"]
    assert placed == round(s["clearance"] * s["objects"])
    assert aside == s["set_aside"] and s["manual_sort"] is True
    assert right == round(s["right_bin_rate"] * (placed - aside)) if placed > aside else right == 0
    assert right == round(s["sorted_right_rate"] * total)
    v = s["verification"]["against_success"]
    assert (fn, fp) == (v["fn"], v["fp"])
    lines = [json.loads(x) for x in (out / "picks.jsonl").read_text().splitlines()]
    for p in lines:  # each pick has its strip of key frames and its row (object, tool, material answer)
        assert (tmp_path / "demo" / "images" / f"cell-pick-{p['attempt']}.png").stat().st_size > 5000
        assert p["object"] in html and p["tool"] in html
        if p["predicted"]:
            assert f"{p['predicted']} ({p['confidence']:.2f}" in html
