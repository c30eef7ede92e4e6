"""The tabletop's grasp choice: the best-quality grasp whose opening fits the 2F-85's stroke and which
the motion accepts; the refused better ones are recorded with why; none left gives an explicit cause."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import graspkit.cell  # noqa: F401

pytest.importorskip("mujoco")

from graspkit.cell.motion import Unreachable  # noqa: E402
from graspkit.cell.execute import open_jaws, tip_profile  # noqa: E402
from graspkit.cell.tabletop import (GRASP_DEPTH, JAW_MARGIN, OBJECT_ABOVE, OPENING_MARGIN, PAD_FLOOR_MARGIN,  # noqa: E402
                                    PAD_HALF_WIDTH, TIP_CLEARANCE, choose_grasp, closing_height, fits,
                                    no_grasp_verdict, pads_floor, required_opening, stroke)


def _grasp(required: float, quality: float, x: float = 0.5) -> dict:
    return {"x": x, "y": 0.0, "yaw": 0.0, "opening": 0.05, "top": 0.05, "width": min(required, 0.05),
            "required": required, "quality": quality}


def _box_points(centre, half, yaw: float, height: float = 0.04, step: float = 0.001) -> np.ndarray:
    """A box's top face sampled every ``step`` m, plus the table around it (z 0), world frame."""
    u = np.arange(-half[0], half[0] + 1e-9, step)
    v = np.arange(-half[1], half[1] + 1e-9, step)
    uu, vv = np.meshgrid(u, v)
    c, s = np.cos(yaw), np.sin(yaw)
    top = np.stack([centre[0] + c * uu - s * vv, centre[1] + s * uu + c * vv, np.full_like(uu, height)], -1)
    tx, ty = np.meshgrid(np.arange(-0.2, 0.2, 0.004), np.arange(-0.2, 0.2, 0.004))
    table = np.stack([tx + centre[0], ty + centre[1], np.zeros_like(tx)], -1)
    return np.concatenate([top.reshape(-1, 3), table.reshape(-1, 3)])


@pytest.mark.parametrize("half,yaw,closing,expected", [
    ((0.03, 0.05), 0.0, (1.0, 0.0), 0.060),  # across the short side
    ((0.03, 0.05), 0.0, (0.0, 1.0), 0.100),  # along the long side: wider than the stroke, not cut down
    ((0.03, 0.05), np.pi / 6, (np.cos(np.pi / 6), np.sin(np.pi / 6)), 0.060),  # turned box, turned line
])
def test_the_required_opening_of_a_centred_box_is_its_side_along_the_closing_line(half, yaw, closing, expected):
    pts = _box_points((0.5, 0.1), half, yaw)
    assert required_opening(pts, (0.5, 0.1), closing) == pytest.approx(expected, abs=0.002)


def test_a_round_object_reads_its_full_diameter():
    r, step = 0.043, 0.001  # the tuna can: 86 mm across, just over the stroke
    u = np.arange(-r, r + 1e-9, step)
    uu, vv = np.meshgrid(u, u)
    inside = uu ** 2 + vv ** 2 <= r * r
    disc = np.stack([0.5 + uu[inside], vv[inside], np.full(inside.sum(), 0.033)], -1)
    for a in (0.0, 0.7, 2.0):
        need = required_opening(disc, (0.5, 0.0), (np.cos(a), np.sin(a)))
        assert need == pytest.approx(2 * r, abs=0.0015)
        assert not fits(need)


def test_off_centre_the_jaws_need_twice_the_farther_side():
    pts = _box_points((0.5, 0.0), (0.02, 0.02), 0.0)  # 40 mm box
    assert required_opening(pts, (0.51, 0.0), (1.0, 0.0)) == pytest.approx(0.060, abs=0.002)  # 10 mm off: 2 x 30
    # a long bar whose far end lies beyond the jaws' reach: the reach is cut at the stroke, still too wide
    bar = _box_points((0.5, 0.0), (0.15, 0.01), 0.0)
    assert not fits(required_opening(bar, (0.5, 0.0), (1.0, 0.0)))


