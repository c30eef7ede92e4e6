"""``graspkit demo``: every capability end to end on simulated data, one HTML report.

First the cell (issue 16, item 6): one bin cleared end to end in MuJoCo by the scene, material and
verification steps together (:mod:`graspkit.cell.demo`). Then each job on its own, where a panel
shows what the cell does not: the geometry of a grasp, the scene job's plan, the grasp network,
grasp points on a conveyor, material images, container scans.

Each step is a function ``run_demo(section, ctx) -> str`` in ``graspkit.<job>.demo``
that fills its report section and returns a one-line result; the geometry core's step lives here. A job whose demo module does not exist
yet is listed in the report as not built, never skipped silently.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.report import Report, Section

log = logging.getLogger(__name__)

#: (step name, "module:function" of the step): the cell, then the jobs in the order of a pick cycle
STEPS: list[tuple[str, str]] = [
    ("cell", "graspkit.cell.demo:run_demo"),
    ("geometry", "graspkit.cli.demo:geometry_step"),
    ("scene", "graspkit.scene.demo:run_demo"),
    ("grasp", "graspkit.grasp.demo:run_demo"),
    ("points", "graspkit.points.demo:run_demo"),
    ("material", "graspkit.material.demo:run_demo"),
    ("verify", "graspkit.verify.demo:run_demo"),
]


@dataclass
class DemoContext:
    out_dir: Path
    seed: int
    device: str

    def rng(self, step: str) -> np.random.Generator:
        """A generator per step, so that one step's draws never shift another's."""
        return np.random.default_rng([self.seed, sum(map(ord, step))])

    def classify_materials(self, images: list[np.ndarray]) -> list[dict] | None:
        """The material job's shipped model on ``images`` (``None`` when no model is shipped).

        The scene step asks for this; the call lives here, at the top of the stack, because one job
        never imports another."""
        if not images:
            return []
        from graspkit.material.predict import MaterialClassifier

        try:
            clf = MaterialClassifier.load(None, device=self.device)
        except FileNotFoundError as exc:
            log.warning("no material model: %s", exc)
            return None
        return clf.classify(images)


def run_demo(out: str | Path) -> dict:
    from graspkit.console import progress, settings
    from graspkit.runtime import track

    s = settings()
    ctx = DemoContext(out_dir=Path(out), seed=s.seed, device=s.device)
    report = Report("graspkit demo: one bin cleared in the simulated cell, then each job on its own", ctx.out_dir)
    steps = []

    with progress():
        for name, target in track(STEPS, "demo steps"):
            module, func = target.split(":")
            section = report.section(name)
            t0 = time.perf_counter()
            if not _module_exists(module):
                result = "not built yet"
                section.text(f"The {name} job is not part of this build yet.")
            else:
                result = getattr(importlib.import_module(module), func)(section, ctx)
            dt = time.perf_counter() - t0
            log.info("demo step %s: %s (%.1f s)", name, result, dt)
            steps.append({"step": name, "seconds": round(dt, 2), "result": result})
    path = report.write()
    return {"report": str(path), "steps": steps}


def _module_exists(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # a parent package is missing
        return False


def geometry_step(section: Section, ctx: DemoContext) -> str:
    """The geometry core at work: a grasp on a box, its rectangle, its robot-frame pose."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    from graspkit.geometry import (Grasps, PinholeCamera, image_to_robot_grasps, rectangle_iou,
                                   top_grasp_correct, transform_from_euler)

    rng = ctx.rng("geometry")
    cam = PinholeCamera.from_fov(fov_y_deg=45.0, width=320, height=240)
    # camera 0.8 m above the robot's table origin, looking straight down (camera z = -robot z)
    T_robot_camera = transform_from_euler("x", [180.0], translation=[0.4, 0.0, 0.8], degrees=True)
    # a 12 x 6 x 5 cm box lying on the table, rotated by a random yaw, seen in the depth image
    yaw = rng.uniform(-np.pi / 2, np.pi / 2)
    depth = np.full((cam.height, cam.width), 0.8)
    ys, xs = np.mgrid[0:cam.height, 0:cam.width]
    pts = cam.deproject(xs.ravel(), ys.ravel(), np.full(xs.size, 0.75)).reshape(cam.height, cam.width, 3)
    c, s_ = np.cos(yaw), np.sin(yaw)
    u = pts[..., 0] * c - pts[..., 1] * s_
    v = pts[..., 0] * s_ + pts[..., 1] * c
    box = (np.abs(u) < 0.06) & (np.abs(v) < 0.03)
    depth[box] = 0.75
    # grasp across the box's short side: closing direction = the box's v axis, as seen in the image
    closing_img = np.array([-s_, c])  # (dx, dy) in image pixels of the v axis
    angle = np.arctan2(-closing_img[1], closing_img[0])
    px = 0.06 * cam.fx / 0.75 * 1.4  # opening: box width plus 40 % clearance, in pixels
    grasp = Grasps.from_arrays(x=[cam.cx], y=[cam.cy], angle=[angle], opening=[px], jaw=[px / 2])
    robot = image_to_robot_grasps(grasp, depth, cam, T_robot_camera)
    truth = Grasps.from_arrays(x=[cam.cx + 2], y=[cam.cy - 1], angle=[angle + 0.1], opening=[px], jaw=[px / 2])
    iou = float(rectangle_iou(grasp.corners(), truth.corners())[0, 0])

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.imshow(depth, cmap="viridis")
    for g, colour in ((grasp, "red"), (truth, "white")):
        ax.add_patch(Polygon(g.corners()[0], closed=True, fill=False, edgecolor=colour, linewidth=2))
    ja, jb = grasp.jaw_points()
    ax.plot([ja[0, 0], jb[0, 0]], [ja[0, 1], jb[0, 1]], "r--")
    ax.set_title("depth (m) with predicted (red) and true (white) grasp")
    section.image("grasp-rectangle", fig, "A grasp across a box seen top-down; the dashed line spans the opening.")
    r = robot.to_records()[0]
    section.table(["quantity", "value"], [
        ["image grasp (x, y) px", f"({grasp.x[0]:.1f}, {grasp.y[0]:.1f})"],
        ["image angle (deg)", float(np.rad2deg(grasp.angle[0]))],
        ["robot position (m)", ", ".join(f"{v:.3f}" for v in r["position"])],
        ["robot yaw (deg)", float(np.rad2deg(r["yaw"]))],
        ["approach vector", ", ".join(f"{v:.2f}" for v in r["approach"])],
        ["opening (m)", r["opening"]],
        ["IoU with the true rectangle", iou],
        ["correct (IoU > 0.25, angle < 30 deg)", top_grasp_correct(grasp, truth)],
    ])
    return f"grasp at robot ({r['position'][0]:.3f}, {r['position'][1]:.3f}, {r['position'][2]:.3f}) m, " \
           f"opening {r['opening'] * 100:.1f} cm, IoU {iou:.2f}"

