"""Splits, the preprocessing transform, augmentation consistency, target maps and extraction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from graspkit.geometry import Grasps, top_grasp_correct
from graspkit.grasp.augment import Augmentation, augmented_input
from graspkit.grasp.extract import ExtractionSettings, extract_grasps
from graspkit.grasp.sample import GraspSample
from graspkit.grasp.splits import split
from graspkit.grasp.targets import grasp_maps
from graspkit.grasp.transform import GraspTransform, fit_table, support_hull, workspace_mask


@dataclass(frozen=True)
class Item:
    name: str
    object_id: str


ITEMS = [Item(f"{v}_{o}", f"obj{o:02d}") for o in range(30) for v in range(4)]


def test_object_split_holds_out_whole_objects_8_1_1():
    parts = split(ITEMS, "object", seed=1)
    objs = {k: {it.object_id for it in v} for k, v in parts.items()}
    assert not (objs["train"] & objs["test"]) and not (objs["train"] & objs["val"]) and not (objs["val"] & objs["test"])
    assert [len(objs[k]) for k in ("train", "val", "test")] == [24, 3, 3]
    assert sum(len(v) for v in parts.values()) == len(ITEMS)


def test_kept_split_leaves_named_objects_in_their_parts_and_splits_the_rest_by_the_rule():
    base = split(ITEMS, "object", seed=1)
    keep = {it.object_id: part for part, members in base.items() for it in members}
    # every object named: the kept split is the base split itself, whatever the seed
    assert split(ITEMS, "object", seed=7, keep=keep) == base
    # ten new objects: the old ones stay put, the new ones are split among themselves as alone
    new = [Item(f"{v}_{o}", f"new{o:02d}") for o in range(10) for v in range(2)]
    both = split(ITEMS + new, "object", seed=3, keep=keep)
    alone = split(new, "object", seed=3)
    for part in ("train", "val", "test"):
        assert [it for it in both[part] if it.object_id.startswith("obj")] == base[part]
        assert [it for it in both[part] if it.object_id.startswith("new")] == alone[part]
    # without it, one more object reshuffles the old ones: what the option guards against
    fresh = split(ITEMS + new, "object", seed=1)
    assert {it.object_id for it in fresh["train"]} & {it.object_id for it in base["test"]}
    with pytest.raises(ValueError, match="object-wise"):
        split(ITEMS, "image", keep=keep)
    with pytest.raises(ValueError, match="parts must be"):
        split(ITEMS, "object", keep={"obj00": "holdout"})


def test_image_split_mixes_objects_and_is_reproducible():
    a, b, c = split(ITEMS, "image", seed=5), split(ITEMS, "image", seed=5), split(ITEMS, "image", seed=6)
    assert a == b and a != c
    assert [len(a[k]) for k in ("train", "val", "test")] == [96, 12, 12]
    # image-wise: test objects are (mostly) also seen in training
    assert {it.object_id for it in a["test"]} & {it.object_id for it in a["train"]}
    with pytest.raises(ValueError, match="split kind"):
        split(ITEMS, "scene")


def test_plane_fit_recovers_box_height_on_tilted_table():
    # inverse depth of a tilted plane is affine in pixels; a box 5 cm nearer sits on it
    H = W = 120
    ys, xs = np.mgrid[0:H, 0:W]
    depth = 1.0 / (0.9 + 0.3 * xs / W + 0.2 * ys / H)
    box = (np.abs(xs - 60) < 20) & (np.abs(ys - 50) < 15)
    depth = np.where(box, depth - 0.05, depth)
    depth[5:8, 5:8] = np.nan  # missing data -> height 0
    h = fit_table(depth).height
    assert np.abs(h[box] - 0.05).max() < 1e-4
    assert np.abs(h[~box]).max() < 1e-4


def _table_and_wall_scene():
    """A 120 x 120 depth image: a tilted table filling the lower 80 rows, a box standing on it, and
    above the table's far edge a wall 0.4 m nearer to the camera than the table would be there."""
    H = W = 120
    ys, xs = np.mgrid[0:H, 0:W]
    table = 1.0 / (0.9 + 0.3 * xs / W + 0.2 * ys / H)
    box = (np.abs(xs - 60) < 12) & (np.abs(ys - 80) < 10)
    wall = ys < 40
    depth = np.where(wall, table - 0.4, np.where(box, table - 0.05, table))
    return depth, box, wall


