"""Objects on the support, and the clusters outside it with their reasons, on clouds built by hand.

The scene: a 1.0 x 0.8 m table (z = 0) seen from 1.2 m above its centre, with three boxes on it
(one seen only from its top, as a camera straight above sees a tall box); a coplanar bench
beyond the table with a box standing 1.8 m beyond the table's edge; a sheet floating 0.5 m over
the table, under which the table is seen. What is planned and what is outside, and why, follow
from the construction.
"""

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.geometry.transforms import apply_transform, invert_transform
from graspkit.io.pointcloud import PointCloud, write_pcd
from graspkit.scene.config import OnSupportConfig, SceneConfig
from graspkit.scene.pipeline import FIRST_OUTSIDE, plan_picks, segment_cloud
from graspkit.scene.support import support_extent
from graspkit.sim.raycast import camera_looking_at

STEP = 0.004  # sampling of every surface (m), finer than the 5 mm voxels
TABLE = (-0.5, 0.5, -0.4, 0.4)  # x0, x1, y0, y1 (m)
BENCH = (2.1, 2.6, -0.3, 0.3)  # at the table's height, 1.6 m beyond its edge
# name: centre (x, y), size (length x, width y, height), sides seen
BOXES = {"narrow": ((-0.2, 0.15), (0.10, 0.06, 0.08), True),
         "tall, top only": ((0.2, -0.15), (0.20, 0.15, 0.12), False),
         "small": ((0.25, 0.2), (0.08, 0.05, 0.05), True),
         "beyond": ((2.3, 0.0), (0.18, 0.12, 0.10), True)}  # its centre 1.8 m beyond the table's edge
SHEET = ((-0.25, -0.2), 0.12, 0.5)  # centre, side, height over the table
T_WORLD_CAMERA = camera_looking_at((0.0, 0.0, 1.2), (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0))


def _grid(a0, a1, b0, b1):
    a, b = np.meshgrid(np.arange(a0, a1, STEP) + STEP / 2, np.arange(b0, b1, STEP) + STEP / 2)
    return a.ravel(), b.ravel()


def _flat(x0, x1, y0, y1, z, holes=()):
    x, y = _grid(x0, x1, y0, y1)
    keep = np.ones(len(x), bool)
    for (cx, cy), (lx, ly, _), _ in holes:  # the support is not seen under a box standing on it
        keep &= ~((np.abs(x - cx) < lx / 2) & (np.abs(y - cy) < ly / 2))
    return np.stack([x[keep], y[keep], np.full(keep.sum(), z)], axis=1)


def _box(centre, size, sides):
    (cx, cy), (lx, ly, h) = centre, size
    faces = [_flat(cx - lx / 2, cx + lx / 2, cy - ly / 2, cy + ly / 2, h)]
    if sides:
        for sign in (-1, 1):
            a, z = _grid(cy - ly / 2, cy + ly / 2, 0.0, h)
            faces.append(np.stack([np.full(len(a), cx + sign * lx / 2), a, z], axis=1))
            a, z = _grid(cx - lx / 2, cx + lx / 2, 0.0, h)
            faces.append(np.stack([a, np.full(len(a), cy + sign * ly / 2), z], axis=1))
    return np.vstack(faces)


def _scene_world() -> np.ndarray:
    on_table = [b for name, b in BOXES.items() if name != "beyond"]
    (sx, sy), side, height = SHEET
    parts = [_flat(*TABLE, 0.0, holes=on_table), _flat(*BENCH, 0.0, holes=[BOXES["beyond"]]),
             _flat(sx - side / 2, sx + side / 2, sy - side / 2, sy + side / 2, height)]
    parts += [_box(*b) for b in BOXES.values()]
    pts = np.vstack(parts)
    return pts + np.random.default_rng(0).normal(0, 0.0005, pts.shape)


@pytest.fixture(scope="module")
def cloud() -> PointCloud:
    return PointCloud(apply_transform(invert_transform(T_WORLD_CAMERA), _scene_world()))


def _near(xy, centre, tol=0.015):
    return np.linalg.norm(np.asarray(xy)[:2] - centre) < tol


