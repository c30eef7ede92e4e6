"""A scenario run: trials, their JSON lines, the summary and the HTML report, written atomically.

``tabletop``: ``OUT/trials.jsonl`` (one trial per line, rewritten after each object, so a stopped
run keeps what it finished), ``OUT/summary.json`` and ``OUT/index.html`` with key frames of each
object's first trial (the camera's picture with the executed grasp, the grasp, the hold, the place).

``bin``: ``OUT/picks.jsonl`` (one pick per line, rewritten after each run), ``OUT/runs.jsonl``
(each run's objects and where they ended), ``OUT/summary.json`` and ``OUT/index.html`` with key
frames of the first run's picks (the camera with the target, the tool change, the grasp, the
classification picture, the place).

``container``: ``OUT/picks.jsonl`` (one pick per line, with the verify job's verdict and the
physics' outcome), ``OUT/summary.json``, ``OUT/index.html`` (run 0's key frames and scans).

``conveyor``: ``OUT/parts.jsonl`` (each part's fate), ``OUT/attempts.jsonl`` (each pick),
``OUT/summary.json``, ``OUT/index.html``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from graspkit.cell.objects import DEFAULT_TABLETOP, check_object_names
from graspkit.io.atomic import write_bytes, write_json, write_text

SCENARIOS = ("tabletop", "bin", "container", "conveyor")
NOT_YET: tuple[str, ...] = ()


def check_scenario(name: str) -> str:
    if name in SCENARIOS:
        return name
    if name in NOT_YET:
        raise ValueError(f"--scenario: {name!r} is not built yet; this graspkit runs: {', '.join(SCENARIOS)}")
    raise ValueError(f"--scenario: unknown scenario {name!r}; choose {', '.join(SCENARIOS)}")


def _draw_grasp(rgb: np.ndarray, grasps) -> np.ndarray:
    from skimage.draw import line

    img = rgb.copy()
    if grasps is None or not len(grasps):
        return img
    a, b = grasps.jaw_points()
    h, w = img.shape[:2]
    for off in (-1, 0, 1):
        rr, cc = line(int(round(a[0, 1])) + off, int(round(a[0, 0])), int(round(b[0, 1])) + off, int(round(b[0, 0])))
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        img[rr[ok], cc[ok]] = (230, 20, 20)
    return img


def run_tabletop(out: str | Path, trials: int, seed: int, objects: list[str] | None = None,
                 model: str | None = None, device: str = "auto", image_size: int = 320,
                 progress=None, command: str = "", video: bool = False, rect: bool = True,
                 rect_gripper=None, as_predicted: bool = False) -> dict:
    """Run ``trials`` picks of each object (default: :data:`DEFAULT_TABLETOP`), write the outputs in
    ``out`` and return the summary. ``progress(iterable, description, total)`` wraps the trial loop;
    ``video``: also ``out/video.mp4``, the key frames of each object's first trial; ``rect``: judge
    each picture's grasps by the rectangle metric and the holds-check too
    (:mod:`graspkit.cell.rectcheck`; the summary's ``rect_vs_physics``), with ``rect_gripper`` (a
    :class:`graspkit.sim.tabletop.Gripper`; default: the grasp simulator's); ``as_predicted``: only the
    model's own grasps, unmoved (``run_trial``'s ``fallback``, ``centre`` and ``slide`` off)."""
    from graspkit.cell.tabletop import TabletopCell, run_trial, summarise

    if trials < 1:
        raise ValueError(f"--trials: expected at least 1 trial per object, got {trials}")
    names = check_object_names(list(objects) if objects else list(DEFAULT_TABLETOP))
    out = Path(out)
    predictor = load_for("grasp", model, "grasp-default", device)
    results, frames = [], {}
    wall0 = time.perf_counter()
    jobs = [(k, name, t) for k, name in enumerate(names) for t in range(trials)]
    it = progress(jobs, "tabletop trials", len(jobs)) if progress else jobs
    cell, cell_key = None, None
    for k, name, t in it:
        if cell_key != (k, name):
            if cell is not None:
                cell.close()
                _write_trials(out, results)
            cell, cell_key = TabletopCell(name, k, seed, image_size=image_size), (k, name)
        keep = t == 0
        shots: list[tuple[str, np.ndarray]] = []

        def on_frame(label, image, grasps, shots=shots):
            shots.append((label, _draw_grasp(image, grasps) if label == "camera" else image))

        r = run_trial(cell, predictor, seed, k, t, on_frame=on_frame if keep else None, rect=rect,
                      rect_gripper=rect_gripper, fallback=not as_predicted, centre=not as_predicted,
                      slide=not as_predicted)
        if keep:
            frames[name] = (shots, r)
        results.append(r)
    if cell is not None:
        cell.close()
    wall = time.perf_counter() - wall0
    summary = summarise(results, rect_gripper=rect_gripper)
    summary.update({"seed": seed, "trials_per_object": trials, "objects": names, "as_predicted": as_predicted,
                    **_timing(summary, wall),
                    "model": model or "grasp-default", "out": str(out), "command": command})
    _write_trials(out, results)
    if video:
        shots = [(f"{name} {label}", image) for name, (imgs, _) in frames.items() for label, image in imgs]
        summary["video"] = str(write_video(out / "video.mp4", [i for _, i in shots], [c for c, _ in shots]))
    write_json(out / "summary.json", summary)
    summary["report"] = str(_report(out, summary, results, frames))
    return summary


VIDEO_SIDE = 320  # px: every key frame is letterboxed to this square
VIDEO_FPS = 2.0  # frames per second: each key frame shows for half a second


def write_video(path: Path, images: list[np.ndarray], captions: list[str] | None = None) -> Path:
    """An MP4 (OpenCV's ``mp4v`` writer) of ``images`` (RGB uint8, any size: letterboxed to
    :data:`VIDEO_SIDE`), each captioned, written atomically; ``ValueError`` when OpenCV cannot
    write MP4 here."""
    import cv2

    from graspkit.io.atomic import atomic_path

    path = Path(path)
    with atomic_path(path, suffix=".mp4") as tmp:
        w = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), VIDEO_FPS, (VIDEO_SIDE, VIDEO_SIDE))
        if not w.isOpened():
            raise ValueError(f"--video: this OpenCV cannot write MP4 ({path})")
        try:
            for i, img in enumerate(images):
                h, wd = img.shape[:2]
                k = VIDEO_SIDE / max(h, wd)
                small = cv2.resize(img, (max(1, int(wd * k)), max(1, int(h * k))), interpolation=cv2.INTER_AREA)
                frame = np.zeros((VIDEO_SIDE, VIDEO_SIDE, 3), np.uint8)
                y0, x0 = (VIDEO_SIDE - small.shape[0]) // 2, (VIDEO_SIDE - small.shape[1]) // 2
                frame[y0:y0 + small.shape[0], x0:x0 + small.shape[1]] = small[..., :3]
                frame = cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
                if captions:
                    cv2.putText(frame, captions[i][:48], (6, VIDEO_SIDE - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                                (255, 255, 255), 1, cv2.LINE_AA)
                w.write(frame)
        finally:
            w.release()
    return path


def _write_trials(out: Path, results) -> None:
    write_text(out / "trials.jsonl", "".join(json.dumps(r.to_dict()) + "\n" for r in results))


def _summary_section(title: str, out: Path, summary: dict, text: str, unit: str):
    """A report with its summary section: ``text``, the failures by cause (counted in ``unit``)
    and the command."""
    from graspkit.report.html import Report

    rep = Report(title, out)
    s = rep.section("Summary")
    s.text(text)
    s.table(["cause", unit], [[c, n] for c, n in summary["failures"].items()])
    s.code(summary.get("command", ""))
    if summary.get("video"):
        s.text("Video of these key frames: video.mp4 (beside this page).")
    return rep, s


def _report(out: Path, summary: dict, results, frames) -> Path:
    rep, _ = _summary_section(
        "graspkit cell: tabletop (paper 004's protocol in physics)", out, summary,
        f"{summary['trials']} trials ({summary['trials_per_object']} per object, seed {summary['seed']}): "
        f"{summary['successes']} successes ({summary['success_rate']:.1%}); held 10 cm for 3 s in "
        f"{summary['held_rate']:.1%}. Picks per hour (simulated time): {summary['picks_per_hour_sim']}. "
        f"Perception median {summary['perception_ms']['median']} ms; simulation ran "
        f"{summary['real_time_factor']}x real time. When none of the model's grasps fitted, a finer "
        f"extraction's decided {summary['fallback']['executed']} trials ({summary['fallback']['successes']} "
        f"succeeded) and a grasp slid along its closing line {summary['slid']['executed']} "
        f"({summary['slid']['successes']} succeeded).", "trials")
    o = rep.section("Per object")
    o.table(["object", "trials", "held", "successes", "success rate"],
            [[n, e["trials"], e["held"], e["successes"], e["success_rate"]] for n, e in summary["per_object"].items()])
    rvp = summary.get("rect_vs_physics")
    if rvp:
        v = rep.section("Rectangle metric and holds-check vs physics")
        v.text(f"Over the {rvp['executed']} executed grasps: does each offline judge foretell the physics' "
               f"verdict ({rvp['physics']})?")
        v.table(["judge", "agreement", "precision", "recall", "tp", "fp", "fn", "tn"],
                [[j, rvp[j]["agreement"], rvp[j]["precision"], rvp[j]["recall"], rvp[j]["tp"], rvp[j]["fp"],
                  rvp[j]["fn"], rvp[j]["tn"]] for j in ("rectangle", "holds")])
    k = rep.section("Key frames")
    for name, (shots, r) in frames.items():
        verdict = "success" if r.success else f"failure: {r.cause}" + (f" ({r.reason})" if r.reason else "")
        for label, image in shots:
            k.image(f"{name}-{label}", image, caption=f"{name}, trial 0, {label} - {verdict}")
    t = rep.section("Trials")
    t.table(["object", "trial", "success", "cause", "grasp rank (refused)", "moved mm (centred, slid)",
             "perception ms", "planning ms", "execution s (sim)"],
            [[r.object, r.trial, r.success, r.cause or "",
              ("-" if r.rank is None else str(r.rank)) + "".join(f" {x['rank']}: {x['why']}" for x in r.refused),
              f"{r.centred_mm:g}, {r.slid_mm:g}", round(r.perception_ms, 1), round(r.planning_ms, 1),
              round(r.execution_s, 2)] for r in results])
    return rep.write()


def check_bin_objects(names: list[str]) -> list[str]:
    """A bin pile's names: each a known object with a material (``ValueError`` naming ``--objects``)."""
    from graspkit.cell.objects import MATERIAL

    check_object_names(names)
    bad = [n for n in names if n not in MATERIAL]
    if bad:
        raise ValueError(f"--objects: {', '.join(bad)} is neither carton nor plastic; the bin scenario sorts "
                         f"{', '.join(sorted(MATERIAL))}")
    return names


