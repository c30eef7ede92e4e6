"""The one preprocessing of the grasp job, stored in every model bundle.

Train, evaluate and predict all call :class:`GraspTransform`; nothing else turns images into
network input, so no scale factor can differ between them (GR-ConvNet's width is scaled by 150 in
evaluation but by S/2 in training; here it is ``width_scale``, saved with the weights).

Pipeline for one RGB-D image ``(H, W)``:

1. an affine map from the image to the ``input_size`` square: by default a centred square crop
   of side ``crop_fraction * min(H, W)`` resized (no labels involved); augmentation composes a
   random rotation / zoom / shift onto it;
2. depth -> height above the dominant far plane (fitted robustly in inverse depth, where a plane is
   exactly affine in pixel coordinates), times ``depth_scale``, clipped to [-1, 1]; missing depth = 0;
3. RGB -> [0, 1], minus the image's per-channel mean, divided by its standard deviation (plus
   ``rgb_eps``), which removes most of the colour and exposure differences between cameras.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from functools import lru_cache

import numpy as np

from graspkit.geometry import Grasps


@dataclass(frozen=True)
class Frame:
    """The affine map from original image pixels to network-input pixels: ``p_in = A @ [x, y, 1]``."""

    A: np.ndarray  # (2, 3)
    size: int

    @property
    def scale(self) -> float:
        """Length scale (input pixels per image pixel); the map is a similarity."""
        return float(np.sqrt(abs(np.linalg.det(self.A[:, :2]))))

    @property
    def rotation(self) -> float:
        """Rotation of the map, radians, in graspkit's angle convention (counter-clockwise on screen)."""
        return float(np.arctan2(-self.A[1, 0], self.A[0, 0]))

    def inverse(self) -> "Frame":
        M = np.vstack([self.A, [0, 0, 1]])
        return Frame(np.linalg.inv(M)[:2], self.size)

    def map_grasps(self, g: Grasps) -> Grasps:
        """Grasps from the source pixels of this map to its target pixels."""
        if len(g) == 0:
            return g
        xy = np.stack([g.x, g.y, np.ones(len(g))], axis=1) @ self.A.T
        s = self.scale
        return Grasps.from_arrays(xy[:, 0], xy[:, 1], g.angle + self.rotation, g.opening * s, g.jaw * s, g.quality)


def similarity(cx: float, cy: float, scale: float, angle: float, tx: float, ty: float) -> np.ndarray:
    """``(2, 3)`` map: about ``(cx, cy)`` rotate by ``angle`` (radians, counter-clockwise on screen) and
    scale by ``scale``, then put that point at ``(tx, ty)``."""
    c, s = np.cos(angle) * scale, np.sin(angle) * scale
    # on screen (y down) a counter-clockwise rotation by a is [[c, s], [-s, c]]
    R = np.array([[c, s], [-s, c]])
    t = np.array([tx, ty]) - R @ np.array([cx, cy])
    return np.hstack([R, t[:, None]])


#: the input channels a grasp network can read (prepare_with_table builds them)
CHANNELS = ("depth", "r", "g", "b")
NAN_RESIZE = ("majority", "any")


