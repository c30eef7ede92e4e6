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


# --- implausible clouds ---------------------------------------------------------------------------

@pytest.mark.parametrize("transform, expected", [
    (lambda p: np.zeros_like(p), r"every one of the 2500 points is \(0, 0, 0\): no data"),
    (lambda p: p * 1e30, "implausible coordinates"),
    (lambda p: p * 1000.0, "looks like millimetres, not metres"),
    (lambda p: p * np.array([1, 1, -1], np.float32), "behind the camera"),
    (lambda p: np.repeat(p[:1], 5000, axis=0), "one spot, no scene"),
    (lambda p: np.full_like(p, np.nan), "only 0 finite points"),
    (lambda p: p * 30.0, "implausible coordinates"),  # 27-30 m away: neither metres nor millimetres
    (lambda p: p * 0.01, "only 0 of the 2500 points lie 0.05-20 m"),  # 1 cm from the lens
])
@pytest.mark.parametrize("suffix", [".pcd", ".ply"])
def test_implausible_cloud_is_refused_naming_the_file(tmp_path, transform, expected, suffix):
    pts = transform(_scene_points()).astype(np.float32)
    p = (_pcd if suffix == ".pcd" else lambda q, a: _ply(q, a, True))(tmp_path / f"odd{suffix}", pts)
    with pytest.raises(DataFormatError, match=expected) as err:
        read_cloud(p)
    assert str(p) in str(err.value)


def test_plausible_cloud_with_holes_and_zeros_still_reads(tmp_path):
    pts = _scene_points()
    pts[::10] = np.nan  # no return
    pts[1::10] = 0.0  # some sensors write (0, 0, 0) for no return
    c = read_cloud(_pcd(tmp_path / "ok.pcd", pts))
    assert len(c) == len(pts)


def test_implausible_cloud_through_the_cli_is_one_line_and_exit_2(tmp_path):
    p = _pcd(tmp_path / "mm.pcd", _scene_points() * 1000.0)
    for command in ("segment", "plan"):
        r = runner.invoke(app, ["scene", command, str(p), "--json"])
        assert r.exit_code == 2 and "mm.pcd" in r.output and "millimetres" in r.output
        assert len(r.output.strip().splitlines()) == 1


# --- depth images ---------------------------------------------------------------------------------

def _ramp_depth(h: int = 48, w: int = 64) -> np.ndarray:
    """A plausible depth image in metres: a tilted floor about a metre away, one hole."""
    d = 0.9 + 0.3 * np.linspace(0, 1, h)[:, None] + 0.001 * np.arange(w)[None, :]
    d[0, 0] = 0.0
    return d


def test_valid_depth_images_read_as_metres(tmp_path):
    d = _ramp_depth()
    cv2.imwrite(str(tmp_path / "d.png"), np.round(d * 1000).astype(np.uint16))
    np.testing.assert_allclose(read_depth_image(tmp_path / "d.png"), np.round(d * 1000) / 1000)
    cv2.imwrite(str(tmp_path / "d.tiff"), d.astype(np.float32))
    np.testing.assert_allclose(read_depth_image(tmp_path / "d.tiff"), d, atol=1e-6)
    cv2.imwrite(str(tmp_path / "mm.tiff"), (d * 1000).astype(np.float32))  # mm with the scale said: fine
    np.testing.assert_allclose(read_depth_image(tmp_path / "mm.tiff", 0.001), d, atol=1e-6)
    np.testing.assert_allclose(read_depth_image(tmp_path / "d.png", 0.0005), np.round(d * 1000) * 0.0005)


@pytest.mark.parametrize("name, make, expected", [
    ("const.png", lambda d: np.full(d.shape, 1000, np.uint16), "one flat value"),
    ("eight.png", lambda d: np.round(d * 100).astype(np.uint8), "8-bit image: expected a 16-bit PNG in millimetres"),
    ("mm.tiff", lambda d: (d * 1000).astype(np.float32), "looks like millimetres; float depth is in metres"),
    ("const.tiff", lambda d: np.full(d.shape, 0.8, np.float32), "one flat value"),
    ("huge.tiff", lambda d: (d * 1e30).astype(np.float32), "implausible depth"),  # not "millimetres"
])
def test_implausible_depth_image_is_refused_naming_the_file(tmp_path, name, make, expected):
    p = tmp_path / name
    cv2.imwrite(str(p), make(_ramp_depth()))
    with pytest.raises(DataFormatError, match=expected) as err:
        read_depth_image(p)
    assert str(p) in str(err.value)


@pytest.mark.parametrize("scale", ["0", "-0.001", "nan", "1e9", "inf"])
def test_bad_depth_scale_is_refused_naming_the_option(tmp_path, scale):
    d = _ramp_depth()
    cv2.imwrite(str(tmp_path / "d.png"), np.round(d * 1000).astype(np.uint16))
    (tmp_path / "cam.json").write_text('{"fx": 50, "fy": 50, "cx": 32, "cy": 24, "width": 64, "height": 48}')
    args = ["scene", "segment", str(tmp_path / "d.png"), "--intrinsics", str(tmp_path / "cam.json"), "--json"]
    r = runner.invoke(app, [*args, "--depth-scale", scale])
    assert r.exit_code == 2 and "--depth-scale" in r.output and len(r.output.strip().splitlines()) == 1
    with pytest.raises(ValueError, match="--depth-scale"):
        read_depth_image(tmp_path / "d.png", float(scale))
    r = runner.invoke(app, [*args, "--depth-scale", "0.001"])  # a valid scale reaches the segmentation
    assert "--depth-scale" not in r.output


def test_depth_scale_for_a_cloud_file_is_refused(tmp_path):
    p = _pcd(tmp_path / "c.pcd", _scene_points())
    r = runner.invoke(app, ["scene", "segment", str(p), "--depth-scale", "0.001"])
    assert r.exit_code == 2 and "--depth-scale applies to depth images" in r.output
