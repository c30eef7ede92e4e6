"""The rectangle metric and the geometric holds-check, judged against physics (issue 16, item 5).

For one tabletop picture this labels ground-truth rectangles the way the grasp job's training data
is labelled, and puts the model's candidate grasps through the grasp job's two offline judges:

- **rectangle metric** (:func:`graspkit.geometry.grasp_matches`: IoU > 0.25 and angle < 30 degrees
  with some ground-truth rectangle) against labels made by the grasp simulator's own labeller,
  :func:`graspkit.sim.tabletop.antipodal_grasps` (sampled antipodal top-down grasps, friction cone,
  free jaws and palm) projected into this camera's picture by
  :func:`graspkit.sim.tabletop.project_grasps`, capped at ``SceneConfig.max_grasps`` grasps as
  :func:`graspkit.sim.tabletop.render_scene` caps them;
- **holds-check** (:func:`graspkit.sim.tabletop.grasps_hold`): does a top-down grasp exist that
  would be drawn as this image grasp and that passes the same checks.

The labeller works on a triangle mesh, not on a depth image: it casts rays against the object to
find contacts and normals. The depth image has neither the object's far side nor its normals, so
the mesh is the object's **collision geometry** in the cell at its settled pose, read from MuJoCo
(a YCB mesh's convex hull, which is what MuJoCo collides with; a procedural object's boxes and
cylinders as triangle meshes), on the table plane ``z = 0``: what the physics grips, so a verdict
that differs from the physics is the judge's, not a mismatch of shapes. Unless another is given,
both judges use the grasp simulator's default :class:`graspkit.sim.tabletop.Gripper` (12 cm
opening, 2 cm finger depth, friction 0.4): the judges as the grasp job uses them, not re-tuned to
the 2F-85. The object's
mask (MuJoCo's segmentation render) fills the scene's mask.

Labelling draws from its own generator, so the trial's physics and picture are unchanged.
"""

from __future__ import annotations

import numpy as np

from graspkit.geometry import Grasps, grasp_matches

#: the physical verdict the judges are scored against (tabletop's: lifted 10 cm, held 3 s)
PHYSICS = "held"