def test_table_support_and_workspace_keep_the_table_and_drop_the_wall():
    depth, box, wall = _table_and_wall_scene()
    fit = fit_table(depth)
    assert fit.support[~wall & ~box].all() and not fit.support[wall | box].any()
    ws = support_hull(fit.support)
    assert ws[box].all()                      # objects on the table lie inside its hull
    assert not ws[:38].any()                  # the wall (2 rows of slack for the hull's edge) does not
    assert support_hull(np.zeros_like(fit.support)) is None   # no table found: no restriction
    assert workspace_mask(fit_table(np.full_like(depth, np.nan))) is None


def test_workspace_is_on_the_support_not_below_it_past_its_edge_or_in_the_dark():
    """An L-shaped table (its convex hull covers half of the missing corner): in the bottom-right
    corner a floor 0.5 m below the table, in the top-left corner no depth (a dark area), on the table
    a box with a 3-pixel and a 9-pixel Kinect hole and a board whose top rises 0.45 m above the table."""
    H = W = 120
    ys, xs = np.mgrid[0:H, 0:W]
    inv_table = 0.9 + 0.3 * xs / W + 0.2 * ys / H
    table = 1.0 / inv_table
    floor = (ys >= 80) & (xs >= 80)
    dark = (ys < 30) & (xs < 30)
    box = (np.abs(xs - 55) < 12) & (np.abs(ys - 60) < 10)
    hole = ((np.abs(xs - 55) <= 1) & (np.abs(ys - 60) <= 1)) | ((np.abs(xs - 48) <= 4) & (np.abs(ys - 60) <= 4))
    board = (xs >= 95) & (ys >= 20) & (ys < 50)
    board_top = board & (ys < 30)
    depth = np.where(box, table - 0.05, table)
    depth = np.where(board, table - np.where(board_top, 0.45, 0.2), depth)
    depth = np.where(floor, table + 0.5, depth)
    depth = np.where(dark | hole, np.nan, depth)
    fit = fit_table(depth)
    hull_only = support_hull(fit.support)
    ws = workspace_mask(fit)
    # the bare hull lets part of the floor and of the dark corner in: the old mask's failure
    assert hull_only[floor].any() and hull_only[dark].any()
    assert not ws[floor].any() and not ws[dark].any()      # never below the table, never in the dark
    assert ws[box].all()                                   # the object, its holes included
    assert not ws[board_top].any()                          # more than 0.3 m above the table
    assert ws[board & ~board_top].all()                     # 0.2 m: still graspable height
    assert ws[~(floor | dark | box | board)][hull_only[~(floor | dark | box | board)]].all()  # the table itself
    assert workspace_mask(fit, max_height=None)[board_top].all()


def test_extraction_ignores_a_stronger_peak_outside_the_workspace():
    from graspkit.grasp.extract import ExtractionSettings, extract_grasps

    S = 96
    q = np.zeros((S, S))
    q[20, 70], q[60, 30] = 1.0, 0.6          # the stronger peak lies beyond the table
    maps = {"quality": q * 50, "cos": np.ones((S, S)), "sin": np.zeros((S, S)), "width": np.full((S, S), 0.2)}
    ws = np.zeros((S, S), bool)
    ws[40:, :] = True
    plain = extract_grasps(maps, 100.0, 0.5, ExtractionSettings(sigma=1.0))
    kept = extract_grasps(maps, 100.0, 0.5, ExtractionSettings(sigma=1.0), workspace=ws)
    assert (plain.x[0], plain.y[0]) == (70, 20)
    assert (kept.x[0], kept.y[0]) == (30, 60) and np.all(kept.y >= 40)
    # no peak clears the threshold: the fallback takes the best pixel inside the workspace, even
    # where the quality there is below zero and zero (masked) outside
    low = {**maps, "quality": np.full((S, S), -0.5)}
    low["quality"][20, 70], low["quality"][70, 10] = 0.1, -0.1
    fallback = extract_grasps(low, 100.0, 0.5, ExtractionSettings(sigma=0.0), workspace=ws)
    assert len(fallback) == 1 and (fallback.x[0], fallback.y[0]) == (10, 70)


