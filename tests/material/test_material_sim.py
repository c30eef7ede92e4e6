"""The carton/plastic image simulator: deterministic, varied, and without a colour shortcut."""

import numpy as np
import pytest

from graspkit.sim.material_images import material_samples, render_material_image, write_material_dataset


def test_images_are_a_pure_function_of_seed_and_index():
    a = list(material_samples(6, seed=11))
    b = list(material_samples(6, seed=11))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.image, y.image)
    assert [s.material for s in a] == ["carton", "plastic"] * 3
    assert a[0].image.shape == (150, 150, 3) and a[0].image.dtype == np.uint8
    assert not np.array_equal(a[0].image, next(material_samples(1, seed=12)).image)


def test_variety_covers_the_papers_hard_cases():
    kinds = {s.kind for s in material_samples(160, seed=2)}
    for needed in ("box/white", "box/lightblue", "box/brown", "bottle/clear", "bag/"):
        assert any(k.startswith(needed) for k in kinds), needed
    assert any(k.endswith("/print") for k in kinds if k.startswith(("box", "flat", "gable")))


def test_mean_colour_is_no_shortcut():
    """A nearest-class-mean classifier on the mean RGB and its spread stays far from the CNN's job."""
    s = list(material_samples(240, seed=7))
    feats = np.array([np.concatenate([x.image.reshape(-1, 3).mean(0), x.image.reshape(-1, 3).std(0)]) for x in s])
    y = np.array([x.material == "plastic" for x in s])
    train, test = slice(0, 160), slice(160, None)
    mu, sd = feats[train].mean(0), feats[train].std(0) + 1e-9
    f = (feats - mu) / sd
    c0, c1 = f[train][~y[train]].mean(0), f[train][y[train]].mean(0)
    pred = np.linalg.norm(f[test] - c1, axis=1) < np.linalg.norm(f[test] - c0, axis=1)
    assert (pred == y[test]).mean() < 0.75


def test_unknown_material_and_dataset_layout(tmp_path):
    with pytest.raises(ValueError, match="no image simulator for material 'glass'"):
        render_material_image("glass", np.random.default_rng(0))
    write_material_dataset(tmp_path, 4, seed=1)
    assert sorted(p.name for p in (tmp_path / "plastic").iterdir()) == ["plastic_00001.png", "plastic_00003.png"]
    assert (tmp_path / "index.csv").read_text().splitlines()[0] == "file,class,kind"


def test_workers_write_the_same_files(tmp_path):
    """Two drawing processes write byte for byte what one writes (picture i depends on (seed, i) only)."""
    one, two = tmp_path / "one", tmp_path / "two"
    write_material_dataset(one, 6, seed=3, style="photo")
    write_material_dataset(two, 6, seed=3, style="photo", workers=2)
    files = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file())
    assert len(files) == 6 + 2  # six pictures, index.csv, dataset.json
    assert files == sorted(p.relative_to(two) for p in two.rglob("*") if p.is_file())
    for rel in files:
        assert (one / rel).read_bytes() == (two / rel).read_bytes(), rel


def test_workers_draw_the_same_samples_in_order():
    """material_samples in two processes yields the same images, classes and kinds, in index order,
    as the loop in this process."""
    one = list(material_samples(6, seed=5, style="framed"))
    two = list(material_samples(6, seed=5, style="framed", workers=2))
    assert [s.material for s in two] == ["carton", "plastic"] * 3
    for a, b in zip(one, two):
        assert (a.material, a.kind) == (b.material, b.kind)
        np.testing.assert_array_equal(a.image, b.image)
    with pytest.raises(ValueError, match="workers"):
        next(material_samples(2, seed=5, workers=0))
