"""The pieces of the scene pipeline against second implementations and hand-computed cases."""

import json

import numpy as np
import pytest
from scipy.spatial.distance import pdist, squareform

from graspkit.io.errors import DataFormatError
from graspkit.scene import filters
from graspkit.scene.config import SceneConfig, config_from_dict, load_config
from graspkit.scene.evaluate import match, point_set_iou
from graspkit.scene.filters import to_world, voxel_downsample
from graspkit.scene.pose import load_pose, pose_from_support_plane
from graspkit.scene.segmentation import euclidean_clusters
from graspkit.scene.tools import cup_coverage


def _voxels_by_dict(points, voxel):
    origin = points.min(axis=0)
    groups = {}
    for p in points:
        groups.setdefault(tuple(np.floor((p - origin) / voxel).astype(int)), []).append(p)
    return sorted(tuple(np.round(np.mean(v, axis=0), 9)) for v in groups.values())


@pytest.mark.parametrize("dense_cells", [10**9, 1])  # the lookup-table path and the sorting path
def test_voxel_downsample_matches_a_dictionary_grouping(monkeypatch, dense_cells):
    monkeypatch.setattr(filters, "DENSE_GRID_CELLS", dense_cells)
    pts = np.random.default_rng(1).uniform(0, 0.1, (500, 3))
    cent, inv = voxel_downsample(pts, 0.02)
    assert sorted(tuple(np.round(c, 9)) for c in cent) == _voxels_by_dict(pts, 0.02)
    np.testing.assert_allclose(cent[inv].mean(axis=0), pts.mean(axis=0))  # every point maps to its voxel


def test_euclidean_clusters_match_brute_force_components():
    pts = np.random.default_rng(2).uniform(0, 1, (300, 3))
    labels = euclidean_clusters(pts, 0.1)
    adj = squareform(pdist(pts)) < 0.1
    # components by repeated flooding
    truth = -np.ones(len(pts), int)
    for start in range(len(pts)):
        if truth[start] >= 0:
            continue
        stack, truth[start] = [start], start
        while stack:
            i = stack.pop()
            for j in np.flatnonzero(adj[i] & (truth < 0)):
                truth[j] = start
                stack.append(j)
    same_pred = labels[:, None] == labels[None, :]
    same_true = truth[:, None] == truth[None, :]
    assert (same_pred == same_true).all()


def test_to_world_equals_the_matrix_product():
    from graspkit.geometry.transforms import apply_transform, transform_from_euler

    T = transform_from_euler("xyz", [0.3, -0.2, 1.0], translation=[0.1, 0.2, 0.9])
    p = np.random.default_rng(3).normal(size=(50, 3))
    np.testing.assert_allclose(to_world(T, p), apply_transform(T, p), atol=1e-12)
    np.testing.assert_allclose(to_world(T, p.astype(np.float32)), apply_transform(T, p), atol=1e-5)


def test_pose_from_plane_maps_the_plane_to_z0_and_the_camera_above():
    n = np.array([0.1, -0.7, -0.6])
    n /= np.linalg.norm(n)
    plane = np.array([*n, 0.8])  # camera at the origin is 0.8 m from the plane
    T = pose_from_support_plane(plane)
    on_plane = -0.8 * n + np.cross(n, [1, 0, 0]) * 0.3
    assert abs((T[:3, :3] @ on_plane + T[:3, 3])[2]) < 1e-12
    np.testing.assert_allclose(T[:3, 3][2], 0.8)  # camera height
    T2 = pose_from_support_plane(-plane)  # either sign of the plane gives the same frame
    np.testing.assert_allclose(T, T2, atol=1e-12)


def test_cup_coverage_of_a_square_patch_by_hand():
    g = np.arange(0, 0.1 + 1e-9, 0.005)
    xx, yy = np.meshgrid(g, g)
    patch = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], 1)
    up = np.array([0, 0, 1.0])
    cov = cup_coverage(patch, np.array([[0.05, 0.05, 0], [0.0, 0.0, 0], [0.2, 0.2, 0]]), up, 0.04, 0.005)
    assert cov[0] == 1.0
    assert 0.2 < cov[1] < 0.35  # a cup centred on a corner rests on about a quarter of its disc
    assert cov[2] == 0.0


def test_iou_and_matching_by_hand(monkeypatch):
    from graspkit.scene import evaluate

    truth = np.array([1, 1, 1, 1, 2, 2, 0, 0, 5])
    pred = np.array([0, 0, 0, -1, 1, 1, 1, -1, 0])
    valid = np.ones(len(truth), bool)
    valid[-1] = False  # a point without a return is in neither set
    monkeypatch.setattr(evaluate, "MIN_TRUTH_POINTS", 1)
    iou, t_ids, p_ids = point_set_iou(pred, truth, valid)
    assert t_ids == [1, 2] and p_ids == [0, 1]
    np.testing.assert_allclose(iou, [[3 / 4, 0], [0, 2 / 3]])
    monkeypatch.setattr(evaluate, "MIN_TRUTH_POINTS", 3)  # object 2 (2 points) no longer counts
    assert point_set_iou(pred, truth, valid)[1] == [1]
    m = match(np.array([[0.75, 0.1], [0.6, 0.55]]))
    assert m == [(0, 0, 0.75), (1, 1, 0.55)]


