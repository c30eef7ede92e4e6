"""Why the material classifier fails on real photos (issue 20, item 1): what separates carton from
plastic in the simulated images and in the real ones.

Twelve simple image statistics are measured on simulated images (a fresh seed) and on a folder of
real photos (``../shared/realdata/trashnet``: ``cardboard/`` = carton, ``plastic/``). For each
statistic the table gives the class separation (ROC AUC of the statistic alone, carton vs plastic;
0.5 = none, 1 or 0 = complete) in each domain, and the shift between domains (how far the real
class means lie from the simulated ones, in simulated standard deviations). A statistic that
separates the simulated classes but not the real ones (or the other way round) is a shortcut the
simulator teaches or a cue it never shows. Two summary checks: a logistic regression on all the
statistics trained on simulation and scored on the real photos, and a domain classifier (simulated
vs real, cross-validated AUC: 1.0 means the domains are told apart at a glance).

This reads statistics of the real photos, never a trained model's accuracy on them: it says where
the domains differ, not which simulator setting scores best.

Run: .venv/bin/python benchmarks/material_gap.py [--style photo|framed|rendered|studio] [--n 400] [--seed 515151]
     [--real ../shared/realdata/trashnet] [--png docs/material_gap.png] [--sheet SHEET.png] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from material_real import FOLDERS as REAL_CLASS_FOLDERS, real_set  # noqa: E402

FEATURES = {
    "brightness": "mean value (HSV V) of the picture",
    "saturation": "mean saturation",
    "kraft_share": "share of kraft-brown pixels (hue 15-45 deg, saturation 0.2-0.75, value 0.3-0.9)",
    "white_share": "share of bright neutral pixels (saturation < 0.12, value > 0.6): white board, white plastic",
    "border_background": "share of the 12 px border that is bright and neutral (the object does not fill the frame)",
    "dark_share": "share of dark pixels (value < 0.25): ink, shadows",
    "edge_density": "share of Canny edge pixels (grey, thresholds 60 / 140)",
    "fine_texture": "std of grey minus its Gaussian blur (sigma 1.5), 0-255",
    "colourfulness": "Hasler-Suesstrunk colourfulness",
    "highlight_share": "share of near-saturated pixels (value > 0.96)",
    "hue_spread": "circular spread of the hue of saturated pixels (0 one hue, 1 all hues)",
    "centre_contrast": "|mean grey of the central third - mean grey of the border|",
}


def statistics(image: np.ndarray) -> np.ndarray:
    """The :data:`FEATURES` of one ``(H, W, 3)`` uint8 RGB image, in that order."""
    img = cv2.resize(image, (150, 150), interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
    h, s, v = hsv[..., 0] * (360 / 256), hsv[..., 1] / 255, hsv[..., 2] / 255
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    neutral_bright = (s < 0.12) & (v > 0.6)
    border = np.ones_like(neutral_bright)
    border[12:-12, 12:-12] = False
    r, g, b = (img[..., k].astype(np.float32) for k in range(3))
    rg, yb = r - g, 0.5 * (r + g) - b
    colourful = np.hypot(rg.std(), yb.std()) + 0.3 * np.hypot(rg.mean(), yb.mean())
    sat = s > 0.25
    if sat.sum() > 20:
        ang = np.deg2rad(h[sat])
        hue_spread = 1 - np.hypot(np.cos(ang).mean(), np.sin(ang).mean())
    else:
        hue_spread = 0.0
    centre = grey[50:100, 50:100].astype(np.float32).mean()
    return np.array([
        v.mean(), s.mean(),
        ((h >= 15) & (h <= 45) & (s >= 0.2) & (s <= 0.75) & (v >= 0.3) & (v <= 0.9)).mean(),
        neutral_bright.mean(), neutral_bright[border].mean(), (v < 0.25).mean(),
        (cv2.Canny(grey, 60, 140) > 0).mean(),
        (grey.astype(np.float32) - cv2.GaussianBlur(grey.astype(np.float32), (0, 0), 1.5)).std(),
        colourful, (v > 0.96).mean(), hue_spread, abs(centre - grey[border].astype(np.float32).mean()),
    ])


def auc(x: np.ndarray, y: np.ndarray) -> float:
    from sklearn.metrics import roc_auc_score

    return float(roc_auc_score(y, x))


def real_photos(root: Path) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Statistics, labels (0 carton, 1 plastic) and pictures of the real photos (material_real's reader)."""
    images, labels, _ = real_set(root, list(REAL_CLASS_FOLDERS))
    return np.array([statistics(im) for im in images]), labels, list(images)


def simulated(n: int, seed: int, style: str) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    from graspkit.sim.material_images import material_samples

    feats, labels, images = [], [], []
    for smp in material_samples(n, seed, style=style):
        images.append(smp.image)
        feats.append(statistics(smp.image))
        labels.append(0 if smp.material == "carton" else 1)
    return np.array(feats), np.array(labels), images