def _bar_sample(angle: float = 0.0) -> GraspSample:
    """A 20 px wide vertical bar in a 160x200 image; the grasp closes across it (along x)."""
    H, W = 160, 200
    rgb = np.full((H, W, 3), 200, np.uint8)
    depth = np.full((H, W), 0.8, np.float32)
    rgb[:, 90:110] = 30
    depth[:, 90:110] = 0.75
    g = Grasps.from_arrays([100.0], [80.0], [angle], [40.0], [12.0])
    return GraspSample(rgb=rgb, depth=depth, grasps=g, object_id="bar", name="bar")


def test_augmentation_moves_grasps_with_the_image():
    t = GraspTransform(input_size=96)
    sample = _bar_sample()
    aug = Augmentation(depth_noise=0.0, depth_dropout=0.0)
    for seed in range(6):
        x, g, size = augmented_input(t, aug, sample, np.random.default_rng(seed))
        assert x.shape == (4, 96, 96) and size == 96
        a, b = g.jaw_points()
        centre = np.array([g.x[0], g.y[0]])
        if not (0 <= centre[0] < 95 and 0 <= centre[1] < 95):
            continue
        # the grasp centre lies on the bar (height 5 cm -> 0.5 after scaling), the open jaws beside it
        assert x[0, int(round(centre[1])), int(round(centre[0]))] == pytest.approx(0.5, abs=0.06)
        for p in (a[0], b[0]):
            if 0 <= p[0] < 95 and 0 <= p[1] < 95:
                assert abs(x[0, int(round(p[1])), int(round(p[0]))]) < 0.06


def test_a_grasp_listed_once_per_jaw_size_paints_as_its_largest_jaw(monkeypatch):
    from graspkit.grasp.targets import largest_jaw_only

    rng = np.random.default_rng(3)
    n = 40
    base = Grasps.from_arrays(rng.uniform(10, 54, n), rng.uniform(10, 54, n), rng.uniform(-1.5, 1.5, n),
                              rng.uniform(8, 30, n), np.ones(n))
    jaws = [np.sort(rng.choice([4.0, 8.0, 12.0, 16.0, 24.0], size=rng.integers(1, 6), replace=False)) for _ in range(n)]
    # Jacquard order: each grasp's rows together, one per jaw size
    rows = np.repeat(np.arange(n), [len(j) for j in jaws])
    listed = Grasps(base.x[rows], base.y[rows], base.angle[rows], base.opening[rows], np.concatenate(jaws),
                    base.quality[rows])
    largest = Grasps(base.x, base.y, base.angle, base.opening, np.array([j.max() for j in jaws]), base.quality)
    got = largest_jaw_only(listed)
    np.testing.assert_array_equal(got.x, largest.x)
    np.testing.assert_array_equal(got.jaw, largest.jaw)
    # the same maps as painting every row (the widest opening first, so narrower grasps win)
    from graspkit.grasp import targets

    fast = grasp_maps(listed, 64, 32.0)
    monkeypatch.setattr(targets, "largest_jaw_only", lambda g: g)
    every_row = grasp_maps(listed, 64, 32.0)
    painted = (every_row[0] > 0).sum()
    assert painted > 500  # the grasps overlap: the painting order matters
    # the nested rectangles share their jaw-side edges, whose rasterisation from other end points
    # can differ by a pixel (measured: 26 of 2,406 painted pixels here); at most 2 % may differ
    assert np.sum(np.any(fast != every_row, axis=0)) <= 0.02 * painted


def test_grasp_maps_and_extraction_invert_each_other():
    g = Grasps.from_arrays([40.0], [30.0], [0.6], [30.0], [12.0])
    m = grasp_maps(g, 64, width_scale=32.0)
    assert m[0, 30, 40] == 1.0 and m[0, 0, 0] == 0.0
    assert m[1, 30, 40] == pytest.approx(np.cos(1.2), abs=1e-6) and m[2, 30, 40] == pytest.approx(np.sin(1.2), abs=1e-6)
    assert m[3, 30, 40] == pytest.approx(30.0 / 32.0)
    # the painted region is the centre third of the opening: 10 px along the closing line
    d = np.array([np.cos(0.6), -np.sin(0.6)])
    assert m[0, int(round(30 + 3 * d[1])), int(round(40 + 3 * d[0]))] == 1.0
    assert m[0, int(round(30 + 9 * d[1])), int(round(40 + 9 * d[0]))] == 0.0
    maps = dict(zip(("quality", "cos", "sin", "width"), m))
    out = extract_grasps(maps, width_scale=32.0, jaw_ratio=0.5, settings=ExtractionSettings(sigma=1.0))
    assert out.angle[0] == pytest.approx(0.6, abs=1e-6)
    assert out.opening[0] == pytest.approx(30.0, rel=0.05) and out.jaw[0] == pytest.approx(out.opening[0] / 2)
    assert abs(out.x[0] - 40) <= 2 and abs(out.y[0] - 30) <= 2


