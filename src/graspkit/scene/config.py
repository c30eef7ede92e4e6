"""Configuration of scene perception and tool choice: workspace, support plane, what is on the
support, clustering, tools.

Everything a cell changes (the gripper's opening, the cup's size, the workspace box) is here, not
in the code. A config round-trips through JSON (:meth:`SceneConfig.to_dict` / :func:`load_config`);
a JSON file may give only the values it changes. Lengths in metres, angles in degrees.

The defaults suit a camera looking down at a floor or a table from 0.5-2 m (e.g. the Kinect
clouds of PCL): the workspace is a box in the world frame, whose ``z = 0`` is the support plane
when the camera pose is estimated from the cloud.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from graspkit.io.errors import DataFormatError


@dataclass(frozen=True)
class Workspace:
    """Pass-through limits in the world frame (metres) plus the sensor's useful range."""

    x: tuple[float, float] = (-1.0, 2.5)
    y: tuple[float, float] = (-1.5, 1.5)
    z: tuple[float, float] = (-0.05, 1.0)
    max_range: float = 3.0  # camera-frame distance beyond which Kinect-class depth is too noisy


@dataclass(frozen=True)
class SupportConfig:
    """RANSAC removal of the floor / table / bin bottom."""

    distance: float = 0.012  # inlier distance of the plane, and minimal height of object points
    iterations: int = 300
    engine: str = "numpy"  # RANSAC: "numpy" (repeatable from the seed) or "open3d" (segment_plane)
    max_tilt_deg: float = 25.0  # with a known pose, the support's normal is this close to world z
    attempts: int = 3  # planes tried before giving up on a near-horizontal one


@dataclass(frozen=True)
class OnSupportConfig:
    """Which clusters are objects to pick: those on the support, inside its extent
    (:mod:`graspkit.scene.support`). The others are reported as outside, with the reason.

    On 60 simulated bin and floor scenes (``--seed 7``, 196 objects) every cluster lies on the
    support with a wide margin: at least 96 % of each footprint inside the hull, and the support seen
    beneath none of the 39 objects whose lowest point is more than 3 cm above it. With a link of 15
    to 30 mm, 57 to 58 of the 60 supports were one piece; the others had a second piece of 2-3 % of
    the support's points, in a bin."""

    link: float = 0.03  # gaps in the support's inliers wider than this cut it into pieces (m)
    min_inside: float = 0.5  # least share of an object's footprint inside the support's convex hull
    rest_height: float = 0.03  # an object whose lowest point is at most this high above the support rests on it
    max_seen_beneath: float = 0.5  # a higher one hangs when the support is seen beneath more of its footprint
    max_distance: float | None = None  # objects whose centre is farther from the camera are outside (None: any)


@dataclass(frozen=True)
class ClusterConfig:
    method: str = "euclidean"  # "euclidean" (KD-tree, PCL's EuclideanClusterExtraction) or "dbscan" (Open3D)
    voxel: float = 0.005  # voxel size of the working cloud
    tolerance: float = 0.025  # neighbour distance (Euclidean) / eps (DBSCAN)
    link_voxel: float = 0.01  # the neighbour graph is built on voxels this large (speed)
    min_points: int = 30  # voxels: smaller clusters are noise
    max_points: int = 200_000
    dbscan_min_points: int = 4
    #: a cluster whose footprint is wider than this (m) is cut where the top surfaces of touching
    #: objects meet (segmentation.split_touching: top surfaces where the height map's slope is at
    #: most split_max_slope, each at least split_min_area m^2, grown by a watershed, kept apart where
    #: their fitted planes lie split_min_step m or more apart where they meet); None: never
    split_wider_than: float | None = None
    split_max_slope: float = 0.5
    split_min_area: float = 0.001
    split_min_step: float = 0.015


@dataclass(frozen=True)
class PlaneConfig:
    """Per-object RANSAC plane: the surface a tool approaches."""

    distance: float = 0.006
    iterations: int = 150
    engine: str = "numpy"
    max_tilt_deg: float = 50.0  # a larger plane leaning more than this gives way to one facing up ...
    min_share: float = 0.1  # ... holding at least this share of the object's points
    attempts: int = 3  # planes fitted in turn looking for it


