"""The cell's RGB-D camera: MuJoCo's offscreen renderer, headless (EGL, else OSMesa).

:func:`render_rgbd` renders colour and depth from the camera ``rgbd`` of a cell. MuJoCo's depth
buffer is turned into metres by its renderer (z-depth along the optical axis, as
:class:`graspkit.geometry.PinholeCamera` expects); then the grasp simulator's sensor model
(:func:`graspkit.sim.tabletop.stereo_noise`: axial noise growing with z², 1 mm steps, holes at
depth edges and in blobs) makes it a stereo camera's depth. The intrinsics follow from the
camera's vertical field of view (square pixels, principal point at the centre) and its pose from
MuJoCo's camera frame (looking along -z, y up) turned into OpenCV's (z forward, y down).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from graspkit.geometry import PinholeCamera

#: MuJoCo camera frame -> OpenCV camera frame (x right, y down, z forward)
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


def ensure_headless_gl() -> str:
    """Pick an offscreen OpenGL backend before MuJoCo's renderer loads one: ``MUJOCO_GL`` as set,
    else EGL (Mesa's software EGL works without a display or GPU). PyOpenGL's note that its optional
    accelerator module is missing is kept out of the log."""
    import logging

    logging.getLogger("OpenGL").setLevel(logging.WARNING)
    return os.environ.setdefault("MUJOCO_GL", "egl")  # also done on importing graspkit.cell


@dataclass
class RGBD:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, 0 = no data (sensor model applied)
    perfect_depth: np.ndarray  # (H, W) float32 metres, as rendered
    camera: PinholeCamera
    T_world_camera: np.ndarray  # 4x4, OpenCV camera frame -> world


class CameraRig:
    """A renderer bound to one cell model and camera (re-used for every picture of that model)."""

    def __init__(self, model, camera: int | str, size: int = 320) -> None:
        ensure_headless_gl()
        import mujoco

        self.model = model
        self.camera = camera if isinstance(camera, int) else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self.size = size
        self._renderer = mujoco.Renderer(model, size, size)
        self.intrinsics = PinholeCamera.from_fov(float(model.cam_fovy[self.camera]), size, size)

    def pose(self, data) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = data.cam_xmat[self.camera].reshape(3, 3) @ _MJ_TO_CV
        T[:3, 3] = data.cam_xpos[self.camera]
        return T

    def render(self, data, rng: np.random.Generator | None = None) -> RGBD:
        """Colour and depth of the current state; ``rng`` adds the stereo sensor model (none: perfect)."""
        from graspkit.sim.tabletop import stereo_noise

        r = self._renderer
        r.disable_depth_rendering()
        r.update_scene(data, camera=self.camera)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(data, camera=self.camera)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        far = float(self.model.stat.extent * self.model.vis.map.zfar)
        perfect = np.where(depth < 0.999 * far, depth, 0.0).astype(np.float32)
        noisy = perfect if rng is None else stereo_noise(perfect, perfect > 0, rng)
        return RGBD(rgb=rgb, depth=noisy, perfect_depth=perfect, camera=self.intrinsics, T_world_camera=self.pose(data))

    def segmentation(self, data) -> np.ndarray:
        """``(H, W)`` id of the geom seen at each pixel of this camera (-1: none): the truth the
        scenarios score perception against (never given to perception)."""
        import mujoco

        r = self._renderer
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, camera=self.camera)
        seg = r.render().copy()
        r.disable_segmentation_rendering()
        return np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)

    def view(self, data, camera: int | str) -> np.ndarray:
        """An RGB picture from any camera of the model (key frames of a report)."""
        r = self._renderer
        r.disable_depth_rendering()
        r.update_scene(data, camera=camera)
        return r.render().copy()

    def close(self) -> None:
        self._renderer.close()
