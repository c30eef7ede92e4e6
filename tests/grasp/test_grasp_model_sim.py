"""The grasp network family, its loss, and the tabletop simulator's geometric ground truth."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspkit.grasp.losses import grasp_loss
from graspkit.grasp.model import OUTPUTS, PRESETS, GraspNet, build_grasp_net, count_parameters, preset


@pytest.mark.parametrize("name,low,high", [("grconvnet", 1.85e6, 1.95e6), ("improved", 1.95e6, 2.05e6)])
def test_paper_parameter_counts(name, low, high):
    # paper 004 table 1: GR-ConvNet 1,900,900; proposed 1,992,862 (32 channels)
    n = count_parameters(build_grasp_net(**preset(name)))
    assert low < n < high


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_variants_are_one_definition_with_named_outputs(name):
    net = build_grasp_net(**preset(name, channels=4, blocks=1)).eval()
    assert type(net) is GraspNet
    out = net(torch.randn(2, 4, 32, 48))
    assert set(out) == set(OUTPUTS)
    assert all(v.shape == (2, 1, 32, 48) for v in out.values())
    with pytest.raises(ValueError, match="divisible"):
        net(torch.randn(1, 4, 30, 30))


def test_improved_differs_from_baseline_where_the_paper_says():
    base, imp = (build_grasp_net(**preset(n)) for n in ("grconvnet", "improved"))
    names = lambda m: {type(x).__name__ for x in m.modules()}  # noqa: E731
    assert "Dropout" in names(base) and "Dropout" not in names(imp)
    assert {"SqueezeExcite", "SpatialChannelSE", "DecoderBlock"} <= names(imp)
    assert not ({"SqueezeExcite", "DecoderBlock"} & names(base))


def test_smooth_l1_beta_1_by_hand():
    target = torch.zeros(1, 4, 1, 2)
    pred = {k: torch.zeros(1, 1, 1, 2) for k in OUTPUTS}
    pred["quality"] = torch.tensor([[[[0.5, 3.0]]]])  # 0.5*0.25 = 0.125 ; 3 - 0.5 = 2.5 -> mean 1.3125
    parts = grasp_loss(pred, target)
    assert parts["quality"].item() == pytest.approx(1.3125)
    assert parts["loss"].item() == pytest.approx(1.3125)


def _box_scene(size=(0.04, 0.10, 0.05)):
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import table_mesh
    from graspkit._deps import open3d

    o3d = open3d()
    box = o3d.geometry.TriangleMesh.create_box(*size)
    v = np.asarray(box.vertices) - [size[0] / 2, size[1] / 2, 0]
    scene = MeshScene()
    scene.add(*table_mesh())
    obj = scene.add(v, np.asarray(box.triangles))
    return scene, obj, v


def test_antipodal_grasps_of_a_box_close_across_its_faces():
    from graspkit.sim.tabletop import Gripper, antipodal_grasps

    g = Gripper()
    scene, obj, v = _box_scene()
    w = antipodal_grasps(scene, obj, v, g, np.random.default_rng(0))
    n = len(w["opening"])
    assert n > 50
    d = w["direction"]
    # friction cone: closing direction within atan(mu) of a face normal (x or y axis)
    cone = np.arctan(g.mu)
    ax = np.minimum(np.arccos(np.clip(np.abs(d[:, 0]), 0, 1)), np.arccos(np.clip(np.abs(d[:, 1]), 0, 1)))
    assert np.all(ax <= cone + 1e-6)
    # the 10 cm side does not fit a 12 cm gripper with clearance in most directions; the jaws span the
    # width actually between the contacts plus 2 x clearance
    across_x = np.abs(d[:, 0]) > np.cos(cone)
    width_x = 0.04 / np.abs(d[across_x, 0])
    extra = w["opening"][across_x] - width_x
    assert np.all(extra >= 2 * g.clearance[0] - 1e-3) and np.all(extra <= 2 * g.clearance[1] + 1e-3)
    # contacts below the top, above the fingertip clearance
    assert np.all(w["height"] < 0.05) and np.all(w["height"] >= g.tip_clearance)
    # centres on the box
    assert np.all(np.abs(w["centre"][:, 0]) <= 0.02 + 1e-3) and np.all(np.abs(w["centre"][:, 1]) <= 0.05 + 1e-3)


def test_a_narrower_gripper_gets_no_label_across_the_10_cm_side():
    import dataclasses

    from graspkit.sim.tabletop import Gripper, antipodal_grasps

    scene, obj, v = _box_scene()  # 4 x 10 x 5 cm
    cone = np.arctan(Gripper().mu)
    for stroke, across_long in ((0.12, True), (0.085, False)):
        g = dataclasses.replace(Gripper(), max_opening=stroke)
        w = antipodal_grasps(scene, obj, v, g, np.random.default_rng(0))
        assert len(w["opening"]) > 20 and np.all(w["opening"] <= stroke + 1e-9)
        # closing along y (the 10 cm side needs 10 cm + clearance): only the wide gripper has such labels
        assert bool(np.any(np.abs(w["direction"][:, 1]) > np.cos(cone))) is across_long


def _ring_scene(R=0.05, r=0.01):
    from graspkit._deps import open3d
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import table_mesh

    torus = open3d().geometry.TriangleMesh.create_torus(R, r, 60, 20)
    v = np.asarray(torus.vertices) + [0.0, 0.0, r]
    scene = MeshScene()
    scene.add(*table_mesh())
    return scene, scene.add(v, np.asarray(torus.triangles)), v


def test_count_hits_tells_inside_from_outside_and_counts_a_shared_edge_once():
    scene, obj, _ = _ring_scene()
    pts = np.array([[0.05, 0.0, 0.01],  # in the tube
                    [0.0, 0.0, 0.01],  # in the hole
                    [0.08, 0.0, 0.01]])  # outside
    along_x = scene.count_hits(pts, np.array([1.0, 0.0, 0.0]), obj)
    # from the tube: its outer wall; from the hole: near and far tube, 2 walls each; outside: nothing
    assert along_x.tolist() == [1, 2, 0]
    against_x = scene.count_hits(pts, np.array([-1.0, 0.0, 0.0]), obj)
    # the ray at y = 0 runs through vertices of the mesh, where two or more triangles meet
    assert against_x.tolist() == [3, 2, 4]
    assert scene.count_hits(pts, np.array([1.0, 0.0, 0.0]), 0).tolist() == [0, 0, 0]  # the table


def test_a_ring_is_grasped_across_its_rim_when_it_is_too_wide_to_grasp_whole():
    from graspkit.sim.tabletop import Gripper, antipodal_grasps

    R, r, g = 0.05, 0.01, Gripper()
    scene, obj, v = _ring_scene(R, r)  # 12 cm across: wider than the gripper opens
    w = antipodal_grasps(scene, obj, v, g, np.random.default_rng(0))
    assert len(w["opening"]) > 50
    # the jaws pinch the 2 cm tube: one inside the hole, one outside
    rho = np.linalg.norm(w["centre"][:, :2], axis=1)
    assert np.all(np.abs(rho - R) < r)
    width = w["opening"] - 2 * np.asarray(g.clearance)[:, None]
    assert np.all(width[1] <= 2 * r / np.cos(np.arctan(g.mu)) + 1e-3) and np.all(width[0] >= 1.8 * r)
    # closing along the radius, within the friction cone
    radial = w["centre"][:, :2] / rho[:, None]
    assert np.all(np.abs(np.sum(radial * w["direction"][:, :2], axis=1)) >= np.cos(np.arctan(g.mu)) - 1e-3)


def test_each_jaw_size_is_kept_only_where_its_footprint_is_clear():
    """A 4 x 10 cm bar with a 2 x 2 cm post 3 mm beside its long side (one object). Jaws that close
    across the bar land on the post when they reach its y range; a second implementation (shapely
    footprint polygons against the top view) must agree with the simulator's sampled check wherever
    the footprint is more than 5 mm from the object's outline."""
    from shapely.geometry import Polygon, box as rect

    from graspkit._deps import open3d
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import Gripper, _merge, antipodal_grasps, table_mesh

    o3d = open3d()

    def cuboid(x0, y0, sx, sy, h):
        m = o3d.geometry.TriangleMesh.create_box(sx, sy, h)
        return np.asarray(m.vertices) + [x0, y0, 0.0], np.asarray(m.triangles)

    v, f = _merge([cuboid(-0.02, -0.05, 0.04, 0.10, 0.05), cuboid(0.023, -0.01, 0.02, 0.02, 0.05)])
    scene = MeshScene()
    scene.add(*table_mesh())
    obj = scene.add(v, f)
    g = Gripper()
    w = antipodal_grasps(scene, obj, v, g, np.random.default_rng(0), n_centres=800)
    top_view = rect(-0.02, -0.05, 0.02, 0.05).union(rect(0.023, -0.01, 0.043, 0.01))
    surely_in, surely_out = top_view.buffer(-0.005), top_view.buffer(0.005)
    checked = {True: 0, False: 0}
    for c, d, o, jaws in zip(w["centre"], w["direction"], w["opening"], w["jaws"]):
        lat = np.array([-d[1], d[0]])
        for size, clear in zip(g.jaw_sizes, jaws):
            feet = [Polygon([c[:2] + side * (o / 2 + t) * d[:2] + u * lat for t, u in
                             [(0, -size / 2), (g.jaw_thickness, -size / 2), (g.jaw_thickness, size / 2), (0, size / 2)]])
                    for side in (-1.0, 1.0)]
            if any(foot.intersects(surely_in) for foot in feet):
                assert not clear
                checked[False] += 1
            elif not any(foot.intersects(surely_out) for foot in feet):
                assert clear
                checked[True] += 1
    assert checked[True] > 100 and checked[False] > 100
    # the post blocks the big jaws of some grasps whose small jaws still fit
    assert np.any(w["jaws"][:, 0] & ~w["jaws"][:, -1])


