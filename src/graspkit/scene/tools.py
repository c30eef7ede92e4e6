"""Tool choice of the multifunctional end effector (paper 001 section 4.2).

The gripper when the object's width (PCA; with ``ToolConfig.jaw_width``, the jaws' span at the goal
where that is less) plus clearance fits the gripper's opening; otherwise the
suction cup, but only where the object offers a planar patch that covers the cup's disc; otherwise
no tool. Every decision carries its reason, with the numbers that made it, and names the other
tool when its rule accepts the object too (what a cell may fall back on when the first one failed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.scene.config import ToolConfig
from graspkit.scene.grasp_goal import ObjectGeometry, plane_basis


@dataclass(frozen=True)
class ToolChoice:
    tool: str  # "gripper", "suction" or "none"
    reason: str
    fits_gripper: bool
    cup_coverage: float  # how well the cup rests at its goal
    tilt_deg: float  # angle between the patch normal and the support's up direction
    position: np.ndarray  # (3,) world goal of this tool (the suction goal may move off the centroid)
    alternative: str | None = None  # the other tool, when its rule accepts the object as well
    alternative_position: np.ndarray | None = None  # (3,) that tool's world goal


MAX_CUP_CANDIDATES = 48  #: patch points tried as suction goals, nearest to the centroid first


def cup_coverage(patch: np.ndarray, centres: np.ndarray, normal: np.ndarray, diameter: float,
                 spacing: float) -> np.ndarray:
    """For each of ``centres`` ``(K, 3)``: how well a cup of ``diameter`` would rest on the patch.

    Probes on the cup's face (a grid) and on its rim (a circle) count as resting when a patch point
    lies within ``0.75 * spacing`` of them (in the patch's plane); the result is the smaller of the
    two fractions, since the cup seals only where its rim rests on the plane and its face is carried.
    """
    from scipy.spatial import cKDTree

    centres = np.atleast_2d(centres)
    if len(patch) == 0:
        return np.zeros(len(centres))
    basis = plane_basis(normal)
    uv = patch @ basis.T
    r = diameter / 2
    g = np.arange(-r, r + 1e-12, spacing / 2)
    gx, gy = np.meshgrid(g, g)
    face = np.stack([gx.ravel(), gy.ravel()], axis=1)
    face = face[np.hypot(face[:, 0], face[:, 1]) <= r]
    n_rim = max(16, int(np.ceil(2 * np.pi * r / (spacing / 2))))
    a = np.linspace(0, 2 * np.pi, n_rim, endpoint=False)
    rim = r * np.stack([np.cos(a), np.sin(a)], axis=1)
    probes = (centres @ basis.T)[:, None, :] + np.vstack([face, rim])[None]
    dist, _ = cKDTree(uv).query(probes.reshape(-1, 2), distance_upper_bound=0.75 * spacing)
    rests = np.isfinite(dist).reshape(len(centres), -1)
    return np.minimum(rests[:, :len(face)].mean(axis=1), rests[:, len(face):].mean(axis=1))


def suction_goal(geom: ObjectGeometry, cfg: ToolConfig, spacing: float) -> tuple[np.ndarray, float]:
    """The goal nearest to the patch centroid whose cup disc is covered (or the best covered one)."""
    patch = geom.plane_points
    up = geom.normal
    if len(patch) == 0:
        return geom.position, 0.0
    at_centroid = cup_coverage(patch, geom.position, up, cfg.cup_diameter, spacing)
    if at_centroid[0] >= cfg.cup_coverage:  # the common case: no search needed
        return geom.position, float(at_centroid[0])
    order = np.argsort(np.linalg.norm(patch - geom.position, axis=1))
    step = max(1, len(order) // MAX_CUP_CANDIDATES)  # spread over the whole patch, nearest first
    cand = np.vstack([geom.position, patch[order[::step][:MAX_CUP_CANDIDATES]]])
    cov = cup_coverage(patch, cand, up, cfg.cup_diameter, spacing)
    ok = np.flatnonzero(cov >= cfg.cup_coverage)
    k = int(ok[0]) if len(ok) else int(np.argmax(cov))
    # keep the goal's height at the patch's top, as for the centroid goal
    goal = cand[k] + ((geom.position - cand[k]) @ up) * up
    return goal, float(cov[k])


def choose_tool(geom: ObjectGeometry, up: np.ndarray, cfg: ToolConfig, spacing: float) -> ToolChoice:
    """Pick the tool for one object; ``spacing`` = the point spacing (voxel size) of the patch."""
    height = float(geom.dimensions[2])
    width = float(geom.grip_width)  # the footprint's width, or the jaws' span at the goal (ToolConfig.jaw_width)
    tilt = float(np.degrees(np.arccos(np.clip(abs(geom.normal @ up), -1, 1))))
    need = width + cfg.gripper_clearance
    fits = need <= cfg.gripper_opening and height >= cfg.gripper_min_height
    cup_position, coverage = suction_goal(geom, cfg, spacing)  # also when the gripper is taken: the fallback
    suction_ok = coverage >= cfg.cup_coverage and tilt <= cfg.suction_max_tilt_deg
    what = (f"width {width:.3f} m" if width >= geom.dimensions[1] else
            f"jaws' span at the goal {width:.3f} m (footprint width {geom.dimensions[1]:.3f} m)")
    grip_text = (f"{what} + {cfg.gripper_clearance:.3f} m clearance "
                 f"{'fits' if need <= cfg.gripper_opening else 'exceeds'} the {cfg.gripper_opening:.3f} m opening")
    if need <= cfg.gripper_opening and height < cfg.gripper_min_height:
        grip_text += f", but height {height:.3f} m is below {cfg.gripper_min_height:.3f} m"
    cup_text = (f"planar patch covers {100 * coverage:.0f} % of the {cfg.cup_diameter:.3f} m cup"
                f" (tilt {tilt:.0f} deg)")
    if fits and (cfg.prefer == "gripper" or not suction_ok):
        if suction_ok:
            return ToolChoice("gripper", f"{grip_text}; else suction: {cup_text}", fits, coverage, tilt,
                              geom.grip_position, "suction", cup_position)
        return ToolChoice("gripper", grip_text, fits, coverage, tilt, geom.grip_position)
    if suction_ok:
        why = "gripper preferred off" if fits else grip_text
        return ToolChoice("suction", f"{why}; {cup_text}", fits, coverage, tilt, cup_position,
                          "gripper" if fits else None, geom.grip_position if fits else None)
    need_cov = f"needs {100 * cfg.cup_coverage:.0f} % and tilt <= {cfg.suction_max_tilt_deg:.0f} deg"
    return ToolChoice("none", f"{grip_text}; {cup_text}, {need_cov}", fits, coverage, tilt, geom.position)