def test_the_required_opening_ignores_what_lies_outside_the_pads_strip_and_refuses_a_non_unit_direction():
    box = _box_points((0.5, 0.0), (0.02, 0.02), 0.0)
    beside = _box_points((0.5, PAD_HALF_WIDTH + 0.03), (0.08, 0.005), 0.0)  # a long bar off the strip
    far = _box_points((0.5 + stroke() + 0.03, 0.0), (0.01, 0.01), 0.0)  # beyond the jaws' reach
    pts = np.concatenate([box, beside, far])
    assert required_opening(pts, (0.5, 0.0), (1.0, 0.0)) == pytest.approx(0.040, abs=0.002)
    assert required_opening(_box_points((0.5, 0.0), (0.0, 0.0), 0.0)[1:], (0.5, 0.0), (1.0, 0.0)) == 0.0  # only table
    with pytest.raises(ValueError, match="unit vector"):
        required_opening(pts, (0.5, 0.0), (2.0, 0.0))


def _open_cup(r_out: float, wall: float, height: float, floor: float, step: float = 0.001) -> np.ndarray:
    """What a camera straight above sees of an open cup at the origin: its rim (a ring ``wall``
    thick at ``height``), its inside floor (at ``floor``) and the table around it (z 0)."""
    u = np.arange(-0.2, 0.2 + 1e-9, step)
    uu, vv = np.meshgrid(u, u)
    rr = np.hypot(uu, vv)
    z = np.where(rr <= r_out - wall, floor, np.where(rr <= r_out, height, 0.0))
    return np.stack([uu, vv, z], -1).reshape(-1, 3)


def test_the_pads_pass_over_a_cups_inside_floor_but_not_over_its_rim():
    cup = _open_cup(r_out=0.045, wall=0.004, height=0.08, floor=0.008)  # a mug's body: 90 mm across
    z = closing_height(0.08, 0.09)
    assert z == pytest.approx(0.08 - GRASP_DEPTH)  # a tall object: the jaws close 3 cm below its rim
    floor = pads_floor(z)
    assert floor == pytest.approx(z - tip_profile()[1].max() - PAD_FLOOR_MARGIN)  # about 2.7 cm above the table
    assert 0.008 < floor < 0.08
    # across the wall, centred on it, closing radially: one pad comes down inside the cup (over its
    # floor, 2.7 cm below the pads), the other outside; the far rim, 86-90 mm away, is beyond the
    # open fingers' links (74 mm)
    on_wall = ((0.043, 0.0), (1.0, 0.0))
    assert not fits(required_opening(cup, *on_wall))  # without the jaws' height: the floor and far rim count
    # the wall alone: its inner edge comes nearest the TCP at the strip's side, sqrt(41^2 - 11^2) mm out
    inner = np.sqrt(0.041 ** 2 - PAD_HALF_WIDTH ** 2)
    assert required_opening(cup, *on_wall, z) == pytest.approx(2 * (0.043 - inner), abs=0.0015)
    # across the whole cup: the rim is 90 mm across either way
    across = ((0.0, 0.0), (0.0, 1.0))
    assert required_opening(cup, *across, z) == pytest.approx(0.090, abs=0.002)
    assert not fits(required_opening(cup, *across, z))
    # a wall 10 mm off the TCP: under the pad band (outer faces ~51 mm) it is read wherever it lies
    assert required_opening(cup, (0.053, 0.0), (1.0, 0.0), z) == pytest.approx(2 * (0.053 - inner), abs=0.0015)


