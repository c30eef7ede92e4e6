"""The three labelling tasks, chosen by what DATA holds.

=============  ================================================  ============================  =================
kind           DATA                                              one item                      exports
=============  ================================================  ============================  =================
``pairs``      verify data (state tables ``*.tsv`` below DATA)   a consecutive pair of states  ``verify-labels``
``rectangles`` Cornell (``pcd*r.png``) or Jacquard               an RGB-D image                ``cornell`` or
               (``*_RGB.png``; ``grasp simulate`` output)                                      ``jacquard``
``points``     a points folder (``labels.json`` + images)        an image                      ``points``
=============  ================================================  ============================  =================

An item is named inside DATA by its ``key`` (a relative path and what it picks out there); the
client only ever sends an item's database id, and every file read is found from the key by the
task itself, inside DATA. A task also gives the pictures of an item (PNG bytes), its starting
label (what the data's own label files hold), the model's guess with the item's queue priority
(lower = ask first), and checks a label the browser sends (:class:`LabelError` names the field).
"""

from __future__ import annotations

import logging
import math
import re
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.io.images import encode_png

log = logging.getLogger(__name__)

#: queue orders: ``uncertainty`` (the model's least sure first), ``disagreement`` (the model most
#: against the data's own labels first), ``data`` (DATA's own order)
ORDERS = ("uncertainty", "disagreement", "data")
PAIR_LABELS = {"success": 0, "failure": 1, "not_evaluable": None}
MAX_RECTANGLES = 5000  # simulated Jacquard views hold several hundred
MAX_POINTS = 500
MAX_MODE_CHARS = 80


