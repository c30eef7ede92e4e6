"""From an image grasp to a grasp the robot can execute (paper 004, ``G_r = T_rc(T_ic(G_i))``).

``T_ic`` lifts the image grasp into the camera frame with the depth at its centre and the
intrinsics; ``T_rc`` (``T_robot_camera``) carries it into the robot frame. The gripper approaches
along the camera's viewing ray through the grasp centre and closes along the image closing
direction, so a top-down camera yields a top-down grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.geometry.camera import PinholeCamera
from graspkit.geometry.grasp import Grasps
from graspkit.geometry.transforms import apply_transform, check_rigid, rotate_vectors


@dataclass(frozen=True)
class RobotGrasps:
    """``N`` grasps in the robot frame (metres, radians).

    - ``position`` ``(N, 3)``: the point between the jaws;
    - ``approach`` ``(N, 3)``: unit vector the gripper moves along to reach the object;
    - ``closing`` ``(N, 3)``: unit vector from one jaw to the other, orthogonal to ``approach``;
    - ``yaw`` ``(N,)``: angle of ``closing`` in the robot's x-y plane, wrapped to ``(-pi/2, pi/2]``;
    - ``opening`` ``(N,)``: jaw distance in metres; ``quality`` ``(N,)`` as predicted.
    """

    position: np.ndarray
    approach: np.ndarray
    closing: np.ndarray
    yaw: np.ndarray
    opening: np.ndarray
    quality: np.ndarray

    def rotation(self) -> np.ndarray:
        """Gripper orientations ``(N, 3, 3)``: columns = closing axis, approach x closing, approach."""
        y = np.cross(self.approach, self.closing)
        return np.stack([self.closing, y, self.approach], axis=-1)

    def to_records(self) -> list[dict]:
        return [dict(position=self.position[i].tolist(), approach=self.approach[i].tolist(),
                     closing=self.closing[i].tolist(), yaw=float(self.yaw[i]),
                     opening=float(self.opening[i]), quality=float(self.quality[i]))
                for i in range(len(self.yaw))]


def image_to_robot_grasps(grasps: Grasps, depth, camera: PinholeCamera,
                          T_robot_camera=None) -> RobotGrasps:
    """Lift image grasps with a depth image ``(H, W)`` (metres) into the robot frame.

    The depth at each grasp centre is read at the nearest pixel; a grasp whose centre has no depth
    (0, NaN, or outside the image) raises, since guessing a height would send the robot astray.
    """
    from graspkit.geometry.grasp import wrap_angle

    T = np.eye(4) if T_robot_camera is None else check_rigid(T_robot_camera, "T_robot_camera")
    d = np.asarray(depth, dtype=np.float64)
    if d.shape != (camera.height, camera.width):
        raise ValueError(f"depth: expected shape ({camera.height}, {camera.width}) to match the camera, got {d.shape}")
    col = np.rint(grasps.x).astype(int)
    row = np.rint(grasps.y).astype(int)
    inside = (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
    if not np.all(inside):
        i = int(np.argmin(inside))
        raise ValueError(f"grasp {i} centre ({grasps.x[i]:.1f}, {grasps.y[i]:.1f}) lies outside the "
                         f"{camera.width}x{camera.height} image")
    z = d[row, col]
    bad = ~(np.isfinite(z) & (z > 0))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(f"grasp {i} centre ({grasps.x[i]:.1f}, {grasps.y[i]:.1f}) has no depth ({z[i]})")

    centre_c = camera.deproject(grasps.x, grasps.y, z)
    ja, jb = grasps.jaw_points()
    jaw_a = camera.deproject(ja[:, 0], ja[:, 1], z)
    jaw_b = camera.deproject(jb[:, 0], jb[:, 1], z)
    approach_c = centre_c / np.linalg.norm(centre_c, axis=1, keepdims=True)
    closing_c = jaw_b - jaw_a
    # keep the closing axis orthogonal to the approach (the jaws close across the viewing ray)
    closing_c -= np.sum(closing_c * approach_c, axis=1, keepdims=True) * approach_c
    closing_c /= np.linalg.norm(closing_c, axis=1, keepdims=True)

    position = apply_transform(T, centre_c)
    approach = rotate_vectors(T, approach_c)
    closing = rotate_vectors(T, closing_c)
    yaw = wrap_angle(np.arctan2(closing[:, 1], closing[:, 0]))
    return RobotGrasps(position=position, approach=approach, closing=closing, yaw=yaw,
                       opening=np.linalg.norm(jaw_b - jaw_a, axis=1), quality=grasps.quality.copy())
