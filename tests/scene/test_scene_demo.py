"""The scene step of `graspkit demo`: a simulated bin, its pick plan and each object's material."""

import re
from pathlib import Path

from graspkit.cli.demo import DemoContext
from graspkit.report import Report


def test_scene_demo_step_fills_its_section(tmp_path):
    from graspkit.scene.demo import run_demo

    ctx = DemoContext(out_dir=Path(tmp_path), seed=2, device="cpu")
    report = Report("t", tmp_path)
    result = run_demo(report.section("scene"), ctx)
    m = re.match(r"(\d+)/(\d+) objects found, (\d+) right tools, (\d+)/(\d+) materials right", result)
    assert m, result
    found, total, tools, _, picked = map(int, m.groups())
    assert total >= 3 and found == total and tools == total and picked == total
    html = report.write().read_text()
    assert "pick-plan" in html and "expected tool" in html
