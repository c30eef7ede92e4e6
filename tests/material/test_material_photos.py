"""The ``photo`` style of the material simulator: deterministic, every option does what it says."""

import cv2
import numpy as np
import pytest

from graspkit.sim.material_images import material_samples
from graspkit.sim.material_photos import PhotoOptions, _Frame, _refract, object_extent, render_photo


def _photos(n, seed, **options):
    opts = PhotoOptions(**options)
    return [render_photo(("carton", "plastic")[i % 2], np.random.default_rng([seed, i]), options=opts) for i in range(n)]


def test_photos_are_a_pure_function_of_seed_and_index():
    a = list(material_samples(4, seed=5, style="photo"))
    b = list(material_samples(4, seed=5, style="photo"))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.image, y.image)
        assert x.image.shape == (150, 150, 3) and x.image.dtype == np.uint8
    assert [s.material for s in a] == ["carton", "plastic"] * 2
    assert not np.array_equal(a[0].image, next(material_samples(1, seed=6, style="photo")).image)
    with pytest.raises(ValueError, match="style: expected one of studio, photo, framed"):
        next(material_samples(1, seed=0, style="painting"))


def test_every_kind_look_and_background_is_drawn():
    kinds = [s.kind.split("/") for s in material_samples(120, seed=3, style="photo")]
    carton = {k[0] for k in kinds if k[0] in ("sheet", "box", "torn")}
    boards = {k[1] for k in kinds if k[0] in ("sheet", "box", "torn")}
    plastic = {k[0] for k in kinds if k[0] in ("bottle", "lid", "tray", "cup", "bag")}
    looks = {k[1] for k in kinds if k[0] in ("bottle", "lid", "tray", "cup", "bag")}
    assert carton == {"sheet", "box", "torn"} and boards == {"kraft", "white", "printed"}
    assert plastic == {"bottle", "lid", "tray", "cup", "bag"} and looks >= {"clear", "white", "coloured"}
    assert {k[-1] for k in kinds} == {"white", "floor", "conveyor", "clutter"}
    parts = {p for k in kinds for p in k}
    assert {"print", "tape", "label", "fold", "flaps"} <= parts


def _border_white_share(image):
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV_FULL).astype(np.float32) / 255
    border = np.ones(image.shape[:2], bool)
    border[12:-12, 12:-12] = False
    return float(((hsv[..., 1] < 0.12) & (hsv[..., 2] > 0.6))[border].mean())


def test_background_option_and_framing_from_the_field_of_view():
    """A white board shows round a plastic object when the camera sees 60 cm; much less of it when
    it sees 25 cm (the same objects fill more of the frame), and none on a conveyor belt."""
    kw = dict(plastic_kinds={"bottle": 1}, plastics={"coloured": 1}, gain=(1, 1), vignetting=(0, 0), glare_p=0,
              colour_temperature=(0, 0), green_tint=(0, 0))
    wide = _photos(16, 1, backgrounds={"white": 1}, field_of_view_m=(0.6, 0.6), **kw)[1::2]
    narrow = _photos(16, 1, backgrounds={"white": 1}, field_of_view_m=(0.25, 0.25), **kw)[1::2]
    belt = _photos(16, 1, backgrounds={"conveyor": 1}, field_of_view_m=(0.6, 0.6), **kw)[1::2]
    w, n, b = (np.mean([_border_white_share(s.image) for s in x]) for x in (wide, narrow, belt))
    assert w > 0.85 and b < 0.05 and n < w - 0.04
    assert all(s.kind.endswith("/conveyor") for s in belt)


def _object_extent_in_image(image):
    """The longer side of the box round the pixels that are not the white board, over the frame."""
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV_FULL).astype(np.float32) / 255
    thing = (hsv[..., 1] > 0.2) | (hsv[..., 2] < 0.55)
    thing = cv2.morphologyEx(thing.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    ys, xs = np.nonzero(thing)
    return max(np.ptp(xs) + 1, np.ptp(ys) + 1) / image.shape[0]


def test_object_framing_spans_the_drawn_extent_whatever_the_class():
    """Framed on the object, a bottle and a carton panel both span the drawn 60 % of the frame; a
    platform camera seeing 60 cm shows the same bottle far smaller than the panel (the scale cue
    that tells the classes apart in simulation and not in photos taken by a person)."""
    kw = dict(backgrounds={"white": 1}, plastic_kinds={"bottle": 1}, plastics={"coloured": 1}, carton_kinds={"sheet": 1},
              boards={"kraft": 1}, shadow_p=0, gain=(1, 1), vignetting=(0, 0), glare_p=0, noise=(0, 0),
              colour_temperature=(0, 0), green_tint=(0, 0), jpeg_p=0, squash_p=0)
    framed = _photos(16, 3, framing="object", object_extent=(0.6, 0.6), closeup_p=0, **kw)
    fixed = _photos(16, 3, field_of_view_m=(0.6, 0.6), **kw)
    ext = {name: [np.median([_object_extent_in_image(s.image) for s in x[k::2]]) for k in (0, 1)]
           for name, x in (("framed", framed), ("fixed", fixed))}
    carton, plastic = ext["framed"]
    assert 0.5 < carton < 0.68 and 0.5 < plastic < 0.68
    assert ext["fixed"][1] < 0.7 * ext["fixed"][0]


def test_object_extent_is_the_longer_side_over_the_frame():
    mask = np.zeros((100, 200), np.float32)
    assert object_extent(mask) == 0.0
    mask[10:40, 50:110] = 1.0  # 30 rows of 100, 60 columns of 200: 0.30 either way
    assert object_extent(mask) == pytest.approx(0.3)
    mask[10:90, 50:60] = 1.0  # now 80 rows tall
    assert object_extent(mask) == pytest.approx(0.8)


def test_framed_style_is_a_pure_function_of_seed_and_index_and_differs_from_photo():
    a = list(material_samples(4, seed=5, style="framed"))
    b = list(material_samples(4, seed=5, style="framed"))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.image, y.image)
    photo = list(material_samples(4, seed=5, style="photo"))
    assert [s.material for s in a] == [s.material for s in photo]
    assert not any(np.array_equal(x.image, y.image) for x, y in zip(a, photo))


