"""Grasps, rectangles, IoU and the rectangle metric against hand-computed and second-method results."""

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from graspkit.geometry import (Grasps, angle_difference, grasp_matches, rectangle_iou,
                               top_grasp_correct, wrap_angle)


def random_grasps(rng, n=50):
    return Grasps.from_arrays(x=rng.uniform(0, 640, n), y=rng.uniform(0, 480, n),
                              angle=rng.uniform(-np.pi, np.pi, n), opening=rng.uniform(5, 80, n),
                              jaw=rng.uniform(5, 40, n), quality=rng.uniform(0, 1, n))


def test_corners_by_hand_axis_aligned_and_vertical():
    g = Grasps.from_arrays(x=[10.0, 0.0], y=[20.0, 0.0], angle=[0.0, np.pi / 2], opening=[8.0, 4.0], jaw=[2.0, 2.0])
    c = g.corners()
    # angle 0: opening along +x, jaw along image y
    np.testing.assert_allclose(c[0], [[6, 19], [14, 19], [14, 21], [6, 21]])
    # angle +90 deg: the closing direction points up the screen (-y), p0 -> p1 spans the opening
    np.testing.assert_allclose(c[1], [[-1, 2], [-1, -2], [1, -2], [1, 2]], atol=1e-12)
    assert np.isclose(np.linalg.norm(c[1, 1] - c[1, 0]), 4.0)


def test_angle_is_counter_clockwise_on_screen():
    g = Grasps.from_arrays(x=[0.0], y=[0.0], angle=[np.pi / 4], opening=[2 * np.sqrt(2)], jaw=[1.0])
    a, b = g.jaw_points()
    # the second jaw lies to the right and ABOVE (smaller row) the first
    np.testing.assert_allclose(b[0] - a[0], [2.0, -2.0])


def test_corners_round_trip(rng=np.random.default_rng(1)):
    g = random_grasps(rng)
    back = Grasps.from_corners(g.corners(), quality=g.quality)
    for f in ("x", "y", "opening", "jaw", "quality"):
        np.testing.assert_allclose(getattr(back, f), getattr(g, f), atol=1e-9)
    np.testing.assert_allclose(angle_difference(back.angle, g.angle), 0, atol=1e-9)


def test_from_corners_hand_case_cornell_order():
    # a Cornell rectangle: first edge (p0 -> p1) spans the opening, 40 px wide at 45 deg on screen
    p0 = np.array([100.0, 100.0])
    d = np.array([1.0, -1.0]) / np.sqrt(2)
    n = np.array([1.0, 1.0]) / np.sqrt(2)
    corners = np.array([p0, p0 + 40 * d, p0 + 40 * d + 10 * n, p0 + 10 * n])
    g = Grasps.from_corners(corners)
    assert np.isclose(g.angle[0], np.pi / 4)
    assert np.isclose(g.opening[0], 40) and np.isclose(g.jaw[0], 10)
    np.testing.assert_allclose([g.x[0], g.y[0]], corners.mean(axis=0))


def test_wrap_angle_range_and_symmetry():
    a = np.linspace(-3 * np.pi, 3 * np.pi, 1001)
    w = wrap_angle(a)
    assert np.all(w > -np.pi / 2 - 1e-12) and np.all(w <= np.pi / 2 + 1e-12)
    np.testing.assert_allclose(np.cos(2 * w), np.cos(2 * a), atol=1e-9)  # same grasp axis
    assert wrap_angle(-np.pi / 2) == pytest.approx(np.pi / 2)


def test_angle_difference_by_hand():
    deg = np.deg2rad
    assert angle_difference(deg(10), deg(170)) == pytest.approx(deg(20))
    assert angle_difference(deg(-80), deg(80)) == pytest.approx(deg(20))
    assert angle_difference(deg(0), deg(90)) == pytest.approx(deg(90))


def test_jacquard_sign_flip_and_round_trip(rng=np.random.default_rng(2)):
    g = Grasps.from_jacquard([[512.0, 300.0, 30.0, 50.0, 20.0]])
    assert g.angle[0] == pytest.approx(-np.pi / 6)
    assert (g.opening[0], g.jaw[0]) == (50.0, 20.0)
    h = random_grasps(rng)
    back = Grasps.from_jacquard(h.to_jacquard())
    np.testing.assert_allclose(angle_difference(back.angle, h.angle), 0, atol=1e-9)
    np.testing.assert_allclose(back.opening, h.opening)


