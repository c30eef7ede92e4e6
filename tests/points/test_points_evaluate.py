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


def test_tolerance_is_on_the_72_map_whatever_the_output_stride():
    """A full-resolution (stride 1) model is judged on paper 002's map (4 input px a pixel), as a
    stride-4 model is: 5 input px off (1.25 map px) is found, 7 px (1.75 map px) is not."""
    labels = [LabelledPoint(20.5, 20.5, "a"), LabelledPoint(44.5, 44.5, "b")]
    pred = [LabelledPoint(25.5, 20.5, "a"), LabelledPoint(44.5, 51.5, "b")]
    found = {}
    for stride in (1, 4):
        def maps(points, stride=stride):
            return render_schematic(points, CLASSES, (64, 64), stride, 8.0)[None]

        ev = evaluate_maps(maps(pred), maps(labels), [labels], CLASSES, stride, 8.0 / stride)
        found[stride] = ev.confusion.tolist()
    assert found[1] == found[4] == [[1, 0, 0], [0, 0, 1], [0, 1, 0]]
