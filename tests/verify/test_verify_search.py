"""Hyperband search: two worker processes complete one shared study (journal file, PostgreSQL), no trial
run twice; resume; clear errors for a wrong --storage."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def _worker(data, storage, worker_id, n_trials=2, study="s"):
    cmd = [sys.executable, "-m", "graspkit.cli.main", "--quiet", "verify", "search", str(data),
           "--storage", storage, "--study-name", study, "--n-trials", str(n_trials), "--max-epochs", "1",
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


@pytest.mark.slow
def test_two_workers_on_one_postgresql_study_run_every_trial_once(postgres_url, tiny_data):
    """The study on a real PostgreSQL server (Optuna's RDB storage): 2 worker processes, 2 trials each,
    every trial run once, by one process, with one set of parameters."""
    import uuid

    import optuna
    import sqlalchemy

    from graspkit.verify.search import open_storage

    name = f"verify-test-{uuid.uuid4().hex[:8]}"
    procs = [_worker(tiny_data, postgres_url, w, n_trials=2, study=name) for w in (1, 2)]
    for p in procs:
        out, err = p.communicate(timeout=180)
        assert p.returncode == 0, err[-2000:]
    storage = open_storage(postgres_url)
    try:
        trials = optuna.load_study(study_name=name, storage=storage).get_trials()
        assert sorted(t.number for t in trials) == list(range(4))  # total = 2 + 2, distinct numbers
        assert all(t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED) for t in trials)
        assert len({t.user_attrs["worker"].split(":")[0] for t in trials}) == 2  # by both processes
        # each enqueued draw was taken by exactly one trial, and no trial got parameters twice
        assert len({tuple(sorted(t.params.items())) for t in trials}) == 4
        ids = [t._trial_id for t in trials]
        engine = sqlalchemy.create_engine(storage.url)
        with engine.connect() as c:
            dup = c.execute(sqlalchemy.text(
                "SELECT trial_id, param_name, count(*) FROM trial_params WHERE trial_id = ANY(:ids) "
                "GROUP BY trial_id, param_name HAVING count(*) > 1"), {"ids": ids}).all()
            twice = c.execute(sqlalchemy.text(
                "SELECT trial_id, count(*) FROM trial_values WHERE trial_id = ANY(:ids) "
                "GROUP BY trial_id HAVING count(*) > 1"), {"ids": ids}).all()
        engine.dispose()
        assert dup == [] and twice == []  # no parameter and no objective value written twice for a trial
    finally:
        optuna.delete_study(study_name=name, storage=storage)


def test_storage_mistakes_are_one_line_errors_naming_the_option(tiny_data):
    from typer.testing import CliRunner

    from graspkit.cli.main import app
    from graspkit.verify.search import open_storage

    cases = {"nothing": "expected sqlite:///FILE", "foo://bar": "unknown database kind 'foo'",
             "postgresql://me:secret@127.0.0.1:1/db": "cannot open the study database"}
    for url, message in cases.items():
        with pytest.raises(ValueError, match="--storage") as err:
            open_storage(url)
        assert message in str(err.value) and "secret" not in str(err.value)  # the password is hidden
    res = CliRunner().invoke(app, ["verify", "search", "--data", str(tiny_data), "--storage", "foo://bar"])
    assert res.exit_code == 2 and "error: --storage foo://bar: unknown database kind" in res.output
