"""The container scenario (paper 000's cell, graspkit.cell.container): the wall and the scanner
against the verify simulator's own, the unloader's geometry, and one sequence through the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import graspkit.cell  # noqa: F401  (headless OpenGL before MuJoCo)
from graspkit.cell import container as ct
from graspkit.cell.pickcheck import failure_confusion
from graspkit.cli.main import app

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def cell():
    return ct.build_container_cell(5, 0)[0]


def test_the_wall_is_the_verify_simulators(cell):
    from graspkit.sim.container import SimConfig

    cfg = SimConfig()
    assert len(cell.boxes) >= 10 and cell.static  # three rows of stacks and the load behind them
    for k, b in enumerate(cell.boxes):
        d, w, h = b.size
        assert cfg.parcel_depth[0] <= d <= cfg.parcel_depth[1] and h <= cfg.parcel_height[1]
        assert w <= cfg.parcel_width[1]
        mass = cell.model.body_mass[cell.parcel_bodies[k]]
        assert ct.DENSITY[0] * b.size.prod() <= mass <= ct.DENSITY[1] * b.size.prod()
    x_face = min(b.center[0] - b.size[0] / 2 for b in cell.boxes)
    gap = x_face - cell.scanner[0]
    assert cfg.scanner_gap[0] - 0.05 <= gap <= cfg.scanner_gap[1] + 0.05
    assert cfg.scanner_height[0] <= cell.scanner[2] <= cfg.scanner_height[1]


def test_the_scan_of_the_physics_state_is_the_verify_simulators_scan(cell):
    from graspkit.sim.container import ScannerModel, World, scan_world

    d = ct.new_data(cell, settle_s=0.0)  # the parcels where the wall put them
    ours = ct.scan(cell, d, np.random.default_rng(7), 42)
    world = World(cell.length, cell.width, cell.height, list(cell.boxes) + list(cell.static), cell.scanner.copy(),
                  None, False, cell.pitch_start, cell.pitch_step)
    # the gantry parked behind the scanner is out of its view, so the two worlds show the same surfaces;
    # the physics' boxes are 2 mm smaller (so stacked boxes do not start in contact)
    theirs = scan_world(world, np.random.default_rng(7), ScannerModel(), 42)
    assert ours.distances.shape == theirs.distances.shape and np.array_equal(ours.pitches, theirs.pitches)
    both = (ours.distances < 8191) & (theirs.distances < 8191)
    assert both.mean() > 0.98
    diff = np.abs(ours.distances - theirs.distances)[both]
    assert np.median(diff) <= 1.0 and np.mean(diff > 50) < 0.01


def test_the_unloader_holds_the_pad_above_the_plate(cell):
    d = mujoco.MjData(cell.model)
    q = np.array([2.0, 0.3, 1.0, -0.2])
    d.qpos[cell.arm_qpos] = q
    mujoco.mj_forward(cell.model, d)
    nose = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_GEOM, "nose")
    top = d.geom_xpos[nose][2] + cell.model.geom_size[nose][2]
    front = d.geom_xpos[nose][0] + cell.model.geom_size[nose][0]
    assert front == pytest.approx(q[0], abs=1e-9)  # the carriage's x is the plate's front edge
    tcp = d.site_xpos[cell.tcp_site].copy()
    assert tcp[2] - top == pytest.approx(ct.PAD_ABOVE_PLATE, abs=1e-6) and tcp[1] == pytest.approx(q[1])
    axis = d.site_xmat[cell.tcp_site].reshape(3, 3)[:, 2]
    assert np.allclose(axis, [1, 0, 0], atol=1e-9)  # the pad faces the wall
    d.qpos[cell.arm_qpos[3]] += 0.1
    mujoco.mj_forward(cell.model, d)
    assert d.site_xpos[cell.tcp_site][0] - tcp[0] == pytest.approx(0.1)  # the reach moves the pad alone
    assert d.geom_xpos[nose][0] + cell.model.geom_size[nose][0] == pytest.approx(front)


@pytest.mark.parametrize("gone, others, delta, turned, expect", [
    (True, False, (-4.0, 0.5, -1.0), 0.0, "success"),
    (True, True, (-4.0, 0.5, -1.0), 0.0, "neighbour"),
    (False, False, (0.005, 0.005, 0.0), 0.0, "untouched"),   # 7 mm: nothing moved
    (False, True, (0.0, 0.0, 0.0), 0.0, "shifted"),          # only another parcel moved
    (False, False, (-0.3, 0.1, -0.4), 10.0, "dropped"),      # it fell
    (False, False, (-0.08, 0.01, 0.0), 5.0, "shifted"),      # drawn 8 cm nearer the scanner
    (False, False, (0.098, -0.001, 0.017), 23.8, "pushed"),  # seed 4 run 5 pick 0's parcel: 9.8 cm back
    (False, False, (0.012, 0.0, 0.0), 0.0, "pushed"),
    (False, False, (-1.175, -0.004, -0.039), 90.0, "dropped"),  # seed 10 run 4 pick 3: fell off the plate
    (False, False, (-0.6, 0.0, 0.0), 0.0, "dropped"),        # off its stack, upright
    (False, False, (-0.1, 0.0, 0.0), 50.0, "dropped"),       # toppled where it stood
])
def test_the_truth_of_a_pick_by_hand(gone, others, delta, turned, expect):
    assert ct.outcome_of(gone, others, np.array(delta), turned) == expect


@pytest.mark.slow
def test_cli_container_sequence_judged_by_the_verify_job(tmp_path):
    out = tmp_path / "container"
    r = CliRunner().invoke(app, ["--quiet", "cell", "run", "--scenario", "container", "--trials", "1", "--pile", "2",
                                 "--seed", "0", "--out", str(out), "--json", "--record"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    for key in ("scenario", "trials", "success_rate", "per_object", "verification", "outcomes"):
        assert key in s
    picks = [json.loads(x) for x in (out / "picks.jsonl").read_text().splitlines()]
    assert s["scenario"] == "container" and s["picks"] == len(picks) == 2
    for p in picks:
        assert p["outcome"] in ct.OUTCOMES and p["success"] == (p["outcome"] == "success")
        assert p["verdict"] in ("success", "failure") and 0.0 <= p["p_failure"] <= 1.0
        assert p["seal"] == 1.0  # both parcels of this wall are reached and sealed on
    judged = [p for p in picks if p["verdict"] != "unknown" and p["outcome"] != "untouched"]
    c = failure_confusion([p["verdict"] == "success" for p in judged], [p["success"] for p in judged])
    assert {k: s["verification"][k] for k in c} == c
    assert s["verification"]["not_evaluated"] == sum(p["outcome"] == "untouched" for p in picks)
    assert s["outcomes"] == {o: sum(p["outcome"] == o for p in picks) for o in ct.OUTCOMES}
    assert "Key frames" in (out / "index.html").read_text()
    # --record: the same picks as a verify data set; verify eval reads the scans back from the files
    # and must reach the cell's own verdicts
    from graspkit.io.container_scans import read_pick_labels, read_state_table

    rec = out / "recording"
    states = read_state_table(rec / "sequences" / "seq_00000.tsv")
    assert [x.seq_num for x in states] == [0, 1, 2]
    labels = read_pick_labels(rec / "labels.csv")
    assert [(x.before_seq, x.after_seq, x.mode) for x in labels] == [(k, k + 1, p["outcome"]) for k, p in enumerate(picks)]
    assert [x.label for x in labels] == [None if p["outcome"] == "untouched" else int(not p["success"]) for p in picks]
    ev = CliRunner().invoke(app, ["--quiet", "verify", "eval", str(rec), "--out", str(tmp_path / "ev"), "--json"])
    assert ev.exit_code == 0, ev.output
    m = json.loads(ev.stdout)
    assert m["confusion"]["matrix"] == [[c["tn"], c["fp"]], [c["fn"], c["tp"]]]
    bad = CliRunner().invoke(app, ["cell", "run", "--scenario", "bin", "--trials", "1", "--out", str(tmp_path / "b"),
                                   "--record"])
    assert bad.exit_code != 0 and "--record" in bad.output and "Traceback" not in bad.output