def run_bin_scenario(out: str | Path, trials: int, seed: int, objects: list[str] | None = None,
                     pile: int = 6, device: str = "auto", image_size: int = 320, progress=None,
                     command: str = "", video: bool = False, manual_sort: bool = True, model: str | None = None,
                     station: bool = False) -> dict:
    """``trials`` runs of the bin scenario (:mod:`graspkit.cell.binpick`), each a pile of ``objects``
    (default: ``pile`` objects drawn by the seed); outputs in ``out``; returns the summary.
    ``video``: also ``out/video.mp4``, the key frames of run 0. ``manual_sort``: unsure answers to the
    manual-sort bin. ``model``: the material model (default: :data:`binpick.MATERIAL_MODEL`). ``station``: also
    keep every classification picture, filed by the object's true material (the label a person
    sorting them would give; the simulation knows it) as ``out/station/<material>/s<seed>-r<run>-a<attempt>.png``:
    the class folders ``graspkit material train`` reads, e.g. to fine-tune a model on this station's
    own pictures (``--init``)."""
    from graspkit.cell.binpick import MATERIAL_MODEL, run_bin, summarise

    if objects:
        _check_runs(trials)
        check_bin_objects(list(objects))
    else:
        _check_runs(trials, pile, "objects")
    out = Path(out)
    material = load_for("material", model, MATERIAL_MODEL, device)
    keep = (lambda pick, picture: _keep_station(out / "station", seed, pick, picture)) if station else None
    runs, frames, wall = _runs(trials, progress, "bin runs", lambda r, on_frame: run_bin(
        seed, r, material, names=objects, n_objects=pile, image_size=image_size, on_frame=on_frame,
        manual_sort=manual_sort, station=keep),
        lambda runs: _write_bin(out, runs))
    summary = summarise(runs)
    summary.update({"seed": seed, "runs": trials, "pile": len(objects) if objects else pile,
                    "objects_given": list(objects) if objects else None, **_timing(summary, wall),
                    "material_model": model or MATERIAL_MODEL, "manual_sort": manual_sort, "out": str(out),
                    "station": str(out / "station") if station else None,
                    "command": command})
    if video:
        summary["video"] = str(write_video(out / "video.mp4", [f[2] for f in frames],
                                           [f"pick {a} {label}" + (f" {p.object or ''}" if p else "")
                                            for a, label, _, p in frames]))
    write_json(out / "summary.json", summary)
    summary["report"] = str(_bin_report(out, summary, runs, frames))
    return summary