def test_a_low_point_beside_the_pads_counts_only_under_them_and_a_high_one_out_to_the_links():
    jaws = open_jaws()
    assert 0.046 < jaws.pad_outer < 0.056  # the 2F-85 open: pads' inner faces 42.7 mm out, 8 mm thick
    assert 0.0 <= jaws.links_above < 0.01 and 0.06 < jaws.links_outer < 0.085
    z = 0.06
    box = _box_points((0.5, 0.0), (0.01, 0.01), 0.0, height=0.09)  # 20 mm post between the jaws
    for h, dist, counts in [(0.05, jaws.pad_outer + JAW_MARGIN - 0.002, True),  # under the pad
                            (0.05, jaws.pad_outer + JAW_MARGIN + 0.002, False),  # beyond it, below the links
                            (0.07, jaws.links_outer + JAW_MARGIN - 0.002, True),  # under a finger link
                            (0.07, jaws.links_outer + JAW_MARGIN + 0.002, False)]:  # beyond every part
        post = np.concatenate([box, [[0.5 + dist, 0.0, h]]])
        need = required_opening(post, (0.5, 0.0), (1.0, 0.0), z)
        assert need == pytest.approx(2 * dist if counts else 0.020, abs=0.0015), (h, dist)


def test_low_objects_keep_every_point_above_the_table():
    # a 4 cm box: the jaws close near the table, so nothing above it may be passed over
    z = closing_height(0.04, 0.06)
    gaps, drops = tip_profile()
    assert z == pytest.approx(max(0.01, TIP_CLEARANCE + float(np.interp(0.06, gaps, drops))))
    assert pads_floor(z) == OBJECT_ABOVE


def test_stroke_is_the_2f85s_and_the_fit_keeps_the_margin():
    s = stroke()
    assert 0.084 < s < 0.087  # Robotiq's datasheet: 85 mm stroke
    assert OPENING_MARGIN == pytest.approx(0.002)
    assert fits(s - OPENING_MARGIN) and not fits(s - OPENING_MARGIN + 1e-4)
    assert fits(0.05) and not fits(0.086)


def test_a_too_wide_first_grasp_gives_way_to_the_second():
    grasps = [_grasp(0.100, 0.9), _grasp(0.060, 0.8), _grasp(0.050, 0.7)]
    planned = []

    def plan(g):
        planned.append(g["required"])
        return ("motion", g["required"])

    rank, g, motion, refused = choose_grasp(3, lambda k: grasps[k], plan)
    assert rank == 1 and g is grasps[1] and motion == ("motion", 0.060)
    assert planned == [0.060]  # the wide one never reaches the planner
    assert [(r["rank"], r["why"]) for r in refused] == [(0, "too wide")]
    assert "100.0 mm" in refused[0]["reason"] and "stroke" in refused[0]["reason"]
    assert refused[0]["required"] == 0.100


def test_an_unreachable_fitting_grasp_gives_way_and_is_recorded():
    grasps = [_grasp(0.040, 0.9, x=2.0), {}, _grasp(0.095, 0.6), _grasp(0.030, 0.5)]

    def plan(g):
        if g["x"] > 1.0:
            raise Unreachable("no IK solution within 1 mm / 1 deg")
        return "ok"

    rank, g, _, refused = choose_grasp(4, lambda k: grasps[k], plan)
    assert rank == 3 and g is grasps[3]
    assert [(r["rank"], r["why"]) for r in refused] == [(0, "unreachable"), (1, "no depth"), (2, "too wide")]
    assert refused[0]["reason"] == "no IK solution within 1 mm / 1 deg"


def test_no_fitting_grasp_is_refused_with_the_reason_and_nothing_is_planned():
    grasps = [_grasp(0.110, 0.9), _grasp(0.092, 0.8), {}]

    def plan(g):
        raise AssertionError("a grasp wider than the stroke must not be planned")

    rank, g, motion, refused = choose_grasp(3, lambda k: grasps[k], plan)
    assert rank is None and g is None and motion is None
    cause, reason = no_grasp_verdict(refused)
    assert cause == "no_fitting_grasp"
    assert "92.0 mm" in reason and "85." in reason  # the narrowest refused object against the stroke


