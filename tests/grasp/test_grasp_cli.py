"""End to end through the CLI on tiny simulated data: simulate, train (and resume), eval, export, predict."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from graspkit.cli.main import app
from graspkit.geometry import Grasps

runner = CliRunner()

TINY = ["--input-size", "64", "--train-size", "32", "--channels", "4", "--threads", "1"]


def _run(*args: str):
    return runner.invoke(app, [*args])


def _flat(text: str) -> str:
    """CLI output with Rich's line wrapping undone."""
    return " ".join(text.split())


@pytest.fixture(scope="module")
def tiny_model(sim_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("grasp-model")
    r = _run("--seed", "1", "grasp", "train", str(sim_dir), "--out", str(out / "m"), "--epochs", "1",
             "--split-by", "image", *TINY, "--json")
    assert r.exit_code == 0, r.output
    return out / "m", json.loads(r.stdout)


def test_simulate_labels_for_the_given_stroke_and_renders_it_again(tmp_path):
    from graspkit.grasp.sample import find_samples
    from graspkit.sim.tabletop import view_scene

    r = _run("--seed", "2", "grasp", "simulate", "--n", "2", "--size", "64", "--max-opening", "0.085",
             "--out", str(tmp_path), "--json")
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "simulation.json").read_text())["max_opening"] == 0.085
    ref = find_samples(tmp_path, "jacquard")[0]
    sample = ref.load()
    scene = view_scene(ref.files.folder, sample.name, sample.rgb)  # the run's gripper, from simulation.json
    assert scene.gripper.max_opening == 0.085
    r = _run("grasp", "simulate", "--n", "1", "--max-opening", "5", "--out", str(tmp_path / "bad"))
    assert r.exit_code != 0 and "--max-opening" in r.output and "Traceback" not in r.output


