"""The RGB-D camera: MuJoCo's depth in metres as z-depth (a flat table reads the camera's height in
every pixel, corners included), pixels deprojected back onto the world, and the stereo sensor model."""

from __future__ import annotations

import numpy as np
import pytest

import graspkit.cell  # noqa: F401

pytest.importorskip("mujoco")

from graspkit.cell.camera import CameraRig  # noqa: E402
from graspkit.cell.objects import object_spec  # noqa: E402
from graspkit.cell.world import CAMERA_HEIGHT, PICK_CENTRE, build_cell, place_object  # noqa: E402


@pytest.fixture(scope="module")
def carton_picture():
    rng = np.random.default_rng(5)
    cell = build_cell(object_spec("carton", rng), image_size=96)
    d = cell.new_data()
    place_object(cell, d, float(PICK_CENTRE[0]), float(PICK_CENTRE[1]), 0.4)
    rig = CameraRig(cell.model, cell.camera, size=96)
    try:
        return cell, d, rig.render(d), rig.render(d, np.random.default_rng(1))
    finally:
        rig.close()


def test_depth_is_z_depth_in_metres(carton_picture):
    cell, d, perfect, _ = carton_picture
    z = perfect.perfect_depth
    corners = [z[0, 0], z[0, -1], z[-1, 0], z[-1, -1]]
    assert np.allclose(corners, CAMERA_HEIGHT, atol=2e-3)  # the table at z = 0, not the ray length
    # the carton's top, seen at the image centre, at its true height
    box = cell.obj.parts[0]
    top = d.xpos[cell.object_body][2] + box.pos[2] + box.size[2]  # body frame at its base
    assert CAMERA_HEIGHT - z[48, 48] == pytest.approx(top, abs=3e-3)


def test_pixels_deproject_onto_the_world(carton_picture):
    _, _, pic, _ = carton_picture
    pts = pic.camera.depth_to_points(pic.perfect_depth)
    world = pts @ pic.T_world_camera[:3, :3].T + pic.T_world_camera[:3, 3]
    table = world[world[:, 2] < 0.005]
    assert len(table) > 0.3 * len(world) and np.abs(table[:, 2]).max() < 2e-3
    # the image's centre column runs along world y, row 0 at larger y (camera above, image "up" = +y)
    assert world[:, 1].max() > PICK_CENTRE[1] + 0.1 and world[:, 1].min() < PICK_CENTRE[1] - 0.1


def test_sensor_model_adds_noise_and_holes(carton_picture):
    _, _, perfect, noisy = carton_picture
    valid = noisy.depth > 0
    assert 0.0 < 1 - valid.mean() < 0.5  # some holes, mostly data
    err = np.abs(noisy.depth[valid] - perfect.perfect_depth[valid])
    assert 0 < np.median(err) < 0.005
    assert noisy.rgb.shape == (96, 96, 3) and noisy.rgb.std() > 5
