"""Demo step: simulated pictures of picked cartons and plastics, classified by the shipped model."""

from __future__ import annotations

import numpy as np

N_IMAGES = 16


def run_demo(section, ctx) -> str:
    """Classify ``N_IMAGES`` fresh simulated images with the default model; fill ``section``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from graspkit.material.evaluate import confusion_matrix, scores_from_confusion
    from graspkit.material.predict import MaterialClassifier
    from graspkit.sim.material_images import material_samples

    seed = int(ctx.rng("material").integers(0, 2**31 - 1))
    try:
        clf = MaterialClassifier.load(None, device=ctx.device)
    except FileNotFoundError as exc:
        section.text(f"No material model is shipped in this build: {exc}")
        return "no default material model"
    samples = list(material_samples(N_IMAGES, seed, tuple(c for c in clf.classes if c in ("carton", "plastic")),
                                    style="photo"))
    results = clf.classify([s.image for s in samples])
    truth = np.array([clf.classes.index(s.material) for s in samples])
    pred = np.array([clf.classes.index(r["material"]) for r in results])
    report = scores_from_confusion(confusion_matrix(truth, pred, len(clf.classes)), clf.classes)
    fig, axes = plt.subplots(2, N_IMAGES // 2, figsize=(2 * N_IMAGES // 2, 4.6))
    for ax, s, r in zip(axes.ravel(), samples, results):
        ax.imshow(s.image)
        ax.set_title(f"{r['material']} {r['confidence']:.2f}\n({s.kind})", fontsize=7,
                     color="green" if r["material"] == s.material else "red")
        ax.axis("off")
    fig.tight_layout()
    section.image("material-predictions", fig, "Simulated images (true kind in brackets) and the shipped model's "
                                               "prediction; red = wrong.")
    section.table(["class", "images", "recall"], [[c, v["support"], v["recall"]] for c, v in report["per_class"].items()])
    return f"{int(np.trace(np.asarray(report['confusion'])))}/{N_IMAGES} images classified right"