def test_quality_jaw_fraction_narrows_the_painted_strip_across_the_closing_line():
    g = Grasps.from_arrays([32.0], [32.0], [0.0], [30.0], [24.0])  # closing along x, jaw along y
    whole, third = grasp_maps(g, 64, 32.0), grasp_maps(g, 64, 32.0, jaw_fraction=1 / 3)
    rows = lambda m: np.nonzero(m[0].any(axis=1))[0]  # noqa: E731
    cols = lambda m: np.nonzero(m[0].any(axis=0))[0]  # noqa: E731
    # across the closing line: 24 px of jaw, then 8 px; along it the centre third (10 px) both times
    assert len(rows(whole)) in (24, 25) and len(rows(third)) in (8, 9)
    assert np.array_equal(cols(whole), cols(third)) and len(cols(third)) in (10, 11)
    assert abs(rows(third).mean() - 32.0) <= 0.5  # centred on the grasp
    assert np.all(whole[:, third[0] > 0] == third[:, third[0] > 0])  # same angle and width
    with pytest.raises(ValueError, match="jaw_fraction"):
        grasp_maps(g, 64, 32.0, jaw_fraction=0.0)


def test_gaussian_quality_peaks_at_the_centre_and_keeps_the_flat_maps_elsewhere():
    g = Grasps.from_arrays([32.0], [32.0], [0.0], [30.0], [24.0])  # strip 10 px along x, 24 px along y
    flat, gauss = grasp_maps(g, 64, 32.0), grasp_maps(g, 64, 32.0, profile="gaussian")
    assert gauss[0, 32, 32] == pytest.approx(1.0)
    # sigma = a quarter of the strip: 2.5 px along the closing line, 6 px across it
    assert gauss[0, 32, 36] == pytest.approx(np.exp(-0.5 * (4 / 2.5) ** 2), rel=1e-5)
    assert gauss[0, 38, 32] == pytest.approx(np.exp(-0.5), rel=1e-5)
    assert np.array_equal(gauss[0] > 0, flat[0] > 0) and np.array_equal(gauss[1:], flat[1:])
    # two overlapping grasps: each pixel keeps the larger of the two bumps
    two = Grasps.from_arrays([32.0, 35.0], [32.0, 32.0], [0.0, 0.0], [30.0, 30.0], [24.0, 24.0])
    both = grasp_maps(two, 64, 32.0, profile="gaussian")
    each = [grasp_maps(two[[k]], 64, 32.0, profile="gaussian")[0] for k in range(2)]
    assert np.allclose(both[0], np.maximum(*each))
    with pytest.raises(ValueError, match="profile"):
        grasp_maps(g, 64, 32.0, profile="tent")


def test_centre_fraction_puts_the_grasp_in_the_middle_of_a_quality_plateau():
    q = np.zeros((64, 64))
    q[20:31, 30:45] = 0.9  # a plateau 11 rows x 15 columns, centred on row 25, column 37
    q[21, 43] = 1.0  # its maximum, off to one corner
    maps = {"quality": q, "cos": np.ones_like(q), "sin": np.zeros_like(q), "width": np.full_like(q, 0.5)}
    peak = extract_grasps(maps, 32.0, 0.5, ExtractionSettings(sigma=0.0, width_sigma=0.0))
    assert (peak.x[0], peak.y[0]) == (43.0, 21.0)
    mid = extract_grasps(maps, 32.0, 0.5, ExtractionSettings(sigma=0.0, width_sigma=0.0, centre_fraction=0.8))
    # the centroid of the plateau, pulled a little towards the brighter corner pixel
    w = np.where(q >= 0.8, q, 0.0)
    rows, cols = np.nonzero(w)
    assert mid.x[0] == pytest.approx(np.sum(cols * w[rows, cols]) / w.sum())
    assert mid.y[0] == pytest.approx(np.sum(rows * w[rows, cols]) / w.sum())
    assert abs(mid.x[0] - 37) < 0.1 and abs(mid.y[0] - 25) < 0.1 and mid.quality[0] == 1.0
    with pytest.raises(ValueError, match="centre_fraction"):
        ExtractionSettings(centre_fraction=1.5)