@dataclass(frozen=True)
class ToolConfig:
    """The multifunctional tool of paper 001: a parallel gripper and a suction cup."""

    gripper_opening: float = 0.085  # Robotiq 2F-85
    gripper_clearance: float = 0.01  # free space wanted beside the object when the jaws open
    gripper_min_height: float = 0.015  # lower objects give the fingers nothing to hold
    #: the jaws' width across their closing line (m). With it, what the gripper must span is the
    #: object's extent along the closing line within a strip this wide through the goal, turned to
    #: make it least (the jaws close on what lies between them: one bottle of two touching end to
    #: end, not the pair's footprint); None: the footprint's width (paper 001)
    jaw_width: float | None = None
    cup_diameter: float = 0.04
    cup_coverage: float = 0.85  # fraction of the cup's disc the planar patch must cover
    suction_max_tilt_deg: float = 50.0  # steepest patch the cup can approach
    prefer: str = "gripper"  # when both tools fit


@dataclass(frozen=True)
class SceneConfig:
    workspace: Workspace = field(default_factory=Workspace)
    support: SupportConfig = field(default_factory=SupportConfig)
    on_support: OnSupportConfig = field(default_factory=OnSupportConfig)
    cluster: ClusterConfig = field(default_factory=ClusterConfig)
    plane: PlaneConfig = field(default_factory=PlaneConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def __post_init__(self) -> None:
        check_scene_config(self)


#: ``(field, low, high, integer, open_low)`` of every number of a :class:`SceneConfig`: a value out of
#: range would not fail but give a confident wrong answer (tolerance 0: every voxel its own object;
#: min_points 0: noise as objects; cup_coverage 2: no patch ever fits), so each is checked on load.
_RANGES: tuple[tuple[str, float | None, float | None, bool, bool], ...] = (
    ("workspace.max_range", 0.0, 100.0, False, True),
    ("support.distance", 0.0, 1.0, False, True),
    ("support.iterations", 1, 10_000, True, False),  # numpy RANSAC scores all hypotheses at once
    ("support.max_tilt_deg", 0.0, 90.0, False, True),
    ("support.attempts", 1, 100, True, False),
    ("on_support.link", 0.0, 1.0, False, True),
    ("on_support.min_inside", 0.0, 1.0, False, False),
    ("on_support.rest_height", 0.0, 1.0, False, True),
    ("on_support.max_seen_beneath", 0.0, 1.0, False, False),
    ("on_support.max_distance", 0.0, 100.0, False, True),  # None (no limit) is not checked
    ("cluster.voxel", 0.0, 1.0, False, True),
    ("cluster.tolerance", 0.0, 10.0, False, True),
    ("cluster.link_voxel", 0.0, 1.0, False, True),
    ("cluster.min_points", 1, None, True, False),
    ("cluster.max_points", 1, None, True, False),
    ("cluster.dbscan_min_points", 1, None, True, False),
    ("cluster.split_wider_than", 0.0, 10.0, False, True),  # None (never cut) is not checked
    ("cluster.split_max_slope", 0.0, 100.0, False, True),
    ("cluster.split_min_area", 0.0, 1.0, False, True),
    ("cluster.split_min_step", 0.0, 1.0, False, False),
    ("plane.distance", 0.0, 1.0, False, True),
    ("plane.iterations", 1, 10_000, True, False),
    ("plane.max_tilt_deg", 0.0, 90.0, False, False),
    ("plane.min_share", 0.0, 1.0, False, False),
    ("plane.attempts", 1, 20, True, False),
    ("tool.gripper_opening", 0.0, 2.0, False, True),
    ("tool.gripper_clearance", 0.0, 1.0, False, False),
    ("tool.gripper_min_height", 0.0, 2.0, False, False),
    ("tool.jaw_width", 0.0, 1.0, False, True),  # None (the footprint's width) is not checked
    ("tool.cup_diameter", 0.0, 1.0, False, True),
    ("tool.cup_coverage", 0.0, 1.0, False, True),
    ("tool.suction_max_tilt_deg", 0.0, 90.0, False, True),
)


#: fields whose default ``None`` means "no limit"; JSON gives them a number or ``null``
_OPTIONAL = ("on_support.max_distance", "tool.jaw_width", "cluster.split_wider_than")


def check_scene_config(cfg: SceneConfig) -> None:
    """Every field of ``cfg`` in its range; else ``ValueError("<section>.<field>: expected ...")``."""
    from graspkit.nn.contract import check_number

    for name, low, high, integer, open_low in _RANGES:
        section, key = name.split(".")
        value = getattr(getattr(cfg, section), key)
        if value is not None or name not in _OPTIONAL:
            check_number(name, value, low, high, integer=integer, open_low=open_low)
    c, t = cfg.cluster, cfg.tool
    if c.min_points > c.max_points:
        raise ValueError(f"cluster.min_points: expected <= cluster.max_points ({c.max_points}), got {c.min_points}")
    if t.gripper_clearance >= t.gripper_opening:
        raise ValueError(f"tool.gripper_clearance: expected < tool.gripper_opening ({t.gripper_opening}), "
                         f"got {t.gripper_clearance}")
    if c.method not in ("euclidean", "dbscan"):
        raise ValueError(f"cluster.method: expected 'euclidean' or 'dbscan', got {c.method!r}")
    for name, engine in (("support", cfg.support.engine), ("plane", cfg.plane.engine)):
        if engine not in ("numpy", "open3d"):
            raise ValueError(f"{name}.engine: expected 'numpy' or 'open3d', got {engine!r}")
    if t.prefer not in ("gripper", "suction"):
        raise ValueError(f"tool.prefer: expected 'gripper' or 'suction', got {t.prefer!r}")
    for name in ("x", "y", "z"):
        lo, hi = getattr(cfg.workspace, name)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"workspace.{name}: expected (low, high) with finite low < high, got {[lo, hi]}")


