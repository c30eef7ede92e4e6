"""Collision shapes: the hull kept where it is true to the object, convex parts where it is not, and
in the physics the air of a concave object's hull is air again."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import graspkit.cell  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads)

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("coacd")

from graspkit.cell import collision, world  # noqa: E402
from graspkit.cell.objects import YCB_MASS_G, ObjectSpec, object_spec, ycb_dir  # noqa: E402
from graspkit.io.atomic import sha256_file  # noqa: E402

ARM, WIDTH, HEIGHT = 0.10, 0.02, 0.02  # an L of two 10 x 2 x 2 cm arms meeting at the origin


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)
    # outward-wound quads of the cube's corner numbering (bit 2: x, bit 1: y, bit 0: z)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return v, np.array(f)


def _l_shape() -> tuple[np.ndarray, np.ndarray]:
    """A closed L-shaped prism (no inner faces): its outline extruded, triangulated by hand."""
    outline = np.array([[0, 0], [ARM, 0], [ARM, WIDTH], [WIDTH, WIDTH], [WIDTH, ARM], [0, ARM]], float)
    n = len(outline)
    v = np.concatenate([np.c_[outline, np.zeros(n)], np.c_[outline, np.full(n, HEIGHT)]])
    bottom = [(0, 3, 1), (1, 3, 2), (0, 5, 3), (3, 5, 4)]  # two rectangles of the L, seen from below
    faces = [(a, b, c) for a, b, c in bottom] + [(a + n, c + n, b + n) for a, b, c in bottom]
    for i in range(n):  # the side walls, counter-clockwise outline -> outward
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    return v, np.array(faces)


def _write_stl(path: Path, v: np.ndarray, f: np.ndarray) -> Path:
    tri = v[f].astype(np.float32)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"], rec["v"] = n, tri
    with open(path, "wb") as fh:
        fh.write(b"graspkit test L".ljust(80, b"\0"))
        fh.write(np.uint32(len(f)).tobytes())
        fh.write(rec.tobytes())
    return path


def test_gap_is_nil_for_a_box_and_the_hypotenuse_distance_for_an_l():
    v, f = _box((0, 0, 0), (0.06, 0.04, 0.03))
    split, gap = collision.needs_parts(v, f)
    assert not split and gap < 1e-3
    v, f = _l_shape()
    split, gap = collision.needs_parts(v, f)
    # the hull's slanted face runs from (ARM, WIDTH) to (WIDTH, ARM); its middle stands
    # (ARM + WIDTH) / 2 - WIDTH = 4 cm from the inner corner along both axes: 5.66 cm off
    far = np.hypot((ARM + WIDTH) / 2 - WIDTH, (ARM + WIDTH) / 2 - WIDTH)
    assert split and 0.5 * far < gap <= far + 1e-3


def test_l_decomposes_into_convex_parts_of_its_own_volume():
    v, f = _l_shape()
    parts = collision.decompose(v, f)
    assert len(parts.vertices) >= 2
    true_volume = 2 * ARM * WIDTH * HEIGHT - WIDTH * WIDTH * HEIGHT
    hull_volume = float(parts.volumes().sum())
    assert hull_volume == pytest.approx(true_volume, rel=0.15)  # the hull of the L: 2.8x this
    for pv in parts.vertices:  # every part within the L's bounding box (no bloated parts)
        assert pv.min() > -2e-3 and pv[:, :2].max() < ARM + 2e-3


def test_parts_files_round_trip_and_bad_files_are_refused(tmp_path):
    v, f = _l_shape()
    parts = collision.decompose(v, f)
    p = tmp_path / "l.npz"
    collision.save_parts(p, parts, "abc")
    back = collision.load_parts(p, "abc")
    assert len(back.vertices) == len(parts.vertices)
    assert np.allclose(np.concatenate(back.vertices), np.concatenate(parts.vertices), atol=1e-6)
    assert collision.load_parts(p, "another mesh") is None
    assert [f.name for f in tmp_path.iterdir()] == ["l.npz"]  # written through a temporary file, renamed
    bad = tmp_path / "cut.npz"
    bad.write_bytes(p.read_bytes()[:200])
    with pytest.raises(ValueError, match="cut.npz"):
        collision.load_parts(bad)
    z = dict(np.load(p))
    z["vertex_counts"] = z["vertex_counts"] + 1
    np.savez(tmp_path / "counts.npz", **z)
    with pytest.raises(ValueError, match="counts.npz.*do not add up"):
        collision.load_parts(tmp_path / "counts.npz")
    z = dict(np.load(p))
    z["vertices"][0, 0] = np.nan
    np.savez(tmp_path / "nan.npz", **z)
    with pytest.raises(ValueError, match="nan.npz.*non-finite"):
        collision.load_parts(tmp_path / "nan.npz")


def test_shipped_manifest_covers_every_known_object_and_matches_the_installed_meshes():
    manifest = json.loads((collision.SHIPPED / collision.MANIFEST).read_text())
    assert set(manifest) == set(YCB_MASS_G)
    for name in ("011_banana", "025_mug", "037_scissors", "055_baseball", "004_sugar_box"):
        e = manifest[name]
        assert e["source_sha256"] == sha256_file(ycb_dir() / f"{name}.stl"), name
        assert (e["collision"] == "parts") == (e["gap_p99_mm"] > collision.GAP_LIMIT_M * 1e3)
    assert manifest["011_banana"]["collision"] == "parts" and manifest["055_baseball"]["collision"] == "hull"
    banana = collision.collision_parts("011_banana", ycb_dir() / "011_banana.stl")
    assert banana is not None and len(banana.vertices) == manifest["011_banana"]["parts"]


def _ball_in_the_notch(obj: ObjectSpec) -> float:
    """Height (m) at which a 1 cm ball, let go 5 cm above the L's notch, comes to rest on a table
    (the plane z = 0) beside the L, fixed there, with the cell's contact settings."""
    spec = mujoco.MjSpec()
    world._apply_contact(spec)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    world.add_object(spec, obj, pos=[0.0, 0.0, 0.0])
    ball = spec.worldbody.add_body(name="ball", pos=[0.045, 0.045, HEIGHT + 0.05])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], mass=0.01)
    m = spec.compile()
    d = mujoco.MjData(m)
    obj_dof = m.jnt_dofadr[m.body_jntadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")]]
    for _ in range(600):  # 1.2 s: the ball falls 5-7 cm and settles
        mujoco.mj_step(m, d)
        d.qvel[obj_dof:obj_dof + 6] = 0  # the L held where it lies
    return float(d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ball")][2])


def test_a_concave_mesh_not_in_the_manifest_is_decomposed_into_the_cache_and_its_notch_is_empty(
        tmp_path, monkeypatch):
    stl = _write_stl(tmp_path / "l_shape.stl", *_l_shape())
    monkeypatch.setenv("GRASPKIT_CACHE", str(tmp_path / "cache"))
    collision.collision_parts.cache_clear()
    obj = ObjectSpec("l_shape", 0.05, (0.5, 0.5, 0.5, 1.0), mesh_file=stl)
    parts = collision.collision_parts("l_shape", stl)
    assert parts is not None and list((tmp_path / "cache" / "collision").glob("l_shape-*.npz"))
    # the ball lands in the notch, on the table (its centre 1 cm up), not on the hull's top (3 cm)
    assert _ball_in_the_notch(obj) == pytest.approx(0.01, abs=3e-3)
    # the same L as one hull (what MuJoCo did with the bare mesh): the ball rests on the filled notch
    monkeypatch.setattr(collision, "collision_parts", lambda name, path: None)
    assert _ball_in_the_notch(obj) == pytest.approx(HEIGHT + 0.01, abs=3e-3)


def test_a_decomposed_ycb_object_keeps_its_mass_and_renders_its_true_mesh():
    banana = object_spec("011_banana", np.random.default_rng(0))
    cell = world.build_cell(banana)
    m = cell.model
    geoms = cell.object_geoms
    collide = [g for g in geoms if m.geom_contype[g] or m.geom_conaffinity[g]]
    seen = [g for g in geoms if not (m.geom_contype[g] or m.geom_conaffinity[g])]
    assert len(seen) == 1 and len(collide) >= 2
    assert all(m.geom_group[g] == 3 for g in collide) and m.geom_group[seen[0]] == 0
    assert m.body_mass[cell.object_body] == pytest.approx(YCB_MASS_G["011_banana"] / 1000, rel=1e-6)
    # a box keeps its single hull
    box = world.build_cell(dataclasses.replace(object_spec("004_sugar_box", np.random.default_rng(0))))
    assert len(box.object_geoms) == 1
