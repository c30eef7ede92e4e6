"""kill -9 of a real ``graspkit label serve`` while labels stream in: none that the server
acknowledged is lost (benchmarks/label_bench.py runs the same loop with 100 kills)."""

import pytest

from crashloop import crash_loop


@pytest.mark.slow
def test_no_acknowledged_label_is_lost_over_kill_9(tmp_path, pairs_data):
    report = crash_loop(pairs_data, tmp_path / "crash.db", kills=4, seed=1)
    assert report.kills == 4
    assert report.acknowledged > 0  # labelling did happen between the kills
    assert report.lost == []
    assert report.in_flight_kept <= report.in_flight