@dataclass(frozen=True)
class GraspTransform:
    """Preprocessing parameters; ``to_dict`` / ``from_dict`` store them in ``config["preprocessing"]``."""

    input_size: int = 224
    crop_fraction: float = 1.0
    depth_scale: float = 10.0  # 1 input unit = 10 cm of height
    rgb_eps: float = 0.05
    width_scale: float = 112.0  # width map = opening in input pixels / width_scale
    jaw_ratio: float = 0.5  # jaw size of predicted grasps = opening * jaw_ratio (GG-CNN / GR-ConvNet)
    channels: tuple[str, ...] = ("depth", "r", "g", "b")
    # how depth holes (NaN) survive the resize to the input: "majority" = an input pixel is the mean of
    # the valid source pixels under it, NaN only where fewer than half are valid; "any" = NaN wherever
    # any source pixel is (plain area / linear resampling: a 1 % hole share becomes ~3 % on Jacquard's
    # stereo depth). Bundles from before this option were trained with "any" and keep it.
    nan_resize: str = "majority"

    def __post_init__(self) -> None:
        from graspkit.nn.contract import check_number

        check_number("preprocessing.input_size", self.input_size, 16, 4096, integer=True)
        check_number("preprocessing.crop_fraction", self.crop_fraction, 0.0, 2.0, open_low=True)
        check_number("preprocessing.depth_scale", self.depth_scale, 0.0, open_low=True)
        check_number("preprocessing.rgb_eps", self.rgb_eps, 0.0)
        check_number("preprocessing.width_scale", self.width_scale, 0.0, open_low=True)
        check_number("preprocessing.jaw_ratio", self.jaw_ratio, 0.0, open_low=True)
        if self.nan_resize not in NAN_RESIZE:
            raise ValueError(f"preprocessing.nan_resize: expected one of {list(NAN_RESIZE)}, got {self.nan_resize!r}")
        bad = [c for c in self.channels if c not in CHANNELS]
        if not self.channels or bad or len(set(self.channels)) != len(self.channels):
            raise ValueError(f"preprocessing.channels: expected distinct names from {list(CHANNELS)}, "
                             f"got {list(self.channels)}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "GraspTransform":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"preprocessing: unknown keys {sorted(unknown)}")
        d = dict(d)
        if "channels" in d:
            d["channels"] = tuple(d["channels"])
        d.setdefault("nan_resize", "any")  # what every bundle written before the option was trained with
        return cls(**d)

    def frame(self, height: int, width: int, centre: tuple[float, float] | None = None,
              crop_fraction: float | None = None) -> Frame:
        """The crop-and-resize map of an ``height x width`` image (centred unless ``centre`` is given)."""
        side = (self.crop_fraction if crop_fraction is None else crop_fraction) * min(height, width)
        if centre is None:
            cx, cy = (width - 1) / 2, (height - 1) / 2
        else:  # keep the crop inside the image where possible
            cx = float(np.clip(centre[0], side / 2 - 0.5, width - side / 2 - 0.5)) if side <= width else (width - 1) / 2
            cy = float(np.clip(centre[1], side / 2 - 0.5, height - side / 2 - 0.5)) if side <= height else (height - 1) / 2
        c = (self.input_size - 1) / 2
        return Frame(similarity(cx, cy, self.input_size / side, 0.0, c, c), self.input_size)

    def warp(self, rgb: np.ndarray, depth: np.ndarray, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        """RGB ``(S, S, 3)`` uint8 and depth ``(S, S)`` float32 (NaN = no data) in input pixels."""
        import cv2

        S = frame.size
        d = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float32)
        interp = cv2.INTER_AREA if frame.scale < 0.5 else cv2.INTER_LINEAR
        if np.allclose(frame.A[:, :2], np.diag(np.diag(frame.A[:, :2]))) and interp == cv2.INTER_AREA:
            # pure crop + shrink: resize with area averaging (no aliasing); NaNs spread like linear
            return self._crop_resize(rgb, d, frame)
        rgb_w = cv2.warpAffine(rgb, frame.A, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        resample = lambda a, fill: cv2.warpAffine(a, frame.A, (S, S), flags=cv2.INTER_LINEAR,  # noqa: E731
                                                  borderMode=cv2.BORDER_CONSTANT, borderValue=fill)
        return rgb_w, self._resample_depth(d, resample)

    def _resample_depth(self, d: np.ndarray, resample) -> np.ndarray:
        """``resample(array, border value)`` applied to depth with holes, as :attr:`nan_resize` says."""
        if self.nan_resize == "any":
            return resample(d, float("nan"))
        valid = np.isfinite(d)
        weight = resample(valid.astype(np.float32), 0.0)
        total = resample(np.where(valid, d, 0.0).astype(np.float32), 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(weight >= 0.5, total / weight, np.nan).astype(np.float32)

    def _crop_resize(self, rgb: np.ndarray, depth: np.ndarray, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        S = frame.size
        inv = frame.inverse().A
        x0, y0 = inv @ np.array([-0.5, -0.5, 1.0])
        x1, y1 = inv @ np.array([S - 0.5, S - 0.5, 1.0])
        H, W = depth.shape
        pad = int(np.ceil(max(0.0, -x0, -y0, x1 - W, y1 - H))) + 1
        r = cv2.copyMakeBorder(rgb, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        d = cv2.copyMakeBorder(depth, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=float("nan"))
        xs0, ys0 = int(round(x0 + 0.5)) + pad, int(round(y0 + 0.5)) + pad
        xs1, ys1 = int(round(x1 + 0.5)) + pad, int(round(y1 + 0.5)) + pad
        rc, dc = r[ys0:ys1, xs0:xs1], d[ys0:ys1, xs0:xs1]
        return (cv2.resize(rc, (S, S), interpolation=cv2.INTER_AREA),
                self._resample_depth(dc, lambda a, fill: cv2.resize(a, (S, S), interpolation=cv2.INTER_AREA)))

    def normalise(self, rgb: np.ndarray, depth: np.ndarray, table: TableFit | None = None) -> np.ndarray:
        """Warped RGB ``(S, S, 3)`` uint8 + depth ``(S, S)`` (NaN = none) -> network input ``(4, S, S)`` float32.

        ``table``: the fit of this very depth image, when the caller already has it."""
        height = (table if table is not None else fit_table(depth)).height
        d = np.clip(height * self.depth_scale, -1.0, 1.0)
        x = rgb.astype(np.float32) / 255.0
        x = x - x.reshape(-1, 3).mean(axis=0)
        x = x / (float(x.std()) + self.rgb_eps)
        out = {"depth": d, "r": x[..., 0], "g": x[..., 1], "b": x[..., 2]}
        return np.stack([out[c] for c in self.channels]).astype(np.float32)

    def prepare(self, rgb: np.ndarray, depth: np.ndarray, frame: Frame | None = None) -> tuple[np.ndarray, Frame]:
        """Full-size RGB ``(H, W, 3)`` uint8 and depth ``(H, W)`` metres -> input ``(C, S, S)`` and its frame."""
        x, frame, _ = self.prepare_with_table(rgb, depth, frame)
        return x, frame

    def prepare_with_table(self, rgb: np.ndarray, depth: np.ndarray,
                           frame: Frame | None = None) -> tuple[np.ndarray, Frame, TableFit]:
        """As :meth:`prepare`, plus the table fit of the warped depth (input pixels)."""
        if frame is None:
            frame = self.frame(*depth.shape)
        rgb_w, d_w = self.warp(rgb, depth, frame)
        table = fit_table(d_w)
        return self.normalise(rgb_w, d_w, table), frame, table


def _surface_features(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1)


@dataclass(frozen=True)
class TableFit:
    """The dominant surface of a depth image: ``height`` (metres above it, float32, 0 where unknown
    or behind it), ``support`` (bool: valid pixels lying on it, within the fit's tolerance) and
    ``beyond`` (bool: valid pixels more than the fit's ``below`` behind it: a floor past the table's
    edge, a wall behind it)."""

    height: np.ndarray
    support: np.ndarray
    beyond: np.ndarray


@lru_cache(maxsize=4)
def _grid_features(H: int, W: int) -> np.ndarray:
    """The surface features of every pixel of an ``H x W`` image (read-only; the same few sizes recur)."""
    gy, gx = np.mgrid[0:H, 0:W]
    f = _surface_features(gx / W - 0.5, gy / H - 0.5)
    f.flags.writeable = False
    return f


def _solve_each(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve each square system ``A[i] x = b[i]``; ``ok[i]`` is False (and ``x[i]`` 0) where ``A[i]`` is singular."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0], np.ones(len(A), bool)
    except np.linalg.LinAlgError:  # one singular sample: solve them one by one and skip it
        x, ok = np.zeros(b.shape), np.ones(len(A), bool)
        for i in range(len(A)):
            try:
                x[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                ok[i] = False
        return x, ok


def fit_table(depth: np.ndarray, tolerance: float = 0.008, hypotheses: int = 96, stride: int = 4,
              below: float = 0.03) -> TableFit:
    """Fit the dominant surface (the table) of a depth image ``(H, W)`` metres; NaN = no data.

    The table is fitted by RANSAC in inverse depth as a quadratic in pixel coordinates: a plane is
    exactly affine there for z-depth images, and the quadratic terms absorb the curvature of range
    images (Cornell's tiffs hold distance from the camera, not z). The surface with most points
    within ``tolerance`` metres wins and is refined by least squares on them. Hypotheses come from a generator seeded
    by the image size, so the result is deterministic. Pixels more than ``below`` metres behind the
    plane (walls or floor beyond the table) carry no information about the objects: height 0.
    """
    H, W = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    out = np.zeros((H, W), dtype=np.float32)
    if valid.sum() < 10:
        return TableFit(out, np.zeros((H, W), bool), np.zeros((H, W), bool))
    ys, xs = np.mgrid[0:H:stride, 0:W:stride]
    keep = valid[::stride, ::stride]
    if keep.sum() < 10:
        ys, xs = np.mgrid[0:H, 0:W]
        keep = valid
        z = depth[keep].astype(np.float64)
    else:
        z = depth[::stride, ::stride][keep].astype(np.float64)
    X = _surface_features(xs[keep] / W - 0.5, ys[keep] / H - 0.5)
    inv = 1.0 / z
    rng = np.random.default_rng([H, W])
    # all hypotheses at once: one batched solve and one matrix product instead of a loop of them
    idx = np.stack([rng.choice(len(z), X.shape[1], replace=False) for _ in range(hypotheses)])
    coefs, ok = _solve_each(X[idx], inv[idx])
    pred = X @ coefs.T  # (points, hypotheses)
    inl = (pred > 1e-6) & (np.abs(1.0 / np.maximum(pred, 1e-6) - z[:, None]) < tolerance)
    counts = np.where(ok, inl.sum(axis=0), -1)
    best = inl[:, int(np.argmax(counts))] if ok.any() else None  # the first of the most supported
    coef = np.array([float(np.median(inv)), 0, 0, 0, 0, 0])
    for _ in range(3):  # refine on the inliers
        if best is None or best.sum() < X.shape[1]:
            break
        coef, *_ = np.linalg.lstsq(X[best], inv[best], rcond=None)
        best = np.abs(1.0 / np.maximum(X @ coef, 1e-6) - z) < tolerance
    plane = 1.0 / np.maximum(_grid_features(H, W) @ coef, 1e-6)
    h = plane[valid] - depth[valid]
    out[valid] = np.where(h < -below, 0.0, h).astype(np.float32)
    support = np.zeros((H, W), bool)
    support[valid] = np.abs(h) < tolerance
    beyond = np.zeros((H, W), bool)
    beyond[valid] = h < -below
    return TableFit(out, support, beyond)


def support_hull(support: np.ndarray, min_fraction: float = 0.05, min_piece: float = 0.1) -> np.ndarray | None:
    """The convex hull of the table's support (bool ``(H, W)``), the extent a grasp must lie within.

    The support's large pieces count (each at least ``min_piece`` of the largest: an object lying
    across the table splits it in two), specks that merely happen to lie on the fitted surface do
    not. Objects standing on the table fall inside the hull; walls and clutter past the table's edge
    fall outside it. ``None`` (no restriction) when the support covers less than ``min_fraction``
    of the image, i.e. no table was found.
    """
    import cv2

    if support.mean() < min_fraction:
        return None
    n, labels, stats, _ = cv2.connectedComponentsWithStats(support.astype(np.uint8), connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    pieces = 1 + np.flatnonzero(areas >= min_piece * areas.max())
    pts = cv2.findNonZero(np.isin(labels, pieces).astype(np.uint8))
    mask = np.zeros(support.shape, np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(pts), 1)
    return mask.astype(bool)


def workspace_mask(table: TableFit, max_height: float | None = 0.3, min_height: float = -0.01,
                   dark_area: float = 0.01) -> np.ndarray | None:
    """Where grasps may lie: on the support, i.e. on points at or above the fitted table and inside
    its extent (:func:`support_hull`; None where no table was found).

    Inside the hull, what lies below the table (a floor seen past its edge, the far side of a hole;
    more than ``-min_height`` metres below it) is no workspace, nor is an area without depth that
    reaches the image's border and covers at least ``dark_area`` of the image (the world beyond the
    sensor's range, a dark floor; holes inside it, on an object, are left to the network), nor are
    points more than ``max_height`` metres above the table (the top of a backdrop board; None: no
    limit).
    """
    import cv2

    mask = support_hull(table.support)
    if mask is None:
        return None
    known = (table.height != 0) | table.support | table.beyond  # valid depth (height 0: invalid, or exactly on the table)
    # no depth over a large area reaching the image's border is the world beyond (too far, too dark);
    # holes inside (Kinect holes on a shiny or dark object, stereo holes) are left to the network
    n, parts, stats, _ = cv2.connectedComponentsWithStats((~known).astype(np.uint8), connectivity=8)
    H, W = known.shape
    x0, y0 = stats[1:, cv2.CC_STAT_LEFT], stats[1:, cv2.CC_STAT_TOP]
    x1, y1 = x0 + stats[1:, cv2.CC_STAT_WIDTH], y0 + stats[1:, cv2.CC_STAT_HEIGHT]
    outside = ((x0 == 0) | (y0 == 0) | (x1 == W) | (y1 == H)) & (stats[1:, cv2.CC_STAT_AREA] >= dark_area * H * W)
    dark = np.isin(parts, 1 + np.flatnonzero(outside))
    mask &= ~dark & ~table.beyond & (table.height >= min_height)
    if max_height is not None:
        mask &= table.height <= max_height
    return mask