def test_config_json_is_partial_and_checked(tmp_path):
    cfg = config_from_dict({"tool": {"gripper_opening": 0.14}, "workspace": {"x": [-0.3, 0.3]}})
    assert cfg.tool.gripper_opening == 0.14 and cfg.workspace.x == (-0.3, 0.3)
    assert cfg.tool.cup_diameter == SceneConfig().tool.cup_diameter
    assert config_from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg  # round trip through JSON
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"tool": {"cup_size": 0.1}}))
    with pytest.raises(DataFormatError, match=r"c\.json, field 'tool\.cup_size': unknown key"):
        load_config(p)
    p.write_text(json.dumps({"workspace": {"z": [1.0, 0.0]}}))
    with pytest.raises(DataFormatError, match=r"c\.json, field 'workspace\.z': expected \(low, high\)"):
        load_config(p)
    p.write_text('{"tool": {"gripper_opening": 0.1,,}}')
    with pytest.raises(DataFormatError, match=r"c\.json, line 1: invalid JSON"):
        load_config(p)


@pytest.mark.parametrize("section, key, value, expected", [
    ("cluster", "tolerance", 0.0, "expected > 0"),
    ("cluster", "min_points", 0, "expected >= 1"),
    ("cluster", "min_points", 500_000, "expected <= cluster.max_points"),
    ("cluster", "voxel", float("nan"), "expected a finite number"),
    ("cluster", "voxel", 0.0, "expected > 0"),
    ("workspace", "max_range", 0.0, "expected > 0"),
    ("support", "distance", 0.0, "expected > 0"),
    ("support", "max_tilt_deg", -5.0, "expected > 0"),
    ("support", "iterations", 0, "expected >= 1"),
    ("tool", "gripper_opening", 0.0, "expected > 0"),
    ("tool", "gripper_opening", float("nan"), "expected a finite number"),
    ("tool", "cup_coverage", 2.0, "expected <= 1"),
    ("tool", "cup_diameter", 0.0, "expected > 0"),
    ("tool", "gripper_clearance", 0.2, "expected < tool.gripper_opening"),
    ("on_support", "link", 0.0, "expected > 0"),
    ("on_support", "min_inside", 1.5, "expected <= 1"),
    ("on_support", "rest_height", -0.01, "expected > 0"),
    ("on_support", "max_seen_beneath", -0.1, "expected >= 0"),
    ("on_support", "max_distance", 0.0, "expected > 0"),
    ("on_support", "max_distance", "far", "expected a number or null"),
    ("cluster", "split_wider_than", 0.0, "expected > 0"),
    ("cluster", "split_min_step", -0.01, "expected >= 0"),
])
def test_every_config_number_is_range_checked_naming_its_field(tmp_path, section, key, value, expected):
    """A value that would not crash but give a confident wrong plan (tolerance 0, cup_coverage 2) is
    refused on load, naming the file and the field."""
    p = tmp_path / "config.json"
    p.write_text(json.dumps({section: {key: value}}))  # json.dumps writes NaN, as json.load reads it
    with pytest.raises(DataFormatError) as err:
        load_config(p)
    assert f"config.json, field '{section}.{key}': {expected}" in str(err.value)
    p.write_text(json.dumps({section: {key: getattr(getattr(SceneConfig(), section), key)}}))
    assert load_config(p) == SceneConfig()  # the default value of the same field is fine


def test_max_distance_is_a_number_or_null():
    """``on_support.max_distance`` is the one optional number: null (the default) sets no limit."""
    assert SceneConfig().on_support.max_distance is None
    assert config_from_dict({"on_support": {"max_distance": 2}}).on_support.max_distance == 2.0
    assert config_from_dict({"on_support": {"max_distance": None}}) == SceneConfig()


def test_pose_file_errors(tmp_path):
    p = tmp_path / "pose.json"
    p.write_text(json.dumps({"T_world_camera": np.eye(4).tolist()}))
    np.testing.assert_array_equal(load_pose(p), np.eye(4))
    p.write_text(json.dumps({"T_world_camera": (2 * np.eye(4)).tolist()}))
    with pytest.raises(DataFormatError, match=r"pose\.json, field 'T_world_camera'"):
        load_pose(p)
    p.write_text(json.dumps({"pose": 1}))
    with pytest.raises(DataFormatError, match="expected an object with a 4x4 'T_world_camera'"):
        load_pose(p)


