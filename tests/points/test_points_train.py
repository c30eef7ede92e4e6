"""Training views keep image and schematic aligned (crops at the stride, quarter turns)."""

import numpy as np

from graspkit.io.point_labels import LabelledPoint
from graspkit.points.dataset import LoadedSet, PointTransform
from graspkit.points.locator import locate
from graspkit.points.train import Augmenter, TrainSettings, heatmap_loss


def test_augmented_targets_follow_the_image():
    t = PointTransform(classes=["a"], input_size=96, channels="gray", mean=[0.0], std=[1.0], radius=8.0)
    rng = np.random.default_rng(0)
    images, targets, pts = [], [], []
    for _ in range(4):
        p = [LabelledPoint(float(4 * rng.integers(4, 20) + 1.5), float(4 * rng.integers(4, 20) + 1.5), "a", 8.0)]
        img = np.zeros((96, 96), np.uint8)
        img[int(p[0].y) - 1:int(p[0].y) + 3, int(p[0].x) - 1:int(p[0].x) + 3] = 255  # bright 4x4 block at the point
        images.append(img)
        targets.append(t.targets(p))
        pts.append(p)
    data = LoadedSet(np.stack(images), np.stack(targets), None, pts, [[]] * 4, [{}] * 4, ["x"] * 4)
    aug = Augmenter(data, t, TrainSettings(crop=64, batch=16, background_prob=0.0))
    batch = aug.batch(np.random.default_rng(1))
    assert batch["x"].shape == (16, 1, 64, 64) and batch["grasp"].shape == (16, 1, 16, 16)
    checked = 0
    for x, g in zip(batch["x"], batch["grasp"]):
        dets = locate(g, 2, 0.5, 4)
        if not dets:  # the point was cropped away: the image must show no block either
            assert x[0].max() < 0.4
            continue
        yy, xx = np.nonzero(x[0] > 0.4)
        assert abs(xx.mean() - dets[0].x) < 1.0 and abs(yy.mean() - dets[0].y) < 1.0
        checked += 1
    assert checked >= 4


def test_loss_prefers_the_target():
    import torch

    target = torch.zeros(1, 1, 8, 8)
    target[0, 0, 4, 4] = 1.0
    good = torch.logit(target.clamp(0.01, 0.99))
    bad = torch.zeros_like(good) - 4
    assert heatmap_loss(good, target, 4.0) < heatmap_loss(bad, target, 4.0)


def test_model_card_states_the_output_stride_it_was_trained_with():
    from graspkit.points.train import model_card

    def card(stride):
        return model_card("supports", TrainSettings(output_stride=stride), {}, 10, 2, 1234, "cmd")

    assert "output 1/4 of the input per side" in card(4)
    assert "output 1/2 of the input per side" in card(2)
    assert "output at the input's resolution" in card(1) and "1/" not in card(1).splitlines()[2]