def load_for(job: str, model: str | None, default: str, device: str = "auto"):
    """The ``job`` predictor of ``model`` (a shipped name or a bundle folder; ``None``: ``default``),
    one thread. The job's own loader refuses a bundle of another job, naming its config's ``job``;
    a bad ``model`` is refused as ``--model``."""
    from graspkit.models.registry import predictor_class

    try:
        # one thread: the cell runs one step at a time, and on a shared 2-core machine a 2-thread
        # forward pass waits on the busier core (measured: the same ~55 ms quiet, far worse loaded)
        return predictor_class(job).load(model or default, device=device, threads=1)
    except (FileNotFoundError, ValueError) as exc:
        if model is None:
            raise
        raise ValueError(f"--model: {exc}") from exc


def _check_runs(trials: int, pile: int | None = None, what: str = "") -> None:
    """``--trials`` (at least one run) and ``--pile`` (1-12 ``what``) of the bin, container and conveyor runs."""
    if trials < 1:
        raise ValueError(f"--trials: expected at least 1 run, got {trials}")
    if pile is not None and not 1 <= pile <= 12:
        raise ValueError(f"--pile: expected 1-12 {what}, got {pile}")


def _timing(summary: dict, wall: float) -> dict:
    """A run's ``wall_s`` and ``real_time_factor`` (simulated seconds per wall second; 0 for no wall time)."""
    return {"wall_s": round(wall, 1),
            "real_time_factor": round(summary["sim_time_s"] / wall, 2) if wall > 0 else 0.0}


