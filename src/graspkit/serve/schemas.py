"""The service's request answers as pydantic models: what ``/openapi.json`` publishes and what
every answer is validated against before it leaves (a mismatch is a server bug, logged, 500).

Where a job's typed result is a plain dataclass that its JSON is made of field for field
(:class:`~graspkit.verify.predict.VerifyResult`, :class:`~graspkit.material.predict.MaterialResult`,
:class:`~graspkit.points.predict.GraspPoint`), the dataclass itself is the schema, so the contract
and the service cannot drift apart. Grasp and scene results carry arrays (maps, clouds) that stay in
process; their JSON form (``to_dict``) is described here.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from graspkit.material.predict import MaterialResult
from graspkit.points.predict import GraspPoint
from graspkit.verify.predict import VerifyResult

Vector3 = list[float]


class Error(BaseModel):
    """Every 4xx / 5xx answer."""

    error: str = Field(description="what is wrong, naming the line and field inside an upload where it can")
    field: str | None = Field(None, description="the request field (form part, header) at fault, if any")


class ImageGrasp(BaseModel):
    """One grasp in the uploaded image's pixels."""

    x: float = Field(description="grasp centre, image column (px)")
    y: float = Field(description="grasp centre, image row (px)")
    angle: float = Field(description="closing direction in the image, radians (x axis = 0, y down)")
    opening: float = Field(description="jaw opening across the object (px)")
    jaw: float = Field(description="jaw width along the closing line (px)")
    quality: float = Field(description="the network's grasp quality at the centre, about 0..1")


class RobotGrasp(BaseModel):
    """One grasp lifted into 3-D with the depth at its centre (metres; the frame in ``frame``)."""

    position: Vector3 = Field(description="the point between the jaws, m")
    approach: Vector3 = Field(description="unit vector the gripper moves along to reach the object")
    closing: Vector3 = Field(description="unit vector from one jaw to the other, orthogonal to approach")
    yaw: float = Field(description="angle of closing in the frame's x-y plane, radians, (-pi/2, pi/2]")
    opening: float = Field(description="jaw distance, m")
    quality: float


class GraspAnswer(BaseModel):
    image: list[ImageGrasp] = Field(description="best grasps first, at most top_k")
    ms: float = Field(description="pre-processing, network and extraction time in the server, ms")
    frame: Literal["camera", "robot"] | None = Field(
        None, description="frame of ``robot``: camera (intrinsics given) or robot (intrinsics and camera_pose)")
    robot: list[RobotGrasp] | None = Field(None, description="the grasps in 3-D, those with depth at their centre")


class VerifyAnswer(BaseModel):
    results: list[VerifyResult] = Field(description="one verdict per pair (a table: each consecutive pair)")


class PointsAnswer(BaseModel):
    points: list[GraspPoint]


class PlannedObject(BaseModel):
    rank: int = Field(description="pick order, 0 first")
    cluster: int
    tool: Literal["gripper", "suction", "none"]
    reason: str = Field(description="why this tool (or none)")
    position: Vector3 = Field(description="the tool's goal, world frame, m")
    normal: Vector3
    dimensions: Vector3 = Field(description="extent along the object's principal axes, m")
    centroid: Vector3
    top: Vector3
    length_axis: Vector3
    closing_axis: Vector3 | None = Field(None, description="gripper only: the jaws close along it")
    grip_width: float | None = Field(None, description="gripper only: what the jaws must span there, m (the "
                                                       "width, or the jaws' span at the goal with tool.jaw_width)")
    n_points: int | None
    n_voxels: int
    cup_coverage: float | None
    tilt_deg: float
    alternative: Literal["gripper", "suction"] | None = Field(
        None, description="the other tool, when its rule accepts the object as well (a fallback)")


class OutsideCluster(BaseModel):
    label: int = Field(description="its points' label in the segmentation: -2, -3, ...")
    reason: str = Field(description="why it is no object to pick (off the support's extent, hanging over it, too far)")
    position: Vector3 = Field(description="its centroid, world frame, m")
    dimensions: Vector3 = Field(description="length, width, height above the support, m")
    n_points: int
    n_voxels: int
    inside: float = Field(description="share of its footprint inside the support's hull")
    distance_from_support: float = Field(description="of its footprint's centre from the support's hull, m")
    lowest: float = Field(description="height of its lowest point above the support, m")
    seen_beneath: float | None = Field(description="share of its footprint under which the support is seen "
                                                   "(null: not looked at, its lowest point resting on the support)")
    distance_from_camera: float


class PlanAnswer(BaseModel):
    frame: Literal["world"]
    pose: Literal["given", "estimated"] = Field(description="T_world_camera as given, or estimated from the support")
    T_world_camera: list[list[float]]
    support_plane: list[float] = Field(description="the support plane a, b, c, d (a x + b y + c z + d = 0), world frame")
    n_points: int
    n_workspace: int
    objects: list[PlannedObject]
    support_hull: list[Vector3] = Field(description="the support's extent: its convex hull, world frame, m")
    outside: list[OutsideCluster] = Field(description="clusters that are no objects to pick, each with why")
    timings_ms: dict[str, float]


class ModelInfo(BaseModel):
    job: str
    architecture: str
    input_shape: list[int]
    backend: Literal["torch", "onnx"]
    classes: list[str] | None


class ModelsAnswer(BaseModel):
    models: dict[str, ModelInfo] = Field(description="endpoint -> the model serving it")
    settings: dict = Field(description="what the service was started with (the token left out)")


#: endpoint -> its answer's model (the OpenAPI response schema)
ANSWERS = {"grasp": GraspAnswer, "verify": VerifyAnswer, "material": MaterialResult, "points": PointsAnswer,
           "scene": PlanAnswer}

__all__ = ["ANSWERS", "Error", "GraspAnswer", "ModelsAnswer", "PlanAnswer", "PointsAnswer", "VerifyAnswer"]
