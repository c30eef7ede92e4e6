"""Demo step: a simulated bin, its pick plan, and the material of each picked object."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np


def run_demo(section, ctx) -> str:
    """Simulate a bin scene, plan the picks, classify each picked object's image; fill ``section``.

    ``ctx`` is the demo's :class:`graspkit.cli.demo.DemoContext`: the material classification comes
    from it (``ctx.classify_materials``), so this job does not import the material job."""
    from graspkit.scene.config import SceneConfig
    from graspkit.scene.evaluate import score_scene
    from graspkit.scene.figure import plan_figure
    from graspkit.scene.pipeline import plan_picks
    from graspkit.scene.simulate import scene_config_for, sim_config_for
    from graspkit.sim.bin_scene import simulate_bin_scene
    from graspkit.sim.material_photos import render_photo

    seed = int(ctx.rng("scene").integers(0, 2**31 - 1))
    base = SceneConfig()
    scene = simulate_bin_scene(seed, sim_config_for(base, "bin"))
    cloud = scene.cloud()
    cfg = scene_config_for(scene, base)
    plan = plan_picks(cloud, cfg, scene.T_world_camera, ctx.seed)
    valid = np.isfinite(cloud.points.reshape(-1, 3)).all(axis=1)
    score = score_scene(plan, scene.labels.reshape(-1), [asdict(o) for o in scene.objects], valid)
    section.image("pick-plan", plan_figure(cloud, plan, "simulated bin", max_points=20_000),
                  "Clusters, grasp goals (square = gripper, circle = suction) and plane normals of a simulated "
                  "Kinect view of a bin.")

    truth_of_cluster = _truth_of_clusters(plan, scene.labels.reshape(-1), valid)
    by_id = {o.id: o for o in scene.objects}
    images, rows = [], []
    for o in plan.objects:
        t = by_id.get(truth_of_cluster.get(o.cluster, -1))
        img = render_photo(t.material, np.random.default_rng(t.image_seed)).image if t else None
        images.append(img)
        rows.append([o.rank, t.kind if t else "(no match)", o.choice.tool, t.tool if t else "",
                     ", ".join(f"{v:.3f}" for v in o.choice.position), t.material if t else ""])
    materials = ctx.classify_materials([im for im in images if im is not None])
    k = 0
    for row, im in zip(rows, images):
        if im is None:
            row += ["", ""]
            continue
        m = materials[k] if materials else None
        k += 1
        row += [m["material"] if m else "no model", f"{m['confidence']:.2f}" if m else ""]
    section.table(["pick", "object", "tool", "expected tool", "goal (m)", "material", "classified", "confidence"],
                  rows)
    if images and any(im is not None for im in images):
        section.image("picked-objects", _strip([im for im in images if im is not None], rows),
                      "What the classification camera sees of each picked object (simulated), in pick order.")
    right_mat = sum(1 for r in rows if r[5] and r[5] == r[6])
    return (f"{score.found}/{score.n_truth} objects found, {score.tool_right} right tools, "
            f"{right_mat}/{len(rows)} materials right, plan {plan.timings_ms['total']:.0f} ms")


def _truth_of_clusters(plan, truth: np.ndarray, valid: np.ndarray) -> dict[int, int]:
    """Cluster index -> the truth object id most of its points show."""
    out = {}
    labels = plan.segmentation.labels
    for o in plan.objects:
        ids = truth[(labels == o.cluster) & valid]
        ids = ids[ids > 0]
        if len(ids):
            out[o.cluster] = int(np.bincount(ids).argmax())
    return out


def _strip(images: list[np.ndarray], rows: list[list]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(images), figsize=(2.2 * len(images), 2.6), squeeze=False)
    for ax, im, r in zip(axes[0], images, [r for r in rows if r[5]]):
        ax.imshow(im)
        ax.set_title(f"{r[0]}: {r[6]}", fontsize=9, color="green" if r[5] == r[6] else "red")
        ax.axis("off")
    fig.tight_layout()
    return fig
