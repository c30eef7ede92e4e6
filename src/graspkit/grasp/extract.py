"""From the network's maps to grasps: smoothed quality peaks, angle ½·atan2(sin, cos), rescaled width."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from graspkit.geometry import Grasps


@dataclass(frozen=True)
class ExtractionSettings:
    """GR-ConvNet's settings: Gaussian sigma 2 on quality, ``peak_local_max(min_distance=20,
    threshold_abs=0.2)``; ``fallback`` takes the global maximum when no peak clears the threshold.
    ``workspace`` (graspkit's addition) keeps the peaks on the table: walls, floor and clutter beyond
    its edge never get a grasp."""

    sigma: float = 2.0
    width_sigma: float = 1.0
    min_distance: int = 20
    threshold: float = 0.2
    top_k: int = 5
    fallback: bool = True
    workspace: bool = True  # peaks only on the support: within the table's hull, not below it (transform.workspace_mask)
    # None: the grasp sits on the peak pixel (GR-ConvNet). A fraction f: it sits on the quality-weighted
    # centroid of the pixels around the peak (within min_distance) that reach f of the peak's quality
    # and connect to it, the middle of a plateau rather than wherever on it the maximum fell (the
    # plateau pixel nearest that centroid where a curved plateau has it off itself)
    centre_fraction: float | None = None
    # the opening the gripper is sent is the network's times this (jaw size unchanged): a margin for
    # a width map that runs short where narrower grasps overlap (targets paint the narrowest)
    opening_gain: float = 1.0

    def __post_init__(self) -> None:
        from graspkit.nn.contract import check_number

        check_number("extraction.sigma", self.sigma, 0.0, 50.0)
        check_number("extraction.width_sigma", self.width_sigma, 0.0, 50.0)
        check_number("extraction.min_distance", self.min_distance, 1, integer=True)
        check_number("extraction.threshold", self.threshold, 0.0, 1.0)  # quality targets are in [0, 1]
        check_number("extraction.top_k", self.top_k, 1, integer=True)
        for name in ("fallback", "workspace"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"extraction.{name}: expected true or false, got {getattr(self, name)!r}")
        if self.centre_fraction is not None:
            check_number("extraction.centre_fraction", self.centre_fraction)
        check_number("extraction.opening_gain", self.opening_gain)
        if self.centre_fraction is not None and not 0.0 < self.centre_fraction < 1.0:
            raise ValueError(f"extraction.centre_fraction must be in (0, 1) or null, got {self.centre_fraction}")
        if not 0.5 <= self.opening_gain <= 3.0:
            raise ValueError(f"extraction.opening_gain must be in [0.5, 3], got {self.opening_gain}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ExtractionSettings":
        if not isinstance(d, dict):
            raise ValueError(f"extraction: expected an object of settings, got {d!r}")
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"extraction.{unknown[0]}: not an extraction setting "
                             f"(known: {', '.join(cls.__dataclass_fields__)})")
        return cls(**d)


def extract_grasps(maps: dict[str, np.ndarray], width_scale: float, jaw_ratio: float,
                   settings: ExtractionSettings = ExtractionSettings(), workspace: np.ndarray | None = None) -> Grasps:
    """Grasps in input pixels from maps ``{"quality", "cos", "sin", "width"}`` each ``(S, S)``.

    ``workspace`` (bool ``(S, S)``, optional): peaks are looked for only there (quality 0 elsewhere,
    after the smoothing, so the map inside is unchanged).

    ``width_scale`` is the factor stored in the bundle's preprocessing (opening = width * scale);
    the jaw of each grasp is ``opening * jaw_ratio``. Sorted by quality, at most ``top_k``.
    """
    from scipy.ndimage import gaussian_filter
    from skimage.feature.peak import peak_local_max  # the module itself: skimage.feature's lazy loader costs 1.6 ms a call

    q = gaussian_filter(np.asarray(maps["quality"], np.float64), settings.sigma)
    if workspace is not None:
        q = np.where(workspace, q, 0.0)
    w = np.asarray(maps["width"], np.float64)
    if settings.width_sigma:
        w = gaussian_filter(w, settings.width_sigma)
    angle = 0.5 * np.arctan2(np.asarray(maps["sin"], np.float64), np.asarray(maps["cos"], np.float64))
    peaks = peak_local_max(q, min_distance=settings.min_distance, threshold_abs=settings.threshold,
                           num_peaks=settings.top_k, exclude_border=False)
    if len(peaks) == 0 and settings.fallback:  # the best pixel, inside the workspace even where q < 0 there
        best = q if workspace is None or not workspace.any() else np.where(workspace, q, -np.inf)
        peaks = np.array([np.unravel_index(int(np.argmax(best)), q.shape)])
    if len(peaks) == 0:
        return Grasps.empty()
    r, c = peaks[:, 0], peaks[:, 1]
    quality = q[r, c]
    y, x = r.astype(np.float64), c.astype(np.float64)
    if settings.centre_fraction is not None:
        y, x = plateau_centres(q, r, c, settings.centre_fraction, settings.min_distance)
        r, c = np.rint(y).astype(int), np.rint(x).astype(int)
    opening = np.maximum(w[r, c] * width_scale, 1.0)
    g = Grasps.from_arrays(x, y, angle[r, c], opening * settings.opening_gain,
                           np.maximum(opening * jaw_ratio, 1.0), quality)
    return g.sorted_by_quality()


def plateau_centres(q: np.ndarray, rows: np.ndarray, cols: np.ndarray, fraction: float,
                    radius: int) -> tuple[np.ndarray, np.ndarray]:
    """For each peak, the quality-weighted centroid ``(row, col)`` of the pixels within ``radius`` that
    reach ``fraction`` of its quality and connect to it (8-neighbours).

    A curved plateau (the rim of a ring, a handle) can have its centroid off itself, over a hole;
    then the plateau pixel nearest the centroid is taken, so a grasp never leaves its plateau."""
    from scipy.ndimage import label

    H, W = q.shape
    out_r, out_c = np.empty(len(rows)), np.empty(len(rows))
    for i, (r, c) in enumerate(zip(rows.tolist(), cols.tolist())):
        r0, r1, c0, c1 = max(r - radius, 0), min(r + radius + 1, H), max(c - radius, 0), min(c + radius + 1, W)
        win = q[r0:r1, c0:c1]
        parts, _ = label(win >= fraction * q[r, c], structure=np.ones((3, 3)))
        plateau = parts == parts[r - r0, c - c0]
        rr, cc = np.nonzero(plateau)
        weight = win[rr, cc]
        y, x = float(np.sum(rr * weight) / np.sum(weight)), float(np.sum(cc * weight) / np.sum(weight))
        if not plateau[int(round(y)), int(round(x))]:
            k = int(np.argmin((rr - y) ** 2 + (cc - x) ** 2))
            y, x = float(rr[k]), float(cc[k])
        out_r[i], out_c[i] = r0 + y, c0 + x
    return out_r, out_c


def set_extraction(folder, changes: dict, command: str) -> ExtractionSettings:
    """Change the extraction settings stored in the grasp bundle ``folder`` (weights untouched).

    ``changes`` maps field names of :class:`ExtractionSettings` to new values (``centre_fraction``
    may be None). The new settings are checked before anything is written; ``config.json`` and
    ``card.md`` are rewritten atomically, the card gaining a line with ``command`` and the change.
    """
    from datetime import datetime, timezone
    from pathlib import Path

    from graspkit.io.errors import DataFormatError
    from graspkit.nn.bundle import CARD, CONFIG, read_config, update_bundle
    from graspkit.io.textfile import read_text

    folder = Path(folder)
    config = read_config(folder)
    unknown = sorted(set(changes) - set(ExtractionSettings.__dataclass_fields__))
    if unknown:
        raise ValueError(f"not extraction settings: {unknown}")
    try:
        old = ExtractionSettings.from_dict(config.get("extraction", {}))
    except TypeError as exc:
        raise DataFormatError(f"not a grasp model's extraction settings ({exc})", path=folder / CONFIG,
                              field="extraction") from None
    new = ExtractionSettings.from_dict({**old.to_dict(), **changes})  # __post_init__ checks the values
    config["extraction"] = new.to_dict()
    config.setdefault("thresholds", {})["quality"] = new.threshold
    diff = {k: [v, new.to_dict()[k]] for k, v in old.to_dict().items() if new.to_dict()[k] != v}
    if not diff:
        return new
    card_path = folder / CARD
    card = read_text(card_path) if card_path.is_file() else ""
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = ", ".join(f"{k} {a} -> {b}" for k, (a, b) in diff.items())
    update_bundle(folder, {CONFIG: config,
                           CARD: card.rstrip("\n") + f"\n\nExtraction changed {stamp} by `{command}`: {lines}.\n"})
    return new