def compare(fs: np.ndarray, ys: np.ndarray, fr: np.ndarray, yr: np.ndarray) -> dict:
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    rows = []
    for j, name in enumerate(FEATURES):
        sd = fs[:, j].std() + 1e-9
        shift = {c: float((fr[yr == k, j].mean() - fs[ys == k, j].mean()) / sd) for k, c in enumerate(REAL_CLASS_FOLDERS)}
        rows.append({"feature": name, "auc_sim": auc(fs[:, j], 1 - ys), "auc_real": auc(fr[:, j], 1 - yr),
                     "shift_carton_sd": shift["carton"], "shift_plastic_sd": shift["plastic"],
                     "sim_mean": [float(fs[ys == k, j].mean()) for k in (0, 1)],
                     "real_mean": [float(fr[yr == k, j].mean()) for k in (0, 1)]})
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)).fit(fs, ys)
    transfer = float((clf.predict(fr) == yr).mean())
    own = float(cross_val_score(make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)), fs, ys, cv=5).mean())
    dom_x = np.vstack([fs, fr])
    dom_y = np.r_[np.zeros(len(fs)), np.ones(len(fr))]
    domain = float(cross_val_score(make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000, class_weight="balanced")),
                                   dom_x, dom_y, cv=5, scoring="roc_auc").mean())
    return {"features": rows, "stats_model_sim_cv_accuracy": own, "stats_model_sim_to_real_accuracy": transfer,
            "domain_auc": domain, "n_sim": int(len(fs)), "n_real": int(len(fr))}


def figure(fs, ys, fr, yr, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(FEATURES)
    fig, axes = plt.subplots(3, 4, figsize=(14, 9))
    for j, ax in enumerate(axes.ravel()):
        lo, hi = np.percentile(np.r_[fs[:, j], fr[:, j]], [1, 99])
        bins = np.linspace(lo, hi + 1e-9, 25)
        for k, (cls, col) in enumerate((("carton", "tab:brown"), ("plastic", "tab:blue"))):
            ax.hist(fs[ys == k, j], bins, density=True, histtype="step", ls="--", color=col, label=f"sim {cls}")
            ax.hist(fr[yr == k, j], bins, density=True, histtype="stepfilled", alpha=0.35, color=col, label=f"real {cls}")
        ax.set_title(names[j], fontsize=10)
        ax.set_yticks([])
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("carton vs plastic: simulated (dashed) and real TrashNet photos (filled)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)


def sheet(images: list[np.ndarray], labels: np.ndarray, path: Path, per_class: int = 10) -> None:
    """``per_class`` images of each class, a row each, at 100 px."""
    rows = []
    for k in (0, 1):
        idx = np.flatnonzero(labels == k)[:per_class]
        tiles = [cv2.resize(images[i], (100, 100), interpolation=cv2.INTER_AREA) for i in idx]
        tiles += [np.full((100, 100, 3), 255, np.uint8)] * (per_class - len(tiles))
        rows.append(np.hstack(tiles))
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--style", default="photo", help="simulator style (photo | framed | rendered | studio)")
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--seed", type=int, default=515151)
    ap.add_argument("--real", type=Path, default=Path(__file__).resolve().parents[1] / ".." / "shared" / "realdata" / "trashnet")
    ap.add_argument("--png", type=Path, help="histograms per statistic")
    ap.add_argument("--sheet", type=Path, help="a contact sheet of simulated images (carton row, plastic row)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    fr, yr, _ = real_photos(args.real)
    fs, ys, sim_images = simulated(args.n, args.seed, args.style)
    out = {"style": args.style, "seed": args.seed, **compare(fs, ys, fr, yr)}
    if args.png:
        figure(fs, ys, fr, yr, args.png)
    if args.sheet:
        sheet(sim_images, ys, args.sheet)
    if args.json:
        print(json.dumps(out, indent=1))
        return
    print(f"style {args.style}: {out['n_sim']} simulated, {out['n_real']} real")
    print(f"{'statistic':18s} {'AUC sim':>8s} {'AUC real':>8s} {'shift carton':>13s} {'shift plastic':>13s}")
    for r in out["features"]:
        print(f"{r['feature']:18s} {r['auc_sim']:8.2f} {r['auc_real']:8.2f} {r['shift_carton_sd']:13.2f} {r['shift_plastic_sd']:13.2f}")
    print(f"statistics model: {out['stats_model_sim_cv_accuracy']:.3f} on simulation (5-fold), "
          f"{out['stats_model_sim_to_real_accuracy']:.3f} trained on simulation, read on the real photos")
    print(f"domain classifier (simulated vs real) AUC {out['domain_auc']:.3f}")


if __name__ == "__main__":
    main()
