"""Pictures of a pick plan: clusters, grasp points and normals (top and side views, and the image
plane for organised clouds); the support's hull, and the clusters outside it in dark grey."""

from __future__ import annotations

import numpy as np

from graspkit.geometry.transforms import apply_transform
from graspkit.io.pointcloud import PointCloud
from graspkit.scene.pipeline import FIRST_OUTSIDE, NOT_OBJECT, PickPlan

OUTSIDE_COLOUR = (0.3, 0.3, 0.3)  #: points of clusters outside the support
TOOL_MARKERS = {"gripper": ("s", "tab:blue"), "suction": ("o", "tab:red"), "none": ("x", "black")}


def plan_figure(cloud: PointCloud, plan: PickPlan, title: str = "pick plan", max_points: int = 60_000):
    """A matplotlib figure: top view (world x-y), side view (world x-z) and, for an organised
    cloud, the image plane with the clusters coloured."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seg = plan.segmentation
    pts_cam = cloud.points.reshape(-1, 3)
    finite = np.isfinite(pts_cam).all(axis=1)
    rng = np.random.default_rng(0)
    idx = np.flatnonzero(finite)
    if len(idx) > max_points:
        idx = np.sort(rng.choice(idx, max_points, replace=False))
    pw = apply_transform(seg.T_world_camera, pts_cam[idx])
    lab = seg.labels[idx]
    cmap = plt.get_cmap("tab20")
    colours = np.where((lab >= 0)[:, None], cmap(np.maximum(lab, 0) % 20)[:, :3], 0.75)
    colours[lab <= FIRST_OUTSIDE] = OUTSIDE_COLOUR
    panels = 3 if cloud.organised else 2
    fig, axes = plt.subplots(1, panels, figsize=(6 * panels, 5.2))
    obj = lab != NOT_OBJECT
    for ax, (i, j), name in ((axes[0], (0, 1), "top view (world x, y)"), (axes[1], (0, 2), "side view (world x, z)")):
        ax.scatter(pw[~obj, i], pw[~obj, j], s=0.3, c=[[0.8, 0.8, 0.8]], rasterized=True)
        ax.scatter(pw[obj, i], pw[obj, j], s=0.6, c=colours[obj], rasterized=True)
        span = np.ptp(pw[:, [i, j]], axis=0).max() if len(pw) else 1.0
        if j == 1 and seg.extent is not None and len(seg.extent.hull) > 2:
            hull = seg.extent.to_world(seg.extent.hull)
            ax.plot(*np.vstack([hull, hull[:1]])[:, [i, j]].T, "--", color="tab:green", lw=1, label="support's hull")
            ax.legend(loc="upper right", fontsize=7)
        for o in plan.objects:
            marker, colour = TOOL_MARKERS[o.choice.tool]
            p, n = o.choice.position, o.geometry.normal
            ax.plot(p[i], p[j], marker, color=colour, markersize=9, markeredgecolor="black")
            ax.annotate("", xy=(p[i] + 0.08 * span * n[i], p[j] + 0.08 * span * n[j]), xytext=(p[i], p[j]),
                        arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.5})
            if j == 1:
                ax.text(p[i], p[j], f" {o.rank}:{o.choice.tool}", fontsize=8)
                if o.choice.tool == "gripper":  # the jaws' closing direction
                    a = o.geometry.closing_axis * o.geometry.grip_width / 2
                    ax.plot([p[i] - a[i], p[i] + a[i]], [p[j] - a[j], p[j] + a[j]], "-", color=colour, lw=2)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel("m")
    if cloud.organised:
        h, w = cloud.grid
        img = np.full((h * w, 3), 0.9)
        img[~finite] = 0.2
        all_lab = seg.labels
        valid_obj = all_lab >= 0
        img[valid_obj] = cmap(all_lab[valid_obj] % 20)[:, :3]
        img[all_lab <= FIRST_OUTSIDE] = OUTSIDE_COLOUR
        axes[2].imshow(img.reshape(h, w, 3))
        for o in plan.objects:  # the goal's nearest cloud point gives its pixel
            pix = np.flatnonzero(all_lab == o.cluster)
            if len(pix):
                pw_o = apply_transform(seg.T_world_camera, pts_cam[pix])
                k = pix[np.argmin(np.linalg.norm(pw_o - o.choice.position, axis=1))]
                marker, colour = TOOL_MARKERS[o.choice.tool]
                axes[2].plot(k % w, k // w, marker, color=colour, markersize=9, markeredgecolor="black")
        axes[2].set_title("image plane: clusters (dark = no return)")
    fig.suptitle(f"{title}: {len(plan.objects)} objects, {len(seg.outside)} outside the support in dark grey "
                 f"(square = gripper, circle = suction, x = none; arrows = plane normals)", fontsize=10)
    fig.tight_layout()
    return fig
