"""Randomised unloading cells (issue 21, item 3): draws within their ranges, each drawn property
reaching the scans (checked against analytic geometry), streams apart from graspkit's one cell."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from graspkit.sim.container import SimConfig, scanner_rotation, simulate_sequence
from graspkit.sim.container_cells import CellRanges, cell_of_sequence, draw_cell


def test_draws_lie_in_their_ranges_and_repeat_by_seed_and_sequence():
    r = CellRanges()
    cells = [cell_of_sequence(k, 3) for k in range(40)]
    assert cell_of_sequence(7, 3) == cells[7] and cell_of_sequence(7, 4) != cells[7]
    for c in cells:
        sc = c.scanner
        assert r.scanner_height[0] <= c.scanner_height[0] == c.scanner_height[1] <= r.scanner_height[1]
        assert r.scanner_lateral[0] <= c.scanner_lateral[0] <= r.scanner_lateral[1]
        assert r.pitch_first[0] <= sc.pitch_start[0] <= r.pitch_first[1]
        assert r.pitch_step[0] <= sc.pitch_step[0] <= r.pitch_step[1]
        last = sc.pitch_start[0] + sc.pitch_step[0] * sc.rows[1]  # the top row of the widest nod
        assert r.pitch_last[0] - sc.pitch_step[0] <= last <= r.pitch_last[1] + sc.pitch_step[0]
        assert sc.rows[0] <= sc.rows[1] and sc.rows[0] >= (1 - r.nodding[1]) * sc.rows[1] - 1
        assert sc.yaw_step in r.yaw_steps and r.range_sigma_mm[0] <= sc.range_sigma_mm <= r.range_sigma_mm[1]
        assert sum(c.p_outcome) == pytest.approx(1.0) and min(c.p_outcome) >= 0
        assert c.parcel_width[0] < c.parcel_width[1] and r.p_drop_unseen[0] <= c.p_drop_unseen <= r.p_drop_unseen[1]
    # the draws spread over their ranges (not one cell forty times)
    heights = [c.scanner_height[0] for c in cells]
    assert max(heights) - min(heights) > 0.5 * (r.scanner_height[1] - r.scanner_height[0])
    assert {c.scanner.yaw_step for c in cells} == set(r.yaw_steps)


def test_a_drawn_scanner_height_and_pattern_reach_the_scan():
    """First state (no fallen parcels): the lowest row's forward rays hit the floor at h / sin(-pitch)."""
    h, pitch = 1.2, -28.0
    ranges = CellRanges(scanner_height=(h, h), scanner_lateral=(0.0, 0.0), scanner_gap=(2.6, 2.6),
                        pitch_first=(pitch, pitch), pitch_step=(0.6, 0.6), pitch_last=(40.0, 40.0),
                        nodding=(0.0, 0.0), yaw_steps=(0.5,), range_sigma_mm=(4.0, 4.0), dropout=(0.0005, 0.0005),
                        p_arm=(0.0, 0.0), p_rereflection=(0.0, 0.0))
    cfg = draw_cell(np.random.default_rng(0), ranges, SimConfig(picks=(1, 1)))
    scans, _ = simulate_sequence(0, 0, cfg)
    s = scans[0]
    assert s.n_rows == round((40.0 - pitch) / 0.6) and len(s.yaws) == 159  # 109..30 deg at 0.5 deg
    assert s.pitches[1] - s.pitches[0] == pytest.approx(0.6, abs=1e-6)
    # the ray's direction in the container frame; keep the columns whose floor hit lies before the wall
    yaw = np.deg2rad(s.yaws)
    p = np.deg2rad(s.pitches[0])
    d = np.stack([np.cos(p) * np.cos(yaw), np.cos(p) * np.sin(yaw), np.full_like(yaw, np.sin(p))], -1) @ scanner_rotation().T
    t_floor = h / -d[:, 2]
    in_container = np.abs(t_floor * d[:, 1]) < cfg.interior[0] / 2 - 0.05
    before_wall = t_floor * d[:, 0] < 2.6 - 0.05
    keep = in_container & before_wall & (s.distances[0] < 8191)
    assert keep.sum() > 60
    err = s.distances[0][keep] - 1000 * t_floor[keep]
    assert np.median(np.abs(err)) < 10 and np.mean(np.abs(err) < 25) > 0.9  # sigma 4 mm, 1 mm rounding


def test_unseen_drops_leave_a_clean_removal_and_seen_ones_a_parcel_in_view():
    base = SimConfig(picks=(3, 3), p_outcome=(0.0, 0.0, 1.0, 0.0, 0.0), p_arm=0.0, p_rereflection=0.0,
                     p_shifted_neighbour=0.0,
                     scanner=replace(SimConfig().scanner, rows=(141, 141), mixed_pixel_prob=0.0, range_sigma_mm=3.0))
    unseen, labels = simulate_sequence(4, 1, replace(base, p_drop_unseen=1.0))
    seen, seen_labels = simulate_sequence(4, 1, base)
    assert all(lab.mode == "dropped+out_of_view" and lab.label == 1 for lab in labels)
    assert all(lab.mode == "dropped" for lab in seen_labels)
    for scans in (unseen, seen):
        for a, b in zip(scans[:-1], scans[1:]):
            both = (a.distances < 8191) & (b.distances < 8191)
            g = (b.distances - a.distances)[both]
            nearer = np.sum(g < -150)
            if scans is unseen:
                assert np.sum(g > 150) > 5 and nearer < 5  # the parcel went, nothing came nearer
            else:
                assert nearer > 5  # the fallen parcel lies in view, nearer than what was behind it


def test_the_cell_stream_leaves_the_default_simulator_alone():
    """The same sequence with graspkit's own cell is unchanged by the new options at their defaults."""
    cfg = SimConfig(picks=(4, 4))
    a, la = simulate_sequence(3, 2, cfg)
    b, lb = simulate_sequence(3, 2, replace(cfg, scanner_lateral=(-0.3, 0.3), shift_m=(0.03, 0.25), p_drop_unseen=0.0))
    assert la == lb and all(x.equals(y) for x, y in zip(a, b))
    assert not math.isclose(cell_of_sequence(3, 2).scanner_height[0], np.mean(cfg.scanner_height))


def test_bad_ranges_are_refused_by_name():
    with pytest.raises(ValueError, match="scanner_height"):
        CellRanges(scanner_height=(1.5, 0.5))
    with pytest.raises(ValueError, match="first-row pitch"):
        CellRanges(pitch_first=(-10.0, 35.0), pitch_last=(30.0, 60.0))


def test_simulate_cli_randomised_records_each_sequence_cell(tmp_path):
    from graspkit.cli.main import app
    from typer.testing import CliRunner

    out = tmp_path / "rand"
    res = CliRunner().invoke(app, ["--seed", "4", "verify", "simulate", "--n", "2", "--picks-min", "2", "--picks-max", "2",
                                   "--cells", "randomised", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    manifest = json.loads((out / "manifest.json").read_text())
    drawn = manifest["cells"]["drawn"]
    assert [d["sequence"] for d in drawn] == [0, 1]
    assert drawn[1]["scanner_height_m"] == round(cell_of_sequence(1, 4).scanner_height[0], 4)
    bad = CliRunner().invoke(app, ["verify", "simulate", "--n", "1", "--cells", "many", "--out", str(tmp_path / "b")])
    assert bad.exit_code != 0 and "--cells" in bad.output and "Traceback" not in bad.output
