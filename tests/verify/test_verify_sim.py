"""The container simulator: geometry against analytic ranges, determinism, outcomes, stable settling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspkit.sim.container import (LABEL_OF, Box, ScannerModel, SimConfig, World, reachable, scan_world,
                                    scanner_rotation, settle_box, simulate_sequence)

QUIET = ScannerModel(range_sigma_mm=0.0, dropout=0.0, grazing_dropout=0.0, mixed_pixel_prob=0.0, rows=(141, 141),
                     pitch_jitter_deg=0.0)


def test_empty_container_ranges_match_the_analytic_floor_and_wall():
    h = 0.5
    world = World(5.898, 2.352, 2.393, boxes=[], scanner=np.array([1.0, 0.0, h]))
    scan = scan_world(world, np.random.default_rng(0), QUIET, seq_num=3)
    assert scan.n_rows == 141 and scan.yaws[0] == 109.0 and scan.yaws[-1] == 30.0 and scan.seq_num == 3
    yaw, pitch = scan.yaw_grid, scan.pitch_grid
    # container-frame ray directions
    d = np.stack([np.cos(np.deg2rad(pitch)) * np.cos(np.deg2rad(yaw)), np.cos(np.deg2rad(pitch)) * np.sin(np.deg2rad(yaw)),
                  np.sin(np.deg2rad(pitch))], -1) @ scanner_rotation().T
    t_floor = np.where(d[..., 2] < 0, h / np.maximum(-d[..., 2], 1e-9), np.inf)
    t_roof = np.where(d[..., 2] > 0, (2.393 - h) / np.maximum(d[..., 2], 1e-9), np.inf)
    t_side = np.where(d[..., 1] != 0, (2.352 / 2) / np.maximum(np.abs(d[..., 1]), 1e-9), np.inf)
    t_end = (5.898 - 1.0) / np.maximum(d[..., 0], 1e-9)
    t = np.minimum.reduce([t_floor, t_roof, t_side, t_end])
    expect = np.where(t * 1000 < 8000, np.round(t * 1000), 8191.0)
    assert np.mean(np.abs(scan.distances - expect) <= 1.0) > 0.999  # (ties at corners aside)
    # scanner yaw 69.5 deg looks straight along the container
    k = int(np.argmin(np.abs(scan.yaws - 69.0)))
    row = int(np.argmin(np.abs(scan.pitches - 0.0)))
    assert scan.distances[row, k] == pytest.approx(4898 / math.cos(math.radians(0.5)), abs=2)


def test_sequences_are_deterministic_by_seed_and_labels_follow_modes():
    cfg = SimConfig(picks=(6, 6))
    a_scans, a_labels = simulate_sequence(2, 5, cfg)
    b_scans, b_labels = simulate_sequence(2, 5, cfg)
    c_scans, _ = simulate_sequence(2, 6, cfg)
    assert a_labels == b_labels and all(x.equals(y) for x, y in zip(a_scans, b_scans))
    assert not np.array_equal(a_scans[0].distances, c_scans[0].distances)
    assert [s.seq_num for s in a_scans] == list(range(2000, 2000 + len(a_scans)))
    for lab in a_labels:
        assert lab.label == LABEL_OF[lab.mode.split("+")[0]] and lab.after_seq == lab.before_seq + 1
    d = a_scans[0].distances
    assert d.min() > 0 and d.max() == 8191.0 and np.all(d == np.round(d))


def _difference(before, after):
    from graspkit.verify.difference import difference_image
    from graspkit.verify.range_image import RangeGrid, project_scan

    grid = RangeGrid()
    return difference_image(project_scan(before, grid), project_scan(after, grid))


@pytest.mark.parametrize("outcome, sign", [("success", +1), ("shifted", -1), ("dropped", -1), ("pushed", +1)])
def test_each_outcome_changes_the_scan_the_way_it_should(outcome, sign):
    p = [0.0] * 6
    p[["success", "shifted", "dropped", "neighbour_pulled_down", "robot_moved", "pushed"].index(outcome)] = 1.0
    cfg = SimConfig(picks=(1, 1), p_outcome=tuple(p), p_arm=0.0, p_rereflection=0.0, p_shifted_neighbour=0.0,
                    scanner=ScannerModel(range_sigma_mm=3.0, mixed_pixel_prob=0.0))
    scans, labels = simulate_sequence(1, 0, cfg)
    assert labels[0].mode == outcome
    g = _difference(scans[0], scans[1])
    big = np.abs(g) > 100
    assert big.sum() > 3  # something visible changed
    assert np.sign(np.median(g[big])) == sign  # removed, pushed back: farther; pulled forward / fallen: nearer


def test_a_pushed_parcel_turns_about_its_lower_rear_edge_then_slides_back():
    from graspkit.sim.container import push_back

    box = Box(np.array([3.0, 0.2, 0.25]), np.array([0.4, 0.5, 0.5]), yaw=0.1)
    v0 = box.mesh()[0]
    tilt = math.radians(20)
    tipped = box.copy()
    push_back(tipped, tilt, 0.0)
    v1 = tipped.mesh()[0]
    # corners 1, 2 are the lower rear edge (local +x, -z; oriented_box_mesh's order): they stay put
    np.testing.assert_allclose(v1[[1, 2]], v0[[1, 2]], atol=1e-12)
    # the upper front edge (corners 4, 7) swings back and down on a circle about that edge
    axis = np.array([math.cos(0.1), math.sin(0.1), 0.0])  # the box's +x, horizontal
    rel0, rel1 = v0[4] - v0[1], v1[4] - v1[1]
    assert np.linalg.norm(rel1) == pytest.approx(np.linalg.norm(rel0))
    ang = math.atan2(rel0 @ axis, rel0[2]), math.atan2(rel1 @ axis, rel1[2])  # from the vertical, in the x-z plane
    assert ang[1] - ang[0] == pytest.approx(tilt)
    assert v1[:, 2].min() == pytest.approx(v0[:, 2].min())  # it rests on that edge: nothing below the support
    slid = box.copy()
    push_back(slid, tilt, 0.1, turn=0.05)
    np.testing.assert_allclose(slid.center - tipped.center, 0.1 * axis, atol=1e-12)
    assert slid.yaw == pytest.approx(0.15) and slid.tilt == pytest.approx(tilt)


def test_a_mix_without_pushed_draws_what_it_drew_before_pushed_existed():
    five = SimConfig(picks=(8, 8), p_outcome=(0.60, 0.15, 0.10, 0.07, 0.08))
    six = SimConfig(picks=(8, 8), p_outcome=(0.60, 0.15, 0.10, 0.07, 0.08, 0.0))
    assert five.p_outcome == six.p_outcome == SimConfig().p_outcome
    a_scans, a_labels = simulate_sequence(4, 3, five)
    b_scans, b_labels = simulate_sequence(4, 3, six)
    assert a_labels == b_labels and all(x.equals(y) for x, y in zip(a_scans, b_scans))
    assert not any(lab.mode.startswith("pushed") for lab in a_labels)
    with_push = SimConfig(picks=(8, 8), p_outcome=(0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    assert all(lab.mode.split("+")[0] == "pushed" and lab.label == 1 for lab in simulate_sequence(4, 3, with_push)[1])


@pytest.mark.parametrize("kwargs, field", [({"p_outcome": (0.5,) * 7}, "p_outcome"),
                                           ({"p_outcome": (1.0, -0.1)}, "p_outcome"),
                                           ({"p_outcome": (0.0, 0.0)}, "p_outcome"),
                                           ({"push_m": (0.2, 0.1)}, "push_m"),
                                           ({"push_tilt_deg": (-1.0, 5.0)}, "push_tilt_deg")])
def test_a_bad_outcome_mix_or_range_is_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SimConfig(**kwargs)


def test_settled_boxes_rest_on_a_support_with_their_centre_over_it():
    rng = np.random.default_rng(0)
    base = [Box(np.array([1.0, 0.0, 0.2]), np.array([0.4, 0.4, 0.4]))]
    for _ in range(20):
        b = settle_box(rng, base, np.array([0.5, 0.3, 0.2]), np.array([rng.uniform(0.6, 1.4), rng.uniform(-0.4, 0.4)]), 2.4)
        if b is None:
            continue
        under = base[0].contains_xy(b.center[:2][None])[0]
        assert b.bottom == pytest.approx(0.4 if under else 0.0, abs=1e-9)  # on the box top or on the floor
        assert sorted(b.size.tolist()) == [0.2, 0.3, 0.5]  # a permutation of the parcel's sides


def test_reachable_parcels_have_nothing_on_top_or_in_front():
    lower = Box(np.array([2.2, 0.0, 0.2]), np.array([0.4, 0.5, 0.4]), row=0)
    upper = Box(np.array([2.2, 0.0, 0.6]), np.array([0.4, 0.5, 0.4]), row=0)
    behind = Box(np.array([2.8, 0.0, 0.2]), np.array([0.4, 0.5, 0.4]), row=1)
    behind_high = Box(np.array([2.8, 0.0, 1.1]), np.array([0.4, 0.5, 0.4]), row=1)
    assert reachable([lower, upper, behind, behind_high]) == [1, 3]
