"""Material job pieces: the LeNet, the transform, augmentation, splits, data folders, scores."""

import cv2
import numpy as np
import pytest
import torch

from graspkit.io.errors import DataFormatError
from graspkit.material.augment import Augmentation
from graspkit.material.data import load_image_folder, read_rgb, split_indices
from graspkit.material.evaluate import confusion_matrix, scores_from_confusion
from graspkit.material.model import build_lenet
from graspkit.material.transform import MaterialTransform


def test_lenet_has_the_papers_layers_and_parameter_count():
    m = build_lenet()
    # conv 3->32, 32->32, 32->64 (3x3 + bias), dense 17*17*64 -> 64, dense 64 -> 2 (150 -> 74 -> 36 -> 17)
    expected = (3 * 32 * 9 + 32) + (32 * 32 * 9 + 32) + (32 * 64 * 9 + 64) + (17 * 17 * 64 * 64 + 64) + (64 * 2 + 2)
    assert sum(p.numel() for p in m.parameters()) == expected
    convs = [l for l in m.features if isinstance(l, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [32, 32, 64] and all(c.kernel_size == (3, 3) for c in convs)
    assert [l.p for l in m.head if isinstance(l, torch.nn.Dropout)] == [0.5]
    out = m.eval().predict(torch.zeros(2, 3, 150, 150))
    assert out["probabilities"].shape == (2, 2)
    torch.testing.assert_close(out["probabilities"].sum(1), torch.ones(2))
    assert build_lenet(num_classes=4)(torch.zeros(1, 3, 150, 150)).shape == (1, 4)  # glass, metal, ...
    with pytest.raises(ValueError, match=r"expected input \(N, 3, 150, 150\)"):
        m(torch.zeros(1, 3, 100, 100))


def test_transform_scales_resizes_and_round_trips():
    t = MaterialTransform()
    img = np.full((300, 200, 3), 255, np.uint8)
    img[..., 0] = 0
    x = t.to_array([img])
    assert x.shape == (1, 3, 150, 150) and x.dtype == np.float32
    np.testing.assert_allclose(x[0, 0], (0 - 0.5), atol=1e-6)
    np.testing.assert_allclose(x[0, 1], (1 - 0.5), atol=1e-6)
    assert MaterialTransform.from_config(t.to_config()) == t
    with pytest.raises(ValueError, match=r"expected \(H, W, 3\) RGB"):
        t.to_array([np.zeros((10, 10), np.uint8)])


def test_augmentation_is_seeded_and_keeps_shape():
    img = np.random.default_rng(0).integers(0, 255, (150, 150, 3), dtype=np.uint8)
    a = Augmentation(p=1.0)
    x1, x2 = a(img, np.random.default_rng(5)), a(img, np.random.default_rng(5))
    np.testing.assert_array_equal(x1, x2)
    assert x1.shape == img.shape and x1.dtype == np.uint8 and not np.array_equal(x1, img)
    np.testing.assert_array_equal(Augmentation(p=0.0)(img, np.random.default_rng(5)), img)


def test_split_is_stratified_disjoint_and_reproducible():
    labels = np.array([0] * 50 + [1] * 30)
    s = split_indices(labels, 3)
    assert [len(s[k]) for k in ("train", "val", "test")] == [48, 16, 16]
    assert [int((labels[s["test"]] == 1).sum())] == [6]
    assert len(np.intersect1d(s["train"], s["test"])) == 0 and len(np.union1d(np.union1d(s["train"], s["val"]), s["test"])) == 80
    np.testing.assert_array_equal(split_indices(labels, 3)["val"], s["val"])
    assert not np.array_equal(split_indices(labels, 4)["val"], s["val"])


def test_confusion_and_scores_by_hand():
    cm = confusion_matrix(np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 0, 1, 1, 1]), 3)
    np.testing.assert_array_equal(cm, [[2, 1, 0], [0, 2, 0], [0, 1, 0]])
    r = scores_from_confusion(cm, ["carton", "plastic", "glass"])
    assert r["accuracy"] == pytest.approx(4 / 6)
    assert r["per_class"]["carton"] == {"recall": pytest.approx(2 / 3), "precision": 1.0, "support": 3}
    assert r["per_class"]["plastic"]["precision"] == pytest.approx(0.5)
    assert r["per_class"]["glass"]["precision"] is None  # never predicted: undefined, not NaN


def test_image_folder_reading_and_its_errors(tmp_path):
    for cls in ("carton", "plastic"):
        (tmp_path / cls).mkdir()
        a = np.full((40, 60, 3), 100, np.uint8)
        a[:, 30:] = 140  # not one colour: a constant image is refused (test below)
        cv2.imwrite(str(tmp_path / cls / "a.png"), a)
    grey = np.full((20, 20), 7, np.uint8)
    grey[10:] = 9
    cv2.imwrite(str(tmp_path / "plastic" / "grey.png"), grey)
    ds = load_image_folder(tmp_path)
    assert ds.classes == ["carton", "plastic"] and ds.images.shape == (3, 150, 150, 3)
    assert ds.labels.tolist() == [0, 1, 1]
    g = ds.images[2].astype(int)
    assert (g[..., 0] == g[..., 1]).all() and (g[..., 1] == g[..., 2]).all() and set(np.unique(g)) <= set(range(7, 10))
    with pytest.raises(DataFormatError, match=r"field 'glass': no folder for class 'glass'"):
        load_image_folder(tmp_path, ["carton", "glass"])
    (tmp_path / "carton" / "bad.png").write_bytes(b"not a png")
    with pytest.raises(DataFormatError, match=r"carton/bad\.png: not a readable image"):
        load_image_folder(tmp_path)
    with pytest.raises(FileNotFoundError):
        read_rgb(tmp_path / "missing.png")


def test_files_that_are_not_images_are_reported_not_dropped_silently(tmp_path, caplog):
    import logging

    import cv2

    from graspkit.material.data import load_image_folder

    rng = np.random.default_rng(0)
    for name in ("carton", "plastic"):
        (tmp_path / name).mkdir()
        cv2.imwrite(str(tmp_path / name / "a.png"), rng.integers(0, 255, (40, 40, 3), dtype=np.uint8))
    (tmp_path / "carton" / "notes.txt").write_text("shot on a Tuesday")
    with caplog.at_level(logging.WARNING):
        ds = load_image_folder(tmp_path, ["carton", "plastic"])
    assert len(ds) == 2 and "notes.txt" in caplog.text and "not used" in caplog.text
