"""Simulators: deterministic, four types / five surfaces, labels on the objects."""

import numpy as np
from shapely.geometry import Point

from graspkit.io.point_labels import read_point_labels
from graspkit.points.simulate import simulate
from graspkit.sim import conveyor, supports


def test_conveyor_is_deterministic_and_labels_fall_on_objects():
    a, objs_a = conveyor.render_scene(np.random.default_rng(3), "wood")
    b, objs_b = conveyor.render_scene(np.random.default_rng(3), "wood")
    assert np.array_equal(a, b) and objs_a == objs_b
    assert 2 <= len(objs_a) <= 4
    for o in objs_a:
        shape, (gx, gy) = conveyor.object_shape(o.type)
        assert shape.contains(Point(gx, gy))  # every grasp point is on material


def test_surfaces_look_different_and_metal_is_not_plastic():
    rng = np.random.default_rng(0)
    means = np.array([conveyor.surface_texture(s, rng).reshape(-1, 3).mean(0) for s in conveyor.ALL_SURFACES])
    d = np.linalg.norm(means[:, None] - means[None], axis=-1)
    assert d[~np.eye(len(means), dtype=bool)].min() > 0.05
    assert len(conveyor.OBJECT_TYPES) == 4 and len(conveyor.SURFACES) == 5
    metallic = [k for k in conveyor.OBJECT_TYPES if conveyor._MATERIAL[k][1]]
    assert len(metallic) == 3 and np.mean(conveyor._MATERIAL["clip"][0]) < 0.1


def test_simulate_writes_the_label_format_deterministically(tmp_path):
    simulate("conveyor", 3, tmp_path / "a", seed=4)
    simulate("conveyor", 3, tmp_path / "b", seed=4)
    assert (tmp_path / "a/labels.json").read_text() == (tmp_path / "b/labels.json").read_text()
    assert (tmp_path / "a/images/000002.png").read_bytes() == (tmp_path / "b/images/000002.png").read_bytes()
    ds = read_point_labels(tmp_path / "a")
    assert ds.classes == conveyor.OBJECT_TYPES and len(ds) == 3
    assert all(im.points for im in ds.images)


def test_supports_three_sizes_and_background_variants(tmp_path):
    simulate("supports", 2, tmp_path / "s", seed=1, backgrounds=["light", "black"])
    ds = read_point_labels(tmp_path / "s")
    assert ds.classes == ["small", "medium", "large"] == ds.centre_classes
    assert len(ds) == 6
    first = ds.images[:3]
    assert [im.meta["background"] for im in first] == ["original", "light", "black"]
    assert first[0].points == first[1].points and first[0].centres == first[2].centres
    assert len(first[0].points) == 3 * len(first[0].centres)
    legs = sorted(supports.SIZES.values())
    assert legs[0] < legs[1] < legs[2]


def test_processed_centre_labels_agree_with_analytic(tmp_path):
    from graspkit.points.cog import AGREEMENT_TOLERANCE_PX

    simulate("supports", 3, tmp_path / "a", seed=2)
    simulate("supports", 3, tmp_path / "p", seed=2, cog_method="processed")
    a, p = read_point_labels(tmp_path / "a"), read_point_labels(tmp_path / "p")
    assert [im.points for im in a.images] == [im.points for im in p.images]
    for ia, ip in zip(a.images, p.images):
        assert ip.meta["cog_method"] == "processed"
        for ca, cp in zip(ia.centres, ip.centres):
            assert ca.type == cp.type and 0 < np.hypot(ca.x - cp.x, ca.y - cp.y) < AGREEMENT_TOLERANCE_PX