def _runs(trials: int, progress, label: str, one, write) -> tuple[list, list, float]:
    """Run ``one(r, on_frame)`` for ``r`` in ``range(trials)`` under ``progress``, calling
    ``write(runs so far)`` after each (so a stopped command keeps what it finished); key frames
    (``on_frame``'s arguments, as tuples) are kept of run 0 only, the later runs get no callback.
    Returns the runs, run 0's frames and the wall seconds."""
    runs: list = []
    frames: list = []
    wall0 = time.perf_counter()
    for r in (progress(range(trials), label, trials) if progress else range(trials)):
        runs.append(one(r, (lambda *args: frames.append(args)) if r == 0 else None))
        write(runs)
    return runs, frames, time.perf_counter() - wall0


def _keep_station(folder: Path, seed: int, pick, picture) -> Path:
    """One classification picture as ``folder/<true material>/s<seed>-r<run>-a<attempt>.png``, written atomically."""
    from graspkit.io.images import encode_png

    return write_bytes(folder / (pick.material or "unknown") / f"s{seed}-r{pick.run}-a{pick.attempt}.png",
                       encode_png(np.ascontiguousarray(picture[..., 2::-1])))  # RGB -> BGR


def _write_bin(out: Path, runs) -> None:
    write_text(out / "picks.jsonl", "".join(json.dumps(p.to_dict()) + "\n" for r in runs for p in r.picks))
    write_text(out / "runs.jsonl", "".join(json.dumps({"run": r.run, "objects": r.objects, "stop": r.stop,
                                                      "picks": len(r.picks), "sim_s": round(r.sim_s, 2),
                                                      "wall_s": round(r.wall_s, 2)}) + "\n" for r in runs))


def percent(x) -> str:
    return "n/a" if x is None else f"{x:.1%}"


