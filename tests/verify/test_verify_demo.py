"""The verify demo step runs the shipped default model on a fresh simulated sequence."""

from __future__ import annotations

import re

from graspkit.cli.demo import DemoContext
from graspkit.report import Report


def test_demo_step_fills_its_section(tmp_path):
    from graspkit.verify.demo import run_demo

    report = Report("t", tmp_path)
    section = report.section("verify")
    result = run_demo(section, DemoContext(out_dir=tmp_path, seed=0, device="cpu"))
    m = re.match(r"(\d+)/(\d+) evaluable picks judged correctly", result)
    assert m and int(m.group(1)) <= int(m.group(2)) and int(m.group(2)) > 0
    assert list((tmp_path / "images").glob("verify-pick-*.png"))
    html = "".join(section.parts)
    assert "p_failure" in html and "<table>" in html
