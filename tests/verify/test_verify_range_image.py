"""Spherical range images, difference images and the pair transform against hand-made scans."""

from __future__ import annotations

import numpy as np
import pytest

from graspkit.io.container_scans import ContainerScan
from graspkit.verify.difference import PairTransform, difference_image, raw_pair
from graspkit.verify.range_image import RangeGrid, project_scan


def scan_of(f, yaws, pitches, seq=0) -> ContainerScan:
    yy, pp = np.meshgrid(yaws, pitches)
    return ContainerScan(seq, f(yy, pp), yaws, pitches)


def brute_nearest(scan: ContainerScan, grid: RangeGrid):
    """An independent nearest-neighbour projection (all pairwise distances)."""
    gy, gp = grid.angles()
    sy, sp = scan.yaw_grid.ravel(), scan.pitch_grid.ravel()
    d2 = (gy.ravel()[:, None] - sy[None]) ** 2 + (gp.ravel()[:, None] - sp[None]) ** 2
    j = np.argmin(d2, axis=1)
    near = np.sqrt(d2[np.arange(len(j)), j]) <= grid.max_gap_deg
    r = scan.distances.ravel()[j]
    valid = near & (r > 0) & (r < scan.max_range_mm)
    return np.where(valid, r, grid.fill_mm).reshape(grid.shape), valid.reshape(grid.shape)


def test_cells_on_sample_angles_read_the_sample():
    f = lambda y, p: 1000.0 + 10 * y + 3 * p  # noqa: E731
    scan = scan_of(f, np.arange(109.0, 29.0, -1.0), np.arange(-25.0, 45.5, 0.5))
    grid = RangeGrid(yaw_min=30, yaw_max=109, pitch_min=-25, pitch_max=45, width=80, height=71)
    img = project_scan(scan, grid, cache=False)
    gy, gp = grid.angles()
    assert img.valid.all() and np.allclose(img.range_mm, f(gy, gp))
    assert gp[0, 0] == 45 and gp[-1, 0] == -25 and gy[0, 0] == 30  # the paper's D: pitch_max on top


def test_matches_brute_force_nearest_neighbour_on_an_irregular_pattern():
    rng = np.random.default_rng(0)
    yaws = np.sort(rng.uniform(30, 109, 60))[::-1]
    pitches = np.sort(rng.uniform(-25, 45, 90))
    scan = scan_of(lambda y, p: rng.uniform(500, 7000, y.shape), yaws, pitches)
    scan.distances[rng.random(scan.distances.shape) < 0.1] = 8191.0
    grid = RangeGrid(width=37, height=29)
    img = project_scan(scan, grid, cache=False)
    r, v = brute_nearest(scan, grid)
    assert np.array_equal(img.valid, v) and np.allclose(img.range_mm, r)


def test_same_size_whatever_the_sample_rate_and_cache_gives_same_result():
    grid = RangeGrid(width=40, height=30)
    f = lambda y, p: 2000.0 + 0 * y + 20 * p  # noqa: E731
    a = project_scan(scan_of(f, np.arange(109.0, 29.0, -1.0), np.linspace(-25, 45, 130)), grid)
    b = project_scan(scan_of(f, np.arange(109.0, 29.0, -0.5), np.linspace(-25, 45, 160)), grid)
    assert a.range_mm.shape == b.range_mm.shape == (30, 40)
    gy, gp = grid.angles()
    for img, rows in ((a, 130), (b, 160)):  # nearest row is at most half a row of pitch away
        assert np.abs(img.range_mm - f(gy, gp)).max() <= 20 * 70 / (rows - 1) / 2 + 1e-3
    again = project_scan(scan_of(f, np.arange(109.0, 29.0, -1.0), np.linspace(-25, 45, 130)), grid)
    assert np.array_equal(again.range_mm, a.range_mm)


def test_no_return_cells_are_marked_not_short():
    yaws, pitches = np.arange(109.0, 29.0, -1.0), np.arange(-25.0, 45.5, 0.5)
    scan = scan_of(lambda y, p: np.full(y.shape, 3000.0), yaws, pitches)
    yy, pp = np.meshgrid(yaws, pitches)
    scan.distances[(yy > 60) & (yy < 80) & (pp > 0) & (pp < 10)] = 8191.0  # nothing came back
    scan.distances[(yy > 90) & (pp < -10)] = 0.0  # the other no-return code
    grid = RangeGrid(yaw_min=20, yaw_max=109, width=90, height=71)  # yaw 20..29 lies outside the scan
    img = project_scan(scan, grid)
    gy, gp = grid.angles()
    assert not img.valid[(gy > 61) & (gy < 79) & (gp > 1) & (gp < 9)].any()
    assert not img.valid[(gy > 91) & (gp < -11)].any()
    assert not img.valid[gy < 27.5].any()  # beyond max_gap_deg of any sample
    assert img.valid[(gy > 35) & (gy < 55)].all()
    assert np.all(img.range_mm[~img.valid] == 8191.0) and np.all(img.range_mm[img.valid] == 3000.0)