def test_framing_options_are_checked():
    with pytest.raises(ValueError, match="framing: expected one of platform, object, got 'zoom'"):
        PhotoOptions(framing="zoom")
    with pytest.raises(ValueError, match="object_extent"):
        PhotoOptions(object_extent=(0.9, 0.4))
    with pytest.raises(ValueError, match="closeup_p"):
        PhotoOptions(closeup_p=-0.1)


def _blockiness(image):
    """Mean jump across 8 px JPEG block borders minus the mean jump elsewhere (grey, columns)."""
    g = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    d = np.abs(np.diff(g, axis=1))
    at = np.zeros(d.shape[1], bool)
    at[7::8] = True
    return float(d[:, at].mean() - d[:, ~at].mean())


def test_jpeg_option_leaves_block_artefacts_and_noise_option_adds_noise():
    kw = dict(squash_p=0, blur_px=(0.2, 0.2), noise=(0.0, 0.0))
    plain = _photos(8, 2, jpeg_p=0, **kw)
    coarse = _photos(8, 2, jpeg_p=1, jpeg_quality=(15, 15), **kw)
    assert np.mean([_blockiness(s.image) for s in coarse]) > np.mean([_blockiness(s.image) for s in plain]) + 0.3
    noisy = _photos(8, 2, jpeg_p=0, squash_p=0, blur_px=(0.2, 0.2), noise=(0.05, 0.05))
    # the same scenes (the same draws) with sensor noise of std 0.05 at twice the output size:
    # averaged over 2 x 2 pixels and scaled by sqrt(signal), about 0.05 / 2 * 0.9 * 255 = 5.7 grey levels
    diff = [np.std(a.image.astype(np.float32) - b.image.astype(np.float32)) for a, b in zip(noisy, plain)]
    assert 3.5 < np.median(diff) < 8


def test_clear_plastic_refracts_the_background_by_the_stated_displacement():
    """Through a clear body the background is displaced across the body's axis by strength x across:
    on a background that grows linearly down the image, the shift reads back exactly."""
    h, w = 60, 80
    ramp = np.repeat(np.linspace(0, 1, h, dtype=np.float32)[:, None], w, axis=1)
    bg = np.repeat(ramp[..., None], 3, axis=2)
    frame = _Frame((h, w), np.array([w / 2, h / 2]), 0.0)  # axis along x, across = down the image
    across = np.full((h, w), 0.5, np.float32)
    seen = _refract(bg, frame, across, strength=8.0, tint=np.ones(3, np.float32))
    slope = 1 / (h - 1)
    inner = seen[15:45, 10:70, 0] - bg[15:45, 10:70, 0]
    np.testing.assert_allclose(inner, 0.5 * 8.0 * slope, atol=2e-3)


def test_kraft_board_reads_brown_and_options_are_checked():
    kraft = _photos(12, 4, boards={"kraft": 1}, carton_kinds={"sheet": 1}, field_of_view_m=(0.25, 0.25),
                    backgrounds={"white": 1}, colour_temperature=(0, 0), green_tint=(0, 0))[::2]
    hue = [np.median(cv2.cvtColor(s.image, cv2.COLOR_RGB2HSV_FULL)[50:100, 50:100, 0]) * 360 / 256 for s in kraft]
    assert 15 < np.median(hue) < 45
    with pytest.raises(ValueError, match="backgrounds: unknown 'sky'"):
        PhotoOptions(backgrounds={"sky": 1.0})
    with pytest.raises(ValueError, match="jpeg_quality"):
        PhotoOptions(jpeg_quality=(90, 40))
    with pytest.raises(ValueError, match="glare_p"):
        PhotoOptions(glare_p=1.5)
    with pytest.raises(ValueError, match="no photo simulator for material 'glass'"):
        render_photo("glass", np.random.default_rng(0))