def test_no_grasps_when_the_object_is_too_wide_or_too_flat():
    from graspkit.sim.tabletop import Gripper, antipodal_grasps

    scene, obj, v = _box_scene((0.16, 0.16, 0.05))  # wider than the 12 cm opening both ways
    assert len(antipodal_grasps(scene, obj, v, Gripper(), np.random.default_rng(0))["opening"]) == 0
    scene, obj, v = _box_scene((0.04, 0.10, 0.004))  # lower than the fingertip clearance
    assert len(antipodal_grasps(scene, obj, v, Gripper(), np.random.default_rng(0))["opening"]) == 0


def test_scenes_are_deterministic_and_grasps_lie_on_the_object():
    from graspkit.sim.tabletop import SceneConfig, render_scene

    cfg = SceneConfig(size=96)
    a, b, c = render_scene(4, 7, cfg), render_scene(4, 7, cfg), render_scene(5, 7, cfg)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.stereo_depth, b.stereo_depth)
    np.testing.assert_array_equal(a.grasps.x, b.grasps.x)
    assert not np.array_equal(a.rgb, c.rgb)
    for s in (a, c):
        assert s.rgb.shape == (96, 96, 3) and s.mask.any()
        r, col = np.rint(s.grasps.y).astype(int), np.rint(s.grasps.x).astype(int)
        assert s.mask[np.clip(r, 0, 95), np.clip(col, 0, 95)].mean() > 0.8
        # stereo depth: noisy where valid, holes marked 0, never where perfect depth is 0 and stereo is not
        valid = s.stereo_depth > 0
        assert 0.0 < 1 - valid.mean() < 0.5
        diff = np.abs(s.stereo_depth[valid] - s.perfect_depth[valid])
        assert 0 < diff.mean() < 0.01


