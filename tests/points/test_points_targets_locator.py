"""Schematic targets and the locator, against hand-computed values."""

import numpy as np
import pytest

from graspkit.io.point_labels import LabelledPoint
from graspkit.points.locator import locate
from graspkit.points.targets import input_to_output, output_to_input, render_schematic


def test_grid_mapping_round_trip():
    # output pixel 0 covers input pixels 0..3, centre 1.5; output pixel 71 covers 284..287
    assert output_to_input(0, 4) == 1.5
    assert output_to_input(71, 4) == 285.5
    assert input_to_output(285.5, 4) == 71
    x = np.linspace(0, 287, 11)
    np.testing.assert_allclose(output_to_input(input_to_output(x, 4), 4), x)


def test_gradient_circle_values():
    # point at input (41.5, 21.5) = output (10, 5); radius 12 input px = 3 output px
    maps = render_schematic([LabelledPoint(41.5, 21.5, "b", 12.0)], ["a", "b"], (64, 64), 4, 99.0)
    assert maps.shape == (2, 16, 16)
    assert maps[0].max() == 0.0
    assert maps[1, 5, 10] == pytest.approx(1.0)
    assert maps[1, 5, 11] == pytest.approx(1 - 1 / 3)
    assert maps[1, 6, 11] == pytest.approx(1 - np.sqrt(2) / 3)
    assert maps[1, 5, 13] == pytest.approx(0.0)      # exactly at the radius
    assert maps[1, 5, 14] == 0.0
    assert (maps[1] > 0).sum() == 25                # lattice points strictly inside a radius-3 disc: 29 - 4 on it


def test_default_radius_and_overlap_keeps_max():
    pts = [LabelledPoint(9.5, 9.5, "a"), LabelledPoint(17.5, 9.5, "a")]
    maps = render_schematic(pts, ["a"], (32, 32), 4, 8.0)
    # output centres (2, 2) and (4, 2), radius 2: the middle pixel (3, 2) is 0.5 from both
    assert maps[0, 2, 3] == pytest.approx(0.5)
    assert maps[0, 2, 2] == pytest.approx(1.0) and maps[0, 2, 4] == pytest.approx(1.0)


def test_size_must_fit_stride():
    with pytest.raises(ValueError, match="multiple"):
        render_schematic([], ["a"], (30, 32), 4, 8.0)


def test_locator_finds_rendered_points_subpixel():
    rng = np.random.default_rng(0)
    pts = [LabelledPoint(float(x), float(y), t, 12.0) for x, y, t in
           zip(rng.uniform(20, 268, 6), rng.uniform(20, 268, 6), ["a", "b", "c", "a", "b", "c"])]
    # keep them apart (more than the circle diameter)
    pts = [p for i, p in enumerate(pts) if all(np.hypot(p.x - q.x, p.y - q.y) > 30 for q in pts[:i])]
    maps = render_schematic(pts, ["a", "b", "c"], (288, 288), 4, 12.0)
    dets = locate(maps, radius=3, threshold=0.5, stride=4)
    assert len(dets) == len(pts)
    for p in pts:
        d = min(dets, key=lambda d: np.hypot(d.x - p.x, d.y - p.y))
        assert ["a", "b", "c"][d.type] == p.type
        assert np.hypot(d.x - p.x, d.y - p.y) < 1.5  # input px (0.4 output px)
        assert 0.5 < d.score <= 1.0


def test_locator_merges_maxima_closer_than_filter_and_thresholds():
    m = np.zeros((1, 20, 20), np.float32)
    m[0, 5, 5], m[0, 5, 6] = 0.9, 0.8       # neighbours: one peak
    m[0, 15, 15] = 0.4                      # below threshold
    m[0, 10, 2], m[0, 10, 3] = 0.7, 0.7     # plateau: one peak between the two pixels
    dets = locate(m, radius=3, threshold=0.5, stride=1)
    assert len(dets) == 2
    assert (dets[0].x, dets[0].y, dets[0].score) == (pytest.approx(5.0 + 0.8 / 1.7, abs=1e-6), 5.0, pytest.approx(0.9))
    assert dets[1].x == pytest.approx(2.5) and dets[1].y == pytest.approx(10.0)


def test_locator_rejects_bad_shape():
    with pytest.raises(ValueError, match=r"\(K, h, w\)"):
        locate(np.zeros((8, 8)), 3)
