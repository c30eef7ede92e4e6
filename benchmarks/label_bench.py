"""Figures of issue 17 (graspkit label): keyboard labelling speed in a real browser, uncertainty
ordering against a random order, and labels lost over 100 random kill -9.

* ``keyboard``: Playwright drives Debian's Chromium (headless) against a real ``graspkit label
  serve`` (pairs of simulated verify data, the shipped verifier guessing); it labels every pair
  with one key each, as fast as the page lets it, waiting for each next pair to be on screen. The
  page measures key press -> next item's three pictures decoded and shown
  (``performance.measure('item-ready')``); the script reports those and labels per minute.
* ``ordering``: an active-learning simulation on simulated verify pairs (10 fresh sequences, another
  seed than the shipped model's data), once as the shipped model's data was simulated and once for
  a shifted cell (:data:`SHIFTED`), split by sequence into a pool (70 %) and a test set (30 %). The
  pool is labelled in the order the app's queue gives (the shipped verifier's p_failure nearest its
  threshold first, fixed for the session) or in 20 random orders; after every 5 labels a learner is
  trained on the labels so far and scored on the test set: ``verifier_head`` refits the shipped
  verifier's last layer on its frozen penultimate features (what a head-only fine-tune does) and
  ``pooled_logreg`` is a fresh classifier on 8 x 8-pooled difference and validity channels (both
  L2 logistic regression, scipy L-BFGS). Reported: the labels each order needs to reach what that
  learner reaches with the whole pool. A full fine-tune (`verify train --init`) per budget and
  order is too slow for a shared 2-core CPU; the learners stand in for it. ``review``: 10 % of the
  labels flipped, how many items ``--order disagreement`` shows before 90 % / all flips are seen.
* ``crash``: HTTP-scripted labelling (tests/label/crashloop.py) while the server is killed with -9
  after a random 0 to 0.6 s, 100 times; every acknowledged label must be in the database.

Run: PYTHONPATH=src .venv/bin/python benchmarks/label_bench.py [--only keyboard|ordering|crash]
     [--work DIR] [--json FILE] [--kills 100]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "label"))  # the real-server helper the tests use


def keyboard(work: Path, sequences: int = 2) -> dict:
    import httpx
    from playwright.sync_api import sync_playwright

    from conftest import Server
    from graspkit.sim.container import simulate_dataset
    from test_label_browser import ARGS, CHROMIUM

    data = work / "keyboard-data"
    if not data.exists():
        simulate_dataset(data, sequences, seed=5, first_index=300)
    db = work / "keyboard.db"
    db.unlink(missing_ok=True)
    server = Server(data, db, "--model", "verify-default", "--annotator", "bench").start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(server.url + "/")
            page.wait_for_function("() => Number(document.body.dataset.shown || 0) >= 1")
            total = httpx.get(server.url + "/api/progress").json()["open"]
            keys = "sf"
            t0 = time.perf_counter()
            for i in range(total):
                page.keyboard.press(keys[i % 2])
                page.wait_for_function("(n) => Number(document.body.dataset.shown) >= n", arg=i + 2)
            wall = time.perf_counter() - t0
            ready = page.evaluate("performance.getEntriesByName('item-ready').map(e => e.duration)")
            progress = page.inner_text("#progress")
            browser.close()
    finally:
        server.stop()
    ready = np.array(ready)
    return {"pairs": total, "seconds": round(wall, 2), "labels_per_minute": round(total / wall * 60, 1),
            "item_ready_ms": {"median": round(float(np.median(ready)), 1), "p95": round(float(np.percentile(ready, 95)), 1),
                              "max": round(float(ready.max()), 1), "n": int(ready.size)},
            "page_progress": progress}


def _features(raw: np.ndarray, block: int = 8) -> np.ndarray:
    """Raw pairs (N, 4, H, W) -> pooled G (scaled), |G| and the two validity masks, flattened."""
    n, _, h, w = raw.shape
    hh, ww = h // block, w // block
    r = raw[:, :3, : hh * block, : ww * block].reshape(n, 3, hh, block, ww, block)
    g = r[:, 0] / 100.0  # decimetres
    parts = [g.mean(axis=(2, 4)), np.abs(g).mean(axis=(2, 4)), r[:, 1].mean(axis=(2, 4)), r[:, 2].mean(axis=(2, 4))]
    return np.concatenate([p.reshape(n, -1) for p in parts], axis=1)


def _fit_predict(x: np.ndarray, y: np.ndarray, x_test: np.ndarray, l2: float = 1.0) -> np.ndarray:
    from scipy.optimize import minimize

    if len(np.unique(y)) < 2:  # one class so far: the classifier can only answer it
        return np.full(len(x_test), y[0] if len(y) else 0)
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-6
    xs, xt = (x - mu) / sd, (x_test - mu) / sd

    def loss(wb):
        w, b = wb[:-1], wb[-1]
        z = xs @ w + b
        p = 1 / (1 + np.exp(-z))
        nll = np.sum(np.logaddexp(0, z) - y * z) + 0.5 * l2 * w @ w
        grad = np.append(xs.T @ (p - y) + l2 * w, np.sum(p - y))
        return nll, grad

    res = minimize(loss, np.zeros(xs.shape[1] + 1), jac=True, method="L-BFGS-B", options={"maxiter": 500})
    return ((xt @ res.x[:-1] + res.x[-1]) > 0).astype(int)


#: a cell unlike the simulated data the shipped verifier learnt from: the scanner farther away and
#: higher, smaller parcels, the arm and re-reflections in view three times as often
SHIFTED = dict(scanner_gap=(2.4, 3.2), scanner_height=(0.5, 0.7), parcel_width=(0.2, 0.45),
               parcel_height=(0.15, 0.35), p_arm=0.18, p_rereflection=0.18)


def _embedding(v, x: np.ndarray) -> np.ndarray:
    """The shipped verifier's penultimate layer (after its first dense layer and ReLU), frozen."""
    import torch

    model = v.engine.model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(x), 256):
            t = torch.as_tensor(x[i:i + 256], device=v.engine.device)
            out.append(model.head[:3](model.features(t)).cpu().numpy())
    return np.concatenate(out)


