"""The bin/floor simulator, and the scene commands end to end (simulate -> plan / segment / eval)."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.geometry.camera import PinholeCamera
from graspkit.sim.bin_scene import BinSceneConfig, kinect_noise, simulate_bin_scene

runner = CliRunner()
REAL_FRAME = Path("/work/shared/realdata/pcl/frame_20121214T142255.814212.pcd")


def test_scene_is_a_pure_function_of_the_seed_with_labels_per_object():
    a, b = simulate_bin_scene(3), simulate_bin_scene(3)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.labels, b.labels)
    assert not np.array_equal(a.depth, simulate_bin_scene(4).depth)
    assert set(np.unique(a.labels)) == {0, *[o.id for o in a.objects]}  # every object is seen
    holes = (a.depth == 0) & (a.labels >= 0)
    assert 0.003 < holes.mean() < 0.2  # the sensor model drops pixels
    for o in a.objects:  # ground truth follows the configured tool sizes
        assert (o.tool == "gripper") == (o.size[1] < BinSceneConfig().max_gripper_width)


def test_kinect_noise_grows_with_the_square_of_the_distance():
    cam = PinholeCamera.from_fov(45, 80, 60)
    normals = np.zeros((60, 80, 3))
    normals[..., 2] = -1.0  # facing the camera
    spread = []
    for z in (1.0, 2.0):
        d = kinect_noise(np.full((60, 80), z), normals, np.random.default_rng(0), cam)
        spread.append(np.std(d[d > 0] - z))
    expected = (0.0012 + 0.0019 * 1.6**2) / (0.0012 + 0.0019 * 0.6**2)
    assert 0.7 * expected < spread[1] / spread[0] < 1.5 * expected


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenes")
    r = runner.invoke(app, ["--seed", "5", "scene", "simulate", "--out", str(out), "--n", "2", "--json"])
    assert r.exit_code == 0, r.output
    return out


def test_eval_finds_the_simulated_objects(scenes, tmp_path):
    r = runner.invoke(app, ["scene", "eval", str(scenes), "--json", "--out", str(tmp_path / "e.json")])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["scenes"] == 2 and s["objects"] >= 4
    assert s["found_rate"] >= 0.75 and s["tool_rate"] >= 0.75
    assert {"cluster", "support_plane", "total"} <= set(s["timings_ms"])
    detail = json.loads((tmp_path / "e.json").read_text())
    assert all(m["iou"] >= 0.5 for sc in detail["scenes"] for m in sc["matches"])


def test_plan_json_and_png_from_a_cloud_and_from_depth(scenes, tmp_path):
    d = scenes / "scene_0000"
    r = runner.invoke(app, ["scene", "plan", str(d / "cloud.pcd"), "--pose", str(d / "scene.json"), "--config",
                            str(d / "config.json"), "--png", str(tmp_path / "p.png"), "--json"])
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    truth = json.loads((d / "scene.json").read_text())["objects"]
    assert len(plan["objects"]) == len(truth)
    for o in plan["objects"]:
        assert o["tool"] in ("gripper", "suction", "none") and o["reason"]
        assert len(o["position"]) == 3 and len(o["normal"]) == 3 and len(o["dimensions"]) == 3
    assert (tmp_path / "p.png").stat().st_size > 10_000
    # the same scene from its depth PNG and intrinsics gives the same objects
    r2 = runner.invoke(app, ["scene", "plan", str(d / "depth.png"), "--intrinsics", str(d / "camera.json"),
                             "--pose", str(d / "scene.json"), "--config", str(d / "config.json"), "--json"])
    assert r2.exit_code == 0, r2.output
    plan2 = json.loads(r2.stdout)
    assert sorted(o["tool"] for o in plan2["objects"]) == sorted(o["tool"] for o in plan["objects"])


def test_segment_writes_labels(scenes, tmp_path):
    d = scenes / "scene_0001"
    r = runner.invoke(app, ["scene", "segment", str(d / "cloud.pcd"), "--pose", str(d / "scene.json"), "--config",
                            str(d / "config.json"), "--labels", str(tmp_path / "l.npy"), "--json"])
    assert r.exit_code == 0, r.output
    labels = np.load(tmp_path / "l.npy")
    assert labels.shape == (480, 640) and labels.max() + 1 == len(json.loads(r.stdout)["objects"])


@pytest.mark.skipif(not REAL_FRAME.is_file(), reason="real PCL sample clouds not present")
def test_real_kinect_cloud_plans_without_options():
    r = runner.invoke(app, ["scene", "plan", str(REAL_FRAME), "--json"])
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    assert plan["pose"] == "estimated"
    # the box on the floor (about 25 x 17 x 9 cm): too wide for the gripper, flat top for the cup
    box = [o for o in plan["objects"] if 0.2 < o["dimensions"][0] < 0.3 and 0.13 < o["dimensions"][1] < 0.21
           and 0.06 < o["dimensions"][2] < 0.12]
    assert len(box) == 1 and box[0]["tool"] == "suction"


def _flat(text: str) -> str:
    return " ".join(text.split())  # the console wraps long lines


def test_bad_inputs_end_in_one_line_errors(tmp_path):
    r = runner.invoke(app, ["scene", "plan", str(tmp_path / "none.pcd")])
    assert r.exit_code == 2 and "no such point-cloud file" in _flat(r.output)
    (tmp_path / "c.json").write_text('{"cluster": {"method": "kmeans"}}')
    (tmp_path / "p.pcd").write_text("VERSION 0.7\nFIELDS x y z\nWIDTH 1\nPOINTS 1\nDATA ascii\n0 0 1\n")
    r = runner.invoke(app, ["scene", "plan", str(tmp_path / "p.pcd"), "--config", str(tmp_path / "c.json")])
    assert r.exit_code == 2 and "c.json" in r.output
    assert "field 'cluster.method': expected 'euclidean' or 'dbscan'" in _flat(r.output)
    r = runner.invoke(app, ["scene", "eval", str(tmp_path)])
    assert r.exit_code == 2 and "no scene folders" in _flat(r.output)


@pytest.mark.parametrize("command", ["plan", "simulate"])
def test_out_of_range_config_is_refused_before_any_work(tmp_path, command):
    (tmp_path / "config.json").write_text('{"cluster": {"voxel": 0.0, "min_points": 0}}')
    (tmp_path / "p.pcd").write_text("VERSION 0.7\nFIELDS x y z\nWIDTH 1\nPOINTS 1\nDATA ascii\n0 0 1\n")
    args = (["plan", str(tmp_path / "p.pcd")] if command == "plan"
            else ["simulate", "--n", "1", "--out", str(tmp_path / "sim")])
    r = runner.invoke(app, ["scene", *args, "--config", str(tmp_path / "config.json")])
    assert r.exit_code == 2 and "config.json, field 'cluster.voxel': expected > 0" in _flat(r.output)
    assert len(r.output.strip().splitlines()) == 1 and not (tmp_path / "sim").exists()