def test_iou_hand_computed_squares():
    a = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    b = a + [1, 0]
    c = a + [5, 5]
    iou = rectangle_iou(a, np.stack([a, b, c]))
    np.testing.assert_allclose(iou, [[1.0, 2 / 6, 0.0]])


def pixel_count_iou(ca, cb, step=0.25):
    """Second method: count sample points inside both polygons on a fine grid."""
    lo = np.minimum(ca.min(0), cb.min(0)) - 1
    hi = np.maximum(ca.max(0), cb.max(0)) + 1
    xs, ys = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    pts = np.stack([xs.ravel(), ys.ravel()], 1)
    ina, inb = MplPath(ca).contains_points(pts), MplPath(cb).contains_points(pts)
    return (ina & inb).sum() / (ina | inb).sum()


def test_iou_matches_pixel_counting(rng=np.random.default_rng(3)):
    for _ in range(20):
        g = Grasps.from_arrays(x=rng.uniform(40, 60, 2), y=rng.uniform(40, 60, 2), angle=rng.uniform(-1.5, 1.5, 2),
                               opening=rng.uniform(20, 40, 2), jaw=rng.uniform(8, 20, 2))
        c = g.corners()
        exact = rectangle_iou(c[0], c[1])[0, 0]
        assert exact == pytest.approx(pixel_count_iou(c[0], c[1]), abs=0.02)


def test_metric_angle_and_iou_thresholds():
    truth = Grasps.from_arrays(x=[100.0], y=[100.0], angle=[0.0], opening=[40.0], jaw=[20.0])
    rot = lambda deg: Grasps.from_arrays(x=[100.0], y=[100.0], angle=[np.deg2rad(deg)], opening=[40.0], jaw=[20.0])
    assert grasp_matches(rot(29), truth)[0]  # IoU still high, angle just inside
    assert not grasp_matches(rot(31), truth)[0]  # angle just outside
    assert grasp_matches(rot(180 - 29), truth)[0]  # modulo 180 deg
    far = Grasps.from_arrays(x=[135.0], y=[100.0], angle=[0.0], opening=[40.0], jaw=[20.0])
    iou = rectangle_iou(far.corners(), truth.corners())[0, 0]
    assert iou == pytest.approx(100 / 1500)  # overlap 5 x 20 px; union 800 + 800 - 100
    assert not grasp_matches(far, truth)[0]


def test_top_grasp_uses_highest_quality():
    truth = Grasps.from_arrays(x=[50.0], y=[50.0], angle=[0.0], opening=[30.0], jaw=[10.0])
    pred = Grasps.from_arrays(x=[50.0, 200.0], y=[50.0, 200.0], angle=[0.0, 0.0], opening=[30.0, 30.0],
                              jaw=[10.0, 10.0], quality=[0.2, 0.9])
    assert not top_grasp_correct(pred, truth)
    assert top_grasp_correct(pred[[0]], truth)
    assert not top_grasp_correct(Grasps.empty(), truth)


@pytest.mark.parametrize("corners, message", [
    (np.full((4, 2), np.nan), "finite"),
    (np.zeros((4, 2)), "zero size"),
    (np.zeros((3, 2)), "expected shape"),
    (np.zeros((2, 4, 3)), "expected shape"),
    ([["a", "b"]] * 4, "expected numbers"),
])
def test_from_corners_rejects_bad_input(corners, message):
    with pytest.raises(ValueError, match=message):
        Grasps.from_corners(corners)


def test_bad_grasp_fields():
    with pytest.raises(ValueError, match="opening and jaw must be > 0"):
        Grasps.from_arrays(x=[0.0], y=[0.0], angle=[0.0], opening=[0.0], jaw=[1.0])
    with pytest.raises(ValueError, match="finite"):
        Grasps.from_arrays(x=[np.nan], y=[0.0], angle=[0.0], opening=[1.0], jaw=[1.0])
    with pytest.raises(ValueError, match=r"expected shape \(2\)"):
        Grasps.from_arrays(x=[0.0, 1.0], y=[0.0], angle=[0.0, 0.0], opening=[1.0, 1.0], jaw=[1.0, 1.0])
    with pytest.raises(ValueError, match=r"jacquard rows: expected shape \(N, 5\)"):
        Grasps.from_jacquard([[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="zero area"):
        rectangle_iou(np.zeros((4, 2)), np.ones((4, 2)))