def test_a_grasp_with_nothing_between_the_jaws_is_passed_over():
    grasps = [_grasp(0.0, 0.9), _grasp(0.05, 0.8)]
    rank, _, _, refused = choose_grasp(2, lambda k: grasps[k], lambda g: "ok")
    assert rank == 1 and [(r["rank"], r["why"]) for r in refused] == [(0, "empty")]
    rank, _, _, refused = choose_grasp(1, lambda k: grasps[k], lambda g: "ok")
    assert rank is None and no_grasp_verdict(refused)[0] == "missed"


@pytest.mark.parametrize("refused,cause", [
    ([], "missed"),
    ([{"rank": 0, "why": "no depth", "required": None, "reason": "no depth under the grasp"}], "missed"),
    ([{"rank": 0, "why": "too wide", "required": 0.1, "reason": "w"},
      {"rank": 1, "why": "unreachable", "required": 0.05, "reason": "no path"}], "unreachable"),
])
def test_the_verdict_without_a_grasp(refused, cause):
    assert no_grasp_verdict(refused)[0] == cause


def test_choose_grasp_refuses_a_negative_count():
    with pytest.raises(ValueError, match="number of grasps"):
        choose_grasp(-1, lambda k: {}, lambda g: None)


class _Turned:
    """The default predictor with its best grasp turned a quarter turn and put first (``keep``: the
    original grasps follow it; else it is the only one)."""

    def __init__(self, predictor, keep: bool) -> None:
        self.predictor, self.keep = predictor, keep

    def predict(self, x, top_k=None):
        p = self.predictor.predict(x, top_k=top_k)
        g = p.grasps
        turned = dataclasses.replace(g[:1], angle=g.angle[:1] + np.pi / 2)
        grasps = turned if not self.keep else type(g)(*(np.concatenate([getattr(turned, f), getattr(g, f)])
                                                         for f in ("x", "y", "angle", "opening", "jaw", "quality")))
        return dataclasses.replace(p, grasps=grasps)


@pytest.mark.slow
def test_in_the_cell_a_grasp_along_the_cartons_long_side_is_refused_and_the_next_one_picks_it():
    from graspkit.cell.tabletop import TabletopCell, run_trial
    from graspkit.models.registry import load

    predictor = load("grasp-default", device="cpu")
    tc = TabletopCell("carton", 0, seed=2)
    try:
        from graspkit.cell.objects import object_spec

        (box,) = object_spec("carton", np.random.default_rng([2, 0, 9999])).parts  # TabletopCell's own draw
        short, long = 2 * min(box.size[:2]), 2 * max(box.size[:2])
        assert short + OPENING_MARGIN < stroke() < long - 0.01  # seed 2's carton (60 x 144 mm) makes the case
        # the choice among the given grasps alone (no fallback list: its peaks are the model's, not turned)
        both = run_trial(tc, _Turned(predictor, keep=True), 2, 0, 0, fallback=False, slide=False)
        alone = run_trial(tc, _Turned(predictor, keep=False), 2, 0, 0, fallback=False, slide=False)
        # slid along its closing line (the carton's long side), no offset lets a pad miss the top
        slid = run_trial(tc, _Turned(predictor, keep=False), 2, 0, 0, fallback=False)
    finally:
        tc.close()
    assert both.refused[0]["rank"] == 0 and both.refused[0]["why"] == "too wide", both.to_dict()
    # along the long side the jaws need at least the whole side (more when off its centre), cut at the stroke
    assert both.refused[0]["required"] >= min(long, 2 * stroke()) - 0.008
    assert both.rank == 1 and both.grasp["required"] == pytest.approx(short, abs=0.008)
    assert both.success, both.to_dict()
    assert alone.rank is None and alone.cause == "no_fitting_grasp" and not alone.held, alone.to_dict()
    assert alone.execution_s == 0.0 and alone.grasp == {} and len(alone.refused) == 1  # nothing moved
    assert "stroke" in alone.reason
    assert slid.rank is None and slid.cause == "no_fitting_grasp" and slid.execution_s == 0.0
    assert [r["rank"] for r in slid.refused] == [0, 1] and slid.refused[1]["why"] == "too wide"


