"""Centres of gravity: the analytic composite formula, shapely's polygon centroid, and the
image-processing method agree."""

import math

import numpy as np
import pytest

from graspkit.points.cog import AGREEMENT_TOLERANCE_PX, processed_centres_of_gravity
from graspkit.sim import supports
from graspkit.sim.supports import (SupportGeometry, analytic_centre_of_gravity, incircle,
                                   rounded_triangle_area_centroid)


def test_rounded_triangle_hand_cases():
    tri = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])
    area, c = rounded_triangle_area_centroid(tri, 0.0)
    assert area == pytest.approx(6.0)
    np.testing.assert_allclose(c, [1.0, 4.0 / 3.0])
    # Steiner: area of a triangle grown by r = A + perimeter * r + pi r^2
    area, _ = rounded_triangle_area_centroid(tri, 0.5)
    assert area == pytest.approx(6.0 + 12.0 * 0.5 + math.pi * 0.25)
    centre, rho = incircle(tri)
    np.testing.assert_allclose(centre, [1.0, 1.0])
    assert rho == pytest.approx(1.0)


@pytest.mark.parametrize("size", supports.SIZE_NAMES)
def test_analytic_equals_polygon_centroid(size):
    geom = SupportGeometry.of_size(size)
    cog, area = analytic_centre_of_gravity(geom)
    shape = geom.shape()
    assert area == pytest.approx(shape.area, rel=1e-4)
    np.testing.assert_allclose(cog, shape.centroid.coords[0], atol=1e-2)
    # the centre of gravity lies in the cut-out, not on material (why paper 003 needs grasp points)
    from shapely.geometry import Point

    assert not shape.contains(Point(*cog))


@pytest.mark.parametrize("background", [None, "light", "dark", "black"])
def test_image_processing_agrees_with_analytic(background):
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(8):
        img, sups, cover = supports.render_supports(rng)
        if background:
            img = supports.replace_background(img, cover, supports.BACKGROUNDS[background], rng)
        measured = processed_centres_of_gravity(img)
        assert len(measured) == len(sups)
        for s in sups:
            d = min(math.hypot(m.x - s.cog[0], m.y - s.cog[1]) for m in measured)
            worst = max(worst, d)
    assert worst < AGREEMENT_TOLERANCE_PX


def test_grasp_points_lie_on_material_next_to_the_cog():
    rng = np.random.default_rng(5)
    img, sups, cover = supports.render_supports(rng, n_supports=1)
    s = sups[0]
    for x, y in s.grasp_points:
        assert cover[int(round(y)), int(round(x))] > 0.99
        assert math.hypot(x - s.cog[0], y - s.cog[1]) < 0.5 * supports.SIZES[s.size]
    assert cover[int(round(s.cog[1])), int(round(s.cog[0]))] < 0.01
