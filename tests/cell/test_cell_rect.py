"""Issue 16, item 5: the rectangle metric and the geometric holds-check on the cell's pictures.

Analytic cases on a box of known size (6 x 14 x 8 cm) lying at the pick centre: the grasps are
drawn from the box's known geometry and projected with the camera alone (not by the labeller);
the confusion counts on hand-made verdicts; and one small run whose summary block must agree with
its trial records."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import graspkit.cell  # noqa: F401

pytest.importorskip("mujoco")

from graspkit.cli.main import app  # noqa: E402

HALF = (0.03, 0.07, 0.04)  # the box's half extents: 6 cm along x, 14 cm along y, 8 cm tall


@pytest.fixture(scope="module")
def box_cell():
    from graspkit.cell.camera import CameraRig
    from graspkit.cell.objects import ObjectSpec, Primitive
    from graspkit.cell.world import PICK_CENTRE, build_cell, place_object

    spec = ObjectSpec("carton", 0.3, (0.6, 0.45, 0.3, 1.0), parts=(Primitive("box", HALF, (0, 0, HALF[2]), 0.3),),
                      source="procedural")
    cell = build_cell(spec)
    data = cell.new_data()
    place_object(cell, data, float(PICK_CENTRE[0]), float(PICK_CENTRE[1]), 0.0, settle_s=0.3)
    rig = CameraRig(cell.model, cell.camera)
    picture = rig.render(data, None)
    mask = np.isin(rig.segmentation(data), cell.object_geoms)
    yield cell, data, picture, mask
    rig.close()


def _image_grasp(picture, centre, direction, opening, jaw):
    """A top-down world grasp at ``centre`` (its height: the plane it is drawn in) -> one image grasp,
    projected by the pinhole model alone."""
    from graspkit.geometry import Grasps, invert_transform
    from graspkit.geometry.transforms import apply_transform

    c, d = np.asarray(centre, float), np.asarray(direction, float)
    lat = np.array([-d[1], d[0], 0.0])
    T = invert_transform(picture.T_world_camera)
    pts = [c, c - d * opening / 2, c + d * opening / 2, c + lat * jaw / 2, c - lat * jaw / 2]
    uv = [np.array(picture.camera.project(apply_transform(T, p[None]))).ravel() for p in pts]
    e = uv[2] - uv[1]
    return Grasps.from_arrays([uv[0][0]], [uv[0][1]], [np.arctan2(-e[1], e[0])], [np.linalg.norm(e)],
                              [np.linalg.norm(uv[3] - uv[4])])


def _concat(grasps):
    from graspkit.geometry import Grasps

    return Grasps.from_arrays(*(np.concatenate([getattr(g, k) for g in grasps]) for k in
                                ("x", "y", "angle", "opening", "jaw")))


def test_the_collision_mesh_is_the_box_where_it_lies(box_cell):
    from graspkit.cell.rectcheck import object_mesh

    cell, data, _, _ = box_cell
    v, f = object_mesh(cell, data)
    centre = data.xpos[cell.object_body]
    lo, hi = v.min(0), v.max(0)
    np.testing.assert_allclose(hi[:2] - lo[:2], 2 * np.array(HALF[:2]), atol=1e-3)
    np.testing.assert_allclose((hi[:2] + lo[:2]) / 2, centre[:2], atol=1e-3)
    assert abs(lo[2]) < 1e-3 and abs(hi[2] - 2 * HALF[2]) < 1e-3
    # outward winding: the signed volume is the box's volume
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6 == pytest.approx(8 * np.prod(HALF), rel=1e-3)


def test_labels_lie_on_the_object_in_the_cameras_picture(box_cell):
    from graspkit.cell.rectcheck import label_scene

    cell, data, picture, mask = box_cell
    scene = label_scene(cell, data, picture, mask, np.random.default_rng(0))
    assert len(scene.grasps) > 20
    r, c = np.rint(scene.grasps.y).astype(int), np.rint(scene.grasps.x).astype(int)
    # the label centres sit on the box's top face, which MuJoCo's segmentation shows as the object
    assert mask[r, c].mean() > 0.97
    # a box's faces are square to world x and y: within the friction cone (atan 0.4 = 22 degrees)
    # of them, so every label's closing line is near the image of world x or y
    p = data.xpos[cell.object_body]
    a0 = _image_grasp(picture, [p[0], p[1], 2 * HALF[2]], [1.0, 0, 0], 0.08, 0.02).angle[0]
    m = np.mod(scene.grasps.angle - a0, np.pi / 2)
    gap = np.minimum(m, np.pi / 2 - m)
    assert gap.max() < np.deg2rad(23)
    assert np.median(gap) < np.deg2rad(15)


def test_box_across_its_short_side_hits_and_holds_beside_or_along_it_neither(box_cell):
    from graspkit.cell.rectcheck import judge

    cell, data, picture, mask = box_cell
    p = data.xpos[cell.object_body]
    top = 2 * HALF[2]
    x_axis, y_axis = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    across = _image_grasp(picture, [p[0], p[1], top], x_axis, 0.08, 0.02)  # 6 cm + 1 cm each side
    beside = _image_grasp(picture, [p[0] + 0.11, p[1], 0.0], x_axis, 0.08, 0.02)  # on the table, 11 cm off
    along = _image_grasp(picture, [p[0], p[1], top], y_axis, 0.16, 0.02)  # 14 cm: wider than the 12 cm gripper
    v = judge(cell, data, picture, mask, _concat([across, beside, along]), np.random.default_rng(1))
    assert v["labels"] > 0
    assert v["rectangle"] == [True, False, False]
    assert v["holds"] == [True, False, False]


def test_confusion_counts_and_ratios():
    from graspkit.cell.rectcheck import confusion

    c = confusion([True, True, False, False, True], [True, False, True, False, True])
    assert (c["tp"], c["fp"], c["fn"], c["tn"], c["n"]) == (2, 1, 1, 1, 5)
    assert c["agreement"] == 0.6 and c["precision"] == round(2 / 3, 4) and c["recall"] == round(2 / 3, 4)
    none = confusion([False, False], [False, True])
    assert none["precision"] is None and none["recall"] == 0.0 and none["agreement"] == 0.5
    with pytest.raises(ValueError, match="2 predictions for 1 outcomes"):
        confusion([True, False], [True])


@pytest.mark.slow
def test_run_summary_block_agrees_with_the_trial_records(tmp_path):
    from graspkit.cell.rectcheck import confusion

    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["cell", "run", "--scenario", "tabletop", "--trials", "1", "--seed", "3",
                                 "--objects", "carton,005_tomato_soup_can", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    block = json.loads(r.stdout)["rect_vs_physics"]
    assert json.loads((out / "summary.json").read_text())["rect_vs_physics"] == block
    lines = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    executed = [t for t in lines if t["rank"] is not None]
    assert block["executed"] == len(executed) and len(executed) >= 1
    for t in lines:
        assert len(t["rect"]["rectangle"]) == len(t["rect"]["holds"]) >= 1
        if t["rank"] is None:
            assert t["rectangle_ok"] is None and t["holds_ok"] is None
        else:
            assert t["rectangle_ok"] == t["rect"]["rectangle"][t["rank"]]
            assert t["holds_ok"] == t["rect"]["holds"][t["rank"]]
    assert block["gripper"]["mu"] == 0.4 and block["gripper"]["max_opening"] == 0.12  # the simulator's judges
    assert "Rectangle metric and holds-check vs physics" in (out / "index.html").read_text()
    held = [t["held"] for t in executed]
    for judge, key in (("rectangle", "rectangle_ok"), ("holds", "holds_ok")):
        c = block[judge]
        assert c["tp"] + c["fp"] + c["fn"] + c["tn"] == len(executed)
        assert c == confusion([t[key] for t in executed], held)


@pytest.mark.slow
def test_judging_leaves_the_trial_unchanged():
    from graspkit.cell.tabletop import TabletopCell, run_trial
    from graspkit.models.registry import load

    predictor = load("grasp-default", device="cpu", threads=1)
    tc = TabletopCell("carton", 0, seed=3)
    try:
        a = run_trial(tc, predictor, 3, 0, 0, rect=True)
        b = run_trial(tc, predictor, 3, 0, 0, rect=False)
    finally:
        tc.close()
    assert a.rect and not b.rect and b.rectangle_ok is None
    assert a.grasp == b.grasp and a.rise_m == b.rise_m and a.held == b.held and a.execution_s == b.execution_s


@pytest.mark.parametrize("name", ["bottle", "005_tomato_soup_can"])
def test_collision_mesh_of_a_bottle_and_a_ycb_hull_where_they_lie(name):
    """A bottle's two cylinders meshed, and a YCB mesh's convex hull: outward (positive signed
    volume), resting on the table, as tall and as wide as the object's own description says."""
    from graspkit.cell.objects import object_spec
    from graspkit.cell.rectcheck import object_mesh
    from graspkit.cell.world import PICK_CENTRE, build_cell, place_object
    from graspkit.sim.tabletop import load_ycb

    spec = object_spec(name, np.random.default_rng(5))
    cell = build_cell(spec)
    data = cell.new_data()
    place_object(cell, data, float(PICK_CENTRE[0]), float(PICK_CENTRE[1]), 0.7, settle_s=0.3)
    v, f = object_mesh(cell, data)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() > 0
    assert abs(v[:, 2].min()) < 2e-3
    if name == "bottle":
        body, neck = spec.parts
        height = 2 * body.size[1] + 2 * neck.size[1]
        width = 2 * body.size[0]
    else:
        raw, _ = load_ycb(name)  # the scanned STL, standing as scanned
        height = float(np.ptp(raw[:, 2]))
        width = float(np.ptp(raw[:, 0]))  # a can: its diameter
    assert float(np.ptp(v[:, 2])) == pytest.approx(height, abs=2e-3)
    # both are round: as wide along world x and y, turned by any yaw
    assert float(np.ptp(v[:, 0])) == pytest.approx(width, abs=3e-3)
    assert float(np.ptp(v[:, 1])) == pytest.approx(width, abs=3e-3)
    # and where MuJoCo puts the object: its geoms' world centres lie inside the mesh's bounds
    for g in cell.object_geoms:
        assert np.all(data.geom_xpos[g] >= v.min(0) - 1e-6) and np.all(data.geom_xpos[g] <= v.max(0) + 1e-6)


