"""The opt-in procedural shapes (bottle, lid, mug, lattice, blob, tool) and `simulate --shapes`."""

from __future__ import annotations

import json

import numpy as np
import pytest


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


def test_outward_flips_an_inside_out_box_and_keeps_a_right_one():
    from graspkit._deps import open3d
    from graspkit.sim.tabletop import _outward

    box = open3d().geometry.TriangleMesh.create_box(0.02, 0.03, 0.05)
    v, f = np.asarray(box.vertices), np.asarray(box.triangles)
    for faces in (f, f[:, ::-1]):
        v2, f2 = _outward(v, faces)
        assert _signed_volume(v2, f2) == pytest.approx(0.02 * 0.03 * 0.05)


@pytest.mark.parametrize("kind", ["bottle", "lid", "mug", "lattice", "blob", "tool"])
def test_extra_shapes_rest_on_the_table_centred_and_face_outwards(kind):
    from graspkit.sim.tabletop import EXTRA_SHAPES, procedural_object

    assert kind in EXTRA_SHAPES
    for seed in range(4):
        v, f = procedural_object(kind, np.random.default_rng(seed))
        again = procedural_object(kind, np.random.default_rng(seed))
        np.testing.assert_array_equal(v, again[0])
        assert abs(v[:, 2].min()) < 1e-12 and 0.004 < v[:, 2].max() < 0.3
        np.testing.assert_allclose(v[:, :2].min(0), -v[:, :2].max(0), atol=1e-12)
        # closed parts wound outwards: the (overlap-counting) volume is positive and below the box's
        extent = v.max(0) - v.min(0)
        assert 0 < _signed_volume(v, f) < 2 * np.prod(extent)


def test_a_lattice_has_holes_in_its_top_view_and_a_lid_is_grasped_by_its_knob():
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import Gripper, antipodal_grasps, heightmap, procedural_object, table_mesh

    v, f = procedural_object("lattice", np.random.default_rng(1))
    scene = MeshScene()
    scene.add(*table_mesh())
    obj = scene.add(v, f)
    hm = heightmap(scene, obj, v, margin=0.0)
    covered = hm.on_object.mean()  # share of the bounding rectangle the top view covers
    assert 0.3 < covered < 0.85

    # a lid wider than the gripper opens, with a knob taller than the finger depth: the only grasps
    # close on the knob
    rng, g = np.random.default_rng(0), Gripper()
    while True:
        v, f = procedural_object("lid", rng)
        rim = v[np.linalg.norm(v[:, :2], axis=1) > 0.04]
        if 2 * rim[:, 0].max() > g.max_opening and v[:, 2].max() - rim[:, 2].max() > g.finger_depth + 0.003:
            break
    scene = MeshScene()
    scene.add(*table_mesh())
    obj = scene.add(v, f)
    world = antipodal_grasps(scene, obj, v, g, np.random.default_rng(0))
    knob_radius = np.max(np.linalg.norm(v[v[:, 2] > v[:, 2].max() - 1e-4, :2], axis=1))
    assert len(world["opening"]) > 10
    assert np.all(np.linalg.norm(world["centre"][:, :2], axis=1) < knob_radius + 1e-3)


def test_extra_shapes_render_with_grasps_and_leave_the_ycb_scenes_as_they_were():
    from graspkit.sim.tabletop import ALL_SHAPES, SceneConfig, object_kind, render_scene

    kinds, same = set(), 0
    for i in range(12):
        new = render_scene(i, 3, SceneConfig(size=96, shapes=ALL_SHAPES))
        kinds.add(object_kind(new.object_id))
        assert len(new.grasps.x) >= 3 and new.mask.any()
        old = render_scene(i, 3, SceneConfig(size=96))
        if old.object_id.startswith("ycb-"):  # drawn before the shape is: the same object, the same image
            same += 1
            assert old.object_id == new.object_id
            np.testing.assert_array_equal(old.rgb, new.rgb)
    assert same >= 4
    assert kinds & {"bottle", "lid", "mug", "lattice", "blob", "tool"}
    with pytest.raises(ValueError, match="unknown procedural shapes"):
        SceneConfig(shapes=("box", "cube"))


def test_simulate_shapes_is_recorded_and_rendered_again(tmp_path):
    import cv2
    from typer.testing import CliRunner

    from graspkit.cli.main import app
    from graspkit.sim.tabletop import object_kind, view_scene

    out = tmp_path / "sim"
    runner = CliRunner()
    r = runner.invoke(app, ["--seed", "2", "grasp", "simulate", "--scenes", "4", "--size", "96", "--out", str(out),
                            "--shapes", "lattice,mug"])
    assert r.exit_code == 0, r.output
    assert json.loads((out / "simulation.json").read_text())["shapes"] == ["lattice", "mug"]
    folders = [p for p in out.iterdir() if p.is_dir()]
    procedural = [p for p in folders if not p.name.startswith("ycb-")]
    assert procedural and all(object_kind(p.name) in ("lattice", "mug") for p in procedural)
    view = next(procedural[0].glob("*_RGB.png"))
    name = view.name[: -len("_RGB.png")]
    scene = view_scene(view.parent, name, cv2.cvtColor(cv2.imread(str(view)), cv2.COLOR_BGR2RGB))
    assert scene.object_id == procedural[0].name

    r = runner.invoke(app, ["grasp", "simulate", "--scenes", "1", "--out", str(tmp_path / "x"), "--shapes", "cube"])
    assert r.exit_code != 0 and "expected classic, all or a comma list" in " ".join(r.output.split())


@pytest.mark.parametrize("board_x, expected", [(None, 0.0), (0.0, 0.5), (0.2, 1.0)])
def test_hidden_share_of_a_box_under_a_board_seen_from_straight_above(board_x, expected):
    """A 6 x 6 cm box under a camera 0.6 m above it; a board at 0.2 m covers x < board_x. Its edge at
    x = 0 projects onto the box's middle (both lie on the optical axis): half the box is hidden."""
    from graspkit._deps import open3d
    from graspkit.geometry import PinholeCamera
    from graspkit.sim.raycast import MeshScene, camera_looking_at
    from graspkit.sim.tabletop import hidden_share, table_mesh

    G = open3d().geometry.TriangleMesh
    box = G.create_box(0.06, 0.06, 0.03)
    v, f = np.asarray(box.vertices) - [0.03, 0.03, 0.0], np.asarray(box.triangles)
    scene = MeshScene()
    scene.add(*table_mesh())
    obj = scene.add(v, f)
    if board_x is not None:
        board = G.create_box(1.0, 1.0, 0.005)
        scene.add(np.asarray(board.vertices) + [board_x - 1.0, -0.5, 0.2], np.asarray(board.triangles))
    cam = PinholeCamera.from_fov(40.0, 161, 161)
    T = camera_looking_at([0.0, 0.0, 0.63], [0.0, 0.0, 0.0], up=[0.0, 1.0, 0.0])
    mask = scene.render_pinhole(cam, T).ids == obj
    assert hidden_share(mask, v, f, cam, T) == pytest.approx(expected, abs=0.03)