def test_the_objects_on_the_table_are_planned_and_the_rest_is_outside_with_its_reason(cloud):
    plan = plan_picks(cloud, SceneConfig(), T_WORLD_CAMERA)
    seg = plan.segmentation
    on_table = [BOXES[k][0] for k in ("narrow", "tall, top only", "small")]
    assert len(plan.objects) == 3
    for centre in on_table:  # the tall box seen from above only stands: the table is not seen under it
        assert sum(_near(o.geometry.centroid, centre) for o in plan.objects) == 1
    tall = next(o for o in plan.objects if _near(o.geometry.centroid, BOXES["tall, top only"][0]))
    assert tall.choice.tool == "suction" and abs(tall.geometry.dimensions[2] - 0.12) < 0.005

    assert len(seg.outside) == 2
    beyond = next(o for o in seg.outside if _near(o.voxels.mean(axis=0), BOXES["beyond"][0]))
    sheet = next(o for o in seg.outside if _near(o.voxels.mean(axis=0), SHEET[0]))
    # the box 1.8 m beyond the edge stands on a coplanar bench, which is not part of the table
    assert beyond.placement.inside == 0.0 and abs(beyond.placement.distance_from_support - 1.8) < 0.02
    assert beyond.placement.reasons == (beyond.placement.reasons[0],)
    assert beyond.placement.reasons[0].startswith("beyond the support's edge: 0 % of its footprint on the support")
    assert "m from the support's hull" in beyond.placement.reasons[0]
    # the sheet is over the table, but the table is seen under it
    assert sheet.placement.inside == 1.0 and sheet.placement.seen_beneath > 0.95
    assert sheet.placement.reasons == ("not resting on the support: lowest point 0.50 m above it (more than "
                                       "0.03 m), and the support is seen beneath 100 % of it",)

    # the support is the table: its hull is the table's outline (within a 15 mm cell), the bench is another piece
    assert seg.extent.pieces == 2
    hull = seg.extent.to_world(seg.extent.hull)
    np.testing.assert_allclose([hull[:, 0].min(), hull[:, 0].max(), hull[:, 1].min(), hull[:, 1].max()], TABLE,
                               atol=0.016)
    # labels: objects 0, 1, 2; the outside clusters -2 and -3, each on its own points
    assert set(np.unique(seg.labels)) == {-1, 0, 1, 2, FIRST_OUTSIDE, FIRST_OUTSIDE - 1}
    assert sorted(o.label for o in seg.outside) == [FIRST_OUTSIDE - 1, FIRST_OUTSIDE]


def test_the_checks_follow_the_configuration(cloud):
    off = replace(SceneConfig(), on_support=OnSupportConfig(min_inside=0.0, max_seen_beneath=1.0))
    assert len(segment_cloud(cloud, off, T_WORLD_CAMERA).objects) == 5  # nothing is outside any more
    near = replace(SceneConfig(), on_support=OnSupportConfig(min_inside=0.0, max_seen_beneath=1.0, max_distance=2.0))
    seg = segment_cloud(cloud, near, T_WORLD_CAMERA)
    assert len(seg.objects) == 4 and len(seg.outside) == 1
    far = seg.outside[0]
    distance = np.linalg.norm(far.voxels.mean(axis=0) - T_WORLD_CAMERA[:3, 3])
    assert distance > 2.0 and far.placement.reasons == (
        f"too far: its centre {distance:.2f} m from the camera (at most 2.00 m)",)


def test_support_pieces_are_cut_by_gaps_wider_than_the_link_and_the_largest_by_points_is_the_support():
    def rect(x0, x1):
        x, y = _grid(x0, x1, 0.0, 0.5)
        return np.stack([x, y, np.zeros(len(x))], axis=1)

    plane = np.array([0.0, 0.0, 1.0, 0.0])
    table, bench = rect(0.0, 1.0), rect(1.04, 2.5)  # a 4 cm gap: wider than the 3 cm link
    weights = np.concatenate([np.full(len(table), 4.0), np.ones(len(bench))])  # the table, near: more points
    extent = support_extent(np.vstack([table, bench]), weights, plane, link=0.03)
    x = extent.to_world(extent.hull)[:, 0]  # the table's points span x = 0.002 .. 0.998; cells are 15 mm
    assert extent.pieces == 2 and -0.013 <= x.min() <= 0.002 and 0.998 <= x.max() <= 1.013
    touching = rect(1.01, 2.5)  # a 1 cm gap, below half the link: one piece
    extent = support_extent(np.vstack([table, touching]), np.ones(len(table) + len(touching)), plane, link=0.03)
    assert extent.pieces == 1 and extent.to_world(extent.hull)[:, 0].max() > 2.49


