"""Scene dressing of the tabletop simulator: facing boards, table edges, thin objects, exposure.

The dressing must stay beyond the reach of every grasp (so that the geometric ground truth is that
of the undressed object), and it draws from its own random stream, so the objects of scene i (hence
the object-wise split) do not change when it is switched on or off.
"""

import numpy as np


def _object(radius=0.05):
    from graspkit._deps import open3d

    o3d = open3d()
    m = o3d.geometry.TriangleMesh.create_cylinder(radius, 0.08, resolution=24)
    v = np.asarray(m.vertices) + [0, 0, 0.04]
    return v, np.asarray(m.triangles), radius


def test_facing_board_stands_beyond_the_gripper_reach_along_the_view():
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import Gripper, facing_board

    g = Gripper()
    v, _, radius = _object()
    reach = radius + g.max_opening / 2 + 0.04
    a = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    d = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    for k in range(20):
        towards = np.array([np.cos(k), np.sin(k)])
        bv, bf = facing_board(v, towards, g, np.random.default_rng(k))
        assert bv[:, 2].min() == 0.0 and bv[:, 2].max() >= 0.2
        scene = MeshScene()
        scene.add(bv, bf)
        # horizontal rays from the object's axis at grasp heights: the board is never within reach
        for z in (0.01, 0.06):
            hits = scene.cast(np.broadcast_to([0.0, 0.0, z], d.shape), d)
            assert np.all(hits.t[np.isfinite(hits.t)] >= reach - 1e-6)
            # and it stands on the far side, around the viewing direction
            seen = np.isfinite(hits.t)
            assert seen.any() and np.all(d[seen, :2] @ towards > 0)


def test_edged_table_top_is_flat_at_zero_within_reach_and_ends_beyond_it():
    from graspkit.sim.raycast import MeshScene
    from graspkit.sim.tabletop import Gripper, edged_table

    g = Gripper()
    v, _, radius = _object()
    reach = radius + g.max_opening / 2 + 0.04
    for k in range(10):
        tv, tf = edged_table(v, g, np.random.default_rng(k))
        scene = MeshScene()
        scene.add(tv, tf)
        a = np.linspace(-np.pi, np.pi, 72, endpoint=False)
        near = np.stack([np.cos(a) * reach * 0.99, np.sin(a) * reach * 0.99, np.full_like(a, 1.0)], axis=1)
        hits = scene.cast(near, np.broadcast_to([0.0, 0.0, -1.0], near.shape))
        np.testing.assert_allclose(hits.t, 1.0, atol=1e-5)  # table top at z = 0 everywhere within reach
        far = np.stack([np.cos(a) * 2.5, np.sin(a) * 2.5, np.full_like(a, 1.0)], axis=1)
        assert not np.isfinite(scene.cast(far, np.broadcast_to([0.0, 0.0, -1.0], far.shape)).t).any()
        assert tv[:, 2].min() == -0.03 and tv[:, 2].max() == 0.0


def test_dressing_keeps_the_objects_of_each_scene_and_changes_the_images():
    from graspkit.sim.tabletop import SceneConfig, render_scene

    plain = SceneConfig(size=64).undressed()
    dressed = SceneConfig(size=64, facing_board_probability=1.0, table_edge_probability=1.0, thin_probability=0.0)
    changed = 0
    for i in range(3):  # a sphere, a foam brick, a can (a ring's grasp centres can miss its thin rim)
        a, b = render_scene(i, 11, plain), render_scene(i, 11, dressed)
        assert a.object_id == b.object_id
        changed += not np.array_equal(a.rgb, b.rgb)
        # grasp centres stay on the object in the dressed scene
        r, c = np.rint(b.grasps.y).astype(int), np.rint(b.grasps.x).astype(int)
        assert b.mask[np.clip(r, 0, 63), np.clip(c, 0, 63)].mean() > 0.8
    assert changed == 3


def test_thin_option_flattens_boxes_and_plates_only():
    from graspkit.sim.tabletop import SceneConfig, render_scene

    cfg = SceneConfig(size=64, ycb_fraction=0.0, thin_probability=1.0, facing_board_probability=0.0,
                      table_edge_probability=0.0)
    seen = 0
    for i in range(12):
        s = render_scene(i, 5, cfg)
        if s.object_id.startswith(("box-", "plate-")):
            seen += 1
            from graspkit.geometry.transforms import apply_transform

            pts = s.camera.depth_to_points(np.where(s.mask, s.perfect_depth, 0.0))
            z = apply_transform(s.T_world_camera, pts)[:, 2]
            assert 0.006 < z.max() <= 0.025 + 1e-3  # top 8-25 mm above the table
    assert seen >= 1
