"""Centre-of-gravity labels of paper 003 (section 2.1), by two independent methods.

* analytic: the composite-area formula (outer rounded triangle minus inner rounded triangle minus
  mounting holes), :func:`graspkit.sim.supports.analytic_centre_of_gravity`, from the design drawing;
* image processing: threshold the grey image, fill the object, take the large cut-out as the
  filled object minus the thresholded one (its largest component; screw holes are neglected, as
  in the paper), and compose the two centres from image moments.

The two agree on simulated supports to within :data:`AGREEMENT_TOLERANCE_PX` (the screw holes
that the image method neglects shift the centre by less than that; see tests/points).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage
from skimage import measure

from graspkit.sim.supports import analytic_centre_of_gravity  # noqa: F401  (the analytic method)

#: stated agreement of the two methods on simulated 288 x 288 supports, in input pixels
AGREEMENT_TOLERANCE_PX = 1.0
MIN_OBJECT_AREA = 200  # px: smaller blobs are noise, not supports


@dataclass(frozen=True)
class MeasuredCentre:
    """Centre of gravity ``(x, y)`` in pixels of one object and the areas that made it."""

    x: float
    y: float
    filled_area: float
    cutout_area: float

    @property
    def area(self) -> float:
        return self.filled_area - self.cutout_area


def object_mask(image: np.ndarray) -> np.ndarray:
    """Binary object mask ``(H, W)`` bool of a grey image (uint8) by Otsu's threshold; the polarity
    is chosen so that the image border is background (objects may be brighter or darker)."""
    if image.ndim != 2:
        raise ValueError(f"expected a (H, W) grey image, got shape {image.shape}")
    blurred = cv2.GaussianBlur(image, (3, 3), 0)
    _, binary = cv2.threshold(blurred, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    binary = binary.astype(bool)
    border = np.concatenate([binary[0], binary[-1], binary[:, 0], binary[:, -1]])
    if border.mean() > 0.5:
        binary = ~binary
    return ndimage.binary_opening(binary, iterations=1)


def processed_centres_of_gravity(image: np.ndarray) -> list[MeasuredCentre]:
    """Image-processing centres of gravity of every object in a grey image, largest first."""
    binary = object_mask(image)
    filled = ndimage.binary_fill_holes(binary)
    labels = measure.label(filled, connectivity=2)
    out = []
    for region in measure.regionprops(labels):
        if region.area < MIN_OBJECT_AREA:
            continue
        obj_filled = labels == region.label
        cut = obj_filled & ~binary
        cut_labels = measure.label(cut, connectivity=1)
        m_f = cv2.moments(obj_filled.astype(np.uint8), binaryImage=True)
        a_f, x_f, y_f = m_f["m00"], m_f["m10"], m_f["m01"]
        a_c = x_c = y_c = 0.0
        if cut_labels.max() > 0:
            biggest = 1 + int(np.argmax(np.bincount(cut_labels.ravel())[1:]))
            m_c = cv2.moments((cut_labels == biggest).astype(np.uint8), binaryImage=True)
            a_c, x_c, y_c = m_c["m00"], m_c["m10"], m_c["m01"]
        area = a_f - a_c
        out.append(MeasuredCentre((x_f - x_c) / area, (y_f - y_c) / area, float(a_f), float(a_c)))
    out.sort(key=lambda c: -c.area)
    return out