class LabelError(ValueError):
    """A label the browser sent that cannot be stored; ``field`` names the JSON field."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


def _number(value: Any, field: str, low: float | None = None, high: float | None = None,
            open_low: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise LabelError(field, f"expected a finite number, got {value!r}")
    v = float(value)
    if low is not None and (v <= low if open_low else v < low) or high is not None and v > high:
        lo = "(-inf" if low is None else f"{'(' if open_low else '['}{low:g}"
        hi = "inf)" if high is None else f"{high:g}]"
        raise LabelError(field, f"expected a number in {lo}, {hi}, got {v:g}")
    return v


def _list(value: Any, field: str, most: int) -> list:
    if not isinstance(value, list):
        raise LabelError(field, f"expected a list, got {type(value).__name__}")
    if len(value) > most:
        raise LabelError(field, f"at most {most} entries, got {len(value)}")
    return value


def _object(value: Any, field: str, keys: set[str]) -> dict:
    if not isinstance(value, dict):
        raise LabelError(field, f"expected an object, got {type(value).__name__}")
    unknown = sorted(set(value) - keys)
    if unknown:
        raise LabelError(f"{field}.{unknown[0]}", f"unknown field (expected {', '.join(sorted(keys))})")
    return value


class _Cache:
    """A small LRU of computed values (pictures, loaded states) keyed by anything hashable."""

    def __init__(self, size: int) -> None:
        self.size, self._d = size, OrderedDict()

    def get(self, key: Any, make: Callable[[], Any]) -> Any:
        if key in self._d:
            self._d.move_to_end(key)
            return self._d[key]
        value = make()
        self._d[key] = value
        while len(self._d) > self.size:
            self._d.popitem(last=False)
        return value


png = encode_png  # the pictures the labelling app serves


def depth_picture(depth: np.ndarray, valid: np.ndarray | None = None) -> bytes:
    """A depth / range image as a colour PNG: near bright, far dark, no data black."""
    import cv2

    d = np.asarray(depth, np.float64)
    ok = np.isfinite(d) & (d > 0) if valid is None else valid & np.isfinite(d)
    out = np.zeros(d.shape + (3,), np.uint8)
    if ok.any():
        lo, hi = np.percentile(d[ok], [2, 98])
        scaled = np.clip((hi - d) / max(hi - lo, 1e-9), 0, 1)
        colour = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)
        out[ok] = colour[ok]
    return png(out)


def difference_picture(g_mm: np.ndarray, valid: np.ndarray, scale_mm: float = 300.0) -> bytes:
    """G = after - before as a PNG: red where the scene moved away (something left), blue where it
    came nearer, white where nothing changed, grey where either scan has no return."""
    t = np.clip(np.asarray(g_mm, np.float64) / scale_mm, -1, 1)
    white = 1 - np.abs(t)
    b = np.where(t < 0, 1.0, white)
    r = np.where(t > 0, 1.0, white)
    out = (np.stack([b, white, r], axis=-1) * 255).astype(np.uint8)  # BGR for cv2
    out[~valid] = (90, 90, 90)
    return png(out)


class Task:
    """What every task kind offers the app and the exporter."""

    kind = ""
    #: the export formats this DATA can be written as
    formats: tuple[str, ...] = ()
    #: the job whose model makes the guesses, and its shipped default
    job = ""
    default_model: str | None = None

    def __init__(self, root: Path) -> None:
        self.root = root
        self._pictures = _Cache(64)

    def keys(self) -> list[str]:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """What the page needs to know about the task (kind, classes, the keys it listens to)."""
        return {"kind": self.kind, "formats": list(self.formats)}

    def info(self, key: str) -> dict[str, Any]:
        """What the page shows about one item besides its pictures."""
        return {"name": key}

    def picture_names(self) -> tuple[str, ...]:
        raise NotImplementedError

    def picture(self, key: str, which: str) -> bytes:
        if which not in self.picture_names():
            raise LabelError("picture", f"expected one of {', '.join(self.picture_names())}, got {which!r}")
        return self._pictures.get((key, which), lambda: self._picture(key, which))

    def _picture(self, key: str, which: str) -> bytes:
        raise NotImplementedError

    def start(self, key: str) -> Any:
        """The label the data's own files hold for this item (``None``: none)."""
        return None

    def check(self, key: str, value: Any) -> Any:
        """The label as stored (checked, rounded to what the export writes)."""
        raise NotImplementedError

    def guesses(self, predictor: Any, keys: Sequence[str], order: str) -> dict[str, tuple[float | None, Any]]:
        """Key -> (priority for ``order``, the model's guess as JSON)."""
        raise NotImplementedError

    def model_fits(self, predictor: Any) -> str | None:
        """Why ``predictor`` cannot guess for this data (``None`` when it can)."""
        job = getattr(getattr(predictor, "config", None), "job", None)
        return None if job == self.job else f"a {job} model cannot guess {self.kind} (give a {self.job} model)"

    def _file(self, rel: str) -> Path:
        """A file of DATA named by a key: resolved, and refused when it lies outside DATA."""
        path = (self.root / rel).resolve()
        if not path.is_relative_to(self.root):
            raise LabelError("item", "names a file outside DATA")
        return path


# ------------------------------------------------------------------------------------- pick pairs