def test_scene_lists_each_grasp_once_per_clear_jaw_size_with_jaws_in_their_ratios():
    """As Jacquard's files: rows of one grasp share centre, angle and opening, and their jaws,
    projected at the same point, stand in the ratios of the jaw sizes (1 : 2 : 3 : 4 : 6 cm)."""
    from graspkit.sim.tabletop import Gripper, SceneConfig, render_scene

    s = render_scene(0, 0, SceneConfig(size=160))
    g = s.grasps
    key = np.round(np.stack([g.x, g.y, g.angle, g.opening], axis=1), 6)
    _, group = np.unique(key, axis=0, return_inverse=True)
    group = group.ravel()
    sizes = np.asarray(Gripper().jaw_sizes)
    counts = np.bincount(group)
    assert counts.max() > 1 and counts.max() <= len(sizes)
    assert len(counts) <= SceneConfig().max_grasps
    from itertools import combinations

    for k in np.nonzero(counts > 1)[0][:20]:
        jaw = np.sort(g.jaw[group == k])
        # some increasing choice of distinct jaw sizes, all seen at one scale (px per metre)
        assert any(np.allclose(jaw / jaw[0], np.array(c) / c[0], rtol=0.03)
                   for c in combinations(sizes, len(jaw)))


def _viewed(scene, obj, v, tilt_deg=0.0):
    """A ``Scene`` holding this world, seen from 0.5 m at ``tilt_deg`` from straight down."""
    from graspkit.geometry import Grasps, PinholeCamera
    from graspkit.sim.raycast import camera_looking_at
    from graspkit.sim.tabletop import Gripper, Scene

    t = np.deg2rad(tilt_deg)
    T = camera_looking_at([0.5 * np.sin(t), 0.0, 0.5 * np.cos(t)], [0.0, 0.0, 0.02], up=(0.0, 1.0, 0.0))
    z = np.zeros((320, 320), dtype=np.float32)
    return Scene(rgb=np.zeros((320, 320, 3), np.uint8), perfect_depth=z, stereo_depth=z, mask=z > 0,
                 grasps=Grasps.empty(), object_id="test", camera=PinholeCamera.from_fov(50.0, 320, 320),
                 T_world_camera=T, mesh=scene, object_index=obj, vertices=v, gripper=Gripper())


