"""One CLI grammar for every job: the same commands, the same option names, DATA as an argument,
and one recorded command line (:func:`graspkit.console.command_line`)."""

from __future__ import annotations

import shlex

import pytest
import typer
from typer.testing import CliRunner

from graspkit import console as common
from graspkit.cli.main import JOBS, app

runner = CliRunner()

#: jobs with a model: each has the five commands; scene (no network) simulates and evaluates
MODEL_JOBS = ("verify", "grasp", "points", "material")
JOB_COMMANDS = {**{j: ("simulate", "train", "eval", "predict", "export") for j in MODEL_JOBS},
                "scene": ("simulate", "eval")}
#: the options each command must offer (with these exact names)
REQUIRED = {
    "simulate": {"--n", "--out", "--json"},
    "train": {"--out", "--device", "--batch-size", "--json"},
    "eval": {"--model", "--device", "--backend", "--json", "--out"},
    "predict": {"--model", "--device", "--backend", "--json"},
    "export": {"--model", "--device", "--out", "--json"},
}
#: verify search is changed in another branch; its ``json_out`` is left alone until then
NOT_YET: set[tuple[str, str]] = set()  # commands exempt from the grammar (none now)


def _group(job: str):
    import importlib

    return typer.main.get_command(importlib.import_module(JOBS[job][0]).app)


def _opts(cmd) -> set[str]:
    return {o for p in cmd.params if p.param_type_name == "option" and not p.hidden for o in p.opts}


#: groups of JOBS that are not jobs with a model (no simulate/train/...), with the commands they hold
TOOL_COMMANDS = {"models": ("list",), "label": ("serve", "export"), "cell": ("run",)}


def test_every_job_is_covered():
    assert set(JOB_COMMANDS) == set(JOBS) - set(TOOL_COMMANDS)


def test_the_cell_runs_with_the_shared_option_names():
    run = _group("cell").commands["run"]
    assert {"--scenario", "--trials", "--seed", "--out", "--json"} <= _opts(run)


def test_label_speaks_the_same_option_names():
    """graspkit label: DATA an argument of serve, --model a name or folder, export's --out and --json."""
    group = _group("label")
    assert set(group.commands) == set(TOOL_COMMANDS["label"])
    serve, export = group.commands["serve"], group.commands["export"]
    data = [p for p in serve.params if p.name == "data"]
    assert data and data[0].param_type_name == "argument"
    assert {"--db", "--model", "--device", "--host", "--port", "--annotator"} <= _opts(serve)
    assert {"--db", "--format", "--out", "--json"} <= _opts(export)
    assert next(p for p in export.params if "--json" in p.opts).name == "as_json"
    res = runner.invoke(app, ["label", "serve", "--help"], terminal_width=200)
    assert res.exit_code == 0 and "DATA" in next(line for line in res.output.splitlines() if "Usage:" in line)


@pytest.mark.parametrize("job", sorted(JOB_COMMANDS))
def test_job_follows_the_grammar(job):
    group = _group(job)
    for name in JOB_COMMANDS[job]:
        cmd = group.commands.get(name)
        assert cmd is not None, f"graspkit {job} has no {name} command"
        if job == "scene" and name == "eval":
            required = {"--json", "--out"}  # no network: no model, device or backend
        else:
            required = REQUIRED[name]
        missing = required - _opts(cmd)
        assert not missing, f"graspkit {job} {name} lacks {sorted(missing)}"
        if name in ("train", "eval"):  # DATA is an argument, never an option
            data = [p for p in cmd.params if p.name == "data"]
            assert data and data[0].param_type_name == "argument", f"graspkit {job} {name}: DATA is no argument"
        res = runner.invoke(app, [job, name, "--help"], terminal_width=200)
        assert res.exit_code == 0, res.output
        if name in ("train", "eval"):
            usage = next(line for line in res.output.splitlines() if "Usage:" in line)
            assert "DATA" in usage, usage
        for opt in required:
            assert opt in res.output, f"graspkit {job} {name} --help does not list {opt}"


