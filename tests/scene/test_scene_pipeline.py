"""Scene perception and tool choice on analytic scenes rendered without noise: known boxes on a floor."""

from dataclasses import replace

import numpy as np
import pytest

from graspkit.geometry.camera import PinholeCamera
from graspkit.io.pointcloud import cloud_from_depth
from graspkit.scene.config import SceneConfig, ToolConfig
from graspkit.scene.evaluate import match, point_set_iou
from graspkit.scene.pipeline import plan_picks, segment_cloud
from graspkit.sim.bin_scene import _box_mesh, _cylinder_mesh
from graspkit.sim.raycast import MeshScene, camera_looking_at

CAM = PinholeCamera.from_fov(50.0, 320, 240)
NARROW = dict(size=(0.10, 0.05, 0.08), centre=(0.15, 0.12), yaw=0.3)  # fits the 8.5 cm gripper
WIDE = dict(size=(0.25, 0.20, 0.10), centre=(-0.15, -0.10), yaw=-0.2)  # suction on its flat top


def _render(extra_cylinder: bool = False, eye=(0.05, -0.08, 1.0)):
    scene = MeshScene()
    v, f = _box_mesh((3.0, 3.0, 0.02))
    scene.add(v - [0, 0, 0.02], f)
    for box in (NARROW, WIDE):
        v, f = _box_mesh(box["size"])
        c, s = np.cos(box["yaw"]), np.sin(box["yaw"])
        scene.add(v @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + [*box["centre"], 0], f)
    if extra_cylinder:  # a wide drum lying on the floor: no flat patch for a large cup
        v, f = _cylinder_mesh(0.08, 0.2, lying=True)
        scene.add(v + [0.2, -0.25, 0], f)
    T = camera_looking_at(eye, (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    r = scene.render_pinhole(CAM, T)
    return cloud_from_depth(r.depth, CAM), T, r.ids


@pytest.fixture(scope="module")
def rendered():
    return _render()


def test_plan_finds_both_boxes_with_analytic_goals_and_dimensions(rendered):
    cloud, T, _ = rendered
    plan = plan_picks(cloud, SceneConfig(), T)
    assert len(plan.objects) == 2
    wide, narrow = plan.objects  # highest first: the 10 cm carton, then the 8 cm box
    for obj, box, tool in ((wide, WIDE, "suction"), (narrow, NARROW, "gripper")):
        g = obj.geometry
        np.testing.assert_allclose(g.position[:2], box["centre"], atol=0.012)
        assert abs(g.position[2] - box["size"][2]) < 0.004  # the highest point of the top face
        assert g.normal @ [0, 0, 1] > 0.995
        np.testing.assert_allclose(g.dimensions, box["size"], atol=0.012)
        assert obj.choice.tool == tool
        # the length axis follows the box's yaw (up to sign)
        assert abs(g.axes[0] @ [np.cos(box["yaw"]), np.sin(box["yaw"]), 0]) > 0.99
    assert "fits the 0.085 m opening" in narrow.choice.reason
    assert "exceeds" in wide.choice.reason and "100 % of the 0.040 m cup" in wide.choice.reason
    d = plan.to_dict()
    assert {"tool", "position", "normal", "dimensions", "reason"} <= set(d["objects"][0])


def test_segments_match_the_rendered_object_ids(rendered):
    cloud, T, ids = rendered
    seg = segment_cloud(cloud, SceneConfig(), T)
    valid = np.isfinite(cloud.points.reshape(-1, 3)).all(axis=1)
    iou, t_ids, p_ids = point_set_iou(seg.labels, ids.reshape(-1), valid)  # mesh 0 = floor is "no object"
    assert t_ids == [1, 2] and len(p_ids) == 2
    assert all(v > 0.9 for _, _, v in match(iou))


def test_tool_choice_follows_the_configuration(rendered):
    cloud, T, _ = rendered
    wide_gripper = replace(SceneConfig(), tool=ToolConfig(gripper_opening=0.30))
    assert [o.choice.tool for o in plan_picks(cloud, wide_gripper, T).objects] == ["gripper", "gripper"]
    huge_cup = replace(SceneConfig(), tool=ToolConfig(cup_diameter=0.30))
    tools = [o.choice.tool for o in plan_picks(cloud, huge_cup, T).objects]
    assert tools == ["none", "gripper"]


def test_curved_wide_object_gets_no_cup_that_needs_a_flat_patch():
    cloud, T, _ = _render(extra_cylinder=True)
    cfg = replace(SceneConfig(), tool=ToolConfig(cup_diameter=0.10))
    plan = plan_picks(cloud, cfg, T)
    drum = min(plan.objects, key=lambda o: np.linalg.norm(o.geometry.centroid[:2] - [0.2, -0.25]))
    assert abs(drum.geometry.dimensions[1] - 0.16) < 0.015 and drum.choice.tool == "none"
    assert "needs 85 %" in drum.choice.reason
    wide = min(plan.objects, key=lambda o: np.linalg.norm(o.geometry.centroid[:2] - WIDE["centre"]))
    assert wide.choice.tool == "suction"


def test_estimated_pose_puts_the_floor_at_zero_and_recovers_the_camera_height(rendered):
    cloud, T, _ = rendered
    plan = plan_picks(cloud, SceneConfig())  # no pose: the world frame comes from the floor
    seg = plan.segmentation
    assert seg.pose_source == "estimated"
    assert abs(seg.T_world_camera[2, 3] - T[2, 3]) < 0.005
    heights = sorted(o.geometry.position[2] for o in plan.objects)
    np.testing.assert_allclose(heights, [0.08, 0.10], atol=0.005)
    assert [o.choice.tool for o in plan.objects] == ["suction", "gripper"]


def test_workspace_pass_through_drops_what_lies_outside(rendered):
    cloud, T, _ = rendered
    only_positive_x = replace(SceneConfig(), workspace=replace(SceneConfig().workspace, x=(0.0, 1.0)))
    seg = segment_cloud(cloud, only_positive_x, T)
    assert len(seg.objects) == 1
    np.testing.assert_allclose(seg.objects[0][:, :2].mean(axis=0), NARROW["centre"], atol=0.02)


def test_dbscan_clustering_gives_the_same_objects(rendered):
    cloud, T, _ = rendered
    cfg = replace(SceneConfig(), cluster=replace(SceneConfig().cluster, method="dbscan"))
    plan = plan_picks(cloud, cfg, T)
    assert [o.choice.tool for o in plan.objects] == ["suction", "gripper"]


@pytest.mark.parametrize("eye", [(0.05, -0.08, 1.0), (0.35, 0.25, 0.9)])
def test_the_gripper_goal_is_centred_across_a_lying_bottle(eye):
    """A bottle of 66 mm lying along x at y = 0.20: whichever band of its curve the object plane
    takes, the jaws' goal lies over its axis across the width (analytic: y = 0.20), and on the
    box's flat top it is the paper's plane centroid."""
    scene = MeshScene()
    v, f = _box_mesh((3.0, 3.0, 0.02))
    scene.add(v - [0, 0, 0.02], f)
    v, f = _cylinder_mesh(0.033, 0.13, lying=True)
    scene.add(v + [-0.1, 0.2, 0], f)
    v, f = _box_mesh(NARROW["size"])
    c, s = np.cos(NARROW["yaw"]), np.sin(NARROW["yaw"])
    scene.add(v @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + [*NARROW["centre"], 0], f)
    T = camera_looking_at(eye, (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    plan = plan_picks(cloud_from_depth(scene.render_pinhole(CAM, T).depth, CAM), SceneConfig(), T)
    bottle = min(plan.objects, key=lambda o: np.linalg.norm(o.geometry.centroid[:2] - [-0.1, 0.2]))
    box = min(plan.objects, key=lambda o: np.linalg.norm(o.geometry.centroid[:2] - NARROW["centre"]))
    assert bottle.choice.tool == "gripper" and abs(bottle.geometry.dimensions[1] - 0.066) < 0.01
    assert abs(bottle.choice.position[1] - 0.2) < 0.004, bottle.choice.position
    np.testing.assert_allclose(bottle.choice.position, bottle.geometry.grip_position)
    assert box.choice.tool == "gripper"
    np.testing.assert_allclose(box.choice.position[:2], NARROW["centre"], atol=0.006)
    np.testing.assert_allclose(box.geometry.grip_position, box.geometry.position, atol=0.006)