def ordering(work: Path, sequences: int = 10, random_orders: int = 20, step: int = 5) -> dict:
    import graspkit
    from graspkit.sim.container import SimConfig, simulate_dataset
    from graspkit.verify.data import load_pairs, split_by_sequence

    v = graspkit.load("verify-default", device="cpu")
    results = {}
    for scenario, cfg in (("as_trained", SimConfig()), ("shifted_cell", SimConfig(**SHIFTED))):
        data = work / f"ordering-{scenario}"
        if not data.exists():
            simulate_dataset(data, sequences, seed=11, cfg=cfg, first_index=700)
        pairs, _ = load_pairs(data, v.transform.grid)
        x_net = v.transform.standardise(pairs.raw)
        p_fail = v.p_failure(x_net)
        pool, test = split_by_sequence(pairs.groups, 0.3, seed=0)
        y = pairs.labels
        app_order = pool[np.argsort(np.abs(p_fail[pool] - v.threshold), kind="stable")]  # as the label queue orders
        budgets = list(range(step, len(pool), step)) + [len(pool)]
        out = {"pairs": len(pairs), "pool": len(pool), "test": len(test), "failures_in_pool": int(y[pool].sum()),
               "shipped_verifier_test_accuracy": round(float(np.mean((p_fail[test] >= v.threshold) == y[test])), 4),
               "budgets": budgets}
        for learner, x in (("pooled_logreg", _features(pairs.raw)), ("verifier_head", _embedding(v, x_net))):
            def curve(order: np.ndarray) -> list[float]:
                return [float(np.mean(_fit_predict(x[order[:k]], y[order[:k]], x[test]) == y[test])) for k in budgets]

            rng = np.random.default_rng(0)
            full = curve(pool)[-1]
            app = curve(app_order)
            rand = np.array([curve(rng.permutation(pool)) for _ in range(random_orders)])

            def needed(c, target) -> int | None:
                return next((k for k, a in zip(budgets, c) if a >= target), None)

            res = {"all_labels_accuracy": round(full, 4), "uncertainty_curve": [round(a, 3) for a in app],
                   "random_curve_mean": [round(a, 3) for a in rand.mean(axis=0)]}
            for name, target in (("reach_all", full), ("reach_all_minus_2pt", full - 0.02)):
                r = [needed(c, target) for c in rand]
                reached = [k for k in r if k is not None]
                res[name] = {"uncertainty_order": needed(app, target),
                             "random_order_median": float(np.median(reached)) if reached else None,
                             "random_order_range": [min(reached), max(reached)] if reached else None,
                             "random_orders_reaching": f"{len(reached)} of {len(r)}"}
            out[learner] = res
        out["review"] = _review(p_fail, y, seed=0)
        results[scenario] = out
    return results


