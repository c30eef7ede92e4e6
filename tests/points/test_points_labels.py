"""The points label format: round trip and precise errors."""

import json

import cv2
import numpy as np
import pytest

from graspkit.io.errors import DataFormatError
from graspkit.io.point_labels import ImageLabels, LabelledPoint, read_point_labels, write_point_labels


def _dataset(tmp_path, points=None):
    (tmp_path / "images").mkdir()
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.zeros((32, 48, 3), np.uint8))
    pts = points if points is not None else [LabelledPoint(10.5, 20.0, "nut", 4.0), LabelledPoint(0.0, 31.0, "clip")]
    rec = ImageLabels("images/a.png", 48, 32, pts, [LabelledPoint(5.0, 6.0, "nut")], meta={"surface": "wood"})
    write_point_labels(tmp_path, ["nut", "clip"], [rec])
    return tmp_path / "labels.json"


def test_round_trip(tmp_path):
    _dataset(tmp_path)
    ds = read_point_labels(tmp_path)
    assert ds.classes == ["nut", "clip"]
    im = ds.images[0]
    assert (im.width, im.height, im.meta) == (48, 32, {"surface": "wood"})
    assert im.points == [LabelledPoint(10.5, 20.0, "nut", 4.0), LabelledPoint(0.0, 31.0, "clip", None)]
    assert im.centres == [LabelledPoint(5.0, 6.0, "nut")]
    assert ds.image_path(0).is_file()


def _edit(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc, indent=2))


@pytest.mark.parametrize("edit, field, words", [
    (lambda d: d["images"][0]["points"][1].update(type="bolt"), "images[0].points[1].type", "unknown type 'bolt'"),
    (lambda d: d["images"][0]["points"][0].update(x=48.0), "images[0].points[0].x", "outside the image"),
    (lambda d: d["images"][0]["points"][0].pop("y"), "images[0].points[0].y", "finite number"),
    (lambda d: d["images"][0]["points"][0].update(radius=-1), "images[0].points[0].radius", "positive"),
    (lambda d: d["images"][0].update(width=0), "images[0].width", "positive integer"),
    (lambda d: d["images"][0].update(file="images/b.png"), "images[0].file", "does not exist"),
    (lambda d: d.update(format="coco"), "format", "graspkit-points"),
    (lambda d: d.update(classes=["a", "a"]), "classes", "duplicate"),
])
def test_bad_fields_are_named(tmp_path, edit, field, words):
    path = _dataset(tmp_path)
    _edit(path, edit)
    with pytest.raises(DataFormatError) as err:
        read_point_labels(tmp_path)
    assert err.value.field == field
    assert words in str(err.value)
    assert str(path) in str(err.value)


def test_invalid_json_names_line(tmp_path):
    path = _dataset(tmp_path)
    lines = path.read_text().splitlines()
    lines[3] = lines[3] + " oops"
    path.write_text("\n".join(lines))
    with pytest.raises(DataFormatError) as err:
        read_point_labels(path)
    assert err.value.line == 4
    assert "invalid JSON" in str(err.value)


def test_missing_label_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="labels.json"):
        read_point_labels(tmp_path)


def test_images_the_labels_do_not_list_are_reported(tmp_path, caplog):
    """An image beside the labelled ones that labels.json leaves out is not used, and said so."""
    import logging

    import cv2

    from graspkit.io.point_labels import ImageLabels, read_point_labels, write_point_labels

    (tmp_path / "images").mkdir()
    for name in ("a.png", "b.png"):
        cv2.imwrite(str(tmp_path / "images" / name), np.zeros((8, 8), np.uint8))
    write_point_labels(tmp_path, ["x"], [ImageLabels("images/a.png", 8, 8, [], [], {})])
    with caplog.at_level(logging.WARNING):
        ds = read_point_labels(tmp_path)
    assert [im.file for im in ds.images] == ["images/a.png"]
    assert "1 image(s)" in caplog.text and "images/b.png" in caplog.text
