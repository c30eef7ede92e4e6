"""The cell step of ``graspkit demo`` (issue 16, item 6): one bin cleared end to end in MuJoCo.

A pile of :data:`DEMO_PILE` objects drawn by the demo's seed from the bin scenario's objects
(:data:`graspkit.cell.objects.DEFAULT_BIN`) is cleared by paper 001's cycle
(:func:`graspkit.cell.binpick.run_bin`): the scene job picks the object and the tool, the tool
changer fetches it, the gripper or the suction cup lifts it, the material job names its material,
the arm places it in that material's bin, and the overhead camera's depth before and after judges
whether it left the pile (:mod:`graspkit.cell.pickcheck`). Each pick is shown as one strip of key
frames with what every job said. The same run is ``graspkit cell run --scenario bin --trials 1
--pile 4 --seed S`` (``S`` the demo's ``--seed``).
"""

from __future__ import annotations

import numpy as np

DEMO_PILE = 4
#: the key frames of a pick shown in its strip, in the order of the cycle
STRIP = ("camera", "grasp", "classify", "placed", "verify")
_TITLES = {"camera": "scene job: target", "grasp": "grasp", "classify": "material camera", "placed": "placed",
           "verify": "camera check"}


def run_demo(section, ctx) -> str:
    """Fill the report ``section`` with the run and return a one-line result."""
    import graspkit.cell  # noqa: F401  (headless OpenGL before MuJoCo)
    from graspkit.cell.binpick import MATERIAL_MODEL, run_bin, summarise
    from graspkit.models.registry import load

    material = load(MATERIAL_MODEL, device=ctx.device, threads=1)
    frames: dict[int, dict[str, np.ndarray]] = {}

    def on_frame(attempt, label, image, pick):
        frames.setdefault(attempt, {}).setdefault(label, image)

    run = run_bin(ctx.seed, 0, material, n_objects=DEMO_PILE, on_frame=on_frame)
    s = summarise([run])
    v = s["verification"]["against_success"]
    placed = sum(o["bin"] is not None for o in run.objects)
    right = sum(o["bin"] is not None and o["bin"] == o["material"] for o in run.objects)
    aside = s["set_aside"]
    section.text(
        f"Paper 001's recycling cell in MuJoCo physics, driven by graspkit's own jobs: a pile of {len(run.objects)} "
        f"objects ({', '.join(o['name'] for o in run.objects)}) drawn by the seed ({ctx.seed}). Each cycle the "
        "overhead RGB-D camera (stereo sensor model) is read by the scene job (support plane, clusters, PCA, "
        "paper 001's tool choice: suction when the object is wider than the gripper); the tool changer swaps "
        "tools; the UR5e plans with mink (IK) and OMPL (paths); the material job classifies the held object in "
        "front of the camera station; the arm places it in that material's bin, or, when the material job is "
        "unsure (below its bundle's threshold), in the grey manual-sort bin beside the carton bin; the overhead "
        "depth before and after judges whether the object left the pile. "
        f"Result: {placed} of {len(run.objects)} objects in a bin ({right} in the bin of their true material, "
        f"{aside} set aside for manual sorting) "
        f"in {s['picks']} picks; the run ended: {run.stop}; {run.sim_s:.0f} s simulated in {run.wall_s:.0f} s wall. "
        f"Same run: graspkit cell run --scenario bin --trials 1 --pile {DEMO_PILE} --seed {ctx.seed}.")
    section.table(
        ["pick", "object (true material)", "tool: scene job (paper's rule on the truth)", "grasp", "material job",
         "destination", "lies in", "camera check", "success", "cause"],
        [[p.attempt, f"{p.object or '?'} ({p.material or '?'})", f"{p.tool} ({p.right_tool or '?'})", _grasp(p),
          "" if p.predicted is None else f"{p.predicted} ({p.confidence:.2f}{', unsure' if p.unsure else ''})",
          p.destination or "", p.landed or "", _checked(p), p.success,
          (p.cause or "") + (f": {p.reason}" if p.reason else "")] for p in run.picks])
    section.table(["figure", "value"], [
        ["objects in a bin (clearance)", f"{placed} / {len(run.objects)}"],
        ["in the bin of their material", f"{right} / {placed - aside}" if placed - aside else "none sorted"],
        ["set aside for manual sorting (material job unsure)", f"{aside} / {placed}" if placed else "none placed"],
        ["right tool (paper 001's rule on the true geometry)", _pct(s["right_tool_rate"])],
        ["camera check vs physics: failures caught / missed, successes doubted", f"{v['tp']} / {v['fn']}, {v['fp']}"],
        ["scene job per pick (median)", f"{s['perception_ms']['median']} ms"],
        ["material job per pick (median)", f"{s['classify_ms']['median']} ms"],
        ["tool changes", s["tool_changes"]],
        ["full bins swapped for empty ones (the bins' cameras)", s["bin_swaps"]],
        ["simulated time / wall", f"{run.sim_s:.0f} s / {run.wall_s:.0f} s ({run.sim_s / max(run.wall_s, 1e-9):.1f}x real time)"],
    ])
    for p in run.picks:
        got = frames.get(p.attempt, {})
        shown = [k for k in STRIP if k in got]
        if shown:
            section.image(f"pick-{p.attempt}", _strip(got, shown),
                          caption=f"pick {p.attempt}: {p.object or '?'} by {p.tool}; material job: "
                                  f"{p.predicted or 'not asked'}; {'in the ' + p.landed + ' bin' if p.landed else 'in no bin'}; "
                                  f"camera check: {_checked(p) or 'none'} (red: farther after the pick, blue: nearer)")
    return (f"bin cell: {placed}/{len(run.objects)} objects in a bin, {right} in the right one, {aside} set aside, "
            f"{s['picks']} picks, "
            f"camera check FN {v['fn']} FP {v['fp']}")


def _grasp(p) -> str:
    g = p.grasp or {}
    if not g.get("position"):
        return ""
    pos = ", ".join(f"{x:.3f}" for x in g["position"])
    extra = f", seal {g['seal']:.0%}" if "seal" in g else (f", yaw {np.degrees(g['yaw']):.0f} deg" if "yaw" in g else "")
    return f"at ({pos}) m{extra}"


def _checked(p) -> str:
    if not p.verify:
        return ""
    return {True: "picked", False: "failed", None: "not evaluable"}[p.verified]


def _pct(x) -> str:
    return "n/a" if x is None else f"{x:.0%}"


def _strip(frames: dict, keys: list[str]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(keys), figsize=(2.4 * len(keys), 2.6))
    for ax, k in zip(np.atleast_1d(axes), keys):
        ax.imshow(frames[k])
        ax.set_title(_TITLES[k], fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    return fig
