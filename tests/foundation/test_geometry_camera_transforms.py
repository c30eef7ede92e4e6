"""Cameras, rigid transforms, scanner coordinates and the image -> robot grasp, by hand and round trip."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspkit.geometry import (Grasps, PinholeCamera, apply_transform, cartesian_to_spherical, compose,
                               image_to_robot_grasps, invert_transform, make_transform, rotate_vectors,
                               spherical_to_cartesian, transform_from_euler)

CAM = PinholeCamera(fx=500.0, fy=400.0, cx=320.0, cy=240.0, width=640, height=480)


def test_deproject_by_hand_and_round_trip(rng=np.random.default_rng(0)):
    p = CAM.deproject([820.0], [40.0], [2.0])
    np.testing.assert_allclose(p, [[2.0, -1.0, 2.0]])  # (820-320)/500*2, (40-240)/400*2
    x, y, z = rng.uniform(0, 640, 100), rng.uniform(0, 480, 100), rng.uniform(0.3, 3, 100)
    u, v = CAM.project(CAM.deproject(x, y, z))
    np.testing.assert_allclose(u, x)
    np.testing.assert_allclose(v, y)


def test_depth_to_points_plane_and_holes():
    cam = PinholeCamera(fx=10.0, fy=10.0, cx=1.5, cy=1.0, width=4, height=3)
    depth = np.full((3, 4), 2.0)
    depth[0, 0] = 0.0
    depth[2, 3] = np.nan
    pts = cam.depth_to_points(depth)
    assert pts.shape == (10, 3)
    np.testing.assert_allclose(pts[:, 2], 2.0)
    np.testing.assert_allclose(pts[0], [(1 - 1.5) / 10 * 2, (0 - 1.0) / 10 * 2, 2.0])  # pixel (x=1, y=0)
    org = cam.depth_to_points(depth, organised=True)
    assert org.shape == (3, 4, 3) and np.isnan(org[0, 0]).all() and np.isnan(org[2, 3]).all()
    with pytest.raises(ValueError, match=r"depth: expected shape \(3, 4\)"):
        cam.depth_to_points(np.zeros((4, 3)))


def test_camera_from_fov_and_scaled():
    cam = PinholeCamera.from_fov(90.0, 200, 100)
    assert cam.fy == pytest.approx(50.0)  # tan(45 deg) = 1: half the height
    half = cam.scaled(0.5)
    # the same ray through the image's right edge in both
    assert (half.width - 0.5 - half.cx) / half.fx == pytest.approx((cam.width - 0.5 - cam.cx) / cam.fx)


def test_camera_errors():
    with pytest.raises(ValueError, match="focal lengths must be > 0"):
        PinholeCamera(fx=0, fy=1, cx=0, cy=0, width=2, height=2)
    with pytest.raises(ValueError, match="behind the camera"):
        CAM.project([[0.0, 0.0, -1.0]])


def test_transforms_by_hand():
    T = make_transform(Rotation.from_euler("z", 90, degrees=True).as_matrix(), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(apply_transform(T, [1.0, 0.0, 0.0]), [1.0, 3.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(rotate_vectors(T, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(compose(T, invert_transform(T)), np.eye(4), atol=1e-12)


def test_compose_equals_sequential_application(rng=np.random.default_rng(4)):
    Ta = transform_from_euler("xyz", rng.uniform(-3, 3, 3), rng.normal(size=3))
    Tb = transform_from_euler("zyx", rng.uniform(-3, 3, 3), rng.normal(size=3))
    p = rng.normal(size=(20, 3))
    np.testing.assert_allclose(apply_transform(compose(Ta, Tb), p), apply_transform(Ta, apply_transform(Tb, p)))
    # invert via numpy's general inverse as an independent check
    np.testing.assert_allclose(invert_transform(Ta), np.linalg.inv(Ta), atol=1e-12)


@pytest.mark.parametrize("T, message", [
    (np.diag([2.0, 1.0, 1.0, 1.0]), "not a rotation"),
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "not a rotation"),
    (np.eye(3), r"expected shape \(4, 4\)"),
    (np.full((4, 4), np.nan), "finite"),
    (np.vstack([np.eye(4)[:3], [1.0, 0, 0, 1]]), "last row"),
])
def test_transform_rejects_bad_input(T, message):
    with pytest.raises(ValueError, match=message):
        invert_transform(T)
    with pytest.raises(ValueError, match=r"points: expected shape \(\.\.\., 3\)"):
        apply_transform(np.eye(4), np.zeros((5, 2)))


def test_spherical_by_hand_and_round_trip(rng=np.random.default_rng(5)):
    np.testing.assert_allclose(spherical_to_cartesian(1000.0, 90.0, 0.0), [0.0, 1000.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(spherical_to_cartesian(2000.0, 0.0, 30.0), [2000 * np.cos(np.pi / 6), 0, 1000.0])
    r, yaw, pitch = rng.uniform(100, 8000, 50), rng.uniform(30, 109, 50), rng.uniform(-30, 30, 50)
    back = cartesian_to_spherical(spherical_to_cartesian(r, yaw, pitch))
    for a, b in zip(back, (r, yaw, pitch)):
        np.testing.assert_allclose(a, b)


# camera 0.8 m above the robot origin offset by 0.4 m in x, looking straight down
T_ROBOT_CAMERA = transform_from_euler("x", [180.0], translation=[0.4, 0.0, 0.8], degrees=True)


def test_image_to_robot_top_down_by_hand():
    depth = np.full((CAM.height, CAM.width), 0.75)
    g = Grasps.from_arrays(x=[320.0, 320.0, 420.0], y=[240.0, 240.0, 240.0], angle=[0.0, np.pi / 2, 0.0],
                           opening=[50.0, 50.0, 50.0], jaw=[10.0, 10.0, 10.0], quality=[0.9, 0.8, 0.7])
    r = image_to_robot_grasps(g, depth, CAM, T_ROBOT_CAMERA)
    # principal point at 0.75 m depth: 5 cm above the table, under the camera
    np.testing.assert_allclose(r.position[0], [0.4, 0.0, 0.05], atol=1e-12)
    # 100 px right of centre at 0.75 m: x_cam = 100/500*0.75 = 0.15 m; camera x = robot x here
    np.testing.assert_allclose(r.position[2], [0.55, 0.0, 0.05], atol=1e-12)
    np.testing.assert_allclose(r.approach[0], [0.0, 0.0, -1.0], atol=1e-12)
    # image angle 0 closes along camera x = robot x; image angle 90 deg (up the screen, camera -y)
    # is robot +y after the 180 deg roll
    np.testing.assert_allclose(np.abs(r.closing[0]), [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(r.closing[1], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(r.yaw[:2], [0.0, np.pi / 2], atol=1e-12)
    assert r.opening[0] == pytest.approx(50 / 500 * 0.75)  # along x: fx
    assert r.opening[1] == pytest.approx(50 / 400 * 0.75)  # along y: fy
    np.testing.assert_allclose(r.quality, [0.9, 0.8, 0.7])
    R = r.rotation()
    np.testing.assert_allclose(R[0] @ R[0].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R[0]) == pytest.approx(1.0)


def test_image_to_robot_errors():
    depth = np.full((CAM.height, CAM.width), 0.75)
    depth[100, 100] = 0.0
    g = Grasps.from_arrays(x=[100.0], y=[100.0], angle=[0.0], opening=[10.0], jaw=[5.0])
    with pytest.raises(ValueError, match="has no depth"):
        image_to_robot_grasps(g, depth, CAM, T_ROBOT_CAMERA)
    out = Grasps.from_arrays(x=[700.0], y=[100.0], angle=[0.0], opening=[10.0], jaw=[5.0])
    with pytest.raises(ValueError, match="outside the 640x480 image"):
        image_to_robot_grasps(out, depth, CAM, T_ROBOT_CAMERA)
    with pytest.raises(ValueError, match="to match the camera"):
        image_to_robot_grasps(g, depth[:10], CAM, T_ROBOT_CAMERA)
