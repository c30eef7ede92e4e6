"""Data filtering: every reason is detected on a hand-made scan, production scans pass."""

from __future__ import annotations

import numpy as np
import pytest

from graspkit.io.container_scans import ContainerScan
from graspkit.verify.filtering import filter_scans, rejection_reason

YAWS = np.arange(109.0, 29.0, -1.0)


def good(seq=1, n_rows=140) -> ContainerScan:
    rng = np.random.default_rng(seq)
    return ContainerScan(seq, np.round(rng.uniform(900, 6000, (n_rows, YAWS.size))), YAWS, np.linspace(-25, 45, n_rows))


def _calib_rows():
    s = good()
    return ContainerScan(2, s.distances[:10], YAWS, s.pitches[:10])


def _marked():
    s = good()
    s.extra = {"state": "Calibration target"}
    return s


def _empty():
    s = good()
    s.distances[np.random.default_rng(0).random(s.distances.shape) < 0.9] = 8191.0
    return s


def _saturated():
    s = good()
    s.distances[:, :40] = 8190.0
    return s


def _blinded():
    s = good()
    s.distances[:60] = 60.0 + np.random.default_rng(0).integers(0, 20, (60, YAWS.size))
    return s


def _truncated():
    s = good()
    s.distances[100:] = 8191.0
    return s


def _frozen():
    s = good()
    s.distances[50:100] = s.distances[50]
    return s


def _non_monotone():
    s = good()
    p = s.pitches.copy()
    p[[10, 11]] = p[[11, 10]]
    return ContainerScan(1, s.distances, YAWS, p)


@pytest.mark.parametrize("make, reason", [
    (_calib_rows, "calibration"), (_marked, "calibration"), (_empty, "empty"), (_saturated, "saturated"),
    (_blinded, "saturated"), (_truncated, "corrupted"), (_frozen, "corrupted"), (_non_monotone, "corrupted")])
def test_reasons(make, reason):
    assert rejection_reason(make()) == reason


def test_counts_by_reason_and_simulated_scans_pass():
    from graspkit.sim.container import simulate_sequence, SimConfig

    sim, _ = simulate_sequence(0, 11, SimConfig(picks=(2, 2)))
    bad = [_empty(), _saturated(), _calib_rows()]
    for k, b in enumerate(bad):
        b.seq_num = 100 + k
    res = filter_scans([good(1), *bad, *sim])
    assert res.counts == {"kept": 1 + len(sim), "calibration": 1, "corrupted": 0, "empty": 1, "saturated": 1}


@pytest.mark.parametrize("values", [
    np.array([3.0, 1.0, 3.0, 2.0, 3.0]),              # whole millimetres: the bincount path
    np.array([1030.0] * 7 + [1031.0] * 3 + [8190.0]),
    np.array([0.5, 0.5, 0.25, 7.0]),                  # fractions: the sort path
    np.array([-1.0, -1.0, 2.0]),
    np.array([2.0**21, 2.0**21, 3.0]),                # beyond the bincount range
])
def test_counts_of_most_common_matches_np_unique(values):
    from graspkit.verify.filtering import counts_of_most_common

    assert counts_of_most_common(values) == np.unique(values, return_counts=True)[1].max()