@pytest.mark.parametrize("job", sorted(JOB_COMMANDS))
def test_json_is_as_json_and_model_takes_a_name(job):
    import importlib
    import inspect
    import typing

    for info in importlib.import_module(JOBS[job][0]).app.registered_commands:
        name = info.name or info.callback.__name__
        if (job, name) in NOT_YET:
            continue
        params = inspect.signature(info.callback).parameters
        hints = typing.get_type_hints(info.callback)
        for pname, param in params.items():
            decls = getattr(param.default, "param_decls", ()) or ()
            if "--json" in decls:
                assert pname == "as_json", f"graspkit {job} {name}: --json is {pname!r}"
            if "--model" in decls:  # a shipped model's name or a folder, passed as given to Predictor.load
                assert hints[pname] == typing.Optional[str], f"graspkit {job} {name}: --model is {hints[pname]}"


@pytest.mark.parametrize("args, old", [
    (["verify", "simulate", "--sequences", "1"], "--sequences"),
    (["grasp", "simulate", "--scenes", "1"], "--scenes"),
    (["points", "simulate", "--images", "1"], "--images"),
    (["points", "train", "--batch", "2"], "--batch"),
])
def test_old_spellings_stay_accepted_on_the_same_option(args, old):
    group = _group(args[0])
    cmd = group.commands[args[1]]
    param = next(p for p in cmd.params if old in p.opts)
    assert param.opts[0] in ("--n", "--batch-size")


def test_neither_data_nor_alias_is_a_clear_error(tmp_path):
    res = runner.invoke(app, ["verify", "train", "--out", str(tmp_path / "m")])
    assert res.exit_code == 2 and "missing argument DATA" in res.output and "Traceback" not in res.output


def test_bad_command_device_is_a_clear_error(tmp_path):
    res = runner.invoke(app, ["material", "eval", str(tmp_path), "--device", "tpu"])
    assert res.exit_code == 2 and "--device" in res.output and "tpu" in res.output


common_app = typer.Typer()
root = typer.Typer()
_seen: dict[str, str] = {}


@root.callback()
def _root(seed: int = typer.Option(0), device: str = typer.Option("auto"),
          verbose: bool = typer.Option(None, "--verbose/--quiet")) -> None:
    pass


@common_app.command("probe")
def _probe(data: list[str] = typer.Argument(None), out: str = typer.Option(None, "--out"),
           n: int = typer.Option(1, "--n", "--count"), flag: bool = typer.Option(False, "--flag/--no-flag"),
           tag: list[str] = typer.Option([], "--tag"), as_json: bool = typer.Option(False, "--json"),
           data_alias: list[str] = typer.Option(None, "--data", hidden=True)) -> None:
    _seen["line"] = common.command_line()


root.add_typer(common_app, name="job")


def _recorded(args: list[str]) -> str:
    """The command line ``command_line()`` records for ``graspkit ARGS``."""
    _seen.clear()
    res = runner.invoke(root, args)
    assert res.exit_code == 0, res.output
    return _seen["line"]


def test_command_line_is_canonical_and_quoted(tmp_path):
    spaced = str(tmp_path / "my data")
    line = _recorded(["--quiet", "job", "probe", spaced, "b", "--count", "3", "--no-flag", "--tag", "x", "--tag",
                      "y z", "--out", "m", "--json"])
    assert line == (f"graspkit --seed 0 job probe {shlex.quote(spaced)} b --out m --n 3 --no-flag --tag x "
                    f"--tag 'y z'")
    # the hidden --data alias is written as the DATA argument; defaults and display-only options
    # (--quiet, --json) are left out; --seed always
    assert _recorded(["--seed", "5", "--device", "cpu", "job", "probe", "--data", spaced]) == \
        f"graspkit --seed 5 --device cpu job probe {shlex.quote(spaced)}"
    # parsed back, the recorded line gives the same parameters
    again = _recorded(shlex.split(line)[1:])
    assert again == line


def test_train_records_its_canonical_command(tmp_path, monkeypatch):
    """``material train`` through the real CLI: the card's command is the canonical one, whatever was typed."""
    import graspkit.material.train as mt

    seen = {}

    def fake_train(data, out, classes, settings, device, checkpoint_dir, resume, command, init=None):
        seen["command"] = command
        return {"test_per_class": {}, "test_accuracy": 1.0}

    monkeypatch.setattr(mt, "train_material", fake_train)
    data = tmp_path / "my data"
    res = runner.invoke(app, ["--quiet", "--seed", "2", "material", "train", "--data", str(data), "--out",
                              str(tmp_path / "m"), "--epochs", "3", "--json"])
    assert res.exit_code == 0, res.output
    assert seen["command"] == (f"graspkit --seed 2 material train {shlex.quote(str(data))} "
                               f"--out {shlex.quote(str(tmp_path / 'm'))} --epochs 3")
