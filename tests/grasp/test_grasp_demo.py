"""The grasp step of `graspkit demo` with the shipped default model."""

from __future__ import annotations

from pathlib import Path

from graspkit.cli.demo import DemoContext
from graspkit.report import Report


def test_demo_step_fills_its_section(tmp_path):
    from graspkit.grasp.demo import N_SCENES, run_demo

    report = Report("t", tmp_path)
    section = report.section("grasp")
    line = run_demo(section, DemoContext(out_dir=tmp_path, seed=0, device="cpu"))
    assert "simulated scenes: top grasp correct (rectangle metric)" in line and line.endswith("hold (geometry)")
    assert 0 <= int(line.split("/")[0]) <= N_SCENES
    images = list(Path(tmp_path, "images").glob("*.png"))
    assert len(images) == N_SCENES
    html = "".join(section.parts)
    assert "<table>" in html and "robot position (m)" in html and "holds (geometry)" in html


def test_default_model_is_shipped_and_lean():
    import json

    from graspkit.grasp.inference import resolve_model_dir

    folder = resolve_model_dir(None)
    config = json.loads((folder / "config.json").read_text())
    assert config["architecture"]["hparams"]["stem_stride"] == 2
    assert (folder / "model.onnx").is_file()
    assert "Command: `graspkit" in (folder / "card.md").read_text()