class PairsTask(Task):
    """Verify data: every consecutive pair of states (``seq_num`` n, n + 1) of each state table."""

    kind = "pairs"
    formats = ("verify-labels",)
    job = "verify"
    default_model = "verify-default"
    _KEY = re.compile(r"^(.+)#(-?\d+)-(-?\d+)$")

    def __init__(self, root: Path, tables: list[Path]) -> None:
        super().__init__(root)
        self.tables = tables
        self._states = _Cache(4)

    def keys(self) -> list[str]:
        out = []
        for table in self.tables:
            rel = table.relative_to(self.root).as_posix()
            seqs = _seq_numbers(table)
            out += [f"{rel}#{a}-{b}" for a, b in zip(seqs, seqs[1:]) if b == a + 1]
        return out

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "labels": list(PAIR_LABELS)}

    def parse(self, key: str) -> tuple[str, int, int]:
        m = self._KEY.match(key)
        if m is None:  # pragma: no cover - keys are made by keys()
            raise LabelError("item", f"not a pair key: {key!r}")
        return m.group(1), int(m.group(2)), int(m.group(3))

    def scans(self, key: str):
        from graspkit.io.container_scans import read_state_table

        rel, b, a = self.parse(key)
        states = self._states.get(rel, lambda: {s.seq_num: s for s in read_state_table(self._file(rel))})
        if b not in states or a not in states:
            raise LabelError("item", f"{rel} no longer holds states {b} and {a}")
        return states[b], states[a]

    def info(self, key: str) -> dict[str, Any]:
        rel, b, a = self.parse(key)
        return {"name": key, "table": rel, "before_seq": b, "after_seq": a}

    def picture_names(self) -> tuple[str, ...]:
        return ("before", "after", "difference")

    def _images(self, key: str):
        from graspkit.verify.range_image import RangeGrid, project_scan

        # the pictures use graspkit's default grid whatever the model (which projects on its own grid),
        # so that an item looks the same before and after a restart that found the guesses cached
        before, after = self.scans(key)
        return project_scan(before, RangeGrid()), project_scan(after, RangeGrid())

    def _picture(self, key: str, which: str) -> bytes:
        from graspkit.verify.difference import difference_image

        before, after = self._images(key)
        if which == "difference":
            return difference_picture(difference_image(before, after), before.valid & after.valid)
        img = before if which == "before" else after
        return depth_picture(img.range_mm, img.valid)

    def file_labels(self) -> dict[str, tuple[int | None, str]]:
        """The labels of DATA's own ``labels.csv`` (if any) by key: (label, mode)."""
        from graspkit.io.container_scans import read_pick_labels

        path = self.root / "labels.csv"
        if not path.is_file():
            return {}
        by_pair = {(p.before_seq, p.after_seq): (p.label, p.mode) for p in read_pick_labels(path)}
        out = {}
        for key in self.keys():
            _, b, a = self.parse(key)
            if (b, a) in by_pair:
                out[key] = by_pair[(b, a)]
        return out

    def check(self, key: str, value: Any) -> Any:
        v = _object(value, "value", {"label", "mode"})
        label = v.get("label")
        if label not in PAIR_LABELS:
            raise LabelError("value.label", f"expected one of {', '.join(PAIR_LABELS)}, got {label!r}")
        mode = v.get("mode", "")
        if not isinstance(mode, str) or len(mode) > MAX_MODE_CHARS or any(c in mode for c in "\r\n\t"):
            raise LabelError("value.mode", f"expected one line of at most {MAX_MODE_CHARS} characters")
        return {"label": label, "mode": mode.strip()}

    def guesses(self, predictor: Any, keys: Sequence[str], order: str) -> dict[str, tuple[float | None, Any]]:
        from graspkit.runtime import track

        file = self.file_labels() if order == "disagreement" else {}
        out = {}
        for key in track(list(keys), "the model's guesses"):
            r = predictor.predict(self.scans(key))
            guess = {"p_failure": r.p_failure, "outcome": r.outcome, "threshold": r.threshold, "reason": r.reason}
            if r.p_failure is None:
                out[key] = (None, guess)
            elif order == "disagreement":
                lab = file.get(key, (None, ""))[0]
                # the more sure the model is of the other answer, the earlier: |p - label| is 1 at worst
                out[key] = (None if lab is None else 1.0 - abs(r.p_failure - lab), guess)
            else:  # p_failure nearest the bundle's decision threshold first
                out[key] = (abs(r.p_failure - r.threshold), guess)
        return out


def _seq_numbers(table: Path) -> list[int]:
    """The ``seq_num`` column of a state table, read without parsing the distances (fast)."""
    from graspkit.io.errors import DataFormatError

    seqs = []
    with open(table, encoding="utf-8", errors="replace") as f:
        header = [h.split("/", 1)[0].strip().lower() for h in f.readline().rstrip("\r\n").split("\t")]
        if "seq_num" not in header:
            raise DataFormatError("no seq_num column", path=table, line=1, field="seq_num")
        col = header.index("seq_num")
        for n, line in enumerate(f, start=2):
            if not line.strip():
                continue
            cells = line.split("\t", col + 1)
            try:
                seqs.append(int(float(cells[col])))
            except (ValueError, IndexError):
                raise DataFormatError("seq_num is not an integer", path=table, line=n, field="seq_num") from None
    return seqs