def test_a_kinect_view_of_a_table_with_a_coplanar_bench_behind_it_without_a_pose():
    """Rendered with the simulator's ray caster and Kinect noise, the pose estimated from the cloud:
    a Kinect 0.75 m above a 1.2 x 0.8 m table and 1 m before its centre, three boxes on the table, a
    30 cm sheet 0.2 m over it, a bench at the table's height 0.4 m behind it (as large as the table)
    with a box on it. The bench holds fewer of the picture's points, so the table is the support."""
    from graspkit.geometry.transforms import compose
    from graspkit.io.pointcloud import cloud_from_depth
    from graspkit.sim.bin_scene import KINECT, _box_mesh, kinect_noise
    from graspkit.sim.raycast import MeshScene

    scene = MeshScene()
    on_table = [((-0.2, -0.15), (0.12, 0.06, 0.08)), ((0.1, 0.1), (0.2, 0.15, 0.1)), ((0.25, -0.2), (0.08, 0.08, 0.2))]
    for size, at in [((8, 8, 0.02), (0, 0, -0.02)), ((1.2, 0.8, 0.75), (0, 0, 0)),  # floor, table
                     *[(sz, (*c, 0.75)) for c, sz in on_table],
                     ((0.6, 1.5, 0.75), (1.3, 0.3, 0)), ((0.2, 0.2, 0.15), (1.3, 0.5, 0.75)),  # bench, its box
                     ((0.3, 0.3, 0.05), (-0.3, 0.25, 0.95))]:  # the sheet, 0.2 m over the table
        v, f = _box_mesh(size)
        scene.add(v + np.array(at), f)
    T = camera_looking_at((-1.0, 0.0, 1.5), (0.1, 0.0, 0.75), up=(0, 0, 1.0))
    r = scene.render_pinhole(KINECT, T)
    depth = kinect_noise(r.depth, r.normals @ T[:3, :3], np.random.default_rng(0), KINECT)
    plan = plan_picks(cloud_from_depth(depth, KINECT), SceneConfig())
    seg = plan.segmentation
    assert seg.pose_source == "estimated" and seg.extent.pieces >= 2
    to_scene = compose(T, invert_transform(seg.T_world_camera))  # estimated world -> the scene's frame
    def where(points):  # x, y in the scene's frame
        return apply_transform(to_scene, points.mean(axis=0)[None])[0][:2]

    def at(clusters, centre):  # the one cluster within 10 cm of centre (the camera sees its near side too)
        near = [c for c in clusters if np.linalg.norm(where(c) - centre) < 0.1]
        assert len(near) == 1, (centre, [where(c) for c in clusters])
        return near[0]

    assert len(plan.objects) == 3
    for centre, _ in on_table:
        at(seg.objects, centre)
    assert len(seg.outside) == 2
    by_voxels = {id(o.voxels): o.placement for o in seg.outside}
    beyond = by_voxels[id(at([o.voxels for o in seg.outside], (1.3, 0.5)))]
    sheet = by_voxels[id(at([o.voxels for o in seg.outside], (-0.3, 0.25)))]
    assert beyond.reasons[0].startswith("beyond the support's edge")
    assert sheet.reasons[0].startswith("not resting on the support: lowest point 0.20 m above it")


def test_simulated_scenes_keep_all_their_objects():
    """A bin and a floor scene of the simulator: every object lies on the support and is found,
    nothing is outside."""
    from dataclasses import asdict

    from graspkit.scene.evaluate import score_scene
    from graspkit.scene.simulate import scene_config_for, sim_config_for
    from graspkit.sim.bin_scene import simulate_bin_scene

    for seed, container in ((11, "bin"), (12, "floor")):
        scene = simulate_bin_scene(seed, sim_config_for(SceneConfig(), container))
        cloud = scene.cloud()
        plan = plan_picks(cloud, scene_config_for(scene, SceneConfig()), scene.T_world_camera)
        assert plan.segmentation.outside == [] and plan.segmentation.extent.pieces == 1
        valid = np.isfinite(cloud.points.reshape(-1, 3)).all(axis=1)
        score = score_scene(plan, scene.labels.reshape(-1), [asdict(o) for o in scene.objects], valid)
        assert score.found == score.n_truth == len(scene.objects)


runner = CliRunner()


def test_plan_and_segment_report_the_outside_clusters_with_their_reasons(cloud, tmp_path):
    write_pcd(tmp_path / "cloud.pcd", cloud)
    (tmp_path / "pose.json").write_text(json.dumps({"T_world_camera": T_WORLD_CAMERA.tolist()}))
    args = [str(tmp_path / "cloud.pcd"), "--pose", str(tmp_path / "pose.json")]
    r = runner.invoke(app, ["scene", "plan", *args, "--json"])
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    assert len(plan["objects"]) == 3 and len(plan["outside"]) == 2
    reasons = sorted(o["reason"] for o in plan["outside"])
    assert reasons[0].startswith("beyond the support's edge") and reasons[1].startswith("not resting on the support")
    for o in plan["outside"]:
        assert {"label", "position", "dimensions", "n_points", "n_voxels", "inside", "distance_from_support",
                "lowest", "seen_beneath", "distance_from_camera"} <= set(o)
        assert o["n_points"] > 500 and len(o["position"]) == 3 and len(o["dimensions"]) == 3
    beyond = next(o for o in plan["outside"] if o["reason"].startswith("beyond"))
    np.testing.assert_allclose(beyond["dimensions"], BOXES["beyond"][1], atol=0.01)
    assert len(plan["support_hull"]) >= 4
    table = runner.invoke(app, ["scene", "plan", *args])
    assert table.exit_code == 0 and "2 outside the support" in table.output  # the table wraps its cells:
    assert all(word in table.output for word in ("outside", "beyond", "resting"))  # single words survive
    seg = runner.invoke(app, ["scene", "segment", *args, "--json"])
    assert seg.exit_code == 0, seg.output
    assert len(json.loads(seg.stdout)["objects"]) == 3
    assert sorted(o["reason"] for o in json.loads(seg.stdout)["outside"]) == reasons