def _two_blob_prediction(frame_A):
    """Quality maps with two peaks 10 px apart (one peak for the extraction's 20 px spacing), angle 0
    everywhere, width 20 px; the prediction as the predictor gives it (its grasps by the bundle's settings)."""
    from types import SimpleNamespace

    from graspkit.grasp.extract import ExtractionSettings, extract_grasps
    from graspkit.grasp.transform import Frame

    S = 64
    yy, xx = np.mgrid[0:S, 0:S].astype(float)
    q = 0.9 * np.exp(-((xx - 30) ** 2 + (yy - 32) ** 2) / 8) + 0.6 * np.exp(-((xx - 40) ** 2 + (yy - 32) ** 2) / 8)
    maps = {"quality": q, "cos": np.ones((S, S)), "sin": np.zeros((S, S)), "width": np.full((S, S), 20.0)}
    predictor = SimpleNamespace(extraction=ExtractionSettings(), transform=SimpleNamespace(width_scale=1.0, jaw_ratio=0.5))
    frame = Frame(np.asarray(frame_A, float), S)
    first = frame.inverse().map_grasps(extract_grasps(maps, 1.0, 0.5, predictor.extraction))
    return predictor, SimpleNamespace(grasps=first, maps=maps, frame=frame, workspace=None)


@pytest.mark.parametrize("A", [[[1, 0, 0], [0, 1, 0]], [[0.5, 0, -10], [0, 0.5, 4]]])
def test_the_fallback_candidates_follow_the_predictors_own_with_the_second_peak(A):
    from graspkit.cell.tabletop import candidates

    predictor, prediction = _two_blob_prediction(A)
    first = prediction.grasps
    assert len(first) == 1  # the 20 px spacing keeps only the better peak
    grasps, n = candidates(predictor, prediction)
    assert n == 1
    # the predictor's grasp comes first, unchanged
    for f in ("x", "y", "angle", "opening", "quality"):
        assert getattr(grasps, f)[0] == pytest.approx(getattr(first, f)[0])
    # the finer spacing finds the second peak, at (40, 32) input pixels: in the image, A^-1 of it
    M = np.linalg.inv(np.vstack([A, [0, 0, 1]]))
    x2, y2 = (M @ [40, 32, 1])[:2]
    second = [i for i in range(n, len(grasps)) if abs(grasps.x[i] - x2) < 1 and abs(grasps.y[i] - y2) < 1]
    assert second, (grasps.x, grasps.y, x2, y2)
    assert grasps.quality[second[0]] < grasps.quality[0]
    # none of the extra ones repeats the first (within 2 px and 10 degrees)
    d = np.hypot(grasps.x[n:] - first.x[0], grasps.y[n:] - first.y[0])
    assert np.all(d > 2.0)
    # without the fallback the list is the predictor's alone
    only, m = candidates(predictor, prediction, fallback=False)
    assert m == 1 and len(only) == 1 and only.x[0] == first.x[0]


def _top_down_picture(shapes, size: int = 320, height: float = 0.45):
    """A camera 0.45 m straight above (0, 0.5) and what it sees: the table (z 0) and ``shapes``, each
    ``(inside(x, y) -> bool array, top z)``, depth by ray (a pixel sees a shape's top where its ray
    meets the top inside the shape's outline)."""
    from types import SimpleNamespace

    from graspkit.geometry import PinholeCamera

    cam = PinholeCamera.from_fov(50.0, size, size)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # camera x = world x, camera y = world -y, looking down
    T[:3, 3] = [0.0, 0.5, height]
    ys, xs = np.mgrid[0:size, 0:size].astype(float)
    rx, ry = (xs - cam.cx) / cam.fx, (ys - cam.cy) / cam.fy  # ray per unit depth, camera frame
    depth = np.full((size, size), height)
    for inside, top in shapes:
        z = height - top
        wx, wy = rx * z, 0.5 - ry * z
        hit = inside(wx, wy) & (z < depth)
        depth[hit] = z
    return SimpleNamespace(camera=cam, depth=depth.astype(np.float32), T_world_camera=T)


