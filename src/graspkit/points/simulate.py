"""Write simulated datasets in the points label format (images/ + labels.json), deterministically.

``conveyor``: RGB scenes of paper 002 (:mod:`graspkit.sim.conveyor`); ``supports``: monochrome
triangular supports of paper 003 (:mod:`graspkit.sim.supports`) with analytic (or image-processed)
centres of gravity, optionally each scene again with the background replaced (paper 003).
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np

from graspkit.io.atomic import atomic_path
from graspkit.io.point_labels import ImageLabels, LabelledPoint, write_point_labels
from graspkit.runtime import track

log = logging.getLogger(__name__)

KINDS = ("conveyor", "supports")


def _write_png(path: Path, image: np.ndarray) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        img = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"could not write {path}")


def simulate(kind: str, n_images: int, out: str | Path, seed: int = 0, surfaces: list[str] | None = None,
             backgrounds: list[str] | None = None, cog_method: str = "analytic") -> Path:
    """Simulate ``n_images`` scenes into ``out`` and return the label file.

    ``surfaces`` (conveyor) picks the surfaces drawn from, default the five training ones;
    ``backgrounds`` (supports) adds a copy of every scene per named replacement background
    (``light``, ``dark``, ``black``); ``cog_method`` (supports) labels centres with the analytic
    formula or the image-processing method.
    """
    out = Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([seed, KINDS.index(kind) if kind in KINDS else 99])
    records: list[ImageLabels] = []
    if kind == "conveyor":
        from graspkit.sim import conveyor

        names = surfaces or conveyor.SURFACES
        for name in names:
            if name not in conveyor.ALL_SURFACES:
                raise ValueError(f"unknown surface {name!r}; expected some of {conveyor.ALL_SURFACES}")
        for i in track(range(n_images), f"simulate {kind}", total=n_images):
            surface = names[i % len(names)]
            img, objs = conveyor.render_scene(rng, surface)
            file = f"images/{i:06d}.png"
            _write_png(out / file, img)
            records.append(ImageLabels(file, img.shape[1], img.shape[0], conveyor.grasp_labels(objs),
                                       meta={"surface": surface}))
        path = write_point_labels(out, conveyor.OBJECT_TYPES, records)
    elif kind == "supports":
        from graspkit.points.cog import processed_centres_of_gravity
        from graspkit.sim import supports

        extra = backgrounds or []
        for name in extra:
            if name not in supports.BACKGROUNDS:
                raise ValueError(f"unknown background {name!r}; expected some of {list(supports.BACKGROUNDS)}")
        if cog_method not in ("analytic", "processed"):
            raise ValueError(f"cog_method must be 'analytic' or 'processed', got {cog_method!r}")
        for i in track(range(n_images), f"simulate {kind}", total=n_images):
            img, sups, cover = supports.render_supports(rng)
            points, centres = supports.support_labels(sups)
            if cog_method == "processed":
                centres = _processed_centres(img, centres, processed_centres_of_gravity)
            variants = [("original", img)] + [(b, supports.replace_background(img, cover, supports.BACKGROUNDS[b], rng))
                                              for b in extra]
            for bg, im in variants:
                file = f"images/{i:06d}{'' if bg == 'original' else '-' + bg}.png"
                _write_png(out / file, im)
                records.append(ImageLabels(file, im.shape[1], im.shape[0], points, centres,
                                           meta={"background": bg, "cog_method": cog_method}))
        path = write_point_labels(out, supports.SIZE_NAMES, records, centre_classes=supports.SIZE_NAMES)
    else:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    log.info("wrote %d images to %s", len(records), out)
    return path


def _processed_centres(img, analytic: list[LabelledPoint], method) -> list[LabelledPoint]:
    """Replace each analytic centre by the nearest image-processing centre (type and radius kept)."""
    measured = method(img)
    out = []
    for c in analytic:
        if not measured:
            out.append(c)
            continue
        m = min(measured, key=lambda m: (m.x - c.x) ** 2 + (m.y - c.y) ** 2)
        out.append(LabelledPoint(m.x, m.y, c.type, c.radius))
    return out
