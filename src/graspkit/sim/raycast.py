"""Ray casting of triangle meshes with Open3D, shared by every simulator.

:class:`MeshScene` holds meshes (metres, world frame) and answers ray queries: depth cameras
(:meth:`render_pinhole`) and laser scanners (:meth:`cast`, any origins/directions). Every hit
carries the id of the mesh it hit, so ground-truth masks come for free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit._deps import open3d
from graspkit.geometry.camera import PinholeCamera
from graspkit.geometry.transforms import check_rigid, invert_transform

#: Open3D's id for "no hit"
NO_HIT = 4294967295


@dataclass
class RayHits:
    """Per-ray results; shapes follow the rays' leading shape ``S``."""

    t: np.ndarray  # (*S,) distance along the (unit) ray, inf = no hit
    ids: np.ndarray  # (*S,) index of the mesh hit (order of MeshScene.add), -1 = no hit
    normals: np.ndarray  # (*S, 3) world-frame surface normals (0 where no hit)


@dataclass
class DepthRender:
    depth: np.ndarray  # (H, W) z-depth in metres, 0 = no hit
    ids: np.ndarray  # (H, W) mesh index, -1 = background / no hit
    normals: np.ndarray  # (H, W, 3) world-frame normals


class MeshScene:
    """A set of triangle meshes to cast rays against."""

    def __init__(self) -> None:
        o3d = open3d()
        self._scene = o3d.t.geometry.RaycastingScene()
        self._o3d_ids: list[int] = []
        self._meshes: list[tuple[np.ndarray, np.ndarray]] = []

    def without(self, index: int) -> "MeshScene":
        """A new scene of the same meshes but mesh ``index`` (what lies behind it, seen through it)."""
        other = MeshScene()
        for i, mesh in enumerate(self._meshes):
            if i != index:
                other.add(*mesh)
        return other

    def add(self, vertices: np.ndarray, triangles: np.ndarray) -> int:
        """Add a mesh (``(V, 3)`` float metres, ``(F, 3)`` int); returns its index in this scene."""
        o3d = open3d()
        v = np.ascontiguousarray(vertices, dtype=np.float32)
        f = np.ascontiguousarray(triangles, dtype=np.uint32)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"mesh: expected vertices (V, 3) and triangles (F, 3), got {v.shape} and {f.shape}")
        if f.size and f.max() >= len(v):
            raise ValueError(f"mesh: triangle index {int(f.max())} out of range for {len(v)} vertices")
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(v)
        mesh.triangle.indices = o3d.core.Tensor(f)
        self._o3d_ids.append(int(self._scene.add_triangles(mesh)))
        self._meshes.append((v, f))
        return len(self._o3d_ids) - 1

    @staticmethod
    def _rays(origins: np.ndarray, directions: np.ndarray):
        """Open3D's ``(N, 6)`` ray tensor of broadcast ``(*S, 3)`` origins and directions, and ``S``."""
        o, d = np.broadcast_arrays(np.asarray(origins, np.float32), np.asarray(directions, np.float32))
        rays = np.concatenate([o.reshape(-1, 3), d.reshape(-1, 3)], axis=1)
        return open3d().core.Tensor(np.ascontiguousarray(rays)), o.shape[:-1]

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> RayHits:
        """Cast rays ``(*S, 3)`` from ``origins`` along unit ``directions`` (world frame)."""
        rays, shape = self._rays(origins, directions)
        ans = self._scene.cast_rays(rays)
        t = ans["t_hit"].numpy().astype(np.float64)
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        lookup = {g: i for i, g in enumerate(self._o3d_ids)}
        ids = np.array([lookup.get(int(g), -1) for g in range(max(self._o3d_ids, default=-1) + 1)] or [-1])
        idx = np.where(gid == NO_HIT, -1, ids[np.clip(gid, 0, len(ids) - 1)])
        normals = ans["primitive_normals"].numpy().astype(np.float64)
        normals[idx < 0] = 0.0
        return RayHits(t=t.reshape(shape), ids=idx.reshape(shape), normals=normals.reshape(*shape, 3))

    def count_hits(self, origins: np.ndarray, directions: np.ndarray, index: int) -> np.ndarray:
        """How often each ray ``(*S, 3)`` crosses mesh ``index`` (odd: the origin lies inside it, for a
        closed mesh). Hits within 1e-5 m of each other along a ray count once: a ray through a shared
        edge or vertex meets two or more triangles at one point."""
        rays, shape = self._rays(origins, directions)
        ans = self._scene.list_intersections(rays)
        ray = ans["ray_ids"].numpy().astype(np.int64)
        t = ans["t_hit"].numpy().astype(np.float64)
        keep = ans["geometry_ids"].numpy().astype(np.int64) == self._o3d_ids[index]
        ray, t = ray[keep], t[keep]
        order = np.lexsort((t, ray))
        ray, t = ray[order], t[order]
        new = np.ones(len(t), dtype=bool)
        new[1:] = (ray[1:] != ray[:-1]) | (np.diff(t) > 1e-5)
        return np.bincount(ray[new], minlength=int(np.prod(shape))).reshape(shape)

    def render_pinhole(self, camera: PinholeCamera, T_world_camera: np.ndarray) -> DepthRender:
        """Render z-depth (metres), mesh ids and normals as seen by ``camera`` at ``T_world_camera``.

        Camera frame as in :mod:`graspkit.geometry.camera` (x right, y down, z forward).
        """
        T = check_rigid(T_world_camera, "T_world_camera")
        ys, xs = np.mgrid[0:camera.height, 0:camera.width]
        d_cam = np.stack([(xs - camera.cx) / camera.fx, (ys - camera.cy) / camera.fy,
                          np.ones_like(xs, dtype=np.float64)], axis=-1)
        z_per_unit = 1.0 / np.linalg.norm(d_cam, axis=-1)  # z-depth per unit of ray length
        d_world = (d_cam * z_per_unit[..., None]) @ T[:3, :3].T
        hits = self.cast(np.broadcast_to(T[:3, 3], d_world.shape), d_world)
        depth = np.where(np.isfinite(hits.t), hits.t * z_per_unit, 0.0)
        return DepthRender(depth=depth, ids=hits.ids, normals=hits.normals)


def camera_looking_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_camera`` of a camera at ``eye`` looking at ``target`` (x right, y down, z forward)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking along 'up': pick any perpendicular
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


__all__ = ["DepthRender", "MeshScene", "RayHits", "camera_looking_at", "invert_transform"]