def _drawn(s, grasps):
    """The image grasps ``project_grasps`` draws for top-down grasps ``(centre, angle_deg, opening)``,
    in order (one jaw size each)."""
    from graspkit.sim.tabletop import project_grasps

    centre, angle_deg, opening = zip(*grasps)
    a = np.deg2rad(angle_deg)
    jaws = np.zeros((len(a), len(s.gripper.jaw_sizes)), dtype=bool)
    jaws[:, 1] = True
    world = {"centre": np.array(centre, dtype=float), "direction": np.stack([np.cos(a), np.sin(a), 0 * a], axis=1),
             "opening": np.array(opening), "jaws": jaws}
    g, _ = project_grasps(world, s.camera, s.T_world_camera, s.gripper.jaw_sizes)
    assert len(g) == len(grasps)
    return g


@pytest.mark.parametrize("tilt", [0.0, 35.0])
def test_grasps_hold_follows_the_geometry_of_a_box(tilt):
    from graspkit.sim.tabletop import grasps_hold

    s = _viewed(*_box_scene(), tilt_deg=tilt)  # 4 x 10 x 5 cm, centred at the origin
    top = [0.0, 0.0, 0.05]
    cases = {  # (centre, closing angle from x, opening) -> holds?
        "across the 4 cm side": ((top, 0.0, 0.06), True),
        "too narrow for the 4 cm side": ((top, 0.0, 0.03), False),
        "across the 10 cm side": ((top, 90.0, 0.115), True),
        "15 deg off the face normal (inside the 21.8 deg cone)": ((top, 15.0, 0.06), True),
        "30 deg off the face normal (outside the cone)": ((top, 30.0, 0.07), False),
        "beside the box, on the table": (([0.07, 0.0, 0.0], 0.0, 0.06), False),
    }
    held = grasps_hold(s, _drawn(s, [args for args, _ in cases.values()]))
    assert dict(zip(cases, held.tolist())) == {k: want for k, (_, want) in cases.items()}


def test_grasps_hold_a_ring_by_its_rim_but_not_whole_when_too_wide():
    from graspkit.sim.tabletop import grasps_hold

    R, r = 0.05, 0.01  # 12 cm across, wider than the gripper opens
    s = _viewed(*_ring_scene(R, r), tilt_deg=20.0)
    rim = ([R, 0.0, 2 * r], 0.0, 0.035)
    whole = ([0.0, 0.0, 0.015], 0.0, 0.12)
    along_rim = ([R, 0.0, 2 * r], 90.0, 0.035)  # closing along the tube: no antipodal contacts
    assert grasps_hold(s, _drawn(s, [rim, whole, along_rim])).tolist() == [True, False, False]
    # and the labels of a rendered scene pass their own check
    from graspkit.sim.tabletop import render_scene

    scene = render_scene(0, seed=3)
    assert grasps_hold(scene, scene.grasps).mean() > 0.9


def test_object_kind_strips_the_seed_and_index_of_procedural_ids_only():
    from graspkit.sim.tabletop import object_kind, render_scene

    assert object_kind("ring-s9-140") == "ring" and object_kind("l-shape-s0-3") == "l-shape"
    assert object_kind("ycb-025-mug") == "ycb-025-mug"
    scene = render_scene(2, seed=3)  # an L-shape (procedural)
    assert object_kind(scene.object_id) == scene.object_id.rsplit("-s3-", 1)[0]
