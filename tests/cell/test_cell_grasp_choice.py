"""The tabletop's grasp choice: the best-quality grasp whose opening fits the 2F-85's stroke and which
the motion accepts; the refused better ones are recorded with why; none left gives an explicit cause."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import graspkit.cell  # noqa: F401

pytest.importorskip("mujoco")

from graspkit.cell.motion import Unreachable  # noqa: E402
from graspkit.cell.tabletop import OPENING_MARGIN, choose_grasp, fits, no_grasp_verdict, stroke  # noqa: E402


def _grasp(opening: float, quality: float, x: float = 0.5) -> dict:
    return {"x": x, "y": 0.0, "yaw": 0.0, "opening": opening, "top": 0.05, "width": opening * 0.8, "quality": quality}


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
        planned.append(g["opening"])
        return ("motion", g["opening"])

    rank, g, motion, refused = choose_grasp(3, lambda k: grasps[k], plan)
    assert rank == 1 and g is grasps[1] and motion == ("motion", 0.060)
    assert planned == [0.060]  # the wide one never reaches the planner
    assert [(r["rank"], r["why"]) for r in refused] == [(0, "too wide")]
    assert "100.0 mm" in refused[0]["reason"] and "stroke" in refused[0]["reason"]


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
    assert "92.0 mm" in reason and "85." in reason  # the narrowest refused opening against the stroke


@pytest.mark.parametrize("refused,cause", [
    ([], "missed"),
    ([{"rank": 0, "why": "no depth", "opening": None, "reason": "no depth under the grasp"}], "missed"),
    ([{"rank": 0, "why": "too wide", "opening": 0.1, "reason": "w"},
      {"rank": 1, "why": "unreachable", "opening": 0.05, "reason": "no path"}], "unreachable"),
])
def test_the_verdict_without_a_grasp(refused, cause):
    assert no_grasp_verdict(refused)[0] == cause


def test_choose_grasp_refuses_a_negative_count():
    with pytest.raises(ValueError, match="number of grasps"):
        choose_grasp(-1, lambda k: {}, lambda g: None)


class _Widened:
    """The default predictor, with the opening of its grasps of rank < ``wide`` scaled by ``factor``
    (pixels), so that they ask for more than the stroke."""

    def __init__(self, predictor, wide: int, factor: float = 3.0) -> None:
        self.predictor, self.wide, self.factor = predictor, wide, factor

    def predict(self, x, top_k=None):
        p = self.predictor.predict(x, top_k=top_k)
        g = p.grasps
        opening = g.opening.copy()
        opening[:self.wide] *= self.factor
        return dataclasses.replace(p, grasps=dataclasses.replace(g, opening=opening))


@pytest.mark.slow
def test_in_the_cell_a_widened_best_grasp_is_passed_over_and_all_widened_fail_without_moving():
    from graspkit.cell.tabletop import TabletopCell, run_trial
    from graspkit.models.registry import load

    predictor = load("grasp-default", device="cpu")
    tc = TabletopCell("carton", 0, seed=3)
    try:
        one = run_trial(tc, _Widened(predictor, 1), 3, 0, 0)
        every = run_trial(tc, _Widened(predictor, 99), 3, 0, 0)
    finally:
        tc.close()
    assert one.rank is not None and one.rank >= 1, one.to_dict()
    assert one.refused[0]["rank"] == 0 and one.refused[0]["why"] == "too wide"
    assert one.refused[0]["opening"] + OPENING_MARGIN > stroke()
    assert one.grasp["opening"] + OPENING_MARGIN <= stroke()
    assert every.rank is None and every.cause == "no_fitting_grasp" and not every.held, every.to_dict()
    assert every.execution_s == 0.0 and every.grasp == {}  # nothing moved
    assert len(every.refused) >= 2 and {r["why"] for r in every.refused} <= {"too wide", "no depth"}
    assert np.all([r["opening"] is None or r["opening"] + OPENING_MARGIN > stroke() for r in every.refused])
