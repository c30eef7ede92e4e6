"""The pick verdict from depth before and after (graspkit.cell.pickcheck), on depth images built by
hand: a flat table 0.62 m from the camera with 5 cm boxes on it."""

import numpy as np
import pytest

from graspkit.cell.pickcheck import CHANGE_M, MIN_PIXELS, difference_picture, failure_confusion, judge_removal

TABLE = 0.62


def scene(*boxes, shape=(120, 160)):
    """Depth of the table with boxes ``(row, col, rows, cols)``, each 5 cm tall."""
    d = np.full(shape, TABLE)
    for r, c, h, w in boxes:
        d[r:r + h, c:c + w] = TABLE - 0.05
    return d


def mask(r, c, h, w, shape=(120, 160)):
    m = np.zeros(shape, bool)
    m[r:r + h, c:c + w] = True
    return m


BOX = (20, 20, 30, 40)
NEIGHBOUR = (70, 90, 20, 30)


def test_a_removed_box_is_picked_and_an_untouched_one_is_not():
    before = scene(BOX, NEIGHBOUR)
    gone = judge_removal(before, scene(NEIGHBOUR), mask(*BOX))
    assert gone.picked is True and gone.removed_share == 1.0 and gone.appeared_share == 0.0
    assert gone.target_px == 30 * 40
    stayed = judge_removal(before, before.copy(), mask(*BOX))
    assert stayed.picked is False and stayed.removed_share == 0.0 and "still there" in stayed.reason


def test_a_box_that_fell_back_in_view_is_not_picked():
    # it left its place and lies, same size, elsewhere: 1200 new pixels nearer = 100 % of its size
    v = judge_removal(scene(BOX), scene((80, 100, 30, 40)), mask(*BOX))
    assert v.picked is False and v.removed_share == 1.0 and v.appeared_share == pytest.approx(1.0)
    assert "fell back" in v.reason


def test_a_neighbour_that_topples_is_not_a_new_object():
    # a 10 x 10 px post 12 cm tall falls over: it now lies 40 x 10 px, 3 cm tall (the same 1200 px cm)
    before = scene(BOX)
    before[80:90, 100:110] = TABLE - 0.12
    after = np.full_like(before, TABLE)
    after[80:90, 100:140] = TABLE - 0.03
    v = judge_removal(before, after, mask(*BOX))
    assert v.picked is True and v.appeared_share == pytest.approx(0.0)
    # the post still stands, and the box that left lies elsewhere turned (20 x 60 px, 5 cm: its volume)
    after = scene((95, 60, 20, 60))
    after[80:90, 100:110] = TABLE - 0.12
    v = judge_removal(before, after, mask(*BOX))
    assert v.picked is False and v.appeared_share == pytest.approx(1.0)


def test_a_neighbour_that_slides_is_not_a_new_object():
    # the neighbour moves 12 px: 12 x 20 px nearer where it arrives, as many farther where it was
    before = scene(BOX, NEIGHBOUR)
    after = scene((70, 102, 20, 30))
    v = judge_removal(before, after, mask(*BOX))
    assert v.picked is True and v.appeared_share == 0.0


def test_changes_below_the_threshold_are_noise():
    before = scene(BOX)
    after = before + (CHANGE_M * 0.9)  # every pixel 9 mm farther: the table did not move, the box is still there
    assert judge_removal(before, after, mask(*BOX)).picked is False
    # a box half taken away (half its pixels farther) is at the rule's edge: 50 % counts as picked
    assert judge_removal(before, scene((20, 40, 30, 20)), mask(*BOX)).removed_share == pytest.approx(0.5)


def test_no_depth_on_the_target_is_not_evaluable():
    before = scene(BOX)
    after = scene()
    before[20:50, 20:60] = 0.0  # a hole over the whole box (a dark or shiny top)
    before[20, 20:20 + MIN_PIXELS - 1] = TABLE - 0.05  # fewer than MIN_PIXELS left
    v = judge_removal(before, after, mask(*BOX))
    assert v.picked is None and v.target_px == MIN_PIXELS - 1 and "need" in v.reason
    with pytest.raises(ValueError, match="one shape"):
        judge_removal(before, after[:-1], mask(*BOX))


def test_the_difference_picture_colours_what_left_and_what_arrived():
    before, after = scene(BOX), scene((80, 100, 30, 40))
    img = difference_picture(before, after, mask(*BOX))
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert tuple(img[35, 40]) == (220, 40, 40)  # inside the box that left: red
    assert tuple(img[95, 120]) == (40, 90, 230)  # where it arrived: blue
    assert tuple(img[5, 150]) == (110, 110, 110)  # unchanged table: grey
    assert tuple(img[20, 40]) == (240, 220, 40)  # the target's outline


def test_confusion_counts_failures_as_positives():
    # verdict picked?   truth success?
    v = [True, True, False, False, True, None]
    t = [True, False, False, True, True, False]
    c = failure_confusion(v, t)
    assert (c["tp"], c["fn"], c["fp"], c["tn"]) == (1, 1, 1, 2)
    assert c["judged"] == 5 and c["not_evaluable"] == 1
    assert c["fn_rate"] == 0.5 and c["fp_rate"] == pytest.approx(1 / 3, abs=1e-4) and c["agreement"] == 0.6
    assert failure_confusion([], [])["fn_rate"] is None


def test_median_max_summarises_and_says_when_there_is_nothing():
    from graspkit.cell.pickcheck import median_max

    assert median_max([3.0, 1.0, 2.04]) == {"median": 2.0, "max": 3.0}
    assert median_max([1.234, 5.678], digits=2) == {"median": 3.46, "max": 5.68}
    assert median_max([]) is None and median_max([], empty={"median": 0.0, "max": 0.0}) == {"median": 0.0, "max": 0.0}
    assert median_max(x for x in (4.0,)) == {"median": 4.0, "max": 4.0}  # any iterable


def test_material_sure_splits_the_answers_by_the_unsure_flag():
    from graspkit.cell.binpick import Pick, material_sure

    def pick(material, predicted, unsure):
        return Pick(run=0, attempt=0, material=material, predicted=predicted, unsure=unsure)

    picks = [pick("carton", "carton", False), pick("plastic", "carton", False), pick("plastic", "plastic", False),
             pick("plastic", "carton", True), pick("carton", "carton", True), pick("carton", "plastic", None)]
    # sure: 3 answers, 2 right; unsure: 2, 1 right; one bundle without a threshold
    assert material_sure(picks) == {"sure": 3, "sure_right": 2, "unsure": 2, "unsure_right": 1, "no_threshold": 1}
    assert material_sure([]) == {"sure": 0, "sure_right": 0, "unsure": 0, "unsure_right": 0, "no_threshold": 0}
