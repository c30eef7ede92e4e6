"""Atomic writes, error messages, the HTML report, run-time helpers and the Open3D loader."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from graspkit import runtime
from graspkit.geometry import PinholeCamera
from graspkit.io import DataFormatError, atomic_path, write_json, write_text
from graspkit.io.camera_file import read_camera
from graspkit.report import Report


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "a.txt"
    write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash mid-write")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]  # no temporary left behind
    write_json(target, {"x": 1})
    assert target.read_text().strip() == '{\n  "x": 1\n}'
    with pytest.raises(ValueError):
        write_json(tmp_path / "nan.json", {"x": float("nan")})  # NaN is not JSON
    assert not (tmp_path / "nan.json").exists()


def test_atomic_write_gives_the_usual_file_mode(tmp_path):
    mask = os.umask(0o022)
    try:
        path = write_text(tmp_path / "m.txt", "x")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600


def test_data_format_error_names_the_place():
    e = DataFormatError("expected 10 numbers, found 9", path="scans/a.tsv", line=12, field="distances/mm")
    assert str(e) == "scans/a.tsv, line 12, field 'distances/mm': expected 10 numbers, found 9"
    assert (e.path, e.line, e.field) == ("scans/a.tsv", 12, "distances/mm")
    assert str(DataFormatError("bad")) == "bad"
    assert isinstance(e, ValueError)


def test_read_camera_and_errors(tmp_path):
    cam = PinholeCamera(fx=500.0, fy=400.0, cx=320.0, cy=240.0, width=640, height=480)
    good = tmp_path / "cam.json"
    good.write_text(json.dumps({"K": cam.K.tolist(), "width": 640, "height": 480}))
    assert read_camera(good) == cam
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"fx": 1, "fy": 1, "cx": 0, "width": 4, "height": 4}))
    with pytest.raises(DataFormatError, match=r"bad.json, field 'cy'"):
        read_camera(bad)


def test_report_writes_html_and_images(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = Report("T <&>", tmp_path)
    s = r.section("Step one")
    s.text("a < b").table(["k", "v"], [["x", 0.123456]])
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    png = s.image("curve", fig, "a curve")
    s.image("array", np.zeros((4, 4, 3), np.uint8))
    page = r.write().read_text()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "images/step-one-curve.png" in page and "T &lt;&amp;&gt;" in page and "0.1235" in page
    assert (tmp_path / "images" / "step-one-array.png").is_file()


def test_resolve_device_and_seed():
    import torch

    assert runtime.resolve_device("cpu").type == "cpu"
    assert runtime.resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="device must be one of"):
        runtime.resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            runtime.resolve_device("cuda")
    a = runtime.seed_everything(7).random(3)
    b = runtime.seed_everything(7).random(3)
    np.testing.assert_array_equal(a, b)


def test_track_is_silent_without_cli():
    assert list(runtime.track(range(3), "x")) == [0, 1, 2]


def test_open3d_loads_through_graspkit_without_system_libusb():
    """open3d needs libusb-1.0.so.0; graspkit preloads the wheel's copy, so no system package is needed."""
    code = ("import ctypes.util, sys\n"
            "from graspkit._deps import open3d\n"
            "o3d = open3d()\n"
            "print(o3d.__version__, ctypes.util.find_library('usb-1.0') is not None)\n")
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    version, system_has_libusb = out.stdout.split()
    assert version.startswith("0.")
    if system_has_libusb == "False":  # this machine lacks the Debian package: a plain import fails
        plain = subprocess.run([sys.executable, "-c", "import open3d"], capture_output=True, text=True,
                               env=env, timeout=120)
        assert plain.returncode != 0 and "libusb-1.0.so.0" in plain.stderr
