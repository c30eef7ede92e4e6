"""Hyperband model search over exactly the paper's CNN space, with Optuna.

Space (paper 000, section 4.3): 2..5 convolutions, each 32..256 filters (step 32) and max, average
or no pooling; a dense layer of 10..1000 units (step 10); dropout 0..0.5 (step 0.1); Adam with
default parameters; binary cross-entropy. Epochs are Hyperband's resource (``HyperbandPruner``,
``min_resource=1``, ``max_resource=max_epochs``, reduction factor 3); each trial trains with
:func:`graspkit.nn.train.fit` and reports its validation loss after every epoch.

Sampling: by default each worker queues uniform random draws from the space (as Keras Tuner's
Hyperband does) that fit the compute budgets below (rejection sampling); ``sampler="tpe"`` lets
Optuna's TPE propose instead, pruning over-budget proposals.

Compute guard: members whose parameter count exceeds ``max_params`` (or whose multiply-accumulates
per pair exceed ``max_macs``) are pruned before they are built (recorded as
``user_attrs["pruned_reason"]``). The space itself is unchanged, but a 5-layer, no-pooling,
256-filter, 1000-unit member on a 48 x 64 input would need ~800 M weights and ~7 G MACs per pair,
which no CPU search here can train.

Workers share a study through a storage URL: ``sqlite:///study.db`` (the default,
``sqlite:///verify-search.db``: embedded, one machine) or ``postgresql://...`` (a server that workers
on several machines join), both Optuna RDB storage, or ``journal:PATH`` / a ``*.log`` path (Optuna's
journal file, safe for several processes on one machine). Every worker opens the study named
``study_name`` with ``load_if_exists``, so starting the same command on several machines (different
``worker_id``) makes them one search; each runs ``n_trials`` trials. Re-running the same command
resumes: the study is loaded and trials continue until ``total_trials`` are finished (complete or pruned); a trial that was
interrupted stays ``RUNNING`` and does not count, so its budget is run again.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspkit.verify.data import PairSet, split_by_sequence
from graspkit.verify.difference import CHANNELS, PairTransform
from graspkit.verify.model import SearchSpace, count_macs, count_parameters, feature_shape

log = logging.getLogger(__name__)


DEFAULT_STORAGE = "sqlite:///verify-search.db"  # embedded: one file in the working folder


@dataclass
class SearchSettings:
    storage: str = DEFAULT_STORAGE  # or postgresql://... to share one study across machines
    study_name: str = "verify-cnn"
    n_trials: int = 10  # trials this worker runs
    total_trials: int | None = None  # stop when the study holds this many finished trials
    max_epochs: int = 9
    batch_size: int = 64
    max_params: int = 5_000_000
    max_macs: int | None = None  # prune members costing more multiply-accumulates per pair
    seed: int = 0
    worker_id: int = 0
    max_pairs: int | None = None  # search on at most this many training pairs (a short search)
    sampler: str = "random"  # random (as Keras Tuner's Hyperband, drawn within the budgets) | tpe


def open_storage(url: str):
    """An Optuna storage from a URL (RDB URL, ``journal:PATH`` or a ``*.log``/``*.journal`` path).

    ``sqlite:///FILE`` is embedded (one machine); ``postgresql://USER[:PASSWORD]@HOST[:PORT]/DB`` is
    a server that workers on several machines share (a bare ``postgresql://`` uses psycopg 3, the
    ``graspkit[postgres]`` extra). Mistakes (a malformed URL, an unknown database, a missing driver,
    a server that does not answer) raise ``ValueError`` naming ``--storage``, password hidden.
    """
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    if url.startswith("journal:"):
        path = url[len("journal:"):]
    elif url.endswith((".log", ".journal")) and "://" not in url:
        path = url
    else:
        if "://" not in url:
            raise ValueError(f"--storage {url!r}: expected sqlite:///FILE, postgresql://..., journal:PATH or FILE.log")
        return _rdb_storage(optuna, url)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return JournalStorage(JournalFileBackend(path))


def _rdb_storage(optuna, url: str):
    import sqlalchemy.exc
    from sqlalchemy.engine import make_url

    try:
        parsed = make_url(url)
    except sqlalchemy.exc.ArgumentError:
        raise ValueError(f"--storage: {url.split('@')[-1]!r} is not a database URL "
                         "(expected sqlite:///FILE or postgresql://USER@HOST[:PORT]/DB)") from None
    shown = parsed.render_as_string(hide_password=True)
    if parsed.drivername in ("postgresql", "postgres"):  # psycopg 3 whatever SQLAlchemy's default
        parsed = parsed.set(drivername="postgresql+psycopg")
    if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    try:
        engine = {"pool_pre_ping": True}  # a worker outlives a dropped connection to a server
        if parsed.get_backend_name() == "postgresql" and "connect_timeout" not in parsed.query:
            engine["connect_args"] = {"connect_timeout": 15}  # an unreachable host fails, not hangs
        return _open_rdb(optuna, parsed.render_as_string(hide_password=False), engine)
    except sqlalchemy.exc.NoSuchModuleError:
        raise ValueError(f"--storage {shown}: unknown database kind {parsed.drivername!r} "
                         "(expected sqlite:///FILE or postgresql://...)") from None
    except ImportError:
        hint = " (pip install 'graspkit[postgres]')" if parsed.get_backend_name() == "postgresql" else ""
        raise ValueError(f"--storage {shown}: the database driver for {parsed.drivername!r} is not installed"
                         f"{hint}") from None
    except sqlalchemy.exc.SQLAlchemyError as exc:
        reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()[0]
        raise ValueError(f"--storage {shown}: cannot open the study database ({reason})") from None


def _open_rdb(optuna, url: str, engine_kwargs: dict, attempts: int = 5):
    """``RDBStorage(url)``, again when another worker created the tables at the same moment.

    Workers started together on an empty PostgreSQL database race to create Optuna's schema; the
    loser's transaction fails on a duplicate key (its DDL rolls back) and, tried again, finds the
    tables made.
    """
    import random
    import time

    import sqlalchemy.exc

    for attempt in range(attempts):
        try:
            return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs)
        except (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.ProgrammingError):
            if attempt == attempts - 1:
                raise
            time.sleep(0.2 + random.random())


def suggest_hparams(trial, space: SearchSpace = SearchSpace()) -> dict[str, Any]:
    """One member of the paper's family, drawn by ``trial`` (Keras Tuner's conditional layout)."""
    n = trial.suggest_int("conv_layers", *space.conv_layers)
    f0, f1, fs = space.filters
    filters = [trial.suggest_int(f"filters_{i}", f0, f1, step=fs) for i in range(n)]
    pooling = [trial.suggest_categorical(f"pooling_{i}", list(space.poolings)) for i in range(n)]
    d0, d1, ds = space.dense_units
    dense = trial.suggest_int("dense_units", d0, d1, step=ds)
    p0, p1, ps = space.dropout
    dropout = round(trial.suggest_float("dropout", p0, p1, step=ps), 1)
    return {"filters": filters, "pooling": pooling, "dense_units": dense, "dropout": dropout}


def draw_params(rng: np.random.Generator, space: SearchSpace = SearchSpace()) -> dict[str, Any]:
    """A uniform draw from the paper's space, as Optuna ``params`` (flat names)."""
    n = int(rng.integers(space.conv_layers[0], space.conv_layers[1] + 1))
    f0, f1, fs = space.filters
    d0, d1, ds = space.dense_units
    p0, p1, ps = space.dropout
    params: dict[str, Any] = {"conv_layers": n}
    for i in range(n):
        params[f"filters_{i}"] = int(f0 + fs * rng.integers(0, (f1 - f0) // fs + 1))
    for i in range(n):
        params[f"pooling_{i}"] = str(space.poolings[int(rng.integers(len(space.poolings)))])
    params["dense_units"] = int(d0 + ds * rng.integers(0, (d1 - d0) // ds + 1))
    params["dropout"] = round(p0 + ps * int(rng.integers(0, round((p1 - p0) / ps) + 1)), 1)
    return params


def draw_within_budget(rng: np.random.Generator, grid, max_params: int, max_macs: int | None,
                       tries: int = 200_000) -> dict[str, Any]:
    """Uniform draws from the space until one fits the budgets (rejection sampling)."""
    for _ in range(tries):
        params = draw_params(rng)
        hp = hparams_from_params(params)
        args = (len(CHANNELS), grid.height, grid.width,  # the search runs on the paper's input
                hp["filters"], hp["pooling"], hp["dense_units"])
        if min(feature_shape(grid.height, grid.width, hp["pooling"])) < 1:
            continue  # pooled away to nothing on this input size
        if count_parameters(*args) <= max_params and (not max_macs or count_macs(*args) <= max_macs):
            return params
    raise ValueError(f"no member of the space fits {max_params} parameters / {max_macs} MACs in {tries} draws")


def hparams_from_params(params: dict[str, Any]) -> dict[str, Any]:
    """Optuna's flat ``params`` of a trial -> model hyper-parameters."""
    n = int(params["conv_layers"])
    return {"filters": [int(params[f"filters_{i}"]) for i in range(n)],
            "pooling": [str(params[f"pooling_{i}"]) for i in range(n)],
            "dense_units": int(params["dense_units"]), "dropout": round(float(params["dropout"]), 1)}


def run_search(pairs: PairSet, settings: SearchSettings, grid, device="cpu") -> dict[str, Any]:
    """Run this worker's trials; return the study's best so far (params, value, counts)."""
    import optuna
    import torch

    from graspkit.nn.train import fit
    from graspkit.runtime import seed_everything
    from graspkit.verify.model import build_verify_cnn
    from graspkit.verify.train import fit_parts, full_hparams

    from graspkit.nn.distributed import is_distributed

    if is_distributed():
        raise ValueError("verify search: start each worker as its own process (same --storage and --study-name), "
                         "not under torchrun")
    train_idx, _ = split_by_sequence(pairs.groups, 0.3, settings.seed)  # the test 30 % is never searched on
    train = pairs.subset(train_idx)
    fit_idx, val_idx = split_by_sequence(train.groups, 0.15, settings.seed + 1)
    if settings.max_pairs and len(fit_idx) > settings.max_pairs:
        fit_idx = np.sort(np.random.default_rng(settings.seed).choice(fit_idx, settings.max_pairs, replace=False))
    fit_set, val_set = train.subset(fit_idx), train.subset(val_idx)
    transform = PairTransform(grid=grid).fit(fit_set.raw)
    x_fit, x_val = transform.standardise(fit_set.raw), transform.standardise(val_set.raw)

    storage = open_storage(settings.storage)
    if settings.sampler not in ("random", "tpe"):
        raise ValueError(f"sampler must be 'random' or 'tpe', got {settings.sampler!r}")
    sampler = optuna.samplers.TPESampler(seed=settings.seed * 1000 + settings.worker_id)
    pruner = optuna.pruners.HyperbandPruner(min_resource=1, max_resource=settings.max_epochs, reduction_factor=3)
    study = optuna.create_study(storage=storage, study_name=settings.study_name, direction="minimize",
                                sampler=sampler, pruner=pruner, load_if_exists=True)
    finished = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)

    def objective(trial) -> float:
        hp = suggest_hparams(trial)
        trial.set_user_attr("worker", f"{os.getpid()}:{settings.worker_id}")
        n_params = count_parameters(3, grid.height, grid.width, hp["filters"], hp["pooling"], hp["dense_units"])
        trial.set_user_attr("parameters", n_params)
        macs = count_macs(3, grid.height, grid.width, hp["filters"], hp["pooling"], hp["dense_units"])
        trial.set_user_attr("macs", macs)
        if n_params > settings.max_params:
            trial.set_user_attr("pruned_reason", f"{n_params} parameters > budget {settings.max_params}")
            raise optuna.TrialPruned()
        if settings.max_macs and macs > settings.max_macs:
            trial.set_user_attr("pruned_reason", f"{macs} multiply-accumulates > budget {settings.max_macs}")
            raise optuna.TrialPruned()
        if min(feature_shape(grid.height, grid.width, hp["pooling"])) < 1:
            trial.set_user_attr("pruned_reason", f"pooling {hp['pooling']} shrinks the input to nothing")
            raise optuna.TrialPruned()
        seed_everything(settings.seed + trial.number)
        model = build_verify_cnn(**full_hparams(hp, grid, len(transform.channels))).to(device)
        opt = torch.optim.Adam(model.parameters())

        def report(epoch: int, metrics: dict) -> None:
            trial.report(metrics["val_loss"], epoch + 1)
            if trial.should_prune():
                raise optuna.TrialPruned()

        tb, lf, ev = fit_parts(x_fit, fit_set.labels, x_val, val_set.labels, batch_size=settings.batch_size,
                               seed=settings.seed, augment=True, device=device, on_epoch=report)
        result = fit(model, opt, tb, lf, ev, epochs=settings.max_epochs, monitor="val_loss", mode="min",
                     description=f"trial {trial.number}")
        trial.set_user_attr("val_auc", result.best_metrics.get("val_auc"))
        return float(result.best_metrics["val_loss"])

    callbacks = [optuna.study.MaxTrialsCallback(settings.total_trials, states=finished)] if settings.total_trials else []
    already = len(study.get_trials(deepcopy=False, states=finished))
    if settings.total_trials is not None and already >= settings.total_trials:
        log.info("study %s already holds %d finished trials", settings.study_name, already)
    else:
        if settings.sampler == "random":  # queue this worker's draws; any worker may run a queued trial
            rng = np.random.default_rng([settings.seed, settings.worker_id, len(study.get_trials(deepcopy=False))])
            waiting = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,)))
            todo = settings.n_trials if settings.total_trials is None else min(
                settings.n_trials, settings.total_trials - already - waiting)
            for _ in range(max(todo, 0)):
                study.enqueue_trial(draw_within_budget(rng, grid, settings.max_params, settings.max_macs))
        study.optimize(objective, n_trials=settings.n_trials, callbacks=callbacks, catch=())
    return study_summary(study)