def _image_grasp(picture, x: float, y: float, z: float, angle: float, opening_px: float = 60.0):
    """A one-grasp prediction at world point (x, y, z), image angle ``angle``."""
    from graspkit.geometry import Grasps
    from graspkit.grasp.inference import Prediction

    T = np.linalg.inv(picture.T_world_camera)
    u, v = picture.camera.project((T[:3, :3] @ [x, y, z] + T[:3, 3])[None])
    g = Grasps.from_arrays(u, v, [angle], [opening_px], [20.0], [1.0])
    return Prediction(grasps=g, maps={}, frame=None, ms_forward=0.0, ms_total=0.0)


def test_a_grasp_off_a_round_objects_axis_moves_onto_it_and_a_long_bar_is_not_moved():
    from graspkit.cell.tabletop import centre_across, centred_grasp, grasp_in_world, picture_cloud

    r, h, cx, cy = 0.035, 0.06, 0.01, 0.49  # a 70 mm cylinder, 60 mm tall
    pic = _top_down_picture([(lambda x, y: (x - cx) ** 2 + (y - cy) ** 2 <= r * r, h)])
    cloud = picture_cloud(pic)
    # closing along world x (image angle 0), 20 mm off the axis in y: the pads' strip (11 mm either
    # side of the line) comes within 9 mm of the axis, where the chord is 2 sqrt(35^2 - 9^2) = 67.6 mm
    pred = _image_grasp(pic, cx, cy + 0.02, h, 0.0)
    here = grasp_in_world(pred, pic, 0, cloud)
    assert here["required"] == pytest.approx(2 * np.sqrt(r ** 2 - (0.02 - PAD_HALF_WIDTH) ** 2), abs=0.003)
    one, shift = centre_across(pred, pic, 0, here, cloud)
    assert abs(shift) == pytest.approx(0.02, abs=0.002)
    g, moved, s = centred_grasp(pred, pic, 0, cloud)
    assert moved is not None and s == shift
    assert (g["x"], g["y"]) == (pytest.approx(cx, abs=0.002), pytest.approx(cy, abs=0.002))
    assert g["required"] == pytest.approx(2 * r, abs=0.004)  # through the axis: the diameter, which fits
    # a bar 200 mm long across the closing line goes on beyond the 80 mm reach: its middle is unknown
    bar = _top_down_picture([(lambda x, y: (np.abs(x - cx) <= 0.02) & (np.abs(y - cy) <= 0.1), 0.03)])
    pb = _image_grasp(bar, cx, cy + 0.03, 0.03, 0.0)
    cb = picture_cloud(bar)
    assert centre_across(pb, bar, 0, grasp_in_world(pb, bar, 0, cb), cb) is None


def test_a_move_that_would_not_fit_the_stroke_is_not_made():
    from graspkit.cell.tabletop import centre_across, centred_grasp, fits, grasp_in_world, picture_cloud, stroke

    r, h, cx, cy = 0.044, 0.05, 0.0, 0.5  # 88 mm across: only a chord off the axis fits the jaws
    pic = _top_down_picture([(lambda x, y: (x - cx) ** 2 + (y - cy) ** 2 <= r * r, h)])
    cloud = picture_cloud(pic)
    pred = _image_grasp(pic, cx, cy + 0.03, h, 0.0)  # the strip's inner edge 19 mm off the axis: a 79 mm chord
    here = grasp_in_world(pred, pic, 0, cloud)
    assert here["required"] == pytest.approx(2 * np.sqrt(r ** 2 - (0.03 - PAD_HALF_WIDTH) ** 2), abs=0.003)
    assert fits(here["required"]) and not fits(2 * r)
    assert 2 * r > stroke()
    one, shift = centre_across(pred, pic, 0, here, cloud)  # the move itself is found ...
    assert abs(shift) == pytest.approx(0.03, abs=0.003)
    g, moved, s = centred_grasp(pred, pic, 0, cloud)  # ... and not made
    assert moved is None and s == 0.0 and g == here


