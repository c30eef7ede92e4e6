"""Cornell and Jacquard readers (and the Jacquard writer) on hand-made files and on the real samples."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from graspkit.geometry import Grasps
from graspkit.io.cornell import find_cornell, read_cornell, read_pcd_depth, read_rectangles
from graspkit.io.errors import DataFormatError
from graspkit.io.jacquard import find_jacquard, read_grasps_txt, read_jacquard, write_jacquard

REAL = Path("/work/shared/realdata")


def _write_cornell(folder: Path, name: str, rect_lines: str, depth: bool = True, cloud: str | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / f"{name}r.png"), np.full((480, 640, 3), 120, np.uint8))
    if depth:
        cv2.imwrite(str(folder / f"{name}d.tiff"), np.full((480, 640), 0.7, np.float32))
    if cloud is not None:
        (folder / f"{name}.txt").write_text(cloud)
    (folder / f"{name}cpos.txt").write_text(rect_lines)


def test_cornell_nan_line_drops_only_its_rectangle(tmp_path):
    lines = "10 10\n50 10\n50 30\n10 30\n" "NaN NaN\n5 5\n6 6\n7 7\n" "100 100\n100 140\n80 140\n80 100\n"
    _write_cornell(tmp_path, "pcd0001", lines)
    g = read_rectangles(tmp_path / "pcd0001cpos.txt")
    assert len(g) == 2
    # first rectangle: opening edge p0 -> p1 along +x, 40 px; jaw 20 px; centre (30, 20)
    assert g.x[0] == pytest.approx(30) and g.y[0] == pytest.approx(20)
    assert g.opening[0] == pytest.approx(40) and g.jaw[0] == pytest.approx(20)
    assert g.angle[0] == pytest.approx(0)
    # third: p0 -> p1 points down the image (+y), i.e. -90 deg in graspkit's convention (= +90 wrapped)
    assert abs(g.angle[1]) == pytest.approx(np.pi / 2)
    assert g.opening[1] == pytest.approx(40)


def test_cornell_bad_lines_name_file_and_line(tmp_path):
    _write_cornell(tmp_path, "pcd0002", "1 2\n3 4 5\n5 6\n7 8\n")
    with pytest.raises(DataFormatError, match=r"pcd0002cpos.txt, line 2"):
        read_rectangles(tmp_path / "pcd0002cpos.txt")
    _write_cornell(tmp_path, "pcd0003", "1 2\n3 x\n5 6\n7 8\n")
    with pytest.raises(DataFormatError, match=r"pcd0003cpos.txt, line 2.*not a number"):
        read_rectangles(tmp_path / "pcd0003cpos.txt")
    _write_cornell(tmp_path, "pcd0004", "1 2\n3 4\n5 6\n")
    with pytest.raises(DataFormatError, match="4 lines per rectangle"):
        read_rectangles(tmp_path / "pcd0004cpos.txt")


PCD_HEADER = """# .PCD v.7 - Point Cloud Data file format
VERSION .7
FIELDS x y z rgb index
SIZE 4 4 4 4 4
TYPE F F F F U
COUNT 1 1 1 1 1
WIDTH {n}
HEIGHT 1
VIEWPOINT 0 0 0 1 0 0 0
POINTS {n}
DATA ascii
"""


def test_cornell_depth_from_pcd_when_no_tiff(tmp_path):
    # points at pixels (row 0, col 5), (row 2, col 639), (row 479, col 0); value = distance
    pts = [(0.3, 0.4, 1.2, 5), (0.0, 0.0, 0.9, 2 * 640 + 639), (-0.6, 0.0, 0.8, 479 * 640)]
    body = "".join(f"{x} {y} {z} 4.2e6 {i}\n" for x, y, z, i in pts)
    _write_cornell(tmp_path / "07", "pcd0705", "10 10\n50 10\n50 30\n10 30\n", depth=False,
                   cloud=PCD_HEADER.format(n=len(pts)) + body)
    (files,) = find_cornell(tmp_path)  # nested folder found
    assert files.depth is None and files.cloud is not None
    sample = read_cornell(files)
    d = sample.depth
    assert d.shape == (480, 640)
    assert d[0, 5] == pytest.approx(np.sqrt(0.3**2 + 0.4**2 + 1.2**2), rel=1e-6)
    assert d[2, 639] == pytest.approx(0.9) and d[479, 0] == pytest.approx(1.0)
    assert np.count_nonzero(d) == 3
    # a cloud in millimetres is converted
    body_mm = "".join(f"{x * 1000} {y * 1000} {z * 1000} 0 {i}\n" for x, y, z, i in pts)
    (tmp_path / "mm.txt").write_text(PCD_HEADER.format(n=3) + body_mm)
    assert read_pcd_depth(tmp_path / "mm.txt")[2, 639] == pytest.approx(0.9)


def test_pcd_errors_name_line_and_field(tmp_path):
    (tmp_path / "a.txt").write_text(PCD_HEADER.format(n=1) + f"0 0 1 0 {640 * 480}\n")
    with pytest.raises(DataFormatError, match=r"a.txt, line 12, field 'index'"):
        read_pcd_depth(tmp_path / "a.txt")
    (tmp_path / "b.txt").write_text(PCD_HEADER.format(n=1).replace("x y z rgb index", "x y z rgb") + "0 0 1 0\n")
    with pytest.raises(DataFormatError, match="field 'FIELDS'"):
        read_pcd_depth(tmp_path / "b.txt")


def test_real_cornell_sample_reads():
    files = find_cornell(REAL / "cornell")
    assert len(files) == 20
    s = read_cornell(files[0])
    assert s.rgb.shape == (480, 640, 3) and s.depth.dtype == np.float32
    lines = [ln for ln in (REAL / "cornell" / "pcd0100cpos.txt").read_text().splitlines() if ln.strip()]
    assert len(s.grasps) == len(lines) // 4
    assert np.all((s.grasps.x > 0) & (s.grasps.x < 640))


def test_jacquard_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (40, 50, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 1.0, (40, 50)).astype(np.float32)
    stereo = depth.copy()
    stereo[3, 4] = 0.0
    mask = depth > 0.7
    g = Grasps.from_arrays([10.0, 20.0], [5.0, 30.0], [0.3, -1.2], [12.0, 20.0], [4.0, 6.0])
    write_jacquard(tmp_path / "obj-a", 3, "obj-a", rgb, depth, stereo, mask, g)
    raw = (tmp_path / "obj-a" / "3_obj-a_stereo_depth.tiff")
    assert cv2.imread(str(raw), cv2.IMREAD_UNCHANGED)[3, 4] == -1.0  # Jacquard marks invalid with -1
    (files,) = find_jacquard(tmp_path)
    assert files.object_id == "obj-a" and files.name == "3_obj-a"
    s = read_jacquard(files, depth="stereo")
    np.testing.assert_array_equal(s.rgb, rgb)
    assert s.depth[3, 4] == 0.0 and s.depth[0, 0] == pytest.approx(depth[0, 0])
    np.testing.assert_array_equal(s.mask, mask)
    np.testing.assert_allclose(s.grasps.angle, g.angle, atol=1e-5)
    np.testing.assert_allclose(s.grasps.opening, g.opening, atol=1e-4)
    # theta on disk is minus graspkit's angle, in degrees
    first = (tmp_path / "obj-a" / "3_obj-a_grasps.txt").read_text().splitlines()[0].split(";")
    assert float(first[2]) == pytest.approx(-np.rad2deg(0.3), abs=1e-3)


def test_jacquard_bad_line(tmp_path):
    p = tmp_path / "0_x_grasps.txt"
    p.write_text("1;2;3;4;5\n1;2;3;4\n")
    with pytest.raises(DataFormatError, match=r"0_x_grasps.txt, line 2"):
        read_grasps_txt(p)
    p.write_text("1;2;3;0;5\n")
    with pytest.raises(DataFormatError, match=r"line 1, field 'w'"):
        read_grasps_txt(p)


def test_real_jacquard_sample_reads():
    files = find_jacquard(REAL / "jacquard")
    assert len(files) == 8 and len({f.object_id for f in files}) == 2
    s = read_jacquard(files[0])
    assert s.rgb.shape == (1024, 1024, 3) and s.mask is not None
    n_lines = len(files[0].path("grasps.txt").read_text().splitlines())
    assert len(s.grasps) == n_lines
    stereo = read_jacquard(files[0], depth="stereo").depth
    assert (stereo == 0).any() and stereo.min() == 0.0  # -1 became "no data"
