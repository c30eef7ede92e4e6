"""The ``rendered`` style: the meshes, the camera's framing and the traced pictures (Mitsuba 3)."""

import numpy as np
import pytest

from graspkit.sim.material_images import material_samples, write_material_dataset
from graspkit.sim.material_render import (BUILDERS, RenderOptions, _bottle, despeckle, frame_extent, grid_surface,
                                          look_at, place_camera, project, render_scene, rest_on_support, revolve)


def _face_normals(V, F):
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


def test_a_cylinder_of_revolution_has_its_radius_and_faces_outwards():
    V, F, UV = revolve(np.full(5, 0.04), np.linspace(0, 0.2, 5), n=36)
    np.testing.assert_allclose(np.hypot(V[:, 0], V[:, 1]), 0.04, atol=1e-12)
    assert V[:, 2].min() == 0 and V[:, 2].max() == pytest.approx(0.2)
    n = _face_normals(V, F)
    c = V[F].mean(1)
    keep = np.linalg.norm(n, axis=1) > 1e-12  # the seam's degenerate triangles have none
    radial = c[keep] * np.array([1, 1, 0])
    assert np.all(np.einsum("ij,ij->i", n[keep], radial) > 0)
    assert UV.min() >= 0 and UV.max() <= 1
    # crushed: y scaled, x not
    Vs, _, _ = revolve(np.full(3, 0.04), np.linspace(0, 0.1, 3), n=36, squash=0.5)
    assert np.abs(Vs[:, 0]).max() == pytest.approx(0.04) and np.abs(Vs[:, 1]).max() == pytest.approx(0.02, rel=0.01)
    # a superellipse fills the square's corners further than the circle does
    Vr, _, _ = revolve(np.full(3, 0.04), np.linspace(0, 0.1, 3), n=64, shape_exp=6)
    assert np.hypot(Vr[:, 0], Vr[:, 1]).max() > 0.04 * 1.2


def test_a_grid_surface_faces_along_du_cross_dv():
    V, F, UV = grid_surface(4, 3, lambda u, v: np.stack([u, v, 0 * u], -1))
    assert len(V) == 12 and len(F) == 2 * 3 * 2
    assert np.all(_face_normals(V, F)[:, 2] > 0)


def test_the_clear_bottle_wall_is_plastic_between_two_surfaces():
    for i in range(40):
        rng = np.random.default_rng([3, i])
        parts = _bottle(rng, RenderOptions(), "clear", [])
        if parts[0].bsdf["type"] not in ("dielectric", "roughdielectric"):
            continue
        outer, inner = parts[0], parts[1]
        assert inner.bsdf is outer.bsdf
        # lying bottles are turned about y: measure the distance from the bottle's own axis
        axis = np.argmax(np.ptp(outer.vertices, 0))
        other = [k for k in range(3) if k != axis]
        ro = np.linalg.norm(outer.vertices[:, other], axis=1).max()
        ri = np.linalg.norm(inner.vertices[:, other], axis=1).max()
        assert 0.0003 < ro - ri < 0.0012  # the wall is 0.4-1 mm thick
        # the inner surface faces the air inside it (towards the axis), the outer one away from it
        for part, sign in ((outer, 1), (inner, -1)):
            n = _face_normals(part.vertices, part.faces)
            c = part.vertices[part.faces].mean(1)
            radial = c.copy()
            radial[:, axis] = 0
            side = np.linalg.norm(n, axis=1) > 1e-14
            dots = np.einsum("ij,ij->i", n[side], radial[side])
            assert np.mean(np.sign(dots) == sign) > 0.95
        break
    else:
        pytest.fail("no clear bottle drawn in 40 tries")


def test_every_object_rests_on_the_support_centred():
    for material, build in BUILDERS.items():
        for i in range(6):
            rng = np.random.default_rng([4, i])
            parts = rest_on_support(build(rng, RenderOptions(), []), rng.uniform(0, 6.28))
            V = np.concatenate([p.vertices for p in parts])
            assert V[:, 2].min() == pytest.approx(0, abs=1e-12)
            np.testing.assert_allclose((V[:, :2].min(0) + V[:, :2].max(0)) / 2, 0, atol=1e-12)
            assert 0.02 < np.ptp(V[:, :2], 0).max() < 1.5  # real sizes, metres


