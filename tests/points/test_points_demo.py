"""The demo step runs the shipped default models on new simulated scenes."""

import pytest

from graspkit.cli.demo import DemoContext
from graspkit.report import Report


@pytest.mark.slow
def test_demo_step_with_shipped_models(tmp_path):
    from graspkit.points.demo import run_demo

    report = Report("t", tmp_path)
    section = report.section("points")
    line = run_demo(section, DemoContext(out_dir=tmp_path, seed=0, device="cpu"))
    assert line.startswith("conveyor ") and "supports " in line
    assert (tmp_path / "images" / "points-conveyor-predictions.png").is_file()
    assert (tmp_path / "images" / "points-supports-predictions.png").is_file()
    assert any("<table>" in p for p in section.parts)