def test_centre_fraction_stays_on_a_curved_plateau():
    # the upper half of a ring (radius 10-13 px about row 32, column 32): its centroid lies in the
    # hole, about 7.4 px above the centre; the grasp must land on the rim instead
    yy, xx = np.mgrid[0:64, 0:64]
    rad = np.hypot(yy - 32, xx - 32)
    q = np.where((rad >= 10) & (rad <= 13) & (yy <= 32), 0.9, 0.0)
    q[19, 32] = 1.0  # the peak, at the top of the rim
    maps = {"quality": q, "cos": np.ones_like(q), "sin": np.zeros_like(q), "width": np.full_like(q, 0.5)}
    g = extract_grasps(maps, 32.0, 0.5, ExtractionSettings(sigma=0.0, width_sigma=0.0, centre_fraction=0.8,
                                                           min_distance=20, top_k=1))
    w = np.where(q >= 0.8, q, 0.0)
    rows, cols = np.nonzero(w)
    cy = np.sum(rows * w[rows, cols]) / w.sum()
    assert q[int(round(cy)), 32] == 0.0  # the centroid itself is off the rim
    assert q[int(g.y[0]), int(g.x[0])] > 0.0  # the grasp is on it
    # the rim pixel nearest the centroid: straight above it, on the inner edge (radius 10)
    assert abs(g.x[0] - 32) <= 1 and g.y[0] == pytest.approx(22, abs=1)


def test_opening_gain_scales_the_opening_only():
    q = np.zeros((64, 64))
    q[30, 30] = 1.0
    maps = {"quality": q, "cos": np.zeros_like(q), "sin": np.ones_like(q), "width": np.full_like(q, 0.5)}
    plain = extract_grasps(maps, 32.0, 0.5, ExtractionSettings(sigma=0.0, width_sigma=0.0))
    wide = extract_grasps(maps, 32.0, 0.5, ExtractionSettings(sigma=0.0, width_sigma=0.0, opening_gain=1.3))
    assert plain.opening[0] == 16.0 and wide.opening[0] == pytest.approx(16.0 * 1.3)
    assert wide.jaw[0] == plain.jaw[0] == 8.0
    assert (wide.x[0], wide.y[0], wide.angle[0]) == (plain.x[0], plain.y[0], plain.angle[0])
    with pytest.raises(ValueError, match="opening_gain"):
        ExtractionSettings(opening_gain=0.0)


def test_extraction_top_k_and_threshold():
    q = np.zeros((64, 64))
    q[10, 10], q[50, 40] = 1.0, 0.6
    from scipy.ndimage import gaussian_filter

    q = gaussian_filter(q, 3) / gaussian_filter(q, 3).max()
    maps = {"quality": q, "cos": np.ones_like(q), "sin": np.zeros_like(q), "width": np.full_like(q, 0.5)}
    g = extract_grasps(maps, 20.0, 0.5, ExtractionSettings(sigma=0.5, min_distance=5, threshold=0.2, top_k=5))
    assert len(g) == 2 and (g.x[0], g.y[0]) == (10, 10) and (g.x[1], g.y[1]) == (40, 50)
    assert g.quality[0] > g.quality[1] and np.all(g.angle == 0)
    flat = {**maps, "quality": np.zeros_like(q)}
    assert len(extract_grasps(flat, 20.0, 0.5, ExtractionSettings(fallback=False))) == 0
    assert len(extract_grasps(flat, 20.0, 0.5, ExtractionSettings(fallback=True))) == 1


def test_oracle_maps_score_perfectly_through_the_full_pipeline():
    """Maps painted from the true grasps, run through transform -> extraction -> back-mapping, are correct."""
    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.model import OUTPUTS

    t = GraspTransform(input_size=96, crop_fraction=0.9)
    samples = [_bar_sample(a) for a in (0.0, 0.4, -1.0, 1.5)]
    for s in samples:
        frame = t.frame(*s.depth.shape)
        m = grasp_maps(frame.map_grasps(s.grasps), 96, t.width_scale)
        pred = GraspPredictor(transform=t, extraction=ExtractionSettings(sigma=1.0),
                              run=lambda x, m=m: {k: m[i][None, None] for i, k in enumerate(OUTPUTS)})
        res = evaluate(pred, [s])
        assert res.accuracy == 1.0 and res.n == 1
        p = pred.predict(s.rgb, s.depth).grasps
        assert top_grasp_correct(p, s.grasps)
        assert p.opening[0] == pytest.approx(40.0, rel=0.1)


