"""The geometry core: grasps and rectangles, cameras, rigid transforms, scanner coordinates.

Plain vectorised NumPy functions with shapes and units in their docstrings; the conventions are
written down once, in :mod:`graspkit.geometry.grasp` (image grasps), :mod:`.camera` (pinhole),
:mod:`.transforms` (``T_<to>_<from>``) and :mod:`.spherical` (container scans).
"""

from graspkit.geometry.camera import PinholeCamera
from graspkit.geometry.grasp import (
    ANGLE_THRESHOLD,
    IOU_THRESHOLD,
    Grasps,
    angle_difference,
    grasp_matches,
    rectangle_iou,
    top_grasp_correct,
    wrap_angle,
)
from graspkit.geometry.robot import RobotGrasps, image_to_robot_grasps
from graspkit.geometry.spherical import cartesian_to_spherical, spherical_to_cartesian
from graspkit.geometry.transforms import (
    apply_transform,
    check_rigid,
    compose,
    invert_transform,
    make_transform,
    rotate_vectors,
    transform_from_euler,
)

__all__ = [
    "ANGLE_THRESHOLD", "IOU_THRESHOLD", "Grasps", "PinholeCamera", "RobotGrasps",
    "angle_difference", "apply_transform", "cartesian_to_spherical", "check_rigid", "compose",
    "grasp_matches", "image_to_robot_grasps", "invert_transform", "make_transform",
    "rectangle_iou", "rotate_vectors", "spherical_to_cartesian", "top_grasp_correct",
    "transform_from_euler", "wrap_angle",
]
