"""The conveyor scenario (paper 002's cell, graspkit.cell.conveyor): the parts' geometry and masses,
the camera's pixel-to-belt projection, tracking on a moving belt, the tracking motion, and one run
through the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import graspkit.cell  # noqa: F401  (headless OpenGL before MuJoCo)
from graspkit.cell import conveyor as cv
from graspkit.cli.main import app
from graspkit.sim.conveyor import OBJECT_TYPES, object_shape

mujoco = pytest.importorskip("mujoco")


def _signed_volume(v: np.ndarray, t: np.ndarray) -> float:
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@pytest.mark.parametrize("kind", OBJECT_TYPES)
def test_a_part_is_its_footprint_extruded_with_its_holes(kind):
    shape, _ = object_shape(kind)
    h = cv.THICKNESS[kind]
    v, t = cv._prism(shape, h)
    # a closed, outward mesh: its volume is the footprint's area (holes out, shapely) times the thickness
    assert _signed_volume(v, t) == pytest.approx(shape.area * 1e-6 * h, rel=1e-6)
    assert v[:, 2].min() == 0.0 and v[:, 2].max() == h


def test_the_parts_masses_and_collision_pieces():
    parts = [cv.Part(k, -1.0 - 0.2 * i, cv.BELT_Y, 0.0, (0.0, 0.0)) for i, k in enumerate(OBJECT_TYPES)]
    cell = cv.build_conveyor_cell(parts)
    for k, part in enumerate(parts):
        shape, _ = object_shape(part.type)
        mass = cv.DENSITY[part.type] * cv.THICKNESS[part.type] * shape.area * 1e-6
        assert cell.model.body_mass[cell.part_bodies[k]] == pytest.approx(mass, rel=1e-6)
    # the heaviest part weighs far less than the small cup holds
    from graspkit.cell.suction import force_limit

    heaviest = max(cell.model.body_mass[b] for b in cell.part_bodies)
    assert force_limit(cv.CUP) > 5 * heaviest * 9.81


def test_pieces_cover_the_footprint():
    from shapely.geometry import Point, box

    for kind in OBJECT_TYPES:
        shape, _ = object_shape(kind)
        cover = None
        for p in cv._pieces(kind):
            g = box(p[1] - p[3], p[2] - p[4], p[1] + p[3], p[2] + p[4]) if p[0] == "box" else Point(p[1], p[2]).buffer(p[3], 64)
            cover = g if cover is None else cover.union(g)
        solid = shape.buffer(0)
        # all of the part (holes filled) within 0.5 mm of the pieces; pieces no more than 12 % larger
        from shapely.geometry import Polygon

        filled = Polygon(solid.exterior)
        assert filled.difference(cover.buffer(0.5)).area < 1.0, kind
        assert cover.area < 1.12 * filled.area, kind


def test_a_pixel_maps_back_to_the_point_it_shows():
    from graspkit.geometry import PinholeCamera

    cam = PinholeCamera.from_fov(40.0, 288, 288)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down, image x = world x, image y = -world y
    T[:3, 3] = [-0.4, 0.45, 0.4]
    for world in ([-0.4, 0.45, 0.003], [-0.35, 0.5, 0.004], [-0.47, 0.39, 0.0]):
        pc = np.linalg.inv(T) @ np.r_[world, 1.0]
        u, v = cam.fx * pc[0] / pc[2] + cam.cx, cam.fy * pc[1] / pc[2] + cam.cy
        assert np.allclose(cv.pixel_on_plane(cam, T, u, v, world[2]), world, atol=1e-9)


def test_one_pixel_is_one_millimetre_on_the_belt():
    parts = [cv.Part("flange", -1.5, cv.BELT_Y, 0.0, (0.0, 0.0))]
    cell = cv.build_conveyor_cell(parts)
    d = cell.new_data()
    mujoco.mj_forward(cell.model, d)
    from graspkit.cell.camera import CameraRig

    rig = CameraRig(cell.model, cell.camera, size=cv.IMAGE)
    try:
        T = rig.pose(d)
        a = cv.pixel_on_plane(rig.intrinsics, T, 0, 143.5, 0.0)
        b = cv.pixel_on_plane(rig.intrinsics, T, 287, 143.5, 0.0)
        assert np.linalg.norm(b - a) == pytest.approx(0.287, abs=1e-6)  # 287 pixel steps = 287 mm
    finally:
        rig.close()


def test_points_on_a_moving_belt_join_one_track():
    eyes = cv.Eyes.__new__(cv.Eyes)
    eyes.tracks = []
    v = 0.05
    for i in range(4):  # the same part seen every half second, 2.5 cm further each time
        t = 0.5 * i
        tr = eyes._match(np.array([-0.5 + v * t, 0.45]), t, v)
        tr.points.append((t, -0.5 + v * t, 0.45, "clip" if i != 2 else "flange", 0.8))
    other = eyes._match(np.array([-0.5 + v * 2.0, 0.45 + 0.03]), 2.0, v)  # 3 cm across: another part
    assert len(eyes.tracks) == 2 and other is eyes.tracks[1] and not other.points
    only = eyes.tracks[0]
    assert len(only.points) == 4 and only.type == "clip"  # the commonest of its points' types
    assert np.allclose(only.at(3.0, v), [-0.5 + v * 3.0, 0.45])


def test_the_tracking_motion_moves_with_the_belt():
    from graspkit.cell.motion import Kinematics, top_down_rotation

    kin = Kinematics("suction")
    R = top_down_rotation(0.0)
    q0 = kin.inverse([0.0, cv.BELT_Y, 0.05], R)
    v = cv.BELT_SPEED

    def where(t):
        return np.array([0.0 + v * t, cv.BELT_Y])

    path = cv.tracking_path(kin, q0, 0.0, where, lambda t: 0.05 - 0.04 * min(1.0, t / 0.5), 1.0, R, blend=0.0)
    for t in (0.2, 0.5, 0.8, 1.0):
        p, Rt = kin.forward(path.sample(t))
        assert np.allclose(p[:2], where(t), atol=1.5e-3)  # IK's 1 mm, and the linear interpolation between steps
        assert p[2] == pytest.approx(0.05 - 0.04 * min(1.0, t / 0.5), abs=1.5e-3)
    # started 2 cm behind, the blend catches up over its time and then tracks
    q_late = kin.inverse([-0.02, cv.BELT_Y, 0.05], R)
    late = cv.tracking_path(kin, q_late, 0.0, where, lambda t: 0.05, 1.0, R, blend=0.5)
    assert np.allclose(kin.forward(late.sample(0.0))[0][:2], [-0.02, cv.BELT_Y], atol=1.5e-3)
    for t in (0.5, 1.0):
        assert np.allclose(kin.forward(late.sample(t))[0][:2], where(t), atol=1.5e-3)


@pytest.mark.slow
def test_cli_conveyor_run_sorts_its_parts(tmp_path):
    out = tmp_path / "conveyor"
    r = CliRunner().invoke(app, ["--quiet", "cell", "run", "--scenario", "conveyor", "--trials", "1", "--pile", "2",
                                 "--seed", "0", "--out", str(out), "--json", "--video"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    for key in ("scenario", "trials", "success_rate", "per_object", "localisation_mm", "type_accuracy",
                "perception_ms", "picks_per_hour_sim"):
        assert key in s
    parts = [json.loads(x) for x in (out / "parts.jsonl").read_text().splitlines()]
    attempts = [json.loads(x) for x in (out / "attempts.jsonl").read_text().splitlines()]
    assert s["scenario"] == "conveyor" and s["parts"] == len(parts) == 2
    assert s["successes"] == sum(p["success"] for p in parts)
    assert s["failures"] == {c: sum(p["cause"] == c for p in parts) for c in cv.CAUSES}
    for p in parts:  # a part lies in the bin of its type when, and only when, it succeeded
        assert p["success"] == (p["bin"] == p["type"]) and (p["cause"] is None) == p["success"]
    for a in attempts:  # each attempt's bin is the type the points job named (when it was carried)
        if a["bin"] is not None and a["cause"] is None:
            assert a["bin"] == a["type"] == a["part_type"]
    # both parts of this seed are seen, located within a few millimetres and sorted
    assert s["seen_rate"] == 1.0 and s["localisation_mm"]["max"] < 5.0 and s["success_rate"] == 1.0
    assert (out / "video.mp4").stat().st_size > 1000 and "Key frames" in (out / "index.html").read_text()


def test_conveyor_refuses_objects(tmp_path):
    r = CliRunner().invoke(app, ["cell", "run", "--scenario", "conveyor", "--objects", "carton", "--out",
                                 str(tmp_path / "x")])
    assert r.exit_code != 0 and "draws its parts" in r.output