def _build(cls, data: Any, where: str, path: Path | None):
    if not isinstance(data, dict):
        raise DataFormatError(f"expected an object, got {type(data).__name__}", path=path, field=where or None)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise DataFormatError(f"unknown key(s) {unknown}; known: {sorted(known)}", path=path,
                              field=f"{where}.{unknown[0]}" if where else unknown[0])
    kwargs = {}
    defaults = cls()
    for name, value in data.items():
        key = f"{where}.{name}" if where else name
        default = getattr(defaults, name)
        if key in _OPTIONAL:
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise DataFormatError(f"expected a number or null, got {value!r}", path=path, field=key)
            kwargs[name] = None if value is None else float(value)
        elif is_dataclass(default):
            kwargs[name] = _build(type(default), value, key, path)
        elif isinstance(default, tuple):
            if not (isinstance(value, (list, tuple)) and len(value) == len(default)
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
                raise DataFormatError(f"expected a list of {len(default)} numbers, got {value!r}", path=path, field=key)
            kwargs[name] = tuple(float(v) for v in value)
        elif isinstance(default, bool) or isinstance(default, str):
            if type(value) is not type(default):
                raise DataFormatError(f"expected a {type(default).__name__}, got {value!r}", path=path, field=key)
            kwargs[name] = value
        elif isinstance(default, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (isinstance(default, int)
                                                                                  and not isinstance(value, int)):
                raise DataFormatError(f"expected a {type(default).__name__}, got {value!r}", path=path, field=key)
            kwargs[name] = type(default)(value)
    try:
        return cls(**kwargs)
    except ValueError as exc:  # "cluster.tolerance: expected > 0, got 0.0" names its field
        name, sep, message = str(exc).partition(": ")
        if sep and message and " " not in name:
            raise DataFormatError(message, path=path, field=name) from None
        raise DataFormatError(str(exc), path=path, field=where or None) from None


def config_from_dict(data: dict[str, Any], path: Path | None = None) -> SceneConfig:
    """A :class:`SceneConfig` from a (partial) dict; unknown keys and wrong types name their field."""
    return _build(SceneConfig, data, "", path)


def load_config(path: str | Path | None) -> SceneConfig:
    """Read a (partial) config JSON; ``None`` gives the defaults."""
    if path is None:
        return SceneConfig()
    from graspkit.io.jsonfile import read_json_file

    return config_from_dict(read_json_file(path, "scene config"), Path(path))