def _bin_report(out: Path, summary: dict, runs, frames) -> Path:
    rep, s = _summary_section(
        "graspkit cell: bin (paper 001's recycling cell in physics)", out, summary,
        f"{summary['runs']} runs of {summary['pile']} objects (seed {summary['seed']}): clearance "
        f"{percent(summary['clearance'])} of {summary['objects']} objects in a bin, "
        f"{summary['attempts_per_object']} attempts per object, right tool {percent(summary['right_tool_rate'])} "
        f"(paper 001's rule on the true geometry), right bin {percent(summary['right_bin_rate'])} of the objects "
        f"in a material bin, {summary['set_aside']} set aside in the manual-sort bin "
        f"({'unsure answers' if summary['manual_sort'] else 'manual sorting off'}), "
        f"{percent(summary['sorted_right_rate'])} of all objects in their right bin, material job correct on "
        f"{percent(summary['material_accuracy'])} of the classified picks. "
        f"{summary['picks_per_hour_sim']} picks per hour (simulated time); scene job median "
        f"{summary['perception_ms']['median']} ms, material job median {summary['classify_ms']['median']} ms; "
        f"{summary['tool_changes']} tool changes, {summary['bin_swaps']} full bins swapped for empty ones, "
        f"{summary['fallbacks']['picks']} picks with the scene job's other "
        f"tool ({summary['fallbacks']['successes']} succeeded); simulation ran {summary['real_time_factor']}x real time.", "picks")
    s.table(["run ended", "runs"], [[c, n] for c, n in summary["stops"].items()])
    v = summary["verification"]
    s.text("Verification (graspkit.cell.pickcheck): the overhead camera's depth before and after each pick that "
           "went to its object, on the target's pixels; a failure is the positive class (paper 000). The camera "
           "sees the pile, not the bins: a pick that left the pile but did not reach its bin is a failure it "
           f"cannot see ({v['out_of_view_failures']} here).")
    s.table(["scored against", "judged", "not evaluable", "failures caught (tp)", "failures missed (fn)",
             "successes doubted (fp)", "FN rate", "FP rate"],
            [[what, c["judged"], c["not_evaluable"], c["tp"], c["fn"], c["fp"], percent(c["fn_rate"]),
              percent(c["fp_rate"])]
             for what, c in (("the pick's success (in its bin)", v["against_success"]),
                             ("the object left the pile", v["against_left_pile"]))])
    o = rep.section("Per object")
    o.table(["object", "objects", "in a bin", "right bin", "set aside", "picks", "successes"],
            [[n, e["objects"], e["in_a_bin"], e["right_bin"], e["set_aside"], e["picks"], e["successes"]]
             for n, e in summary["per_object"].items()])
    k = rep.section("Key frames (run 0)")
    for i, (attempt, label, image, pick) in enumerate(frames):
        what = ""
        if pick is not None:
            what = f" - {pick.object or '?'} ({pick.material or '?'}), {pick.tool}"
            if label == "classify":
                what += f", material job: {pick.predicted} ({pick.confidence:.2f})"
            if label == "verify":
                what += (f", camera: {'picked' if pick.verified else 'failed' if pick.verified is False else 'not evaluable'}"
                         f" ({pick.verify.get('reason', '')}; red: farther after the pick, blue: nearer)")
        k.image(f"{i:03d}-{attempt}-{label}", image, caption=f"pick {attempt}, {label}{what}")
    t = rep.section("Picks")
    t.table(["run", "pick", "object", "material", "tool (right)", "predicted", "bin", "success", "camera says",
             "cause", "scene ms", "classify ms", "cycle s (sim)"],
            [[p.run, p.attempt, p.object or "?", p.material or "?", f"{p.tool} ({p.right_tool or '?'})",
              p.predicted or "", p.landed or "", p.success,
              "" if not p.verify else {True: "picked", False: "failed", None: "not evaluable"}[p.verified],
              (p.cause or "") + (f": {p.reason}" if p.reason else ""),
              round(p.perception_ms, 1), round(p.classify_ms, 1), round(p.execution_s, 1)]
             for r in runs for p in r.picks])
    return rep.write()


