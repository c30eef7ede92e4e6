"""The point-cloud and depth-image reader refuses broken or implausible input, naming the file:
truncated / corrupt PLY (Open3D only warns and returns garbage), clouds that hold no data or are in
the wrong unit, and depth images that cannot be metres. Valid input still reads."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.io.errors import DataFormatError
from graspkit.io.pointcloud import read_cloud, read_cloud_file, read_depth_image

runner = CliRunner()


def _scene_points(n: int = 2000, seed: int = 0) -> np.ndarray:
    """A plausible camera-frame cloud: a floor 1 m below the camera plus a box on it."""
    rng = np.random.default_rng(seed)
    floor = np.c_[rng.uniform(-0.5, 0.5, n), rng.uniform(-0.4, 0.4, n), rng.uniform(0.99, 1.01, n)]
    box = np.c_[rng.uniform(-0.1, 0.1, n // 4), rng.uniform(-0.1, 0.1, n // 4), rng.uniform(0.89, 0.9, n // 4)]
    return np.vstack([floor, box]).astype(np.float32)


def _ply(path: Path, pts: np.ndarray, binary: bool, count: int | None = None) -> Path:
    n = len(pts) if count is None else count
    fmt = "binary_little_endian" if binary else "ascii"
    head = (f"ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
            "end_header\n")
    if binary:
        path.write_bytes(head.encode() + pts.astype("<f4").tobytes())
    else:
        path.write_text(head + "\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in pts.astype(float).tolist()) + "\n")
    return path


def _pcd(path: Path, pts: np.ndarray) -> Path:
    n = len(pts)
    head = (f"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\n"
            f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n")
    path.write_bytes(head.encode() + pts.astype("<f4").tobytes())
    return path


def _truncate(path: Path, frac: float = 0.5) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * frac)])
    return path


# --- PLY ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("binary", [True, False])
def test_valid_ply_reads_exactly(tmp_path, binary):
    pts = _scene_points()
    c = read_cloud_file(_ply(tmp_path / "c.ply", pts, binary))
    np.testing.assert_allclose(c.points, pts, atol=1e-6)


@pytest.mark.parametrize("make, expected", [
    (lambda p, pts: _truncate(_ply(p, pts, True)), "truncated"),
    (lambda p, pts: _truncate(_ply(p, pts, False)), "truncated"),
    (lambda p, pts: _ply(p, pts, True, count=len(pts) + 50), "declares 2550 vertices"),
    (lambda p, pts: p.write_text(_ply(p, pts, False).read_text().replace("end_header\n", "end_header\nabc def ghi\n")),
     "not a number: 'abc'"),
    (lambda p, pts: p.write_bytes(b""), "not a PLY file"),
    (lambda p, pts: p.write_text("ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\n"
                                 "end_header\n"), "no vertex element"),
])
def test_broken_ply_is_refused_naming_the_file(tmp_path, make, expected):
    p = tmp_path / "broken.ply"
    make(p, _scene_points())
    with pytest.raises(DataFormatError, match=expected) as err:
        read_cloud_file(p)
    assert str(p) in str(err.value)


def test_ply_with_latin1_comment_still_reads(tmp_path):
    pts = _scene_points()
    p = _ply(tmp_path / "c.ply", pts, False)
    p.write_bytes(p.read_bytes().replace(b"ply\n", "ply\ncomment capteur \xe9t\xe9\n".encode("latin-1"), 1))
    np.testing.assert_allclose(read_cloud_file(p).points, pts, atol=1e-6)


def test_truncated_ply_through_the_cli_is_one_line_and_exit_2(tmp_path):
    p = _truncate(_ply(tmp_path / "trunc.ply", _scene_points(), True))
    r = runner.invoke(app, ["scene", "segment", str(p), "--json"])
    assert r.exit_code == 2, r.output
    assert "trunc.ply" in r.output and "Open3D" not in r.output
    assert len(r.output.strip().splitlines()) == 1
