"""The command line: light help, version, global options, lazy job groups, the demo runner."""

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from graspkit import __version__
from graspkit.cli import demo as demo_mod
from graspkit.cli.main import JOBS, app

runner = CliRunner()


def test_help_imports_no_heavy_module():
    code = ("import sys\n"
            "from typer.testing import CliRunner\n"
            "from graspkit.cli.main import app\n"
            "r = CliRunner().invoke(app, ['--help'])\n"
            "assert r.exit_code == 0, r.output\n"
            "heavy = [m for m in ('torch', 'open3d', 'mujoco', 'optuna', 'onnxruntime', 'matplotlib',\n"
            "         'graspkit.verify.cli', 'graspkit.grasp.cli') if m in sys.modules]\n"
            "print(' '.join(heavy) or 'none')\n"
            "print(r.output)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    first, _, help_text = out.stdout.partition("\n")
    assert first == "none"
    for job in JOBS:
        assert job in help_text
    assert "demo" in help_text and "--device" in help_text


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"graspkit {__version__}"


def test_bad_device_is_rejected():
    r = runner.invoke(app, ["--device", "tpu", "demo", "--help"])
    assert r.exit_code != 0


@pytest.mark.parametrize("job", sorted(JOBS))
def test_each_job_group_loads_and_has_help(job):
    r = runner.invoke(app, [job, "--help"])
    assert r.exit_code == 0, r.output
    assert "Usage" in r.output


def test_demo_runner_reports_every_step(tmp_path, monkeypatch):
    monkeypatch.setattr(demo_mod, "STEPS", [("geometry", "graspkit.cli.demo:geometry_step"),
                                            ("future", "graspkit.no_such_job.demo:run_demo")])
    r = runner.invoke(app, ["--quiet", "--seed", "3", "demo", "--out", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    steps = {s["step"]: s for s in summary["steps"]}
    assert steps["future"]["result"] == "not built yet"
    assert "opening" in steps["geometry"]["result"]
    page = (tmp_path / "index.html").read_text()
    assert "images/geometry-grasp-rectangle.png" in page and "not part of this build" in page
    assert (tmp_path / "images" / "geometry-grasp-rectangle.png").stat().st_size > 1000