def test_simulate_writes_jacquard_files(tmp_path):
    r = _run("--seed", "2", "grasp", "simulate", "--n", "2", "--size", "64", "--out", str(tmp_path), "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["scenes"] == 2
    from graspkit.io.jacquard import find_jacquard, read_jacquard

    files = find_jacquard(tmp_path)
    assert len(files) == 2
    s = read_jacquard(files[0], depth="stereo")
    assert s.rgb.shape == (64, 64, 3) and len(s.grasps) > 0


def test_train_resume_and_bundle(tiny_model, sim_dir):
    folder, summary = tiny_model
    assert summary["best_epoch"] == 1 and 0.0 <= summary["val_accuracy"] <= 1.0
    config = json.loads((folder / "config.json").read_text())
    assert config["preprocessing"]["width_scale"] == 32.0  # input_size / 2, stored once
    assert config["training"]["batch_size"] == 8 and config["training"]["lr"] == 1e-3
    assert f"graspkit --seed 1 grasp train {sim_dir} --out {folder}" in (folder / "card.md").read_text()
    # resume: a second epoch continues from the checkpoint of the first (--data: the old spelling of DATA)
    r = _run("--seed", "1", "grasp", "train", "--data", str(sim_dir), "--out", str(folder), "--epochs", "2",
             "--split-by", "image", *TINY, "--resume", "--json")
    assert r.exit_code == 0, r.output
    history = json.loads((folder / "config.json").read_text())["training"]["history"]
    assert [h["epoch"] for h in history] == [1, 2]


def test_bundle_keeps_its_split_and_says_what_it_saw(tiny_model, sim_dir, tmp_path):
    import shutil

    from graspkit.grasp.sample import bundle_seen_objects, seen_objects, split_folders
    from graspkit.io.errors import DataFormatError

    folder, _ = tiny_model
    record = json.loads((folder / "split.json").read_text())
    parts = split_folders([sim_dir], "jacquard", "stereo", "image", 1)  # the fixture's split, made again
    assert record["kind"] == "image" and record["seed"] == 1
    assert record["samples"] == {k: len(v) for k, v in parts.items()}
    assert record["objects"]["val"] == sorted({r.object_id for r in parts["val"]})
    with pytest.raises(ValueError, match="image-wise"):
        bundle_seen_objects(folder)  # an image-wise model has no unseen objects

    # an object-wise bundle: its stored split and the one recomputed from its folders agree
    other = tmp_path / "obj"
    shutil.copytree(folder, other)
    (other / "manifest.json").unlink()  # its files are edited by hand below, as an older bundle's could be
    config = json.loads((other / "config.json").read_text())
    config["training"].update(split_by="object", seed=2, data=[str(sim_dir)])
    (other / "config.json").write_text(json.dumps(config))
    (other / "split.json").unlink()
    recomputed = bundle_seen_objects(other)
    assert recomputed == seen_objects([sim_dir], "jacquard", "stereo", 2) and recomputed
    parts = split_folders([sim_dir], "jacquard", "stereo", "object", 2)
    (other / "split.json").write_text(json.dumps({"kind": "object", "objects": {
        k: sorted({r.object_id for r in v}) for k, v in parts.items()}}))
    assert bundle_seen_objects(other) == recomputed
    assert not recomputed & {r.object_id for r in parts["test"]}
    (other / "split.json").write_text('{"kind": "object", "objects": {"test": []}}')
    with pytest.raises(DataFormatError, match="split.json"):
        bundle_seen_objects(other)


def test_fine_tuning_keeps_its_base_objects_in_their_parts(sim_dir, tmp_path):
    from graspkit.grasp.sample import bundle_seen_objects
    from graspkit.sim.tabletop import SceneConfig, write_scenes

    r = _run("--seed", "2", "grasp", "train", str(sim_dir), "--out", str(tmp_path / "base"), "--epochs", "1", *TINY)
    assert r.exit_code == 0, r.output
    more = tmp_path / "more"
    write_scenes(more, 6, seed=4, config=SceneConfig(size=96))
    tune = ["--epochs", "1", "--lr", "0", "--threads", "1"]
    r = _run("--seed", "5", "grasp", "train", str(sim_dir), str(more), "--out", str(tmp_path / "ft"),
             "--init", str(tmp_path / "base"), *tune)
    assert r.exit_code == 0, r.output
    base = json.loads((tmp_path / "base" / "split.json").read_text())
    ft = json.loads((tmp_path / "ft" / "split.json").read_text())
    part_of = {o: part for part, ids in ft["objects"].items() for o in ids}
    for part, ids in base["objects"].items():
        assert ids and all(part_of[o] == part for o in ids)  # every base object where it was
    new = set(part_of) - {o for ids in base["objects"].values() for o in ids}
    assert new and all("-s4-" in o for o in new if not o.startswith("ycb"))
    seen = bundle_seen_objects(tmp_path / "base")
    assert ft["seen_before"] == sorted(seen) and seen <= bundle_seen_objects(tmp_path / "ft")
    assert not set(base["objects"]["test"]) & bundle_seen_objects(tmp_path / "ft")
    # --new-split: the union is split afresh by the seed, as before the option, and nothing is inherited
    r = _run("--seed", "5", "grasp", "train", str(sim_dir), str(more), "--out", str(tmp_path / "fresh"),
             "--init", str(tmp_path / "base"), "--new-split", *tune)
    assert r.exit_code == 0, r.output
    from graspkit.grasp.sample import split_folders

    fresh = json.loads((tmp_path / "fresh" / "split.json").read_text())
    again = split_folders([sim_dir, more], "jacquard", "stereo", "object", 5)
    assert "seen_before" not in fresh
    assert fresh["objects"] == {k: sorted({r.object_id for r in v}) for k, v in again.items()}


def test_eval_json_and_vis(tiny_model, sim_dir, tmp_path):
    folder, _ = tiny_model
    r = _run("grasp", "eval", str(sim_dir), "--format", "jacquard", "--split", "test", "--split-by", "image",
             "--model", str(folder), "--vis", str(tmp_path / "vis"), "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert {"accuracy", "n", "ms_per_image"} <= set(out) and out["protocol"] == "fixed"
    assert out["n"] >= 1 and len(list((tmp_path / "vis").glob("*.png"))) == out["n"] and out["views"] == 1
    r = _run("grasp", "eval", str(sim_dir), "--format", "jacquard", "--split", "test", "--split-by", "image",
             "--model", str(folder), "--views", "4", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["views"] == 4
    r = _run("grasp", "eval", str(sim_dir), "--format", "jacquard", "--model", str(folder), "--views", "5")
    assert r.exit_code != 0 and "views must be one of [1, 4, 8]" in _flat(r.output)


def test_onnx_gives_the_same_grasps_as_torch(tiny_model, sim_dir, tmp_path):
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import find_samples

    folder, _ = tiny_model
    r = _run("grasp", "export", "--model", str(folder), "--out", str(tmp_path / "m.onnx"), "--json")
    assert r.exit_code == 0, r.output
    pt = GraspPredictor.load(folder)
    ox = GraspPredictor.load(folder, backend="onnx", onnx_path=tmp_path / "m.onnx")
    for ref in find_samples(sim_dir, "jacquard")[:3]:
        s = ref.load()
        a, b = pt.predict(s.rgb, s.depth), ox.predict(s.rgb, s.depth)
        for k in a.maps:
            np.testing.assert_allclose(a.maps[k], b.maps[k], atol=1e-4)
        np.testing.assert_allclose(a.grasps.x, b.grasps.x)
        np.testing.assert_allclose(a.grasps.angle, b.grasps.angle, atol=1e-4)
        np.testing.assert_allclose(a.grasps.opening, b.grasps.opening, rtol=1e-4)
        # the workspace the peaks were taken from comes back with the prediction, and holds them
        assert a.workspace is not None and a.workspace.shape == a.maps["quality"].shape
        g_in = a.frame.map_grasps(a.grasps)
        assert a.workspace[np.rint(g_in.y).astype(int), np.rint(g_in.x).astype(int)].all()


def test_predict_image_and_robot_frame(tiny_model, sim_dir, tmp_path):
    from graspkit.geometry import Grasps, image_to_robot_grasps
    from graspkit.io.camera_file import read_camera
    from graspkit.io.jacquard import find_jacquard

    folder, _ = tiny_model
    f = find_jacquard(sim_dir)[0]
    cam = json.loads(f.path("camera.json").read_text())
    (tmp_path / "K.json").write_text(json.dumps({k: cam[k] for k in ("fx", "fy", "cx", "cy", "width", "height")}))
    (tmp_path / "pose.json").write_text(json.dumps({"T_robot_camera": cam["T_world_camera"]}))
    r = _run("grasp", "predict", str(f.path("RGB.png")), str(f.path("perfect_depth.tiff")), "--model", str(folder),
             "--intrinsics", str(tmp_path / "K.json"), "--camera-pose", str(tmp_path / "pose.json"), "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["frame"] == "robot" and 1 <= len(out["image"]) <= 5
    # the robot-frame record of the best grasp is the geometry core's lifting of the image grasp
    import cv2

    depth = cv2.imread(str(f.path("perfect_depth.tiff")), cv2.IMREAD_UNCHANGED)
    g0 = out["image"][0]
    if depth[round(g0["y"]), round(g0["x"])] > 0:
        g = Grasps.from_arrays([g0["x"]], [g0["y"]], [g0["angle"]], [g0["opening"]], [g0["jaw"]], [g0["quality"]])
        ref = image_to_robot_grasps(g, depth, read_camera(tmp_path / "K.json"), np.array(cam["T_world_camera"]))
        np.testing.assert_allclose(out["robot"][0]["position"], ref.position[0], atol=1e-9)
        assert -0.05 < ref.position[0][2] < 0.3  # on (or just above) the simulated table at z = 0


def test_bad_inputs_give_one_line_errors(tiny_model, tmp_path):
    folder, _ = tiny_model
    (tmp_path / "pose.json").write_text('{"T_robot_camera": [[1, 0], [0, 1]]}')
    rgb = tmp_path / "rgb.png"
    import cv2

    cv2.imwrite(str(rgb), np.zeros((64, 64, 3), np.uint8))
    np.save(tmp_path / "d.npy", np.full((64, 64), 0.5, np.float32))
    (tmp_path / "K.json").write_text('{"fx": 50, "fy": 50, "cx": 32, "cy": 32, "width": 64}')
    r = _run("grasp", "predict", str(rgb), str(tmp_path / "d.npy"), "--model", str(folder),
             "--intrinsics", str(tmp_path / "K.json"), "--json")
    assert r.exit_code != 0 and "K.json" in _flat(r.output) and "height" in _flat(r.output)
    (tmp_path / "K.json").write_text('{"fx": 50, "fy": 50, "cx": 32, "cy": 32, "width": 64, "height": 64}')
    r = _run("grasp", "predict", str(rgb), str(tmp_path / "d.npy"), "--model", str(folder),
             "--intrinsics", str(tmp_path / "K.json"), "--camera-pose", str(tmp_path / "pose.json"), "--json")
    assert r.exit_code != 0 and "pose.json" in _flat(r.output) and "T_robot_camera" in _flat(r.output)
    r = _run("grasp", "eval", str(tmp_path), "--format", "cornell", "--model", str(folder))
    assert r.exit_code != 0 and "no cornell samples" in _flat(r.output)
    r = _run("grasp", "eval", str(tmp_path), "--format", "pascal", "--model", str(folder))
    assert r.exit_code != 0 and "format must be one of" in _flat(r.output)


def test_configure_changes_the_stored_extraction_only(tiny_model, sim_dir, tmp_path):
    import dataclasses
    import shutil

    from graspkit.grasp.inference import GraspPredictor
    from graspkit.grasp.sample import find_samples

    folder = tmp_path / "m"
    shutil.copytree(tiny_model[0], folder)
    weights = (folder / "model.safetensors").read_bytes()
    before = GraspPredictor.load(folder)
    assert before.extraction.centre_fraction is None

    r = _run("grasp", "configure", str(folder), "--centre-fraction", "0.8", "--threshold", "0.1", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["centre_fraction"] == 0.8
    config = json.loads((folder / "config.json").read_text())
    assert config["extraction"]["centre_fraction"] == 0.8 and config["thresholds"]["quality"] == 0.1
    assert (folder / "model.safetensors").read_bytes() == weights
    assert "centre_fraction None -> 0.8" in (folder / "card.md").read_text()
    # the bundle now predicts what the old settings with the two fields replaced predict
    after = GraspPredictor.load(folder)
    by_hand = GraspPredictor(before.transform, dataclasses.replace(before.extraction, centre_fraction=0.8, threshold=0.1),
                             engine=before.engine, views=before.views)
    s = find_samples(sim_dir, "jacquard")[0].load()
    a, b = after.predict(s.rgb, s.depth).grasps, by_hand.predict(s.rgb, s.depth).grasps
    assert len(a) == len(b) > 0 and np.allclose(a.x, b.x) and np.allclose(a.y, b.y)

    # a bad value is refused and nothing is written; 'off' goes back to the peak pixel
    config_text = (folder / "config.json").read_text()
    r = _run("grasp", "configure", str(folder), "--centre-fraction", "1.5")
    assert r.exit_code != 0 and "centre_fraction" in _flat(r.output)
    r = _run("grasp", "configure", str(folder), "--centre-fraction", "wide")
    assert r.exit_code != 0 and "'off'" in _flat(r.output)
    assert (folder / "config.json").read_text() == config_text
    r = _run("grasp", "configure", str(folder), "--centre-fraction", "off", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["centre_fraction"] is None
    assert _run("grasp", "configure", str(folder)).exit_code != 0


def test_eval_holds_rerenders_each_scene_and_refuses_foreign_views(tiny_model, tmp_path):
    import re
    import shutil

    import cv2

    from graspkit.geometry import Grasps
    from graspkit.sim.tabletop import SceneConfig, grasps_hold, render_scene

    folder, _ = tiny_model
    data = tmp_path / "sim"
    r = _run("--seed", "4", "grasp", "simulate", "--scenes", "3", "--size", "96", "--out", str(data))
    assert r.exit_code == 0, r.output
    r = _run("grasp", "eval", str(data), "--format", "jacquard", "--model", str(folder), "--holds",
             "--per-image", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    # each verdict is the check on the scene rendered again from (seed 4, index, size 96)
    expected = []
    for p in out["per_image"]:
        scene = render_scene(int(re.match(r"(\d+)_", p["name"]).group(1)), 4, SceneConfig(size=96))
        g = p["grasp"]
        top = Grasps.from_arrays([g["x"]], [g["y"]], [g["angle"]], [g["opening"]], [g["jaw"]])
        expected.append(bool(grasps_hold(scene, top)[0]))
    assert [p["holds"] for p in out["per_image"]] == expected
    assert out["holds"] == pytest.approx(np.mean(expected)) and out["n"] == 3

    # a view the simulator would not render so is refused, naming it
    rgb = next(data.rglob("*_RGB.png"))
    img = cv2.imread(str(rgb))
    img[0, 0] = 255 - img[0, 0]
    cv2.imwrite(str(rgb), img)
    r = _run("grasp", "eval", str(data), "--format", "jacquard", "--model", str(folder), "--holds")
    assert r.exit_code != 0 and "differs from scene" in _flat(r.output)
    # without simulation.json there is no world to check against
    other = tmp_path / "copy"
    shutil.copytree(rgb.parent, other / rgb.parent.name)
    r = _run("grasp", "eval", str(other), "--format", "jacquard", "--model", str(folder), "--holds")
    assert r.exit_code != 0 and "simulation.json" in _flat(r.output)
    r = _run("grasp", "eval", str(data), "--format", "cornell", "--model", str(folder), "--holds")
    assert r.exit_code != 0 and "jacquard" in _flat(r.output)


def test_eval_counts_and_reports_images_it_skips(tiny_model, sim_dir, tmp_path):
    """An image whose label file is missing, or whose labels hold no valid grasp, is listed in
    'skipped' with a warning line, never silently left out of the figures."""
    import shutil

    folder, _ = tiny_model
    data = tmp_path / "data"
    shutil.copytree(sim_dir, data)
    labels = sorted(data.rglob("*_grasps.txt"))
    labels[0].unlink()
    labels[1].write_text("")  # read, but no grasp in it
    missing = labels[0].with_name(labels[0].name.replace("_grasps.txt", "_RGB.png"))
    r = _run("grasp", "eval", str(data), "--format", "jacquard", "--model", str(folder), "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    reasons = {d["path"]: d["reason"] for d in out["skipped"]}
    assert reasons == {str(missing): f"no label file {labels[0].name}",
                       str(labels[1]): "no valid ground-truth grasp"}
    assert out["n"] == len(labels) - 2
    assert "skipped" in _flat(r.output) and "warning" in _flat(r.output)


def test_fine_tune_from_a_bundle_keeps_its_network_and_can_drop_channels(tiny_model, sim_dir, tmp_path):
    import torch

    from graspkit.grasp.inference import GraspPredictor

    folder, _ = tiny_model
    base = GraspPredictor.load(folder, device="cpu")
    r = _run("--seed", "1", "grasp", "train", str(sim_dir), "--out", str(tmp_path / "ft"), "--init", str(folder),
             "--epochs", "1", "--lr", "0", "--split-by", "image", "--threads", "1", "--json")
    assert r.exit_code == 0, r.output
    ft = GraspPredictor.load(tmp_path / "ft", device="cpu")
    assert ft.transform == base.transform and ft.extraction == base.extraction
    a, b = base.engine.model.state_dict(), ft.engine.model.state_dict()
    # lr 0: the weights are the bundle's (batch-norm statistics move in training mode, nothing else)
    assert all(torch.equal(a[k], b[k]) for k in a if "running" not in k and "num_batches" not in k)
    assert "Fine-tuned from" in (tmp_path / "ft" / "card.md").read_text()
    r = _run("--seed", "1", "grasp", "train", str(sim_dir), "--out", str(tmp_path / "d"), "--init", str(folder),
             "--inputs", "depth", "--epochs", "1", "--lr", "0", "--split-by", "image", "--threads", "1")
    assert r.exit_code == 0, r.output
    d = GraspPredictor.load(tmp_path / "d", device="cpu")
    assert d.transform.channels == ("depth",)
    first = next(k for k, v in a.items() if v.ndim == 4)
    assert torch.equal(d.engine.model.state_dict()[first], a[first][:, :1])
    # the depth-only net reads the depth channel of the same input exactly as the bundle's first layer does
    x = torch.randn(1, 4, 64, 64)
    stem_a = base.engine.model.encoder[0][0](x[:, :1].repeat(1, 4, 1, 1) * torch.tensor([1.0, 0, 0, 0]).view(1, 4, 1, 1))
    stem_d = d.engine.model.encoder[0][0](x[:, :1])
    assert torch.allclose(stem_a, stem_d, atol=1e-5)


def test_fine_tune_refuses_what_contradicts_the_bundle(tiny_model, sim_dir, tmp_path):
    folder, _ = tiny_model
    r = _run("grasp", "train", str(sim_dir), "--out", str(tmp_path / "a"), "--init", str(folder), "--variant", "grconvnet")
    assert r.exit_code != 0 and "--variant" in _flat(r.output) and "Traceback" not in r.output
    r = _run("grasp", "train", str(sim_dir), "--out", str(tmp_path / "b"), "--init", str(tmp_path / "nothing"))
    assert r.exit_code != 0 and "nothing" in _flat(r.output) and "Traceback" not in r.output
    r = _run("grasp", "train", str(sim_dir), "--out", str(tmp_path / "c"), "--inputs", "depth,ir")
    assert r.exit_code != 0 and "--inputs" in _flat(r.output) and "Traceback" not in r.output


def test_depth_only_training_reads_one_channel(sim_dir, tmp_path):
    r = _run("--seed", "1", "grasp", "train", str(sim_dir), "--out", str(tmp_path / "m"), "--epochs", "1",
             "--split-by", "image", "--inputs", "depth", *TINY)
    assert r.exit_code == 0, r.output
    config = json.loads((tmp_path / "m" / "config.json").read_text())
    assert config["preprocessing"]["channels"] == ["depth"] and config["architecture"]["hparams"]["in_channels"] == 1
    r = _run("grasp", "eval", str(sim_dir), "--model", str(tmp_path / "m"), "--format", "jacquard", "--json")
    assert r.exit_code == 0, r.output
    # it never reads the colour: a black image gives the grasps of the real one
    from graspkit.grasp.inference import GraspPredictor
    from graspkit.io.jacquard import find_jacquard, read_jacquard

    p = GraspPredictor.load(tmp_path / "m", device="cpu")
    s = read_jacquard(find_jacquard(sim_dir)[0], depth="stereo")
    a, b = p.predict(s.rgb, s.depth).grasps, p.predict(np.zeros_like(s.rgb), s.depth).grasps
    assert np.array_equal(a.x, b.x) and np.array_equal(a.angle, b.angle)
    # fine-tuning it keeps its one channel without being told (--inputs defaults to the bundle's)
    r = _run("--seed", "1", "grasp", "train", str(sim_dir), "--out", str(tmp_path / "ft"), "--init", str(tmp_path / "m"),
             "--epochs", "1", "--lr", "0", "--split-by", "image", "--threads", "1")
    assert r.exit_code == 0, r.output
    assert GraspPredictor.load(tmp_path / "ft", device="cpu").transform.channels == ("depth",)


def test_training_leaves_out_what_a_predictor_would_refuse_and_says_so():
    from graspkit.grasp.sample import GraspSample
    from graspkit.grasp.train import usable_samples

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
    depth = np.full((64, 64), 0.8, np.float32) + rng.normal(0, 1e-3, (64, 64)).astype(np.float32)
    g = Grasps.from_arrays([32.0], [32.0], [0.0], [10.0], [5.0])
    holes = depth.copy()
    holes[:40] = 0.0                                   # 37.5 % of the pixels hold a depth
    samples = [GraspSample(rgb, depth, g, "a", name="ok"), GraspSample(rgb, holes, g, "b", name="holes"),
               GraspSample(rgb, depth, Grasps.empty(), "c", name="empty")]
    kept, out = usable_samples(samples, "train")
    assert [s.name for s in kept] == ["ok"]
    assert [(o["name"], o["part"]) for o in out] == [("holes", "train"), ("empty", "train")]
    assert "depth" in out[0]["reason"] and "37.5" in out[0]["reason"] and out[1]["reason"] == "no labelled grasp"
    # a depth-only network does not read the colour: a grey image is no reason to leave a sample out
    grey = np.full_like(rgb, 128)
    assert len(usable_samples([GraspSample(grey, depth, g, "d", name="grey")], "val", ("depth",))[0]) == 1
    assert len(usable_samples([GraspSample(grey, depth, g, "d", name="grey")], "val")[0]) == 0
