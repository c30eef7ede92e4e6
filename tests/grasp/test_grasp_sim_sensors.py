"""The real-sensor options of the tabletop simulator (graspkit.sim.depth_sensors), each against an
analytic expectation: projector shadows, disparity steps and speckle, see-through, dark and
grazing surfaces, the range limit, distance-from-camera depth and Cornell's inpainting."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from graspkit.geometry import PinholeCamera
from graspkit.sim.depth_sensors import (RGBVariation, StructuredLight, depth_behind, inpaint_depth,
                                        projector_shadow, structured_light_depth, vary_rgb)
from graspkit.sim.raycast import MeshScene, camera_looking_at
from graspkit.sim.tabletop import SceneConfig, render_scene, table_mesh

F = 500.0
CAM = PinholeCamera(fx=F, fy=F, cx=99.5, cy=99.5, width=200, height=200)
# every random effect off: what is left is the geometry and the disparity steps
QUIET = StructuredLight(baseline_m=(0.075, 0.075), speckle_px=(0.0, 0.0), dark_luminance=(0.0, 0.0),
                        shiny_probability=0.0, transparent_probability=0.0, grazing_cos=0.0, edge_hole_share=0.0,
                        fattening_px=(0, 0), inpaint_probability=0.0, range_probability=0.0, min_range_m=0.0)


def _box(half: float, height: float):
    from graspkit.sim.container import oriented_box_mesh

    return oriented_box_mesh((0.0, 0.0, height / 2), (2 * half, 2 * half, height), np.eye(3))


def _scene(with_box: bool = True, z: float = 1.0):
    scene = MeshScene()
    scene.add(*table_mesh())
    box = scene.add(*_box(0.05, 0.1)) if with_box else -1
    T = camera_looking_at((0.0, 0.0, z), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))  # camera x = world x
    return scene, box, T, scene.render_pinhole(CAM, T)


def _points(render, T):
    ys, xs = np.mgrid[0:CAM.height, 0:CAM.width]
    rays = np.stack([(xs - CAM.cx) / F, (ys - CAM.cy) / F, np.ones(xs.shape)], axis=-1)
    return T[:3, 3] + (rays * render.depth[..., None]) @ T[:3, :3].T, rays


def test_projector_shadow_is_the_band_the_geometry_predicts():
    """A 10 cm box (5 cm half side) under a camera 1 m up, projector 7.5 cm along +x: the floor is
    shadowed for x in (0.075 - 0.125 / 0.9, -0.05) = (-0.0639, -0.05) on the far side, nowhere else."""
    scene, box, T, r = _scene()
    pts, _ = _points(r, T)
    valid = r.ids >= 0
    shadow = projector_shadow(scene, pts, valid, T[:3, 3] + np.array([0.075, 0.0, 0.0]))
    row = shadow[100]
    x = pts[100, :, 0]
    lo, hi = 0.075 - 0.125 / 0.9, -0.05
    px = 1.0 / F
    assert np.all((x[row] > lo - 1.5 * px) & (x[row] < hi + 1.5 * px))
    assert row[(x > lo + 1.5 * px) & (x < hi - 1.5 * px)].all()
    assert not shadow[:, x > 0].any() and not shadow[r.ids == box].any()


def test_disparity_steps_grow_with_z_squared():
    scene, _, _, _ = _scene(with_box=False)
    fb = 580.0 * 0.075
    T = camera_looking_at((0.0, -0.9, 0.9), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))  # tilted: z from ~1 to ~1.5
    r = scene.render_pinhole(CAM, T)
    out, drawn = structured_light_depth(QUIET, scene, r, CAM, T, np.full((200, 200, 3), 200.0),
                                        np.zeros((200, 200), bool), np.random.default_rng(0))
    d = out[out > 0].astype(np.float64)
    steps = fb / d / 0.125
    assert np.abs(steps - np.round(steps)).max() < 1e-3   # every depth is f b / (k / 8)
    levels = np.unique(np.round(d, 6))
    gaps = np.diff(levels)
    mid = levels[:-1]
    expected = mid ** 2 * 0.125 / fb                       # dz = z^2 * step / (f b), to first order
    assert np.allclose(gaps, expected, rtol=0.05)
    assert drawn["inpainted"] is False and drawn["range"] is False


def test_speckle_gives_the_depth_noise_of_its_disparity_sigma():
    scene, _, T, r = _scene(with_box=False)
    sl = replace(QUIET, speckle_px=(0.1, 0.1), subpixel=0.0)
    out, _ = structured_light_depth(sl, scene, r, CAM, T, np.full((200, 200, 3), 200.0), np.zeros((200, 200), bool),
                                    np.random.default_rng(1))
    fb = 580.0 * 0.075
    # sigma_z = z^2 sigma_d / (f b), the noise being 0.8 block + 0.6 white (total variance 1)
    err = out[20:-20, 20:-20] - 1.0
    assert abs(err.std() - 0.1 / fb) < 0.15 * 0.1 / fb
    assert abs(err.mean()) < 0.2 * 0.1 / fb


def test_see_through_object_shows_the_table_behind_and_loses_its_outline():
    scene, box, T, r = _scene()
    mask = r.ids == box
    behind = depth_behind(scene, CAM, T, mask, box)
    assert np.allclose(behind[mask], 1.0, atol=1e-4)        # the table at z = 1 behind the box
    sl = replace(QUIET, transparent_probability=1.0)
    out, drawn = structured_light_depth(sl, scene, r, CAM, T, np.full((200, 200, 3), 200.0), mask,
                                        np.random.default_rng(2), see_through=box)
    inner = mask & (out > 0)
    assert drawn["transparent"] and inner.sum() > 0.5 * mask.sum()
    assert np.abs(out[inner] - 1.0).max() < 0.01            # not the box top at 0.9
    import cv2
    outline = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).astype(bool)
    assert not (out[outline] > 0).any()


def test_dark_grazing_and_too_near_surfaces_have_no_depth():
    scene, box, T, r = _scene()
    white = np.full((200, 200, 3), 200.0)
    dark = np.where((r.ids == box)[..., None], 5.0, white)
    out, _ = structured_light_depth(replace(QUIET, dark_luminance=(30.0, 30.0), dark_hole_share=1.0), scene, r, CAM, T,
                                    dark, r.ids == box, np.random.default_rng(3))
    assert not (out[r.ids == box] > 0).any() and (out[r.ids == 0] > 0).mean() > 0.9
    near, _ = structured_light_depth(replace(QUIET, min_range_m=0.95), scene, r, CAM, T, white, r.ids == box,
                                     np.random.default_rng(4))
    assert not (near[r.ids == box] > 0).any()               # the box top at 0.9 m is nearer than 0.95
    T2 = camera_looking_at((0.0, -2.0, 0.25), (0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0))  # the floor at 70-83 degrees
    r2 = scene.render_pinhole(CAM, T2)
    graze, _ = structured_light_depth(replace(QUIET, grazing_cos=0.2), scene, r2, CAM, T2, white, r2.ids == box,
                                      np.random.default_rng(5))
    pts, _ = _points(r2, T2)
    ray = pts - T2[:3, 3]
    with np.errstate(invalid="ignore"):  # no-hit pixels have a zero ray
        cos_floor = np.abs(ray[..., 2]) / np.linalg.norm(ray, axis=-1)   # |n . v| for the floor's normal z
    floor = r2.ids == 0
    assert floor[cos_floor < 0.19].sum() > 1000 and not (graze[floor & (cos_floor < 0.19)] > 0).any()
    assert (graze[floor & (cos_floor > 0.21)] > 0).mean() > 0.9
    assert (graze[r2.ids == box] > 0).any()                  # the box's face, seen head on


def test_range_depth_and_inpainting_as_cornell_made_them():
    scene, box, T, r = _scene()
    white = np.full((200, 200, 3), 200.0)
    z, _ = structured_light_depth(replace(QUIET, subpixel=0.0), scene, r, CAM, T, white, r.ids == box,
                                  np.random.default_rng(6))
    rng_d, drawn = structured_light_depth(replace(QUIET, subpixel=0.0, range_probability=1.0), scene, r, CAM, T,
                                          white, r.ids == box, np.random.default_rng(6))
    _, rays = _points(r, T)
    ok = z > 0
    assert drawn["range"] and np.allclose(rng_d[ok], (z * np.linalg.norm(rays, axis=-1))[ok], rtol=1e-5)
    filled, drawn = structured_light_depth(replace(QUIET, subpixel=0.0, inpaint_probability=1.0), scene, r, CAM, T,
                                           white, r.ids == box, np.random.default_rng(6))
    assert drawn["inpainted"] and (filled > 0).all()
    # the projector's shadow band on the floor is filled with depth between the box top and the floor
    assert (~ok).sum() > 100
    assert filled[~ok].min() >= 0.9 - 1e-3 and filled[~ok].max() <= 1.0 + 1e-3
    plane = np.full((50, 50), 0.8, np.float32)
    plane[20:30, 20:30] = 0.0
    assert np.allclose(inpaint_depth(plane), 0.8, atol=1e-4)


def test_rgb_variation_adds_noise_that_grows_with_intensity():
    cfg = RGBVariation(light_tint=0.0, second_light=(0.0, 0.0), vignetting=(0.0, 0.0), shot_noise=(1.0, 1.0),
                       read_noise=(0.0, 0.0))
    flat = np.concatenate([np.full((100, 100, 3), 25.0), np.full((100, 100, 3), 225.0)], axis=0)
    out = vary_rgb(flat, np.zeros((200, 100)), cfg, np.random.default_rng(7))
    assert abs((out[:100] - 25).std() - 5.0) < 0.3 and abs((out[100:] - 225).std() - 15.0) < 0.6


def test_options_are_checked():
    with pytest.raises(ValueError, match="baseline_m"):
        StructuredLight(baseline_m=(0.1, 0.05))
    with pytest.raises(ValueError, match="inpaint_probability"):
        StructuredLight(inpaint_probability=1.5)
    with pytest.raises(ValueError, match="sensor"):
        SceneConfig(sensor="lidar")
    with pytest.raises(ValueError, match="unknown options"):
        StructuredLight.from_dict({"baseline": 0.1})
    assert StructuredLight.from_dict(StructuredLight().to_dict()) == StructuredLight()


def test_simulated_scene_keeps_its_object_and_grasps_with_the_real_sensor():
    for i in range(4):
        a = render_scene(i, 5, SceneConfig(size=96))
        b = render_scene(i, 5, SceneConfig(size=96, sensor="structured-light", rgb="varied"))
        assert a.object_id == b.object_id
        same_view = np.array_equal(a.perfect_depth, b.perfect_depth)  # not moved back for the range limit
        if same_view:
            assert np.array_equal(a.grasps.x, b.grasps.x) and np.array_equal(a.mask, b.mask)
            assert not np.array_equal(a.stereo_depth, b.stereo_depth) and not np.array_equal(a.rgb, b.rgb)
        again = render_scene(i, 5, SceneConfig(size=96, sensor="structured-light", rgb="varied"))
        assert np.array_equal(again.stereo_depth, b.stereo_depth) and np.array_equal(again.rgb, b.rgb)


def test_cli_simulate_with_the_real_sensor_records_it_and_views_render_again(tmp_path):
    from typer.testing import CliRunner

    from graspkit.cli.main import app
    from graspkit.io.jacquard import find_jacquard, read_jacquard
    from graspkit.sim.tabletop import view_scene

    r = CliRunner().invoke(app, ["--seed", "2", "grasp", "simulate", "--n", "2", "--size", "64", "--sensor",
                                 "structured-light", "--rgb", "varied", "--out", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    sim = json.loads((tmp_path / "simulation.json").read_text())
    assert sim["sensor"] == "structured-light" and sim["rgb"] == "varied"
    files = find_jacquard(tmp_path)[0]
    s = read_jacquard(files, depth="stereo")
    scene = view_scene(files.folder, s.name, s.rgb)
    assert np.allclose(scene.stereo_depth, s.depth, atol=1e-6)
    bad = CliRunner().invoke(app, ["grasp", "simulate", "--n", "1", "--sensor", "lidar", "--out", str(tmp_path / "x")])
    assert bad.exit_code != 0 and "sensor" in bad.output and "Traceback" not in bad.output