def test_transform_round_trips_through_config():
    t = GraspTransform(input_size=128, crop_fraction=0.7, width_scale=64.0)
    assert GraspTransform.from_dict(t.to_dict()) == t
    with pytest.raises(ValueError, match="unknown keys"):
        GraspTransform.from_dict({**t.to_dict(), "zoom": 2})


def test_overlapping_grasps_the_narrowest_wins():
    # two grasps through the same centre: across (20 px) and along (50 px) a bar, listed either way
    across = Grasps.from_arrays([32.0], [32.0], [0.0], [20.0], [10.0])
    along = Grasps.from_arrays([32.0], [32.0], [np.pi / 2], [50.0], [10.0])
    for first, second in ((across, along), (along, across)):
        both = Grasps.from_arrays(np.r_[first.x, second.x], np.r_[first.y, second.y],
                                  np.r_[first.angle, second.angle], np.r_[first.opening, second.opening],
                                  np.r_[first.jaw, second.jaw])
        m = grasp_maps(both, 64, width_scale=64.0)
        assert m[3, 32, 32] == pytest.approx(20.0 / 64.0)
        assert m[1, 32, 32] == pytest.approx(1.0)  # cos 2*0


def test_fixed_protocol_ignores_labels_label_centred_uses_them():
    """A grasp near the image edge: the fixed centred crop cannot see it, the label-centred crop can."""
    from graspkit.grasp.evaluate import evaluate
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.model import OUTPUTS

    s = _bar_sample()
    s.grasps = Grasps.from_arrays([185.0], [20.0], [0.0], [20.0], [8.0])  # top-right corner
    t = GraspTransform(input_size=64, crop_fraction=0.4)
    seen = []

    class Oracle(GraspPredictor):
        """Paints the true grasp into the maps of whatever crop it is given (0 when outside)."""

        def predict(self, rgb, depth, frame=None, top_k=None):
            seen.append(frame.inverse().map_grasps(Grasps.from_arrays([31.5], [31.5], [0.0], [1.0], [1.0])).x[0])
            m = grasp_maps(frame.map_grasps(s.grasps), 64, t.width_scale)
            self.run = lambda x: {k: m[i][None, None] for i, k in enumerate(OUTPUTS)}
            return super().predict(rgb, depth, frame, top_k)

    p = Oracle(transform=t, extraction=ExtractionSettings(sigma=1.0, fallback=False), run=None)
    assert evaluate(p, [s], protocol="fixed").accuracy == 0.0
    assert seen[-1] == pytest.approx(99.5)  # centred on the image, whatever the labels say
    assert evaluate(p, [s], protocol="label-centred", crop_fraction=0.4).accuracy == 1.0
    assert seen[-1] > 150  # moved towards the label


def test_depth_holes_do_not_spread_when_resizing():
    """A 2x shrink of depth with 1 % single-pixel holes: 'any' (what older bundles were trained
    with) makes every output pixel touching a hole NaN, about 4 %; 'majority' keeps the mean of the
    valid pixels under each output pixel (a block mean by hand), NaN only where most are holes."""
    from graspkit.nn.bundle import packaged_model, read_config

    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 0.7, (256, 256)).astype(np.float32)
    holes = rng.random(depth.shape) < 0.01
    depth[holes] = np.nan
    depth[:8, :8] = np.nan  # one large hole: stays a hole
    rgb = rng.integers(0, 255, (256, 256, 3), dtype=np.uint8)
    out = {}
    for mode in ("any", "majority"):
        t = GraspTransform(input_size=128, crop_fraction=1.0, nan_resize=mode)
        out[mode] = t.warp(rgb, depth, t.frame(256, 256))[1]
    blocks = depth.reshape(128, 2, 128, 2)
    valid = np.isfinite(blocks).sum(axis=(1, 3))
    by_hand = np.where(valid >= 2, np.nansum(blocks, axis=(1, 3)) / np.maximum(valid, 1), np.nan)
    assert np.isnan(out["any"]).mean() > 3 * np.isnan(by_hand).mean()  # the spread the option removes
    np.testing.assert_array_equal(np.isnan(out["majority"]), np.isnan(by_hand))
    np.testing.assert_allclose(out["majority"], by_hand, rtol=1e-5, equal_nan=True)
    assert np.isnan(out["majority"][:4, :4]).all()
    # a bundle from before the option keeps what it was trained with; new ones take 'majority'
    assert GraspTransform.from_dict(read_config(packaged_model("grasp-default"))["preprocessing"]).nan_resize == "any"
    assert GraspTransform().nan_resize == "majority"
    with pytest.raises(ValueError, match="preprocessing.nan_resize"):
        GraspTransform(nan_resize="nearest")