# ------------------------------------------------------------------------------- grasp rectangles

class RectanglesTask(Task):
    """Cornell or Jacquard images: positive and negative grasp rectangles on the RGB image.

    A rectangle is ``{x, y, angle, opening, jaw, positive}`` in image pixels (``angle`` radians,
    counter-clockwise on screen, the graspkit convention); stored rounded to what the export
    writes (Cornell corners 3 decimals, Jacquard ``x;y`` 5, ``theta`` 4, ``w;h`` 4)."""

    kind = "rectangles"
    job = "grasp"
    default_model = "grasp-default"

    def __init__(self, root: Path, source: str, images: list[Path]) -> None:
        super().__init__(root)
        self.source = source  # "cornell" | "jacquard"
        self.formats = (source,)
        self.images = {self._key(p): p for p in images}
        self._sizes: dict[str, tuple[int, int]] = {}

    def _key(self, rgb: Path) -> str:
        rel = rgb.relative_to(self.root).as_posix()
        return rel[: -len("r.png")] if self.source == "cornell" else rel[: -len("_RGB.png")]

    def keys(self) -> list[str]:
        return list(self.images)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "source": self.source}

    def stem(self, key: str) -> Path:
        """The item's files without their suffix (``.../pcd0100`` or ``.../0_box``), inside DATA."""
        return self._file(key)

    def rgb_path(self, key: str) -> Path:
        return self._file(key + ("r.png" if self.source == "cornell" else "_RGB.png"))

    def depth(self, key: str) -> np.ndarray:
        import cv2

        from graspkit.io.errors import DataFormatError

        stem = self.stem(key)
        if self.source == "cornell":
            tiff, cloud = Path(f"{stem}d.tiff"), Path(f"{stem}.txt")
            if tiff.is_file():
                d = cv2.imread(str(tiff), cv2.IMREAD_UNCHANGED)
            elif cloud.is_file():
                from graspkit.io.cornell import read_pcd_depth

                w, h = self.size(key)
                return read_pcd_depth(cloud, w, h)
            else:
                raise DataFormatError(f"no depth ({tiff.name} or {cloud.name})", path=stem.parent)
        else:
            kinds = [Path(f"{stem}_{k}_depth.tiff") for k in ("perfect", "stereo")]
            found = next((p for p in kinds if p.is_file()), None)
            if found is None:
                raise DataFormatError(f"no depth ({kinds[0].name} or {kinds[1].name})", path=stem.parent)
            d = cv2.imread(str(found), cv2.IMREAD_UNCHANGED)
        if d is None or d.ndim != 2:
            raise DataFormatError("cannot read a single-channel depth tiff", path=stem.parent)
        d = d.astype(np.float32)
        d[~np.isfinite(d) | (d < 0)] = 0.0
        return d

    def rgb(self, key: str) -> np.ndarray:
        import cv2

        from graspkit.io.errors import DataFormatError

        bgr = cv2.imread(str(self.rgb_path(key)), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataFormatError("cannot read image", path=self.rgb_path(key))
        self._sizes[key] = (bgr.shape[1], bgr.shape[0])
        return np.ascontiguousarray(bgr[:, :, ::-1])

    def size(self, key: str) -> tuple[int, int]:
        if key not in self._sizes:
            self.rgb(key)
        return self._sizes[key]

    def info(self, key: str) -> dict[str, Any]:
        w, h = self.size(key)
        return {"name": key, "width": w, "height": h}

    def picture_names(self) -> tuple[str, ...]:
        return ("rgb", "depth")

    def _picture(self, key: str, which: str) -> bytes:
        if which == "rgb":
            return png(self.rgb(key)[:, :, ::-1])
        return depth_picture(self.depth(key))

    def start(self, key: str) -> Any:
        """The rectangles of the item's own label files (Cornell cpos/cneg, Jacquard grasps.txt)."""
        stem = self.stem(key)
        if self.source == "cornell":
            from graspkit.io.cornell import read_rectangles

            files = [(Path(f"{stem}cpos.txt"), True), (Path(f"{stem}cneg.txt"), False)]
            found = [(read_rectangles(p), pos) for p, pos in files if p.is_file()]
        else:
            from graspkit.io.jacquard import read_grasps_txt

            p = Path(f"{stem}_grasps.txt")
            found = [(read_grasps_txt(p), True)] if p.is_file() else []
        if not found:
            return None
        return {"rects": [rect | {"positive": pos} for g, pos in found for rect in _rects(g)]}

    def check(self, key: str, value: Any) -> Any:
        v = _object(value, "value", {"rects"})
        w, h = self.size(key)
        diag = math.hypot(w, h)
        out = []
        for i, r in enumerate(_list(v.get("rects"), "value.rects", MAX_RECTANGLES)):
            f = f"value.rects[{i}]"
            r = _object(r, f, {"x", "y", "angle", "opening", "jaw", "positive"})
            for name in ("x", "y", "angle", "opening", "jaw", "positive"):
                if name not in r:
                    raise LabelError(f"{f}.{name}", "missing")
            x = _number(r["x"], f"{f}.x", -0.5, w - 0.5)
            y = _number(r["y"], f"{f}.y", -0.5, h - 0.5)
            angle = _number(r["angle"], f"{f}.angle", -10.0, 10.0)
            opening = _number(r["opening"], f"{f}.opening", 0.5, diag)
            jaw = _number(r["jaw"], f"{f}.jaw", 0.5, diag)
            if not isinstance(r["positive"], bool):
                raise LabelError(f"{f}.positive", f"expected true or false, got {r['positive']!r}")
            out.append(self._rounded(x, y, angle, opening, jaw) | {"positive": r["positive"]})
        return {"rects": out}

    def _rounded(self, x: float, y: float, angle: float, opening: float, jaw: float) -> dict[str, float]:
        """One rectangle as its export's text will read back (so that the round trip is exact)."""
        from graspkit.geometry import Grasps

        g = Grasps.from_arrays([x], [y], [angle], [opening], [jaw])
        if self.source == "jacquard":
            from graspkit.io.jacquard import format_grasps_txt, parse_grasps_txt

            g = parse_grasps_txt(format_grasps_txt(g))
        else:
            from graspkit.io.cornell import format_rectangles, parse_rectangles

            g = parse_rectangles(format_rectangles(g))
        return _rects(g)[0]

    def guesses(self, predictor: Any, keys: Sequence[str], order: str) -> dict[str, tuple[float | None, Any]]:
        from graspkit.geometry import Grasps
        from graspkit.geometry.grasp import rectangle_iou
        from graspkit.runtime import track

        out = {}
        for key in track(list(keys), "the model's guesses"):
            try:
                g = predictor.predict((self.rgb(key), self.depth(key)), top_k=5).grasps
            except ValueError as exc:  # an image the model refuses (flat depth, ...): no guess, asked last
                out[key] = (None, {"rects": [], "reason": str(exc)})
                continue
            rects = [r | {"positive": True, "quality": round(float(q), 4)} for r, q in zip(_rects(g), g.quality)]
            guess = {"rects": rects}
            if order == "disagreement":
                start = self.start(key)
                pos = [r for r in (start or {}).get("rects", []) if r["positive"]]
                if not pos or not len(g):
                    out[key] = (None, guess)
                    continue
                truth = Grasps.from_arrays(*([r[k] for r in pos] for k in ("x", "y", "angle", "opening", "jaw")))
                best = float(np.max(rectangle_iou(g[:1], truth)))  # the model's top grasp against the file's
                out[key] = (best, guess)
            else:  # quality ambiguity: the best grasp's quality nearest 0.5 first; no grasp at all first
                out[key] = (abs(float(g.quality.max()) - 0.5) if len(g) else 0.0, guess)
        return out


def _rects(g) -> list[dict[str, float]]:
    return [{"x": float(g.x[i]), "y": float(g.y[i]), "angle": float(g.angle[i]), "opening": float(g.opening[i]),
             "jaw": float(g.jaw[i])} for i in range(len(g))]


# ----------------------------------------------------------------------------------- grasp points

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")


class PointsTask(Task):
    """A points folder (``labels.json``), or a folder of a cell's own images with the object types
    given (``classes``): a point per object of each type, and centres of gravity when the dataset
    names ``centre_classes``."""

    kind = "points"
    formats = ("points",)
    job = "points"

    def __init__(self, root: Path, classes: Sequence[str] | None = None,
                 centre_classes: Sequence[str] | None = None) -> None:
        from graspkit.io.point_labels import LABELS, PointDataset, read_point_labels

        super().__init__(root)
        if (root / LABELS).is_file():
            self.dataset = read_point_labels(root)
            if classes and list(classes) != self.dataset.classes:
                raise ValueError(f"--classes: {root / LABELS} names its own classes {self.dataset.classes}")
        else:
            self.dataset = PointDataset(root, _names(classes, "--classes"), _images(root),
                                        _names(centre_classes or [], "--centre-classes", allow_empty=True))
        self.records = {im.file: im for im in self.dataset.images}

    def keys(self) -> list[str]:
        return list(self.records)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "classes": self.dataset.classes, "centre_classes": self.dataset.centre_classes}

    @property
    def default_model(self) -> str | None:  # type: ignore[override]
        from graspkit.models.registry import names, shipped_folder
        from graspkit.nn.bundle import read_config

        for name in names():
            config = read_config(shipped_folder() / name)
            if config.get("job") == "points" and config.get("classes") == self.dataset.classes:
                return name
        return None

    def model_fits(self, predictor: Any) -> str | None:
        why = super().model_fits(predictor)
        if why is None and list(predictor.classes) != self.dataset.classes:
            return f"the model finds {list(predictor.classes)}, the data holds {self.dataset.classes}"
        return why

    def info(self, key: str) -> dict[str, Any]:
        im = self.records[key]
        return {"name": key, "width": im.width, "height": im.height}

    def picture_names(self) -> tuple[str, ...]:
        return ("image",)

    def read(self, key: str) -> np.ndarray:
        import cv2

        from graspkit.io.errors import DataFormatError

        path = self._file(key)
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise DataFormatError("cannot read image", path=path)
        return img

    def _picture(self, key: str, which: str) -> bytes:
        return png(self.read(key))

    def start(self, key: str) -> Any:
        im = self.records[key]
        if not im.points and not im.centres:
            return None
        return {"points": [p.to_json() for p in im.points], "centres": [p.to_json() for p in im.centres]}

    def check(self, key: str, value: Any) -> Any:
        im = self.records[key]
        v = _object(value, "value", {"points", "centres"})
        out: dict[str, list] = {}
        for name, classes in (("points", self.dataset.classes),
                              ("centres", self.dataset.centre_classes or self.dataset.classes)):
            if name == "centres" and not self.dataset.centre_classes and v.get("centres"):
                raise LabelError("value.centres", "this dataset has no centres of gravity (no centre_classes)")
            pts = []
            for i, p in enumerate(_list(v.get(name, []), f"value.{name}", MAX_POINTS)):
                f = f"value.{name}[{i}]"
                p = _object(p, f, {"x", "y", "type", "radius"})
                x = _number(p.get("x"), f"{f}.x", -0.5, im.width - 0.5)
                y = _number(p.get("y"), f"{f}.y", -0.5, im.height - 0.5)
                if p.get("type") not in classes:
                    raise LabelError(f"{f}.type", f"expected one of {', '.join(classes)}, got {p.get('type')!r}")
                q = {"x": round(x, 3), "y": round(y, 3), "type": p["type"]}
                if p.get("radius") is not None:
                    q["radius"] = round(_number(p["radius"], f"{f}.radius", 0.0, 1e4, open_low=True), 3)
                pts.append(q)
            out[name] = pts
        return out

    def guesses(self, predictor: Any, keys: Sequence[str], order: str) -> dict[str, tuple[float | None, Any]]:
        from graspkit.runtime import track

        out = {}
        for key in track(list(keys), "the model's guesses"):
            img = self.read(key)
            if img.ndim == 3:
                img = np.ascontiguousarray(img[:, :, ::-1])
            try:
                pred = predictor.predict(img)
            except ValueError as exc:
                out[key] = (None, {"points": [], "reason": str(exc)})
                continue
            pts = [{"x": round(p.x, 3), "y": round(p.y, 3), "type": p.type, "score": round(p.score, 4)}
                   for p in pred.points]
            guess = {"points": pts}
            if order == "disagreement":
                im = self.records[key]
                if not im.points:
                    out[key] = (None, guess)
                    continue
                # per type, how many points the model and the file disagree by; the most first
                diff = sum(abs(sum(p.type == c for p in pred.points) - sum(p.type == c for p in im.points))
                           for c in self.dataset.classes)
                out[key] = (-float(diff), guess)
            else:  # the detection whose score lies nearest the locator's threshold first
                thr = float(predictor.threshold)
                out[key] = (min((abs(p.score - thr) for p in pred.points), default=0.0), guess)
        return out


