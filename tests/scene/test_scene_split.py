"""Cutting a cluster of touching objects where their top surfaces meet (segmentation.split_touching),
on clouds built by hand as an overhead camera samples them: top faces, the side walls it sees, and
which object each point belongs to (the expectation the labels are scored against)."""

import numpy as np
import pytest

from graspkit.scene.config import ClusterConfig
from graspkit.scene.segmentation import split_touching, split_wide_clusters

SUPPORT = np.array([0.0, 0.0, 1.0, 0.0])  # the table z = 0, normal up
STEP = 0.003  # the camera's sampling on the surfaces (m)
CELL, MAX_SLOPE, MIN_AREA, MIN_STEP = 0.005, 0.5, 0.001, 0.015


def box_top(x0, x1, y0, y1, z, rng):
    x, y = np.meshgrid(np.arange(x0, x1, STEP), np.arange(y0, y1, STEP))
    return np.column_stack([x.ravel(), y.ravel(), z + rng.normal(0, 0.0005, x.size)])


def wall_at_x(x, y0, y1, z0, z1):
    """A side wall facing -x, seen by a camera off to that side."""
    y, z = np.meshgrid(np.arange(y0, y1, STEP), np.arange(z0, z1, STEP))
    return np.column_stack([np.full(y.size, x), y.ravel(), z.ravel()])


def lying_cylinder(x0, x1, yc, r, rng):
    """The upper half of a cylinder along x (a bottle on its side), as seen from above."""
    x, a = np.meshgrid(np.arange(x0, x1, STEP), np.linspace(0.1, np.pi - 0.1, 60))
    return np.column_stack([x.ravel(), yc + r * np.cos(a.ravel()), r + r * np.sin(a.ravel())
                            + rng.normal(0, 0.0005, x.size)])


def split(points):
    return split_touching(points, SUPPORT, CELL, MAX_SLOPE, MIN_AREA, MIN_STEP)


def agreement(labels, truth):
    """The share of points whose label is their object's, under the best one-to-one naming."""
    from itertools import permutations

    ids = np.unique(truth)
    if len(np.unique(labels)) != len(ids):
        return 0.0
    return max(np.mean(np.array(p)[labels] == truth) for p in permutations(ids))


def test_a_low_box_against_a_tall_one_is_cut_along_the_step_and_the_wall_goes_with_the_tall_box():
    rng = np.random.default_rng(0)
    low = box_top(0.0, 0.10, 0.0, 0.06, 0.03, rng)
    tall = np.vstack([box_top(0.10, 0.20, 0.0, 0.06, 0.08, rng), wall_at_x(0.10, 0.0, 0.06, 0.03, 0.08)])
    points = np.vstack([low, tall])
    truth = np.repeat([0, 1], [len(low), len(tall)])
    labels = split(points)
    assert agreement(labels, truth) >= 0.98
    wall = points[:, 2] > 0.035
    wall &= points[:, 2] < 0.075
    assert (labels[wall] == labels[truth == 1][0]).mean() >= 0.95  # up the wall: the tall box's


def test_a_bottle_lying_beside_a_box_is_cut_from_it():
    """A height-map cell holding the box's edge and the bottle's flank goes whole to the box (its
    highest point): what the bottle loses lies within one cell of the box."""
    rng = np.random.default_rng(1)
    bottle = lying_cylinder(0.0, 0.18, 0.03, 0.03, rng)
    box = box_top(0.0, 0.12, 0.06, 0.14, 0.11, rng)
    points = np.vstack([bottle, box])
    truth = np.repeat([0, 1], [len(bottle), len(box)])
    labels = split(points)
    assert len(set(labels.tolist())) == 2
    box_label = labels[truth == 1][0]
    assert (labels[truth == 1] == box_label).all()
    lost = points[(truth == 0) & (labels == box_label)]
    assert len(lost) < 0.15 * len(bottle)
    assert (lost[:, 1] > 0.06 - CELL).all() and (lost[:, 0] < 0.12 + CELL).all()  # beside the box, within a cell


@pytest.mark.parametrize("what", ["one box", "one lying bottle", "two boxes of one height"])
def test_what_has_no_step_is_not_cut(what):
    rng = np.random.default_rng(2)
    points = {"one box": lambda: box_top(0.0, 0.16, 0.0, 0.10, 0.05, rng),
              "one lying bottle": lambda: lying_cylinder(0.0, 0.2, 0.0, 0.035, rng),
              "two boxes of one height": lambda: np.vstack([box_top(0.0, 0.1, 0.0, 0.06, 0.05, rng),
                                                           box_top(0.1, 0.2, 0.0, 0.06, 0.05, rng)])}[what]()
    assert set(split(points).tolist()) == {0}


def test_a_tilted_plank_is_one_surface():
    """A plane leaning at 0.3 rise over run (17 degrees) is one marker, however high its ends."""
    rng = np.random.default_rng(3)
    p = box_top(0.0, 0.2, 0.0, 0.08, 0.0, rng)
    p[:, 2] += 0.02 + 0.3 * p[:, 0]
    assert set(split(p).tolist()) == {0}


def test_only_clusters_wider_than_the_option_are_cut():
    rng = np.random.default_rng(4)
    low = box_top(0.0, 0.10, 0.0, 0.06, 0.03, rng)
    tall = box_top(0.10, 0.20, 0.0, 0.06, 0.08, rng)
    narrow = box_top(0.5, 0.56, 0.0, 0.04, 0.02, rng)
    narrow_tall = box_top(0.56, 0.60, 0.0, 0.04, 0.06, rng)  # a step, but the pair is 4 cm wide
    points = np.vstack([low, tall, narrow, narrow_tall])
    labels = np.repeat([0, 0, 1, 1], [len(low), len(tall), len(narrow), len(narrow_tall)])
    assert (split_wide_clusters(points, labels, SUPPORT, ClusterConfig()) == labels).all()  # off by default
    out = split_wide_clusters(points, labels, SUPPORT, ClusterConfig(split_wider_than=0.05))
    assert (out[labels == 1] == 1).all()  # 4 cm wide: kept whole
    pieces = [set(out[:len(low)].tolist()), set(out[len(low):len(low) + len(tall)].tolist())]
    assert sorted(pieces, key=min) == [{0}, {2}]  # one keeps its label, the other the one after the last


def test_a_leaning_plank_beside_a_taller_box_keeps_its_high_end():
    """A plank rising 0.3 over run from 2 to 8 cm towards a 12 cm box: its high end is no side wall
    of the box (each surface is compared as the plane it is, not as one height)."""
    rng = np.random.default_rng(5)
    plank = box_top(0.0, 0.2, 0.0, 0.08, 0.0, rng)
    plank[:, 2] += 0.02 + 0.3 * plank[:, 0]
    box = box_top(0.2, 0.3, 0.0, 0.08, 0.12, rng)
    points = np.vstack([plank, box])
    truth = np.repeat([0, 1], [len(plank), len(box)])
    assert agreement(split(points), truth) >= 0.97