def run_conveyor_scenario(out: str | Path, trials: int, seed: int, parts: int = 6, model: str | None = None,
                          device: str = "auto", progress=None, command: str = "", video: bool = False) -> dict:
    """``trials`` runs of the conveyor scenario (:mod:`graspkit.cell.conveyor`), each ``parts`` parts
    drawn by the seed; outputs in ``out`` (``parts.jsonl``, ``attempts.jsonl``, ``summary.json``,
    ``index.html``; ``video``: ``video.mp4`` of run 0's key frames); returns the summary."""
    from graspkit.cell.conveyor import run_conveyor, summarise

    _check_runs(trials, parts, "parts per run")
    out = Path(out)
    predictor = load_for("points", model, "points-conveyor", device)

    def write(runs):
        write_text(out / "parts.jsonl", "".join(json.dumps({"run": x.run, **p}) + "\n" for x in runs for p in x.parts))
        write_text(out / "attempts.jsonl", "".join(json.dumps({"run": x.run, **a.to_dict()}) + "\n"
                                                   for x in runs for a in x.attempts))

    runs, frames, wall = _runs(trials, progress, "conveyor runs",
                               lambda r, on_frame: run_conveyor(seed, r, predictor, n_parts=parts, on_frame=on_frame),
                               write)
    summary = summarise(runs)
    summary.update({"seed": seed, "runs": trials, "parts_per_run": parts, "model": model or "points-conveyor",
                    **_timing(summary, wall),
                    "out": str(out), "command": command})
    if video:
        summary["video"] = str(write_video(out / "video.mp4", [f[1] for f in frames], [f[0] for f in frames]))
    write_json(out / "summary.json", summary)
    summary["report"] = str(_conveyor_report(out, summary, runs, frames))
    return summary


def _conveyor_report(out: Path, summary: dict, runs, frames) -> Path:
    loc = summary["localisation_mm"] or {"median": "n/a", "max": "n/a"}
    rep, s = _summary_section(
        "graspkit cell: conveyor (paper 002's cell in physics)", out, summary,
        f"{summary['runs']} runs of {summary['parts_per_run']} parts on a belt at {summary['belt_speed_m_s']} m/s "
        f"(seed {summary['seed']}): {percent(summary['success_rate'])} of {summary['parts']} parts in the bin of "
        f"their type; seen {percent(summary['seen_rate'])}; points job: type right on "
        f"{percent(summary['type_accuracy'])} of the parts seen, grasp point {loc['median']} mm from the truth "
        f"(median of the parts' medians; max {loc['max']}), {summary['perception_ms']['median']} ms per picture "
        f"(median); {summary['picks_per_hour_sim']} parts per hour (simulated time); simulation ran "
        f"{summary['real_time_factor']}x real time.", "parts")
    o = rep.section("Per type")
    o.table(["type", "parts", "in its bin", "rate"],
            [[n, e["parts"], e["successes"], e["success_rate"]] for n, e in summary["per_object"].items()])
    k = rep.section("Key frames (run 0)")
    for i, (label, image, info) in enumerate(frames):
        k.image(f"{i:03d}-{label}", image, caption=f"{label} {info}")
    t = rep.section("Parts")
    t.table(["run", "part", "type", "bin", "success", "cause", "attempts", "points", "error mm (median)", "type right"],
            [[r.run, p["part"], p["type"], p["bin"] or "", p["success"], p["cause"] or "", p["attempts"], p["points"],
              p["error_mm_median"], p["type_right"]] for r in runs for p in r.parts])
    a = rep.section("Attempts")
    a.table(["run", "track", "named", "part (true type)", "met at (m)", "error mm", "seal", "bin", "cause",
             "planning ms", "cycle s (sim)"],
            [[r.run, x.track, x.type, f"{x.part} ({x.part_type})", x.intercept, x.error_mm, x.seal, x.bin or "",
              (x.cause or "") + (f": {x.reason}" if x.reason else ""), round(x.planning_ms, 1), round(x.execution_s, 2)]
             for r in runs for x in r.attempts])
    return rep.write()


def write_recording(folder: Path, runs, seed: int) -> None:
    """The container runs as a verify data set, the layout ``graspkit verify simulate`` writes:
    ``sequences/seq_<run>.tsv`` (each state's scan, ``seq_num`` = run x 1000 + state), ``labels.csv``
    (the physics' truth of every pick: 0 success, 1 failure, empty for an untouched pick, mode =
    the outcome) and ``manifest.json``; so that ``graspkit verify eval`` scores any verify model
    on the same physical picks. The last run's table is written as it ends (the labels and manifest
    cover every run so far), each file atomically."""
    from graspkit.io.container_scans import write_pick_labels, write_state_table

    last = runs[-1]
    write_state_table(folder / "sequences" / f"seq_{last.run:05d}.tsv", last.scans)
    labels = [lab for r in runs for lab in r.pick_labels()]
    write_pick_labels(folder / "labels.csv", labels)
    counts: dict[str, int] = {}
    for lab in labels:
        counts[lab.mode] = counts.get(lab.mode, 0) + 1
    write_json(folder / "manifest.json", {"generator": "graspkit.cell.container", "seed": seed,
                                          "sequences": len(runs), "pairs": len(labels), "outcomes": counts})


