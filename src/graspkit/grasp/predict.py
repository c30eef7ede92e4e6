"""``graspkit grasp predict``: grasps of one RGB-D image, in pixels and (given a camera) in the robot frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graspkit.io.errors import DataFormatError
from graspkit.nn.contract import InputError


def read_rgb(path: str | Path) -> np.ndarray:
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataFormatError("cannot read an RGB image", path=path)
    return np.ascontiguousarray(bgr[:, :, ::-1])


def decode_rgb(data: bytes, where: str) -> np.ndarray:
    """:func:`read_rgb` of a file's bytes (an upload: PNG, JPEG, ...); errors name ``where``."""
    import cv2

    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if bgr is None:
        raise DataFormatError("cannot read an RGB image", path=where)
    return np.ascontiguousarray(bgr[:, :, ::-1])


def read_depth(path: str | Path) -> np.ndarray:
    """Depth in metres (0 = no data) from a float tiff (metres), a 16-bit PNG (millimetres) or a
    ``.npy`` array (metres): the point-cloud reader's depth loader, as float32."""
    from graspkit.io.pointcloud import read_depth_image

    return read_depth_image(path).astype(np.float32)


def read_pose(path: str | Path) -> np.ndarray:
    """``T_robot_camera`` from JSON: a 4x4 list, or an object with key ``T_robot_camera``."""
    from graspkit.geometry import check_rigid

    from graspkit.io.jsonfile import read_json_file

    path = Path(path)
    data = read_json_file(path, "camera pose file")
    if isinstance(data, dict):
        if "T_robot_camera" not in data:
            raise DataFormatError("expected a 4x4 matrix or an object with 'T_robot_camera'", path=path,
                                  field="T_robot_camera")
        data = data["T_robot_camera"]
    try:
        return check_rigid(np.asarray(data, dtype=np.float64), "T_robot_camera")
    except (ValueError, TypeError) as exc:
        raise DataFormatError(str(exc), path=path, field="T_robot_camera") from None


def predict_files(predictor, rgb_path, depth_path, intrinsics=None, camera_pose=None, top_k: int = 5) -> dict:
    """Grasps of one image pair as a JSON-able dict (``image`` list; ``robot`` list when intrinsics are given)."""
    from graspkit.io.camera_file import read_camera

    if camera_pose is not None and intrinsics is None:
        raise ValueError("--camera-pose needs --intrinsics to lift grasps into 3-D")
    # every input is read and checked before the network runs
    cam = read_camera(intrinsics) if intrinsics is not None else None
    T = read_pose(camera_pose) if camera_pose is not None else None
    return predict_arrays(predictor, read_rgb(rgb_path), read_depth(depth_path), cam, T, top_k,
                          where={"rgb": rgb_path, "depth": depth_path, "intrinsics": intrinsics})


def predict_arrays(predictor, rgb: np.ndarray, depth: np.ndarray, cam=None, T=None, top_k: int = 5,
                   where: dict | None = None) -> dict:
    """:func:`predict_files` of images already read (``graspkit serve`` decodes uploads in memory).
    ``where`` names the source of ``rgb``, ``depth`` and ``intrinsics`` in errors."""
    from graspkit.geometry import image_to_robot_grasps

    where = {"rgb": "rgb", "depth": "depth", "intrinsics": "intrinsics", **(where or {})}
    if rgb.shape[:2] != depth.shape:
        raise DataFormatError(f"depth is {depth.shape[1]}x{depth.shape[0]} but the image is "
                              f"{rgb.shape[1]}x{rgb.shape[0]}", path=where["depth"])
    if cam is not None and (cam.width, cam.height) != (depth.shape[1], depth.shape[0]):
        raise DataFormatError(f"the camera is {cam.width}x{cam.height} but the images are "
                              f"{depth.shape[1]}x{depth.shape[0]}", path=where["intrinsics"])
    try:
        pred = predictor.predict(rgb, depth, top_k=top_k)
    except InputError as exc:  # name the file the bad input came from
        raise DataFormatError(exc.reason, path=where["depth"] if exc.field == "depth" else where["rgb"]) from None
    g = pred.grasps
    out: dict = {"image": pred.to_dict()["grasps"], "ms": round(pred.ms_total, 2)}
    if cam is not None:
        keep = [i for i in range(len(g)) if _has_depth(depth, g.x[i], g.y[i])]
        robot = image_to_robot_grasps(g[keep], depth, cam, T) if keep else None
        out["frame"] = "robot" if T is not None else "camera"
        out["robot"] = robot.to_records() if robot is not None else []
    return out


def _has_depth(depth: np.ndarray, x: float, y: float) -> bool:
    r, c = int(round(y)), int(round(x))
    return 0 <= r < depth.shape[0] and 0 <= c < depth.shape[1] and depth[r, c] > 0