@pytest.mark.parametrize("engine", ["numpy", "open3d"])
def test_ransac_plane_recovers_a_known_plane_among_outliers(engine):
    from graspkit.scene.segmentation import ransac_plane

    rng = np.random.default_rng(4)
    n = np.array([0.2, -0.1, 1.0]) / np.linalg.norm([0.2, -0.1, 1.0])
    basis = np.linalg.svd(n[None])[2][1:]  # two directions in the plane
    on = rng.uniform(-1, 1, (3000, 2)) @ basis + 0.5 * n + rng.normal(0, 0.001, (3000, 1)) * n
    off = rng.uniform(-1, 1, (2000, 3))
    pts = np.vstack([on, off])
    plane, inl = ransac_plane(pts, 0.005, 200, seed=1, engine=engine)
    assert abs(abs(plane[:3] @ n) - 1) < 1e-4 and abs(abs(plane[3]) - 0.5) < 1e-3
    assert np.isin(np.arange(3000), inl).mean() > 0.99 and len(inl) < 3000 + 0.02 * 2000


def test_numpy_ransac_is_repeatable_from_its_seed():
    from graspkit.scene.segmentation import ransac_plane

    pts = np.random.default_rng(5).normal(size=(6000, 3)) * [1, 1, 0.05]
    a, b = ransac_plane(pts, 0.02, 100, seed=9), ransac_plane(pts, 0.02, 100, seed=9)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def _box_top(length, width, height, spacing=0.004):
    """The camera's view of a box standing on z = 0: its top face and the top 1 cm of its sides."""
    gx, gy = np.meshgrid(np.arange(-length / 2, length / 2 + 1e-9, spacing), np.arange(-width / 2, width / 2 + 1e-9, spacing))
    top = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, height)], 1)
    zs = np.arange(height - 0.01, height, spacing)
    side = [np.stack([np.full_like(zs, x), np.zeros_like(zs), zs], 1) for x in (-length / 2, length / 2)]
    return np.vstack([top, *side])


@pytest.mark.parametrize("dims, prefer, tool, alternative", [
    ((0.12, 0.05, 0.06), "gripper", "gripper", "suction"),  # fits the jaws, and its top carries the cup
    ((0.12, 0.05, 0.06), "suction", "suction", "gripper"),
    ((0.03, 0.02, 0.15), "gripper", "gripper", None),  # a top smaller than the 4 cm cup: no fallback
    ((0.20, 0.15, 0.06), "gripper", "suction", None),  # wider than the 85 mm opening: the cup alone
])
def test_the_tool_choice_names_the_other_tool_its_rule_accepts(dims, prefer, tool, alternative):
    from dataclasses import replace

    from graspkit.scene.grasp_goal import object_geometry
    from graspkit.scene.tools import choose_tool

    cfg = SceneConfig()
    geom = object_geometry(_box_top(*dims), np.array([0.0, 0.0, 1.0, 0.0]), cfg.plane)
    c = choose_tool(geom, np.array([0.0, 0.0, 1.0]), replace(cfg.tool, prefer=prefer), 0.004)
    assert (c.tool, c.alternative) == (tool, alternative)
    if alternative is None:
        assert c.alternative_position is None
    else:  # each tool's goal is on the top face, the cup's covered by it
        goal = c.alternative_position if alternative == "suction" else c.position
        assert abs(goal[2] - dims[2]) < 1e-6 and abs(goal[0]) <= dims[0] / 2 and abs(goal[1]) <= dims[1] / 2
        assert c.cup_coverage >= cfg.tool.cup_coverage


def test_the_plane_a_tool_approaches_is_the_top_of_a_standing_box_not_its_larger_side():
    """A 9 x 8 cm box standing 16 cm tall, seen from above and one side: the side face (16 x 9 cm)
    has twice the top's points, yet the tool reaches the top."""
    from graspkit.scene.grasp_goal import object_geometry

    s = 0.004
    gx, gy = np.meshgrid(np.arange(-0.045, 0.045 + 1e-9, s), np.arange(-0.04, 0.04 + 1e-9, s))
    top = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.16)], 1)
    sx, sz = np.meshgrid(np.arange(-0.045, 0.045 + 1e-9, s), np.arange(0.0, 0.16, s))
    side = np.stack([sx.ravel(), np.full(sx.size, -0.04), sz.ravel()], 1)
    assert len(side) > 1.5 * len(top)
    support = np.array([0.0, 0.0, 1.0, 0.0])
    cfg = SceneConfig().plane
    geom = object_geometry(np.vstack([top, side]), support, cfg)
    np.testing.assert_allclose(geom.normal, [0, 0, 1], atol=1e-6)
    assert geom.position[2] == pytest.approx(0.16) and np.abs(geom.position[:2]).max() < 0.005
    # the top's points but its edge rows, which lie within 6 mm of the side's plane and went with it
    assert np.allclose(geom.plane_points[:, 2], 0.16) and len(geom.plane_points) >= 0.85 * len(top)
    # with no face up, the largest plane stays (the side), and so it did before the rule
    side_only = object_geometry(side, support, cfg)
    assert abs(side_only.normal @ [0, 1, 0]) > 0.999
    from dataclasses import replace
    assert abs(object_geometry(np.vstack([top, side]), support, replace(cfg, max_tilt_deg=90.0)).normal[1]) > 0.999