def test_projection_of_known_points():
    eye = np.array([0.0, 0.0, 1.0])
    R = look_at(eye, np.zeros(3), np.array([1.0, 0.0, 0.0]))
    # straight below the camera: the image centre; 90 deg field: 1 m off at 1 m is the frame's edge
    p = project(np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]), eye, R, 90.0, 1.0)
    np.testing.assert_allclose(p[0], [0, 0], atol=1e-12)
    assert abs(p[1, 0]) == pytest.approx(1.0) and p[1, 1] == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(p[2]).all()  # behind the camera
    assert frame_extent(np.array([[0.0, -0.5, 0.0], [0.0, 0.5, 0.0]]), eye, R, 90.0, 1.0) == pytest.approx(0.5)


def test_the_camera_frames_the_object_as_asked():
    box = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.05, 0.05) for z in (0.0, 0.08)])
    for i, extent in enumerate((0.5, 0.8, 1.2)):
        rng = np.random.default_rng([5, i])
        eye, target, up, fov = place_camera(rng, box, extent, RenderOptions(), 4 / 3)
        seen = frame_extent(box, eye, look_at(eye, target, up), fov, 4 / 3)
        assert seen == pytest.approx(extent, rel=0.08)
        assert eye[2] > box[:, 2].max()


def test_despeckle_removes_a_firefly_and_keeps_an_edge():
    img = np.full((20, 20, 3), 0.2)
    img[:, 10:] = 0.8  # an edge
    img[5, 5] = 30.0  # a path that found the lamp
    out = despeckle(img)
    np.testing.assert_allclose(out[5, 5], 0.2)
    mask = np.ones((20, 20), bool)
    mask[5, 5] = False
    np.testing.assert_array_equal(out[mask], img[mask])


def test_bad_options_are_refused_naming_the_field():
    with pytest.raises(ValueError, match="plastic_kinds: unknown 'crate'"):
        RenderOptions(plastic_kinds={"crate": 1.0})
    with pytest.raises(ValueError, match="spp"):
        RenderOptions(spp=0)
    with pytest.raises(ValueError, match="tilt_deg"):
        RenderOptions(tilt_deg=(10.0, 5.0))
    with pytest.raises(ValueError, match="no rendered simulator for material 'glass'"):
        render_scene("glass", np.random.default_rng(0))


def test_rendered_pictures_are_a_pure_function_of_seed_and_index(tmp_path):
    fast = RenderOptions(spp=2, clear_spp_factor=1)
    a = render_scene("plastic", np.random.default_rng([6, 1]), size=48, options=fast)
    b = render_scene("plastic", np.random.default_rng([6, 1]), size=48, options=fast)
    c = render_scene("plastic", np.random.default_rng([6, 2]), size=48, options=fast)
    assert a.image.shape == (48, 48, 3) and a.image.dtype == np.uint8
    np.testing.assert_array_equal(a.image, b.image)
    assert not np.array_equal(a.image, c.image)
    import drjit as dr

    assert dr.thread_count() == 1  # more tracing threads add block borders in a varying order
    dr.set_thread_count(2)  # as a program that chose the variant itself would leave it
    render_scene("plastic", np.random.default_rng([6, 1]), size=48, options=fast)
    assert dr.thread_count() == 1
    assert a.kind.split("/")[0] in ("bottle", "cup", "tray", "lid", "bag")
    # the style through the data set writer, one process and two: the same files
    one, two = tmp_path / "one", tmp_path / "two"
    write_material_dataset(one, 2, seed=7, style="rendered")
    write_material_dataset(two, 2, seed=7, style="rendered", workers=2)
    for f in ("carton/carton_00000.png", "plastic/plastic_00001.png"):
        assert (one / f).read_bytes() == (two / f).read_bytes()
    s = next(material_samples(1, seed=7, style="rendered"))
    assert s.material == "carton" and s.image.shape == (150, 150, 3)
