"""The points step of ``graspkit demo``: simulated conveyor and support scenes through the shipped
default models, with pictures of the schematics and located grasp points."""

from __future__ import annotations

import numpy as np


def run_demo(section, ctx) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from graspkit.points.dataset import PointTransform
    from graspkit.points.evaluate import evaluate_maps
    from graspkit.points.predict import GraspPoint, Predictor, overlay
    from graspkit.points.targets import schematic_rgb
    from graspkit.sim import conveyor, supports
    from graspkit.runtime import resolve_device

    rng = ctx.rng("points")
    device = ctx.device
    rows, results = [], []
    scenes = {
        "conveyor": [conveyor.render_scene(rng, s) for s in conveyor.ALL_SURFACES],
        "supports": [supports.render_supports(rng)[:2] for _ in range(4)],
    }
    for kind, items in scenes.items():
        pred = Predictor.load(None, kind, device=device)
        t: PointTransform = pred.transform
        if kind == "conveyor":
            labels = [conveyor.grasp_labels(objs) for _, objs in items]
            centres = None
        else:
            pairs = [supports.support_labels(s) for _, s in items]
            labels, centres = [p for p, _ in pairs], [c for _, c in pairs]
        images = np.stack([im for im, _ in items])
        maps = pred.maps(t.normalise(images))
        targets = np.stack([t.targets(lab) for lab in labels])
        c_t = np.stack([t.centre_targets(c) for c in centres]) if centres else None
        ev = evaluate_maps(maps["heatmap"], targets, labels, t.classes, t.stride, pred.locator_radius,
                           pred.threshold, centre_pred=maps.get("cog"), centre_targets=c_t)
        fig, axes = plt.subplots(2, len(items), figsize=(2.6 * len(items), 5.4))
        for j, (img, _) in enumerate(items):
            dets = pred.detect(maps["heatmap"][j])
            pts = [GraspPoint(d.x, d.y, t.classes[d.type], d.score) for d in dets]
            axes[0, j].imshow(overlay(img, pts, t.classes, labels[j]))
            axes[0, j].set_title(f"image {j + 1}", fontsize=8)
            axes[1, j].imshow(schematic_rgb(maps["heatmap"][j]))
            axes[1, j].set_title("predicted schematic", fontsize=8)
            for ax in axes[:, j]:
                ax.axis("off")
        section.image(f"{kind}-predictions", fig,
                      f"{kind}: located grasp points (crosses, colour = type; white rings = labels) and the "
                      f"network's schematic (72 x 72; colours as paper 002).")
        j = ev.to_json()
        rows.append([kind, pred.config.architecture.name, ev.n_points, j["accuracy"], j["iou"],
                     j.get("centre_iou", "-"), j["false_positives"]])
        results.append(f"{kind} {j['accuracy'] * 100:.0f} % of {ev.n_points} points")
    section.table(["scenario", "model", "labelled points", "accuracy", "grasp IoU", "centre IoU", "false peaks"], rows)
    section.text("Accuracy = share of labelled grasp points found by a peak of the right type within 1.5 "
                 "output pixels (paper 002); IoU of the schematics binarised at 0.5 (paper 003). The conveyor "
                 "row includes the surface 'cork', never seen in training.")
    return "; ".join(results)
