"""Confusion matrix and IoU on hand-made schematics."""

from graspkit.io.point_labels import LabelledPoint
from graspkit.points.evaluate import evaluate_maps
from graspkit.points.targets import render_schematic

CLASSES = ["a", "b"]


def _maps(points):
    return render_schematic(points, CLASSES, (64, 64), 4, 8.0)


def test_perfect_prediction():
    labels = [LabelledPoint(10.5, 10.5, "a"), LabelledPoint(45.5, 40.5, "b")]
    t = _maps(labels)[None]
    ev = evaluate_maps(t, t, [labels], CLASSES, 4, 2)
    assert ev.accuracy == 1.0 and ev.iou == 1.0
    assert ev.confusion.tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 0]]


def test_wrong_type_missing_and_false_peak():
    labels = [LabelledPoint(10.5, 10.5, "a"), LabelledPoint(45.5, 40.5, "b"), LabelledPoint(45.5, 10.5, "a")]
    pred = [LabelledPoint(10.5, 10.5, "b"),      # right place, wrong type
            LabelledPoint(46.5, 41.5, "b"),      # 0.35 output px off: still correct
            LabelledPoint(10.5, 50.5, "a")]      # on free space; third label missed
    ev = evaluate_maps(_maps(pred)[None], _maps(labels)[None], [labels], CLASSES, 4, 2)
    assert ev.confusion.tolist() == [[0, 1, 1], [0, 1, 0], [1, 0, 0]]
    assert ev.accuracy == 1 / 3
    j = ev.to_json()
    assert j["false_positives"] == 1 and j["missed"] == 1 and j["recall"] == {"a": 0.0, "b": 1.0}
    assert 0 < ev.iou < 1


def test_shift_beyond_tolerance_is_a_miss_and_a_false_peak():
    labels = [LabelledPoint(20.5, 20.5, "a")]
    pred = [LabelledPoint(28.5, 20.5, "a")]  # 2 output px away > 1.5
    ev = evaluate_maps(_maps(pred)[None], _maps(labels)[None], [labels], CLASSES, 4, 2)
    assert ev.confusion.tolist() == [[0, 0, 1], [0, 0, 0], [1, 0, 0]]
    ev2 = evaluate_maps(_maps(pred)[None], _maps(labels)[None], [labels], CLASSES, 4, 2, tolerance=2.5)
    assert ev2.accuracy == 1.0
