"""Material image datasets on disk: one sub-folder per class (``<root>/<class>/*.png|jpg``).

This is the layout ``graspkit material simulate`` writes and the one a folder of real webcam
pictures sorted by hand would have. Splits are stratified and reproducible from a seed (paper 001:
60 % training, 20 % validation, 20 % test).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from graspkit.io.errors import DataFormatError

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
SPLIT_FRACTIONS = (0.6, 0.2, 0.2)  #: train, validation, test (paper 001 section 5.3)


@dataclass
class MaterialDataset:
    images: np.ndarray  # (N, S, S, 3) uint8 RGB, resized to the transform size
    labels: np.ndarray  # (N,) int64 index into classes
    classes: list[str]
    files: list[str]

    def __len__(self) -> int:
        return len(self.labels)

    def subset(self, idx: np.ndarray) -> "MaterialDataset":
        return MaterialDataset(self.images[idx], self.labels[idx], self.classes, [self.files[i] for i in idx])


def read_rgb(path: str | Path) -> np.ndarray:
    """Read an image file as ``(H, W, 3)`` uint8 RGB (grey is replicated, alpha dropped)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image file")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataFormatError("not a readable image (PNG, JPEG, BMP or TIFF expected)", path=path)
    if img.dtype != np.uint8:
        raise DataFormatError(f"expected 8-bit colour, got {img.dtype}", path=path)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    elif img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    else:
        raise DataFormatError(f"expected 1, 3 or 4 channels, got {img.shape[2]}", path=path)
    return img


#: least image side (px): a smaller picture, resized to the network's 150 px, shows no material
MIN_IMAGE_SIDE = 16


def read_checked(path: Path) -> np.ndarray:
    """:func:`read_rgb`, refusing (naming the file) an image the classifier cannot judge: below
    :data:`MIN_IMAGE_SIDE` px or of one colour (the model contract's ``check_image``)."""
    from graspkit.nn.contract import InputError, check_image

    img = read_rgb(path)
    try:
        check_image(img, "image", MIN_IMAGE_SIDE)
    except InputError as exc:
        raise DataFormatError(exc.reason, path=path) from None
    return img


def load_image_folder(root: str | Path, classes: list[str] | None = None, size: int = 150,
                      exact: bool = False) -> MaterialDataset:
    """Read ``root/<class>/*`` for each class (default: every sub-folder, sorted), resized to ``size``.

    Every image is checked (:func:`read_checked`). With ``exact`` (evaluating a model that knows
    ``classes``) a class folder that is not one of ``classes`` is refused rather than left out."""
    from graspkit.material.transform import MaterialTransform

    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such dataset folder")
    found = sorted(p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    classes = list(classes) if classes else found
    extra = [name for name in found if name not in classes]
    if exact and extra:
        raise DataFormatError(f"class folder {extra[0]!r} is not one of the model's classes {classes}; "
                              f"its images cannot be scored (move it out of the dataset)", path=root / extra[0])
    if len(classes) < 2:
        raise DataFormatError(f"expected a sub-folder per class (at least 2), found {found}", path=root)
    transform = MaterialTransform(size=size)
    images, labels, files = [], [], []
    for k, name in enumerate(classes):
        folder = root / name
        if not folder.is_dir():
            raise DataFormatError(f"no folder for class {name!r} (found {found})", path=root, field=name)
        paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        others = [p.name for p in folder.iterdir() if p.is_file() and p.suffix.lower() not in IMAGE_SUFFIXES
                  and not p.name.startswith(".")]
        if others:  # not images by their suffix: not used, and said so
            log.warning("%s: %d file(s) that are not %s images are not used (first: %s)", folder, len(others),
                        "/".join(IMAGE_SUFFIXES), sorted(others)[0])
        if not paths:
            raise DataFormatError(f"class {name!r} has no images ({', '.join(IMAGE_SUFFIXES)})", path=folder)
        for p in paths:
            images.append(transform.resize(read_checked(p)))
            labels.append(k)
            files.append(str(p.relative_to(root)))
    log.info("read %d images of %d classes from %s", len(labels), len(classes), root)
    return MaterialDataset(np.stack(images), np.asarray(labels, np.int64), classes, files)


def split_indices(labels: np.ndarray, seed: int,
                  fractions: tuple[float, float, float] = SPLIT_FRACTIONS) -> dict[str, np.ndarray]:
    """Stratified ``train`` / ``val`` / ``test`` index arrays, reproducible from ``seed``."""
    if abs(sum(fractions) - 1) > 1e-9 or min(fractions) < 0:
        raise ValueError(f"split fractions must be >= 0 and sum to 1, got {fractions}")
    rng = np.random.default_rng([seed, 60_20_20])
    parts: dict[str, list[np.ndarray]] = {"train": [], "val": [], "test": []}
    for k in np.unique(labels):
        idx = rng.permutation(np.flatnonzero(labels == k))
        n_train = int(round(fractions[0] * len(idx)))
        n_val = int(round(fractions[1] * len(idx)))
        parts["train"].append(idx[:n_train])
        parts["val"].append(idx[n_train:n_train + n_val])
        parts["test"].append(idx[n_train + n_val:])
    return {k: np.sort(np.concatenate(v)) for k, v in parts.items()}
