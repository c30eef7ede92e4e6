"""Bin and floor scenes of boxes, cartons, bottles and bags seen by a Kinect-like RGB-D camera.

Paper 001 picks recyclables one by one from a workspace seen by a Kinect from above. This
simulator lays objects out on a floor or in a bin (non-overlapping, as in the paper, which left
clutter to future work), renders them with :meth:`graspkit.sim.raycast.MeshScene.render_pinhole`
and degrades the depth as a structured-light sensor does:

- axial noise growing with the square of the distance (Nguyen et al. 2012,
  ``sigma = 1.2 mm + 1.9 mm * (z - 0.4 m)^2``) and disparity quantisation (1/8 pixel);
- holes at grazing angles, shadow bands beside depth edges, random speckle and, on clear
  plastic, whole patches without returns.

Every pixel keeps the id of the object it shows (``labels``, 0 = floor/bin), so segmentation can
be scored per point. The expected tool of each object follows from its true size and the tool
configuration passed in: sizes are drawn away from the gripper opening and the cup size by a
margin, so that the right tool is never a coin toss.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from graspkit._deps import open3d
from graspkit.geometry.camera import PinholeCamera
from graspkit.geometry.transforms import apply_transform, make_transform
from graspkit.io.atomic import atomic_path, write_json
from graspkit.io.jsonfile import read_json_file
from graspkit.io.pointcloud import PointCloud, cloud_from_depth, write_pcd
from graspkit.sim.raycast import MeshScene, camera_looking_at

log = logging.getLogger(__name__)

KINECT = PinholeCamera(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
KINECT_BASELINE_M = 0.075  #: projector-camera baseline of a Kinect v1 (metres)
KINECT_FOCAL_PX = 580.0  #: focal length of the Kinect v1's IR camera, which sets its disparity steps
KINDS = ("box", "carton", "bottle", "bag")
MATERIAL_OF = {"box": "carton", "carton": "carton", "bottle": "plastic", "bag": "plastic"}


@dataclass(frozen=True)
class BinSceneConfig:
    """What to draw. Lengths in metres."""

    container: str = "bin"  # "bin" (floor + 4 walls) or "floor"
    area: tuple[float, float] = (0.8, 0.6)  # inner size of the bin / of the region objects lie in (x, y)
    wall_height: float = 0.2
    n_objects: tuple[int, int] = (3, 6)  # inclusive range
    kinds: tuple[str, ...] = KINDS
    camera: PinholeCamera = KINECT
    camera_height: tuple[float, float] = (0.9, 1.2)
    camera_tilt_deg: tuple[float, float] = (0.0, 15.0)
    max_gripper_width: float = 0.075  # widest object the gripper takes (opening minus clearance)
    cup_diameter: float = 0.04
    size_margin: float = 0.015  # object widths stay this far below / (2x) above max_gripper_width
    gap: float = 0.05  # minimal free space between footprints
    noise: bool = True


@dataclass(frozen=True)
class SceneObject:
    id: int  # label in the label image (1-based)
    kind: str
    material: str
    size: tuple[float, float, float]  # length, width, height (bottles: length, diameter, diameter)
    T_world_object: list[list[float]]
    tool: str  # the tool the truth rule expects: "gripper" or "suction"
    reason: str
    image_seed: int  # seed of this object's picture for the material classifier


@dataclass
class BinScene:
    camera: PinholeCamera
    T_world_camera: np.ndarray
    depth: np.ndarray  # (H, W) metres, 0 = no return
    rgb: np.ndarray  # (H, W, 3) uint8
    labels: np.ndarray  # (H, W) int, 0 = support / container, k = objects[k - 1]
    objects: list[SceneObject]
    workspace: dict[str, tuple[float, float]]  # world-frame box that holds the objects, not the walls
    container: str = "bin"
    seed: int = 0
    extra: dict = field(default_factory=dict)

    def cloud(self) -> PointCloud:
        """Organised camera-frame cloud with colours and per-point ground-truth labels."""
        c = cloud_from_depth(self.depth, self.camera, self.rgb)
        c.labels = self.labels.copy()
        return c


# ---------------------------------------------------------------------------------------------------
# meshes


def _mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.triangles, dtype=np.int64)


def _box_mesh(size) -> tuple[np.ndarray, np.ndarray]:
    """Box centred on its footprint at z = 0 (sits on the floor)."""
    o3d = open3d()
    v, f = _mesh_arrays(o3d.geometry.TriangleMesh.create_box(*size))
    return v - np.array([size[0] / 2, size[1] / 2, 0.0]), f


def _cylinder_mesh(radius: float, length: float, lying: bool) -> tuple[np.ndarray, np.ndarray]:
    o3d = open3d()
    v, f = _mesh_arrays(o3d.geometry.TriangleMesh.create_cylinder(radius, length, resolution=48, split=4))
    if lying:  # axis along x, resting on the floor
        v = v[:, [2, 1, 0]] * np.array([1, 1, -1]) + np.array([0, 0, radius])
        f = f[:, [0, 2, 1]]
    else:
        v = v + np.array([0, 0, length / 2])
    return v, f


def _bag_mesh(rng: np.random.Generator, a: float, b: float, c: float) -> tuple[np.ndarray, np.ndarray]:
    """A crumpled, flattened ellipsoid whose bottom is pressed flat on the floor."""
    o3d = open3d()
    v, f = _mesh_arrays(o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=24))
    bumps = sum(rng.uniform(0, 0.06) * np.sin(k * np.arctan2(v[:, 1], v[:, 0]) + rng.uniform(0, 6.3))
                for k in (3, 5, 7))
    v = v * (1 + bumps)[:, None] * np.array([a, b, c])
    v[:, 2] = np.maximum(v[:, 2] + 0.45 * c, 0.0)  # flattened bottom
    return v, f


# ---------------------------------------------------------------------------------------------------
# objects


def _draw_object(rng: np.random.Generator, kind: str, cfg: BinSceneConfig):
    """(size, vertices, triangles, footprint radius, tool, reason) of one object in its own frame."""
    lo_grip, hi_grip = 0.03, cfg.max_gripper_width - cfg.size_margin
    lo_big = cfg.max_gripper_width + 2 * cfg.size_margin
    if kind in ("box", "carton"):
        if kind == "box":  # small: fits the gripper
            w = rng.uniform(lo_grip, hi_grip)
            size = (rng.uniform(max(w, 0.06), 0.16), w, rng.uniform(0.04, 0.12))
            tool, reason = "gripper", f"width {w:.3f} m <= {cfg.max_gripper_width:.3f} m"
        else:  # large carton: suction on its flat top
            w = rng.uniform(lo_big, 0.22)
            size = (rng.uniform(w, 0.3), w, rng.uniform(0.05, 0.2))
            tool, reason = "suction", f"width {w:.3f} m > {cfg.max_gripper_width:.3f} m; flat top wider than the cup"
        v, f = _box_mesh(size)
        return size, v, f, np.hypot(size[0], size[1]) / 2, tool, reason
    if kind == "bottle":
        d = rng.uniform(0.045, hi_grip)
        if rng.random() < 0.75:
            length = rng.uniform(0.15, 0.28)
            v, f = _cylinder_mesh(d / 2, length, lying=True)
            size = (length, d, d)
            foot = np.hypot(length, d) / 2
        else:
            length = rng.uniform(0.12, 0.25)
            v, f = _cylinder_mesh(d / 2, length, lying=False)
            size = (d, d, length)
            foot = d / 2 * 1.2
        return size, v, f, foot, "gripper", f"diameter {d:.3f} m <= {cfg.max_gripper_width:.3f} m"
    if kind == "bag":
        a = rng.uniform(0.09, 0.16)
        b = rng.uniform(max(lo_big / 2 + 0.01, 0.06), min(a, 0.12))
        c = rng.uniform(0.03, 0.045)
        v, f = _bag_mesh(rng, a, b, c)
        size = tuple(float(x) for x in v.max(0) - v.min(0))
        return size, v, f, a * 1.1, "suction", "too wide for the gripper; its flat top takes the cup"
    raise ValueError(f"unknown object kind {kind!r}; known: {KINDS}")


def _place(rng: np.random.Generator, radii: list[float], cfg: BinSceneConfig) -> dict[int, np.ndarray]:
    """Footprint centres (x, y) inside the area, pairwise at least ``r_i + r_j + gap`` apart.

    Returns ``{object index: centre}``; an object that finds no free spot in 200 tries is left out.
    """
    half = np.array(cfg.area) / 2
    placed: dict[int, np.ndarray] = {}
    for i, r in enumerate(radii):
        lim = half - r - 0.02
        if (lim <= 0).any():
            continue
        for _ in range(200):
            p = rng.uniform(-lim, lim)
            if all(np.linalg.norm(p - q) >= r + radii[j] + cfg.gap for j, q in placed.items()):
                placed[i] = p
                break
    return placed


def _colour(rng: np.random.Generator, material: str) -> np.ndarray:
    if material == "carton":
        return np.array([0.62, 0.45, 0.28]) * rng.uniform(0.8, 1.15) if rng.random() < 0.7 else rng.uniform(0.5, 0.95, 3)
    return rng.uniform(0.1, 0.95, 3)


# ---------------------------------------------------------------------------------------------------
# sensor model


def kinect_noise(depth: np.ndarray, normals_cam: np.ndarray, rng: np.random.Generator, camera: PinholeCamera,
                 clear: np.ndarray | None = None) -> np.ndarray:
    """Degrade a perfect z-depth image ``(H, W)`` (metres, 0 = nothing) like a Kinect v1 does."""
    d = depth.copy()
    valid = d > 0
    sigma = 0.0012 + 0.0019 * (d - 0.4) ** 2
    d = d + rng.standard_normal(d.shape) * sigma * valid
    fb = KINECT_FOCAL_PX * KINECT_BASELINE_M  # disparity quantised to 1/8 pixel of the IR camera
    with np.errstate(divide="ignore"):
        disp = np.where(valid, fb / np.maximum(d, 1e-6), 0.0)
    disp = np.round(disp * 8) / 8
    d = np.where(valid & (disp > 0), fb / np.maximum(disp, 1e-9), 0.0)
    # grazing angles return nothing
    ys, xs = np.mgrid[0:camera.height, 0:camera.width]
    rays = np.stack([(xs - camera.cx) / camera.fx, (ys - camera.cy) / camera.fy, np.ones(xs.shape)], -1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    cos = np.abs((rays * normals_cam).sum(-1))
    hole = valid & (cos < rng.uniform(0.08, 0.15))
    # shadow bands beside depth edges (the projector sits beside the camera)
    jump = np.zeros_like(valid)
    jump[:, 1:] = np.abs(np.diff(depth, axis=1)) > 0.02
    width = int(rng.integers(2, 6))
    shadow = np.zeros_like(valid)
    for k in range(width):
        shadow[:, k:] |= jump[:, :jump.shape[1] - k]
    hole |= shadow & (rng.random(d.shape) < 0.7)
    hole |= rng.random(d.shape) < 0.004  # speckle
    if clear is not None and clear.any():  # clear plastic: patches without returns
        import cv2

        blob = cv2.GaussianBlur(rng.standard_normal(d.shape).astype(np.float32), (0, 0), 6)
        hole |= clear & (blob > np.quantile(blob, 0.6))
    d[hole] = 0.0
    return d


# ---------------------------------------------------------------------------------------------------
# the scene


def simulate_bin_scene(seed: int, cfg: BinSceneConfig | None = None) -> BinScene:
    """One scene, a pure function of ``seed`` and ``cfg``."""
    cfg = cfg or BinSceneConfig()
    if cfg.container not in ("bin", "floor"):
        raise ValueError(f"container must be 'bin' or 'floor', got {cfg.container!r}")
    rng = np.random.default_rng([seed, 1001])
    scene = MeshScene()
    ax, ay = cfg.area
    floor_half = max(ax, ay) * 2.5
    v, f = _box_mesh((2 * floor_half, 2 * floor_half, 0.02))
    scene.add(v - [0, 0, 0.02], f)  # floor top at z = 0
    n_support = 1
    if cfg.container == "bin":
        t = 0.015
        for sx, sy, cx, cy in ((ax + 2 * t, t, 0, (ay + t) / 2), (ax + 2 * t, t, 0, -(ay + t) / 2),
                               (t, ay, (ax + t) / 2, 0), (t, ay, -(ax + t) / 2, 0)):
            v, f = _box_mesh((sx, sy, cfg.wall_height))
            scene.add(v + [cx, cy, 0], f)
            n_support += 1
    n = int(rng.integers(cfg.n_objects[0], cfg.n_objects[1] + 1))
    drawn = [(_k := str(rng.choice(cfg.kinds)), _draw_object(rng, _k, cfg)) for _ in range(n)]
    placed = _place(rng, [d[3] for _, d in drawn], cfg)
    objects: list[SceneObject] = []
    albedo = [np.array([0.35, 0.35, 0.37]) * rng.uniform(0.7, 1.3)] * n_support
    clear_ids = set()
    for i, c in placed.items():
        kind, (size, v, f, _, tool, reason) = drawn[i]
        yaw = rng.uniform(-np.pi, np.pi)
        R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        T = make_transform(R, [c[0], c[1], 0.0])
        mesh_id = scene.add(apply_transform(T, v), f)
        material = MATERIAL_OF[kind]
        albedo.append(_colour(rng, material))
        if material == "plastic" and rng.random() < 0.3:
            clear_ids.add(mesh_id)
        objects.append(SceneObject(id=len(objects) + 1, kind=kind, material=material,
                                   size=tuple(round(float(s), 4) for s in size), T_world_object=T.tolist(),
                                   tool=tool, reason=reason, image_seed=int(rng.integers(0, 2**31 - 1))))
    # camera above the area, tilted a little
    h = rng.uniform(*cfg.camera_height)
    tilt = np.deg2rad(rng.uniform(*cfg.camera_tilt_deg))
    az = rng.uniform(-np.pi, np.pi)
    eye = np.array([np.cos(az) * h * np.tan(tilt), np.sin(az) * h * np.tan(tilt), h])
    target = np.array([*rng.uniform(-0.05, 0.05, 2), 0.0])
    T_world_camera = camera_looking_at(eye, target, up=(1.0, 0.0, 0.0))
    r = scene.render_pinhole(cfg.camera, T_world_camera)
    mesh_ids = r.ids
    labels = np.where(mesh_ids >= n_support, mesh_ids - n_support + 1, 0)
    normals_cam = r.normals @ T_world_camera[:3, :3]
    depth = r.depth
    if cfg.noise:
        clear = np.isin(mesh_ids, list(clear_ids))
        depth = kinect_noise(depth, normals_cam, rng, cfg.camera, clear)
    # colour: Lambertian shading of per-object albedo under a light from above
    light = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    shade = 0.35 + 0.65 * np.clip(r.normals @ light, 0, 1)
    alb = np.stack(albedo)[np.clip(mesh_ids, 0, None)]
    rgb = np.clip(alb * shade[..., None] + rng.normal(0, 0.02, alb.shape), 0, 1)
    rgb = (np.where((mesh_ids >= 0)[..., None], rgb, 0) * 255).astype(np.uint8)
    margin = 0.02
    workspace = {"x": (-ax / 2 + margin, ax / 2 - margin), "y": (-ay / 2 + margin, ay / 2 - margin),
                 "z": (-0.05, 0.6)}
    return BinScene(cfg.camera, T_world_camera, depth, rgb, labels, objects, workspace, cfg.container, seed,
                    extra={"clear_object_ids": sorted(m - n_support + 1 for m in clear_ids)})


def write_bin_scene(out_dir: str | Path, scene: BinScene) -> Path:
    """Write ``cloud.pcd`` (organised, camera frame, with a ``label`` field), ``depth.png`` (mm),
    ``rgb.png``, ``labels.png`` (16-bit), ``camera.json`` (intrinsics) and ``scene.json`` (camera pose
    ``T_world_camera``, workspace, objects with their expected tools)."""
    import cv2

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_pcd(out / "cloud.pcd", scene.cloud())
    for name, img in (("depth.png", np.round(scene.depth * 1000).astype(np.uint16)),
                      ("rgb.png", cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR)),
                      ("labels.png", scene.labels.astype(np.uint16))):
        with atomic_path(out / name) as tmp:
            if not cv2.imwrite(str(tmp), img):
                raise OSError(f"cannot write {out / name}")
    write_json(out / "camera.json", scene.camera.to_dict())
    write_json(out / "scene.json", {
        "seed": scene.seed, "container": scene.container, "T_world_camera": scene.T_world_camera.tolist(),
        "workspace": {k: list(v) for k, v in scene.workspace.items()},
        "objects": [asdict(o) for o in scene.objects], **scene.extra})
    return out


def read_scene_truth(path: str | Path) -> dict:
    """``scene.json`` of a written scene (a folder or the file itself)."""
    from graspkit.io.errors import DataFormatError

    p = Path(path)
    p = p / "scene.json" if p.is_dir() else p
    d = read_json_file(p, "scene description")
    for key in ("T_world_camera", "objects"):
        if key not in d:
            raise DataFormatError(f"missing {key!r}", path=p, field=key)
    return d


__all__ = ["BinScene", "BinSceneConfig", "KINDS", "KINECT", "SceneObject", "kinect_noise",
           "read_scene_truth", "simulate_bin_scene", "write_bin_scene"]