def _names(values: Sequence[str] | None, option: str, allow_empty: bool = False) -> list[str]:
    names = [v.strip() for v in (values or []) if v.strip()]
    if not names and not allow_empty:
        raise ValueError(f"{option}: give the object types, e.g. --classes nut,plate")
    if len(set(names)) != len(names) or any(len(n) > 64 for n in names):
        raise ValueError(f"{option}: expected distinct names of at most 64 characters, got {names}")
    return names


def _images(root: Path) -> list:
    """Every image under ``root`` (sorted by relative path) as an unlabelled record of its size."""
    import cv2

    from graspkit.io.errors import DataFormatError
    from graspkit.io.point_labels import ImageLabels

    out = []
    for path in sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()):
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise DataFormatError("cannot read image", path=path)
        out.append(ImageLabels(path.relative_to(root).as_posix(), int(img.shape[1]), int(img.shape[0])))
    return out


# ------------------------------------------------------------------------------------ choose one

def open_task(data: str | Path, classes: Sequence[str] | None = None,
              centre_classes: Sequence[str] | None = None) -> Task:
    """The task that DATA holds (a points folder, Cornell, Jacquard or verify data, in that order);
    with ``classes``, a folder of images is a points task with those object types."""
    from graspkit.io.point_labels import LABELS

    root = Path(data).resolve()
    if not root.is_dir():
        raise FileNotFoundError(f"DATA: {data}: no such folder")
    if (root / LABELS).is_file() or classes:
        return PointsTask(root, classes, centre_classes)
    if centre_classes:
        raise ValueError("--centre-classes needs --classes (the object types of the grasp points)")
    cornell = sorted(p for p in root.rglob("pcd*r.png") if re.fullmatch(r"pcd\d+r\.png", p.name))
    if cornell:
        return RectanglesTask(root, "cornell", cornell)
    jacquard = sorted(root.rglob("*_RGB.png"), key=lambda p: p.relative_to(root).as_posix())
    if jacquard:
        return RectanglesTask(root, "jacquard", jacquard)
    from graspkit.verify.data import find_tables

    tables = find_tables(root)
    if tables:
        return PairsTask(root, tables)
    raise FileNotFoundError(f"DATA: {data} holds no labels.json (points), no pcd*r.png (Cornell), no *_RGB.png "
                            f"(Jacquard, grasp simulate) and no *.tsv state tables (verify): nothing to label "
                            f"(for grasp points on images of your own, give --classes)")