def _fit_table_loop(depth, tolerance=0.008, hypotheses=96, stride=4):
    """The RANSAC of fit_table one hypothesis at a time (as it was before it was batched): the
    second implementation the batched one must agree with on which pixels are the table."""
    from graspkit.grasp.transform import _surface_features

    H, W = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    ys, xs = np.mgrid[0:H:stride, 0:W:stride]
    keep = valid[::stride, ::stride]
    z = depth[::stride, ::stride][keep].astype(np.float64)
    X = _surface_features(xs[keep] / W - 0.5, ys[keep] / H - 0.5)
    inv = 1.0 / z
    rng = np.random.default_rng([H, W])
    best, best_count = None, -1
    for _ in range(hypotheses):
        idx = rng.choice(len(z), X.shape[1], replace=False)
        try:
            coef = np.linalg.solve(X[idx], inv[idx])
        except np.linalg.LinAlgError:
            continue
        pred = X @ coef
        inl = (pred > 1e-6) & (np.abs(1.0 / np.maximum(pred, 1e-6) - z) < tolerance)
        if int(inl.sum()) > best_count:
            best, best_count = inl, int(inl.sum())
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(X[best], inv[best], rcond=None)
        best = np.abs(1.0 / np.maximum(X @ coef, 1e-6) - z) < tolerance
    gy, gx = np.mgrid[0:H, 0:W]
    plane = 1.0 / np.maximum(_surface_features(gx / W - 0.5, gy / H - 0.5) @ coef, 1e-6)
    return valid & (np.abs(plane - np.where(valid, depth, 0)) < tolerance)


def test_batched_table_fit_agrees_with_one_hypothesis_at_a_time():
    from graspkit.sim.tabletop import SceneConfig, render_scene

    depth, _, _ = _table_and_wall_scene()
    scenes = [depth] + [render_scene(i, 0, SceneConfig(size=96)).stereo_depth for i in range(3)]
    for d in scenes:
        assert np.array_equal(fit_table(d).support, _fit_table_loop(d))


def test_off_labels_and_off_support_read_the_top_grasp():
    from graspkit.grasp.evaluate import off_labels
    from graspkit.grasp.inference import Prediction
    from graspkit.grasp.transform import Frame, similarity

    truth = Grasps.from_arrays([100.0, 120.0], [50.0, 50.0], [0.0, 0.0], [30.0, 40.0], [10.0, 10.0])
    near = Grasps.from_arrays([150.0], [60.0], [0.0], [20.0], [10.0])   # 31.6 px from (120, 50) < 40
    far = Grasps.from_arrays([170.0], [50.0], [0.0], [20.0], [10.0])    # 50 px > the widest opening 40
    assert off_labels(near, truth) is False and off_labels(far, truth) is True
    assert off_labels(Grasps.empty(), truth) is None
    # a frame that halves the image: image pixel (x, y) -> input (x / 2, y / 2)
    frame = Frame(similarity(0.0, 0.0, 0.5, 0.0, 0.0, 0.0), 64)
    support = np.zeros((64, 64), bool)
    support[:, :32] = True                                 # input columns 0-31: image x < 64
    g = Grasps.from_arrays([40.0, 100.0], [40.0, 40.0], [0.0, 0.0], [10.0, 10.0], [5.0, 5.0], [0.9, 0.8])
    pred = lambda grasps, sup: Prediction(grasps, {}, frame, 0.0, 0.0, support=sup)  # noqa: E731
    assert pred(g, support).off_support() is False          # top grasp at input (20, 20): on it
    assert pred(g[[1, 0]], support).off_support() is True   # top grasp at input (50, 20): off it
    outside = Grasps.from_arrays([300.0], [40.0], [0.0], [10.0], [5.0])   # beyond the input square
    assert pred(outside, np.ones((64, 64), bool)).off_support() is True
    assert pred(g, None).off_support() is None and pred(Grasps.empty(), support).off_support() is None