def study_summary(study) -> dict[str, Any]:
    import optuna

    trials = study.get_trials(deepcopy=False)
    states = {s.name.lower(): sum(t.state == s for t in trials) for s in optuna.trial.TrialState}
    out: dict[str, Any] = {"study": study.study_name, "trials": len(trials), "states": states}
    try:
        best = study.best_trial
    except ValueError:
        return out | {"best": None}
    out["best"] = {"number": best.number, "val_loss": best.value, "val_auc": best.user_attrs.get("val_auc"),
                   "parameters": best.user_attrs.get("parameters"), "hparams": hparams_from_params(best.params)}
    return out


def write_best(path: str | Path, summary: dict) -> Path:
    from graspkit.io.atomic import write_json

    if not summary.get("best"):
        raise ValueError("the study has no completed trial yet")
    return write_json(path, summary["best"]["hparams"])


HPARAM_KEYS = ("filters", "pooling", "dense_units", "dropout", "head")


def read_hparams(text_or_path: str, option: str = "--hparams") -> dict[str, Any]:
    """Hyper-parameters from a JSON file (as ``search --out`` writes) or an inline JSON object.

    Text that does not start with ``{`` is a file name: a missing file is refused as such (not
    read as broken JSON); an unknown key is refused by name (a typo must not train defaults)."""
    from graspkit.io.errors import DataFormatError
    from graspkit.io.textfile import read_text

    p = Path(text_or_path)
    inline = text_or_path.lstrip().startswith(("{", "["))
    if not inline and not p.is_file():
        raise FileNotFoundError(f"{option}: {p}: no such hyper-parameter file (give a JSON file written by "
                                f"`graspkit verify search --out`, or an inline JSON object)")
    where = None if inline else p
    what = f"{option} (inline JSON)" if inline else f"{option} file"

    def bad(message: str, key: str | None = None, line: int | None = None) -> DataFormatError:
        return DataFormatError(f"{what}: {message}", path=where, field=key, line=line)

    src = text_or_path if inline else read_text(p)
    try:
        hp = json.loads(src)
    except json.JSONDecodeError as exc:
        raise bad(f"invalid JSON ({exc.msg})", line=exc.lineno) from None
    if not isinstance(hp, dict):
        raise bad("expected a JSON object of hyper-parameters")
    unknown = sorted(set(hp) - set(HPARAM_KEYS))
    if unknown:
        raise bad(f"unknown hyper-parameter {unknown[0]!r} (known: {', '.join(HPARAM_KEYS)})", unknown[0])
    from graspkit.verify.model import check_hparams

    try:
        check_hparams(list(hp["filters"]), list(hp["pooling"]), int(hp["dense_units"]), float(hp["dropout"]),
                      head=hp.get("head", "flatten"))
    except KeyError as exc:
        raise bad(f"missing hyper-parameter {exc.args[0]!r}", str(exc.args[0])) from None
    except (TypeError, ValueError) as exc:
        raise bad(str(exc)) from None
    out = {"filters": list(hp["filters"]), "pooling": list(hp["pooling"]), "dense_units": int(hp["dense_units"]),
           "dropout": float(hp["dropout"])}
    if "head" in hp:  # optional (graspkit's addition); absent means the paper's flatten head
        out["head"] = hp["head"]
    return out


__all__ = ["DEFAULT_STORAGE", "SearchSettings", "hparams_from_params", "open_storage", "read_hparams", "run_search", "study_summary",
           "draw_params", "draw_within_budget", "suggest_hparams", "write_best"]
