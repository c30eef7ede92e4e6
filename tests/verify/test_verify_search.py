"""Hyperband search: two worker processes complete one shared study, no trial run twice; resume."""

from __future__ import annotations

import os
import subprocess
import sys


def _worker(data, storage, worker_id, n_trials=2):
    cmd = [sys.executable, "-m", "graspkit.cli.main", "--quiet", "verify", "search", "--data", str(data),
           "--storage", storage, "--study-name", "s", "--n-trials", str(n_trials), "--max-epochs", "1",
           "--width", "16", "--height", "12", "--max-params", "200000", "--worker-id", str(worker_id), "--json"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def test_two_workers_share_one_study_and_resume(tiny_data, tmp_path):
    import optuna

    from graspkit.verify.search import open_storage

    storage = f"journal:{tmp_path / 'study.log'}"
    procs = [_worker(tiny_data, storage, w) for w in (1, 2)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err[-2000:]
    study = optuna.load_study(study_name="s", storage=open_storage(storage))
    trials = study.get_trials()
    assert len(trials) == 4 and sorted(t.number for t in trials) == [0, 1, 2, 3]
    assert all(t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED) for t in trials)
    workers = [t.user_attrs["worker"] for t in trials]
    assert sorted(w.split(":")[1] for w in workers) == ["1", "1", "2", "2"]  # each ran its own two
    assert len({w.split(":")[0] for w in workers}) == 2  # in two processes
    # resuming with a total: the study already holds 4, so a rerun capped at 5 adds exactly one
    from graspkit.verify.search import SearchSettings, run_search
    from graspkit.verify.data import load_pairs
    from graspkit.verify.range_image import RangeGrid

    grid = RangeGrid(width=16, height=12)
    pairs, _ = load_pairs(tiny_data, grid)
    summary = run_search(pairs, SearchSettings(storage=storage, study_name="s", n_trials=5, total_trials=5,
                                               max_epochs=1, max_params=200000, worker_id=4), grid)
    finished = summary["states"]["complete"] + summary["states"]["pruned"]
    assert finished == 5 and summary["trials"] == 5
