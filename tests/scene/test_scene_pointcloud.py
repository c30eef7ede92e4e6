"""Point-cloud input: PCD/PLY files (incl. the real organised Kinect clouds) and depth + intrinsics."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from graspkit.geometry.camera import PinholeCamera
from graspkit.io.errors import DataFormatError
from graspkit.io.pointcloud import PointCloud, read_cloud, read_pcd_header, write_pcd

REAL = Path("/work/shared/realdata/pcl")
KINECT_FRAME = REAL / "frame_20121214T142255.814212.pcd"
needs_real = pytest.mark.skipif(not KINECT_FRAME.is_file(), reason="real PCL sample clouds not present")


@needs_real
def test_real_kinect_cloud_is_organised_with_nan_holes():
    c = read_cloud(KINECT_FRAME)
    assert c.organised and c.points.shape == (480, 640, 3)
    nan = ~np.isfinite(c.points).all(axis=2)
    assert 0.05 < nan.mean() < 0.3  # the Kinect's holes and borders
    pts, idx = c.flat()
    assert len(pts) == (~nan).sum() and np.all(np.isfinite(pts))
    assert 0.5 < np.median(pts[:, 2]) < 1.5  # a floor about a metre away, metres not millimetres
    assert c.colors is not None and c.colors.shape == (480, 640, 3)


@needs_real
def test_real_binary_compressed_header():
    h = read_pcd_header(REAL / "milk_color.pcd")
    assert h.data == "binary_compressed" and h.fields == ("x", "y", "z", "rgba") and h.points == 13704
    c = read_cloud(REAL / "milk_color.pcd")
    assert not c.organised and c.points.shape == (13704, 3)


def test_ascii_pcd_written_by_hand(tmp_path):
    p = tmp_path / "hand.pcd"
    p.write_text("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\n"
                 "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n0.1 0.2 1.0\nnan nan nan\n-0.5 0.25 2.0\n0 0 3\n")
    c = read_cloud(p)
    assert c.points.shape == (2, 2, 3)
    np.testing.assert_allclose(c.points[0, 0], [0.1, 0.2, 1.0], atol=1e-6)
    assert np.isnan(c.points[0, 1]).all()
    np.testing.assert_allclose(c.points[1, 0], [-0.5, 0.25, 2.0], atol=1e-6)


def test_write_read_round_trip_keeps_grid_nan_colours_and_labels(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (6, 8, 3))
    pts[2, 3] = np.nan
    col = rng.uniform(0, 1, (6, 8, 3))
    lab = rng.integers(0, 5, (6, 8))
    write_pcd(tmp_path / "c.pcd", PointCloud(pts, col, lab))
    r = read_cloud(tmp_path / "c.pcd")
    assert r.grid == (6, 8)
    np.testing.assert_allclose(np.nan_to_num(r.points, nan=9), np.nan_to_num(pts.astype(np.float32), nan=9), atol=1e-6)
    np.testing.assert_array_equal(r.labels, lab)
    assert np.abs(r.colors - col).max() <= 0.5 / 255 + 1e-9


def test_ply_through_open3d(tmp_path):
    from graspkit._deps import open3d

    o3d = open3d()
    pts = np.array([[0, 0, 1.0], [0.1, 0, 1.0], [0, 0.2, 1.5]])
    o3d.io.write_point_cloud(str(tmp_path / "c.ply"), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    np.testing.assert_allclose(read_cloud(tmp_path / "c.ply").points, pts, atol=1e-6)


def test_depth_image_plus_intrinsics_deprojects_like_the_pinhole_model(tmp_path):
    cam = PinholeCamera(fx=500, fy=400, cx=31.5, cy=23.5, width=64, height=48)
    depth = np.full((48, 48 + 16), 1.25)
    depth[:, :8] = 1.3  # a step: a depth image of one flat value is refused
    depth[0, 0] = 0.0  # no return
    cv2.imwrite(str(tmp_path / "d.png"), np.round(depth * 1000).astype(np.uint16))
    (tmp_path / "cam.json").write_text('{"fx": 500, "fy": 400, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}')
    c = read_cloud(tmp_path / "d.png", tmp_path / "cam.json")
    assert c.grid == (48, 64) and np.isnan(c.points[0, 0]).all()
    # pixel (x=41.5 -> col 41 is 9.5 px right of cx): x = 9.5 / 500 * 1.25
    np.testing.assert_allclose(c.points[10, 41], [9.5 / 500 * 1.25, -13.5 / 400 * 1.25, 1.25], atol=1e-9)
    np.save(tmp_path / "d.npy", depth)
    np.testing.assert_allclose(np.nan_to_num(read_cloud(tmp_path / "d.npy", cam).points), np.nan_to_num(c.points))


def test_bad_pcd_headers_name_line_and_field(tmp_path):
    head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 2\nPOINTS {n}\nDATA {d}\n"
    p = tmp_path / "a.pcd"
    p.write_text(head.format(n=30, d="ascii"))
    with pytest.raises(DataFormatError, match=r"a\.pcd, line 8, field 'POINTS'.*= 20, but POINTS is 30"):
        read_cloud(p)
    p.write_text(head.format(n=20, d="zip"))
    with pytest.raises(DataFormatError, match=r"line 9, field 'DATA'"):
        read_cloud(p)
    p.write_text(head.replace("x y z", "x y intensity").format(n=20, d="ascii"))
    with pytest.raises(DataFormatError, match=r"line 2, field 'FIELDS': no z field"):
        read_cloud(p)
    p.write_text(head.format(n=20, d="ascii") + "0 0 1\n")  # 1 of 20 points
    with pytest.raises(DataFormatError, match=r"field .POINTS.: header promises 20 points, the data has 1 lines"):
        read_cloud(p)


def test_depth_errors_are_precise(tmp_path):
    cv2.imwrite(str(tmp_path / "d.png"), (900 + np.arange(24).reshape(4, 6)).astype(np.uint16))
    with pytest.raises(DataFormatError, match=r"d\.png: a depth image needs camera intrinsics"):
        read_cloud(tmp_path / "d.png")
    cam = PinholeCamera(fx=5, fy=5, cx=2, cy=2, width=5, height=5)
    with pytest.raises(DataFormatError, match=r"depth is 6x4, the intrinsics say 5x5"):
        read_cloud(tmp_path / "d.png", cam)
    with pytest.raises(DataFormatError, match=r"unknown suffix '\.xyz'"):
        read_cloud(tmp_path / "c.xyz")
    with pytest.raises(FileNotFoundError):
        read_cloud(tmp_path / "missing.pcd")
