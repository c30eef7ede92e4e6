"""The verify step of ``graspkit demo``: simulate a short unloading sequence and verify every pick."""

from __future__ import annotations

import numpy as np


def _pair_figure(before, after, g, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
    for ax, img, name in ((axes[0], before, "before (range, mm)"), (axes[1], after, "after (range, mm)")):
        im = ax.imshow(np.where(img.valid, img.range_mm, np.nan), cmap="viridis", vmin=0, vmax=8000)
        ax.set_title(name)
        fig.colorbar(im, ax=ax, fraction=0.035)
    lim = max(200.0, float(np.percentile(np.abs(g), 99.5)))
    im = axes[2].imshow(g, cmap="coolwarm", vmin=-lim, vmax=lim)  # red: farther after, blue: nearer
    axes[2].set_title("difference G = after - before (mm)")
    fig.colorbar(im, ax=axes[2], fraction=0.035)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title)
    return fig


def run_demo(section, ctx) -> str:
    from graspkit.sim.container import SimConfig, simulate_sequence
    from graspkit.verify.difference import difference_image
    from graspkit.verify.predict import Verifier

    rng = ctx.rng("verify")
    scans, labels = simulate_sequence(int(rng.integers(10_000, 20_000)), ctx.seed, SimConfig(picks=(8, 8)))
    verifier = Verifier.load(device=ctx.device)
    by_seq = {s.seq_num: s for s in scans}
    pairs = [(by_seq[lab.before_seq], by_seq[lab.after_seq]) for lab in labels]
    results = verifier.verify_pairs(pairs)
    rows, correct, judged = [], 0, 0
    shown = 0
    for k, (lab, res, (b, a)) in enumerate(zip(labels, results, pairs)):
        truth = {0: "success", 1: "failure", None: "not evaluable"}[lab.label]
        ok = "" if lab.label is None else "unknown" if res["outcome"] == "unknown" else \
            ("yes" if (res["outcome"] == "failure") == (lab.label == 1) else "NO")
        if lab.label is not None:
            judged += 1
            correct += ok == "yes"
        p = res["p_failure"]
        rows.append([k + 1, lab.mode, truth, "-" if p is None else round(p, 4), res["outcome"], ok])
        if shown < 4 and (lab.label == 1 or shown < 2):
            ib, ia = verifier.transform.images(b, a)
            section.image(f"pick-{k + 1}", _pair_figure(ib, ia, difference_image(ib, ia),
                                                        f"pick {k + 1}: {lab.mode} -> {res['outcome']}"),
                          "Range images (row 0 = highest pitch, white = no return) and their difference: a removed "
                          "parcel is red (farther after the pick), a parcel pulled forward or fallen is blue (nearer).")
            shown += 1
    section.text(f"A simulated unloading sequence of {len(labels)} picks, scanned like a SICK LMS 200, each pick "
                 f"judged by the shipped model (threshold {verifier.threshold:.3f} on p_failure).")
    section.table(["pick", "simulated mode", "truth", "p_failure", "verdict", "correct"], rows)
    return f"{correct}/{judged} evaluable picks judged correctly ({len(labels) - judged} not evaluable)"