def _review(p_fail: np.ndarray, y: np.ndarray, seed: int, share: float = 0.1) -> dict:
    """Reviewing someone's labels with ``--order disagreement``: flip ``share`` of the labels (the
    mistakes to find), order as the queue does (``1 - |p_failure - label|`` ascending) and count the
    items reviewed until 90 % / all of the flips are seen; a random order needs 90 % / ~100 % of all."""
    rng = np.random.default_rng(seed)
    ok = np.isfinite(p_fail)
    idx = np.flatnonzero(ok)
    flips = rng.choice(idx, size=max(1, int(round(share * len(idx)))), replace=False)
    noisy = y.copy()
    noisy[flips] = 1 - noisy[flips]
    order = idx[np.argsort(1.0 - np.abs(p_fail[idx] - noisy[idx]), kind="stable")]
    found = np.cumsum(np.isin(order, flips))
    need = {f"reviewed_to_find_{int(q * 100)}pct": int(np.searchsorted(found, np.ceil(q * len(flips))) + 1)
            for q in (0.9, 1.0)}
    return {"items": len(idx), "flipped": len(flips), **need,
            "random_order_expected_90pct": int(round(0.9 * len(idx)))}


def crash(work: Path, kills: int) -> dict:
    from crashloop import crash_loop
    from graspkit.sim.container import SimConfig, simulate_dataset

    data = work / "crash-data"
    if not data.exists():
        simulate_dataset(data, 1, seed=3, cfg=SimConfig(picks=(8, 8)))
    db = work / "crash.db"
    for p in (db, Path(f"{db}-wal"), Path(f"{db}-shm")):
        p.unlink(missing_ok=True)
    t0 = time.perf_counter()
    r = crash_loop(data, db, kills=kills, seed=0)
    return {"kills": r.kills, "acknowledged_labels": r.acknowledged, "acknowledged_lost": len(r.lost),
            "in_flight_at_kill": r.in_flight, "in_flight_kept": r.in_flight_kept,
            "seconds": round(time.perf_counter() - t0, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("keyboard", "ordering", "crash"), action="append")
    ap.add_argument("--work", type=Path, default=Path("runs/label-bench"))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--kills", type=int, default=100)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    parts = args.only or ["keyboard", "ordering", "crash"]
    results = {}
    for part in parts:
        t0 = time.perf_counter()
        results[part] = {"keyboard": lambda: keyboard(args.work), "ordering": lambda: ordering(args.work),
                         "crash": lambda: crash(args.work, args.kills)}[part]()
        results[part]["bench_seconds"] = round(time.perf_counter() - t0, 1)
        print(part, json.dumps(results[part], indent=1), flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