def test_a_grasp_across_a_mug_too_wide_slides_onto_its_wall_and_one_across_a_solid_disc_does_not():
    from graspkit.cell.tabletop import SLIDE_SPAN, fits, grasp_in_world, picture_cloud, slide_along

    # a mug like the YCB one, 93 mm across; the 6.5 mm wall is the test's own
    cx, cy, r_out, r_in, h = 0.0, 0.5, 0.0465, 0.040, 0.08

    def ring(x, y):
        rho = np.hypot(x - cx, y - cy)
        return (rho >= r_in) & (rho <= r_out)

    mug = _top_down_picture([(ring, h), (lambda x, y: np.hypot(x - cx, y - cy) < r_in, 0.008)])
    cloud = picture_cloud(mug)
    pred = _image_grasp(mug, cx, cy, h, 0.0)
    here = grasp_in_world(pred, mug, 0, cloud)
    assert not fits(here["required"])  # across the body
    g, moved, t = slide_along(pred, mug, 0, cloud)
    assert moved is not None
    # the far wall leaves the links' reach (74.1 + 3 mm) once the centre is about 37-40 mm off the
    # axis, and the near wall then stands between the jaws
    assert 0.036 <= abs(t) <= 0.052, t
    assert fits(g["required"]) and 0 < g["required"] < 0.03, g["required"]
    assert np.hypot(g["x"] - cx, g["y"] - cy) == pytest.approx(abs(t), abs=0.003)
    # a solid disc as wide: a pad would come down on it wherever the grasp slides
    disc = _top_down_picture([(lambda x, y: np.hypot(x - cx, y - cy) <= r_out, h)])
    cd = picture_cloud(disc)
    pd = _image_grasp(disc, cx, cy, h, 0.0)
    g2, moved2, t2 = slide_along(pd, disc, 0, cd)
    assert moved2 is None and t2 == 0.0 and not fits(g2["required"])
    assert SLIDE_SPAN >= r_out  # the search reaches beyond the disc's edge


def test_the_summary_counts_the_trials_the_fallback_and_the_slide_decided():
    from graspkit.cell.tabletop import Trial, summarise

    def t(rank, first, slid, success):
        return Trial(object="x", trial=0, success=success, cause=None if success else "missed", held=success,
                     rank=rank, first_candidates=first, slid_mm=slid)

    trials = [t(0, 5, 0.0, True),  # the model's best
              t(6, 5, 0.0, True), t(7, 5, 0.0, False),  # the finer extraction's
              t(9, 7, -40.0, True), t(2, 1, 44.0, False),  # slid (rank 2 of a 1 + 2 list, then slid)
              Trial(object="x", trial=1, success=False, cause="no_fitting_grasp", held=False)]
    s = summarise(trials)
    assert s["fallback"] == {"executed": 2, "successes": 1}
    assert s["slid"] == {"executed": 2, "successes": 1}
    assert s["ranks"]["none"] == 1


def test_the_window_holds_every_pixel_that_shows_a_point_within_its_reach():
    """A second count: every pixel whose point lies within the radius of the grasp centre's point
    (across the view) falls inside the window, for centres all over a picture of a tall box."""
    from graspkit.cell.tabletop import picture_cloud

    # a 20 cm tall box off the camera's axis: its top is seen at 0.25 m, the table at 0.45 m
    pic = _top_down_picture([(lambda x, y: (np.abs(x - 0.07) <= 0.03) & (np.abs(y - 0.45) <= 0.04), 0.2)])
    cloud = picture_cloud(pic)
    world = cloud.world
    H, W = world.shape[:2]
    rng = np.random.default_rng(5)
    for x, y in rng.uniform(0, [W - 1, H - 1], (25, 2)):
        r, c = int(round(y)), int(round(x))
        near = np.hypot(world[..., 0] - world[r, c, 0], world[..., 1] - world[r, c, 1]) <= 0.06
        rows, cols = cloud.window(x, y, 0.06)
        inside = np.zeros((H, W), bool)
        inside[rows, cols] = True
        assert not np.any(near & ~inside), (x, y)