def test_difference_sign_removed_positive_fallen_negative():
    yaws, pitches = np.arange(109.0, 29.0, -1.0), np.arange(-25.0, 45.5, 0.5)
    yy, pp = np.meshgrid(yaws, pitches)
    wall = np.full(yy.shape, 3000.0)
    box = (yy > 50) & (yy < 60) & (pp > 0) & (pp < 10)
    fallen = (yy > 80) & (yy < 90) & (pp < -15)
    before = ContainerScan(1, np.where(box, 2600.0, wall), yaws, pitches)
    after = ContainerScan(2, np.where(fallen, 1800.0, wall), yaws, pitches)
    after.distances[0, :5] = 8191.0
    grid = RangeGrid(width=80, height=71)
    b, a = project_scan(before, grid), project_scan(after, grid)
    g = difference_image(b, a)
    gy, gp = grid.angles()
    assert np.allclose(g[(gy > 51) & (gy < 59) & (gp > 1) & (gp < 9)], 400.0)
    assert np.allclose(g[(gy > 81) & (gy < 89) & (gp < -16)], -1200.0)
    assert np.all(g[~a.valid] == 0) and raw_pair(b, a)[2][~a.valid].sum() == 0


def test_transform_standardises_and_round_trips_through_config():
    rng = np.random.default_rng(1)
    raws = rng.normal(50.0, 200.0, (20, 4, 6, 8)).astype(np.float32)
    raws[:, 1:3] = rng.random((20, 2, 6, 8)) < 0.8           # validity masks
    raws[:, 3] = np.where(raws[:, 1] > 0, rng.uniform(1000, 4000, (20, 6, 8)), 0.0)
    t = PairTransform(grid=RangeGrid(width=8, height=6)).fit(raws)
    assert t.g_mean == pytest.approx(raws[:, 0].astype(np.float64).mean())
    assert t.g_std == pytest.approx(raws[:, 0].astype(np.float64).std())
    x = t.standardise(raws)
    assert x.shape == (20, 3, 6, 8)                            # the paper's input: G and the masks only
    assert abs(x[:, 0].mean()) < 1e-5 and x[:, 0].std() == pytest.approx(1.0, abs=1e-4)
    assert np.array_equal(x[:, 1:], raws[:, 1:3])
    t2 = PairTransform.from_config(t.to_config())
    assert t2 == t and t.to_config()["input_shape"] == [3, 6, 8]
    with pytest.raises(ValueError, match="4 channels"):
        t.standardise(raws[:, :3])


def test_context_transform_adds_the_standardised_before_range_where_valid():
    rng = np.random.default_rng(2)
    raws = np.zeros((10, 4, 6, 8), np.float32)
    raws[:, 0] = rng.normal(0, 300, (10, 6, 8))
    raws[:, 1] = rng.random((10, 6, 8)) < 0.7
    raws[:, 2] = 1
    raws[:, 3] = np.where(raws[:, 1] > 0, rng.uniform(1000, 4000, (10, 6, 8)), 0.0)
    t = PairTransform(grid=RangeGrid(width=8, height=6), context=True).fit(raws)
    valid = raws[:, 1] > 0
    assert t.r_mean == pytest.approx(raws[:, 3][valid].astype(np.float64).mean())
    x = t.standardise(raws)
    assert x.shape == (10, 4, 6, 8)
    assert np.all(x[:, 3][~valid] == 0)                       # no return: 0, not a distance
    assert abs(x[:, 3][valid].mean()) < 1e-4 and x[:, 3][valid].std() == pytest.approx(1.0, abs=1e-3)
    cfg = t.to_config()
    assert cfg["channels"][-1] == "range_before_std" and cfg["input_shape"] == [4, 6, 8]
    assert PairTransform.from_config(cfg) == t
    with pytest.raises(ValueError, match="channels"):
        PairTransform.from_config({**cfg, "channels": ["difference_std"]})


def test_rectilinear_shortcut_equals_the_kd_tree():
    from graspkit.verify.range_image import nearest_sample_map, rectilinear_sample_map

    rng = np.random.default_rng(4)
    yaws = np.sort(rng.uniform(28, 111, 80))[::-1]
    rows = np.sort(rng.uniform(-27, 47, 143))
    grid = RangeGrid(width=64, height=48, max_gap_deg=1.5)
    yy, pp = np.meshgrid(yaws, rows)
    i_tree, c_tree = nearest_sample_map(yy.ravel(), pp.ravel(), grid)
    i_fast, c_fast = rectilinear_sample_map(yaws, rows, grid)
    assert np.array_equal(c_tree, c_fast) and np.array_equal(i_tree[c_tree], i_fast[c_fast])