def object_mesh(cell, data) -> tuple[np.ndarray, np.ndarray]:
    """The object's shape at its current pose: world-frame vertices ``(V, 3)`` and outward-wound
    triangles ``(F, 3)``. An object that collides as convex parts (:mod:`graspkit.cell.collision`)
    gives its true mesh (its visual geom: the parts overlap, and their union's inner faces would stop
    the labeller's rays); otherwise its collision geometry (a mesh geom's convex hull, a box or
    cylinder geom meshed)."""
    import mujoco

    from graspkit._deps import open3d
    from graspkit.cell.world import mesh_vertices
    from graspkit.sim.tabletop import merge_meshes

    m = cell.model
    parts = []
    seen_only = [g for g in cell.object_geoms if m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
                 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    felt = [g for g in cell.object_geoms if m.geom_contype[g] or m.geom_conaffinity[g]]  # not a label
    for g in seen_only[:1] or felt:
        t = m.geom_type[g]
        if seen_only:
            k = m.geom_dataid[g]
            v = mesh_vertices(m, g)
            f = m.mesh_face[m.mesh_faceadr[k]:m.mesh_faceadr[k] + m.mesh_facenum[k]].astype(np.int64)
        elif t == mujoco.mjtGeom.mjGEOM_MESH:
            v, f = _hull(mesh_vertices(m, g))
        elif t == mujoco.mjtGeom.mjGEOM_BOX:
            a, b, c = m.geom_size[g]
            mesh = open3d().geometry.TriangleMesh.create_box(2 * a, 2 * b, 2 * c)
            v, f = np.asarray(mesh.vertices) - [a, b, c], np.asarray(mesh.triangles)
        elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
            r, h = m.geom_size[g][:2]
            mesh = open3d().geometry.TriangleMesh.create_cylinder(r, 2 * h, resolution=48)
            v, f = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
        else:
            raise ValueError(f"rectcheck: object geom {g} has type {int(t)}, neither mesh, box nor cylinder")
        R = data.geom_xmat[g].reshape(3, 3)
        parts.append((v @ R.T + data.geom_xpos[g], np.asarray(f, dtype=np.int64)))
    return merge_meshes(parts)


def _hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``points``, its triangles wound to face outwards."""
    from scipy.spatial import ConvexHull

    h = ConvexHull(points)
    f = h.simplices.copy()
    p = points[f]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", normal, h.equations[:, :3]) < 0
    f[flip] = f[flip][:, ::-1]
    return points, f


def _labeller_world(cell, data):
    """The labeller's ray-cast world of this cell's state: the table plane and the object's mesh
    (:func:`object_mesh`); ``(world, object index, vertices)``."""
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import table_mesh

    v, f = object_mesh(cell, data)
    v = v.copy()
    v[:, 2] = np.maximum(v[:, 2], 0.0)  # settled contacts sink a fraction of a mm below the table plane
    world = MeshScene()
    world.add(*table_mesh())
    return world, world.add(v, f), v


def label_scene(cell, data, picture, mask: np.ndarray, rng: np.random.Generator, gripper=None):
    """The grasp simulator's :class:`~graspkit.sim.tabletop.Scene` of this picture: its ground-truth
    image grasps, labelled from the object's collision geometry (module docstring), and its world
    for :func:`~graspkit.sim.tabletop.grasps_hold`."""
    from graspkit.sim.tabletop import Gripper, Scene, SceneConfig, antipodal_grasps, project_grasps

    g = gripper or Gripper()
    world, obj, v = _labeller_world(cell, data)
    labels = antipodal_grasps(world, obj, v, g, rng)
    grasps, source = project_grasps(labels, picture.camera, picture.T_world_camera, g.jaw_sizes)
    H, W = picture.depth.shape
    inside = np.nonzero((grasps.x >= 0) & (grasps.x < W) & (grasps.y >= 0) & (grasps.y < H))[0]
    grasps, source = grasps[inside], source[inside]
    kept = np.unique(source)
    cap = SceneConfig().max_grasps
    if len(kept) > cap:  # as render_scene caps a scene's labels
        chosen = kept[np.sort(rng.choice(len(kept), cap, replace=False))]
        grasps = grasps[np.nonzero(np.isin(source, chosen))[0]]
    return Scene(rgb=picture.rgb, perfect_depth=picture.perfect_depth, stereo_depth=picture.depth, mask=mask,
                 grasps=grasps, object_id=cell.obj.name, camera=picture.camera,
                 T_world_camera=picture.T_world_camera, mesh=world, object_index=obj, vertices=v, gripper=g)


def cell_gripper():
    """The 2F-85 as the grasp simulator's labeller sees a gripper: the stroke measured in the
    physics less the IK's margin (:func:`graspkit.cell.tabletop.stroke`, ``OPENING_MARGIN``), one jaw
    as wide as its pads (22 mm) and as thick (8 mm); the rest is the simulator's (closing 1-2 cm
    below the local top, friction 0.4, side clearances 4-15 mm). The labeller closes on one line,
    where the 2F-85's 19 mm pads close on whatever of the object lies along their faces, so for
    flat objects it is the stricter of the two (its 6 mm tip clearance under a 16 mm pair of scissors)."""
    from dataclasses import replace

    from graspkit.cell.tabletop import OPENING_MARGIN, PAD_HALF_WIDTH, stroke
    from graspkit.sim.tabletop import Gripper

    return replace(Gripper(), max_opening=stroke() - OPENING_MARGIN, jaw_sizes=(2 * PAD_HALF_WIDTH,),
                   jaw_thickness=0.008)


def top_grasps_of(obj, n_centres: int = 2000, seed: int = 0, gripper=None) -> dict:
    """How many antipodal top grasps of the 2F-85 (:func:`cell_gripper`, or ``gripper``) the grasp
    simulator's labeller finds on ``obj`` (an object name, or an :class:`~graspkit.cell.objects.ObjectSpec`)
    resting as a tabletop trial lets it rest (at the pick centre, yaw 0, settled): ``labels`` (of
    ``n_centres`` x 12 sampled centres and angles) and the narrowest ``opening`` among them (m;
    ``None`` without labels). An object with none cannot be picked from above by this gripper,
    whatever the grasp model proposes."""
    from graspkit.cell.objects import object_spec
    from graspkit.cell.world import PICK_CENTRE, build_cell, place_object
    from graspkit.sim.tabletop import antipodal_grasps

    spec = object_spec(obj, np.random.default_rng([0, 0, 9999])) if isinstance(obj, str) else obj
    cell = build_cell(spec)
    data = cell.new_data()
    place_object(cell, data, float(PICK_CENTRE[0]), float(PICK_CENTRE[1]), 0.0, settle_s=0.5)
    world, index, v = _labeller_world(cell, data)
    labels = antipodal_grasps(world, index, v, gripper or cell_gripper(), np.random.default_rng(seed),
                              n_centres=n_centres)
    n = len(labels["opening"])
    return {"object": spec.name, "labels": n, "opening": float(labels["opening"].min()) if n else None}


def judge(cell, data, picture, mask: np.ndarray, candidates: Grasps, rng: np.random.Generator,
          gripper=None) -> dict:
    """Both judges on each candidate image grasp of this picture: ``labels`` (ground-truth image
    grasps, one per grasp and clear jaw size), ``rectangle`` and ``holds`` (one bool per candidate,
    in the candidates' order). ``gripper``: the labeller's and holds-check's gripper (default: the
    grasp simulator's)."""
    from graspkit.sim.tabletop import grasps_hold

    scene = label_scene(cell, data, picture, mask, rng, gripper)
    if len(candidates) == 0:
        return {"labels": len(scene.grasps), "rectangle": [], "holds": []}
    rect = grasp_matches(candidates, scene.grasps)
    holds = grasps_hold(scene, candidates)
    return {"labels": len(scene.grasps), "rectangle": [bool(x) for x in rect], "holds": [bool(x) for x in holds]}


def confusion(predicted: list[bool], actual: list[bool]) -> dict:
    """How well ``predicted`` success foretells ``actual`` (physical) success: the counts ``tp``
    (predicted and happened), ``fp``, ``fn``, ``tn``, ``agreement`` (share where both agree),
    ``precision`` (of the predicted successes, the share that happened) and ``recall`` (of the
    physical successes, the share predicted); a ratio with nothing to divide is ``None``."""
    if len(predicted) != len(actual):
        raise ValueError(f"confusion: {len(predicted)} predictions for {len(actual)} outcomes")
    p, a = np.asarray(predicted, bool), np.asarray(actual, bool)
    tp, fp = int(np.sum(p & a)), int(np.sum(p & ~a))
    fn, tn = int(np.sum(~p & a)), int(np.sum(~p & ~a))
    n = len(p)

    def ratio(x: int, y: int):
        return round(x / y, 4) if y else None

    return {"n": n, "tp": tp, "fp": fp, "fn": fn, "tn": tn, "agreement": ratio(tp + tn, n),
            "precision": ratio(tp, tp + fp), "recall": ratio(tp, tp + fn)}


def summary_block(trials, gripper=None) -> dict:
    """The summary's ``rect_vs_physics``: over the trials whose grasp was executed, each judge's
    verdict on the executed grasp against :data:`PHYSICS` (:func:`confusion`); also how often each
    judge passes the model's best grasp over all trials judged, and the judges' ``gripper``."""
    from dataclasses import asdict

    from graspkit.cell.pickcheck import median_max
    from graspkit.sim.tabletop import Gripper

    done = [t for t in trials if t.rank is not None and t.rectangle_ok is not None]
    actual = [bool(getattr(t, PHYSICS)) for t in done]
    judged = [t for t in trials if t.rect.get("rectangle")]
    ms = [t.rect["judge_ms"] for t in trials if "judge_ms" in t.rect]
    return {
        "physics": "held: lifted 10 cm and held 3 s (simulated)",
        "executed": len(done),
        "gripper": asdict(gripper or Gripper()),
        "rectangle": confusion([t.rectangle_ok for t in done], actual),
        "holds": confusion([t.holds_ok for t in done], actual),
        "top1_rectangle_rate": round(float(np.mean([t.rect["rectangle"][0] for t in judged])), 4) if judged else None,
        "top1_holds_rate": round(float(np.mean([t.rect["holds"][0] for t in judged])), 4) if judged else None,
        "labels_median": float(np.median([t.rect["labels"] for t in trials if t.rect])) if any(t.rect for t in trials) else None,
        # wall clock of labelling and judging, inside each trial's wall_s (not perception)
        "judge_ms": median_max(ms),
    }


__all__ = ["PHYSICS", "cell_gripper", "confusion", "judge", "label_scene", "object_mesh", "summary_block", "top_grasps_of"]