def run_container_scenario(out: str | Path, trials: int, seed: int, picks: int = 8, model: str | None = None,
                           device: str = "auto", progress=None, command: str = "", video: bool = False,
                           record: bool = False) -> dict:
    """``trials`` unloading sequences of the container scenario (:mod:`graspkit.cell.container`), up
    to ``picks`` picks each, every pick judged by the verify job; outputs in ``out`` (``picks.jsonl``,
    ``summary.json``, ``index.html``; ``video``: ``video.mp4`` of run 0's key frames; ``record``:
    ``recording/``, every scan and the physics' labels as a verify data set, see
    :func:`write_recording`)."""
    from graspkit.cell.container import run_container, summarise

    _check_runs(trials, picks, "picks per run")
    out = Path(out)
    verifier = load_for("verify", model, "verify-default", device)

    def write(runs) -> None:
        write_text(out / "picks.jsonl", "".join(json.dumps(p.to_dict()) + "\n" for x in runs for p in x.picks))
        if record:
            write_recording(out / "recording", runs, seed)
        runs[-1].scans = []  # written (or not wanted): the scans need not stay in memory

    runs, frames, wall = _runs(trials, progress, "container runs",
                               lambda r, on_frame: run_container(seed, r, verifier, picks=picks, on_frame=on_frame),
                               write)
    summary = summarise(runs)
    summary.update({"seed": seed, "runs": trials, "picks_per_run": picks, "model": model or "verify-default",
                    **_timing(summary, wall),
                    "out": str(out), "command": command})
    if video:
        summary["video"] = str(write_video(out / "video.mp4", [f[2] for f in frames],
                                           [f"pick {f[0]} {f[1]}" for f in frames]))
    write_json(out / "summary.json", summary)
    summary["report"] = str(_container_report(out, summary, runs, frames))
    return summary


def _container_report(out: Path, summary: dict, runs, frames) -> Path:
    v = summary["verification"]
    rep, s = _summary_section(
        "graspkit cell: container (paper 000's cell in physics)", out, summary,
        f"{summary['runs']} unloading sequences (seed {summary['seed']}), {summary['picks']} picks: "
        f"{percent(summary['success_rate'])} succeeded in the physics. The verify job ({summary['model']}) judged "
        f"every pick from the laser scans before and after it: FN {percent(v['fn_rate'])} ({v['fn']} of "
        f"{v['tp'] + v['fn']} failures judged successes), FP {percent(v['fp_rate'])} ({v['fp']} of "
        f"{v['fp'] + v['tn']} successes judged failures), {v['unknown']} unknown; {v['not_evaluated']} picks "
        f"moved nothing and are not evaluated (paper 000), {v['not_evaluated_called_failure']} of them called failures; "
        f"{summary['verify_ms']['median'] if summary['verify_ms'] else 'n/a'} ms per pair (median). "
        f"Simulation ran {summary['real_time_factor']}x real time.", "picks")
    o = rep.section("Outcomes (physics) and the verify job's verdicts")
    o.table(["outcome", "picks", "judged failure"],
            [[k, e["picks"], e["judged_failure"]] for k, e in summary["per_object"].items()])
    k = rep.section("Key frames (run 0)")
    for i, (n, label, image, pick) in enumerate(frames):
        what = f" - {pick.outcome}, verify job: {pick.verdict} (p_failure {pick.p_failure:.3f})" \
            if pick is not None and pick.p_failure is not None else ""
        k.image(f"{i:03d}-{n}-{label}", image, caption=f"pick {n}, {label}{what}" +
                (" (range images before, after, and the difference: red farther, blue nearer)" if label == "scans" else ""))
    t = rep.section("Picks")
    t.table(["run", "pick", "parcel", "size (m)", "kg", "pressed mm", "seal", "outcome", "moved", "p_failure",
             "verdict", "cycle s (sim)"],
            [[p.run, p.pick, p.target, p.size, p.mass, p.pressed_mm, p.seal, p.outcome, p.moved,
              None if p.p_failure is None else round(p.p_failure, 4), p.verdict, round(p.execution_s, 1)]
             for r in runs for p in r.picks])
    return rep.write()