def _box(half) -> object:
    from graspkit.cell.objects import ObjectSpec, Primitive

    return ObjectSpec("carton", 0.2, (0.6, 0.45, 0.3, 1.0), parts=(Primitive("box", half, (0, 0, half[2]), 0.2),),
                      source="procedural")


def test_the_labeller_with_the_2f85_finds_top_grasps_only_where_its_stroke_spans_the_object():
    from graspkit.cell.rectcheck import cell_gripper, top_grasps_of
    from graspkit.sim.tabletop import Gripper

    g = cell_gripper()
    assert 0.082 < g.max_opening < 0.085 and g.jaw_sizes == (0.022,)  # the 85.4 mm stroke less the IK's 2 mm
    narrow = top_grasps_of(_box((0.03, 0.07, 0.04)), n_centres=300)  # 6 cm across: fits
    assert narrow["labels"] > 0 and 0.06 <= narrow["opening"] <= g.max_opening
    wide = _box((0.045, 0.06, 0.02))  # 9 x 12 cm, 4 cm tall: no horizontal chord under 9 cm
    assert top_grasps_of(wide, n_centres=300)["labels"] == 0
    assert top_grasps_of(wide, n_centres=300, gripper=Gripper())["labels"] > 0  # the simulator's 12 cm jaws span it


def test_the_default_tabletop_set_is_the_first_less_the_objects_no_top_grasp_fits():
    from graspkit.cell.objects import DEFAULT_TABLETOP, FIRST_TABLETOP, NO_TOP_GRASP
    from graspkit.cell.rectcheck import top_grasps_of

    assert len(DEFAULT_TABLETOP) >= 20  # issue 16: at least 20 YCB objects
    assert set(DEFAULT_TABLETOP) | set(NO_TOP_GRASP) == set(FIRST_TABLETOP)
    for name in NO_TOP_GRASP:  # the 85 mm tuna can, the 90 mm pudding box lying flat
        assert top_grasps_of(name, n_centres=500)["labels"] == 0, name
    for name in DEFAULT_TABLETOP:  # the mug by its wall, the scissors by a blade
        assert top_grasps_of(name, n_centres=500)["labels"] > 0, name
