"""What every CLI command shares: global settings, logging, progress bars, table/JSON output.

Only the CLI configures logging and progress bars; library code just logs and calls
:func:`graspkit.runtime.track`. This module sits below the jobs (each job's ``cli.py`` uses it)
and below ``graspkit.cli`` (which imports the jobs' commands), so it imports neither.
"""

from __future__ import annotations

import json
import logging
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import typer
from rich.console import Console
from rich.table import Table

console = Console(stderr=True)
stdout = Console()


@dataclass
class Settings:
    device: str = "auto"
    seed: int = 0
    verbose: bool | None = None  # True = debug, False = quiet, None = normal


_settings = Settings()


def settings() -> Settings:
    return _settings


def configure(device: str, seed: int, verbose: bool | None) -> None:
    global _settings
    from graspkit.runtime import is_main  # reads torchrun's environment only (no torch import)

    _settings = Settings(device=device, seed=seed, verbose=verbose)
    level = logging.DEBUG if verbose else logging.WARNING if verbose is False else logging.INFO
    if not is_main():  # under torchrun rank 0 tells the story; the others only warn
        level = max(level, logging.WARNING)
    from rich.logging import RichHandler

    logging.basicConfig(level=level, format="%(message)s", datefmt="[%X]",
                        handlers=[RichHandler(console=console, show_path=bool(verbose))], force=True)
    for noisy in ("matplotlib", "PIL", "optuna"):
        logging.getLogger(noisy).setLevel(max(level, logging.WARNING))


@contextmanager
def progress() -> Iterator[None]:
    """Show Rich progress bars (on stderr) for every :func:`graspkit.runtime.track` inside."""
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    from graspkit import runtime

    from graspkit.runtime import is_main

    if _settings.verbose is False or not is_main() or not console.is_terminal and not _force_progress():
        yield
        return
    bar = Progress(SpinnerColumn(), TextColumn("[progress.description]{task.description}"), BarColumn(),
                   MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(), console=console,
                   transient=False)
    with bar:
        runtime.enable_progress(bar)
        try:
            yield
        finally:
            runtime.enable_progress(None)


def _force_progress() -> bool:
    import os

    return os.environ.get("GRASPKIT_PROGRESS", "") == "1"


def emit(data: Any, as_json: bool, table: Callable[[], Table | str] | None = None) -> None:
    """Print a result: JSON on stdout with ``--json``, else a Rich table (or text).

    Under torchrun only rank 0 prints (every process computed the same result)."""
    from graspkit.runtime import is_main

    if not is_main():
        return
    if as_json:
        try:
            text = json.dumps(data, indent=2, allow_nan=False, default=_json_default)
        except ValueError:  # a NaN / infinity: no invented number in a result, and no traceback
            where = _non_finite(data)
            fail(f"result figure {where or '?'!r} is not a finite number; nothing printed (the inputs gave "
                 f"no defined value: check them, or report a graspkit bug if they are valid)")
        sys.stdout.write(text + "\n")
        return
    if table is None:
        stdout.print_json(json.dumps(data, default=_json_default))
    else:
        stdout.print(table())


def _non_finite(data: Any, prefix: str = "") -> str | None:
    """The dotted name of the first NaN / infinite number in ``data`` (``None`` when there is none)."""
    import math

    import numpy as np

    if isinstance(data, np.ndarray):
        data = data.tolist()
    elif isinstance(data, np.generic):
        data = data.item()
    if isinstance(data, float):
        return prefix or "result" if not math.isfinite(data) else None
    if isinstance(data, dict):
        items = ((f"{prefix}.{k}" if prefix else str(k), v) for k, v in data.items())
    elif isinstance(data, (list, tuple)):
        items = ((f"{prefix}[{i}]", v) for i, v in enumerate(data))
    else:
        return None
    for name, value in items:
        found = _non_finite(value, name)
        if found:
            return found
    return None


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "__fspath__"):
        return str(o)
    raise TypeError(f"cannot write {type(o).__name__} as JSON")


def warn_skipped(skipped: list[dict], what: str = "inputs") -> None:
    """One warning line for inputs left out of a result (each also listed in its ``skipped``)."""
    if not skipped:
        return
    shown = "; ".join(f"{d['path']} ({d['reason']})" for d in skipped[:3])
    more = f"; and {len(skipped) - 3} more (see 'skipped' in --json)" if len(skipped) > 3 else ""
    console.print(f"[yellow]warning:[/] {len(skipped)} {what} skipped: {shown}{more}", highlight=False,
                  soft_wrap=True)


def make_table(title: str, headers: list[str], rows: list[list[Any]]) -> Table:
    t = Table(title=title)
    for h in headers:
        t.add_column(h, justify="left" if h == headers[0] else "right")
    for r in rows:
        t.add_row(*(f"{c:.4g}" if isinstance(c, float) else str(c) for c in r))
    return t


def fail(message: str, code: int = 2) -> None:
    """Stop the command with a one-line error (no traceback) and a non-zero exit code."""
    console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


#: exit code of a command stopped by Ctrl-C (128 + SIGINT, as shells report it)
INTERRUPTED = 130

#: errno values that are the machine's state, not a bug, even without a file name
_ENVIRONMENT_ERRNOS = {"ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "EMFILE", "ENFILE"}


def interrupted() -> None:
    """Stop after Ctrl-C: one line and exit code 130 (atomic writers have already removed their
    temporary files while the interrupt passed through them)."""
    console.print("[bold red]interrupted[/]", highlight=False)
    raise typer.Exit(INTERRUPTED)


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message for an error the user can fix (bad input, a path, the machine's
    state), or ``None`` for an error that is a bug and keeps its traceback."""
    import errno

    from graspkit.io.errors import DataFormatError

    if isinstance(exc, DataFormatError):
        return str(exc)
    if isinstance(exc, UnicodeDecodeError):  # a reader that did not name its file: say at least what it is
        return (f"input is not {exc.encoding} text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                "a binary or differently encoded file where text is expected")
    if isinstance(exc, OSError):
        if exc.filename is not None:
            where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 is not None else "")
            return f"{where}: {exc.strerror or exc}"
        if isinstance(exc, FileNotFoundError) or not exc.errno and exc.args and isinstance(exc.args[0], str):
            return str(exc)  # raised by graspkit with its own message (naming the file)
        if exc.errno is not None and errno.errorcode.get(exc.errno) in _ENVIRONMENT_ERRNOS:
            return exc.strerror or str(exc)
        return None
    if isinstance(exc, ValueError):
        return str(exc)
    if isinstance(exc, FloatingPointError):  # training diverged (nn.train: "loss became nan ...; lower the lr")
        return str(exc)
    return None


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn bad-input errors into clean CLI errors; programming errors keep their traceback.

    Bad data (:class:`~graspkit.io.errors.DataFormatError`, ``ValueError``), paths and the
    machine's state (``OSError`` naming a file: missing, not a folder, permission denied, disk
    full) give one line and exit code 2; Ctrl-C gives one line and exit code 130. With
    ``graspkit --verbose`` every error keeps its traceback."""
    try:
        yield
    except KeyboardInterrupt:
        if _settings.verbose:
            raise
        interrupted()
    except (ValueError, OSError, FloatingPointError) as exc:
        message = user_error_message(exc)
        if message is None or _settings.verbose:
            raise
        fail(message)


# --- output paths and options, checked before any work -------------------------------------------
#
# Every command that writes checks its outputs first, so that a bad path fails in a second with one
# line (exit 2) rather than after an hour of training. The rules, the same for every option:
#
# - a folder output (``--out`` of simulate, train, predict; ``--vis``; ``--checkpoint-dir``) must
#   not be an existing file; a file output (``--out`` of eval and export, ``--png``, ``--labels``)
#   must not be an existing folder;
# - missing parent folders are created (when the output is written), so the nearest existing
#   ancestor must be a folder we may write in;
# - an existing output must be writable (it is replaced or written into).


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_creatable(path: Path, option: str) -> None:
    """``path`` does not exist: its missing parents can be made and it can be written."""
    import os

    anchor = _nearest_existing(path.parent if path.parent != path else path)
    if not anchor.is_dir():
        fail(f"{option}: cannot write {path}: {anchor} is a file, not a folder")
    if not os.access(anchor, os.W_OK | os.X_OK):
        fail(f"{option}: cannot write {path}: no permission to write in {anchor}")


def check_out_dir(path: str | Path | None, option: str = "--out", replaced: bool = False) -> None:
    """Refuse (one line, exit 2) a folder output that cannot be written: an existing file, a path
    under a file, a folder without write permission. ``replaced``: the folder is written as a whole
    beside itself and renamed into place (a model bundle), so its parent must be writable too."""
    import os

    if path is None:
        return
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            fail(f"{option}: {path} exists and is not a folder (give a folder name, or remove the file)")
        if not os.access(path, os.W_OK | os.X_OK):
            fail(f"{option}: {path}: no permission to write in this folder")
        if replaced and not os.access(path.resolve().parent, os.W_OK | os.X_OK):
            fail(f"{option}: {path}: no permission to write in {path.resolve().parent} "
                 "(the folder is written beside itself and renamed into place)")
        return
    _check_creatable(path, option)


def check_out_file(path: str | Path | None, option: str = "--out") -> None:
    """Refuse (one line, exit 2) a file output that cannot be written: an existing folder, a path
    under a file, a read-only file or folder."""
    import os

    if path is None:
        return
    path = Path(path)
    if str(path).endswith(os.sep) or path.is_dir():
        fail(f"{option}: {path} is a folder, expected a file name")
    if path.exists():
        if not os.access(path.parent, os.W_OK | os.X_OK):  # written beside itself, renamed into place
            fail(f"{option}: {path}: no permission to write in {path.parent}")
        return
    _check_creatable(path, option)


def check_model_dir(path: str | Path, option: str = "MODEL") -> None:
    """A model bundle that a command changes in place: an existing, writable folder."""
    path = Path(path)
    if not path.exists():
        fail(f"{option}: {path}: no such model folder")
    if not path.is_dir():
        fail(f"{option}: {path} is not a model folder")
    check_out_dir(path, option, replaced=True)


def check_resume(checkpoint_dir: str | Path | None, resume: bool, option: str = "--checkpoint-dir",
                 layouts: tuple[str, ...] = ("last",)) -> None:
    """Check ``--checkpoint-dir`` as a folder output, and that ``--resume`` has a checkpoint to
    continue from (``<checkpoint_dir>/<layout>/state.json`` for one of ``layouts``, see
    :func:`graspkit.nn.train.fit`): resuming from nothing would silently start from scratch."""
    check_out_dir(checkpoint_dir, option)
    if not resume:
        return
    if checkpoint_dir is None:
        fail(f"--resume needs {option} (the folder holding the checkpoints to continue from)")
    folder = Path(checkpoint_dir)
    if not any((folder / layout / "state.json").is_file() for layout in layouts):
        expected = " or ".join(str(folder / layout / "state.json") for layout in layouts)
        fail(f"--resume: no checkpoint to continue from in {option} {folder} (expected {expected}); "
             "leave out --resume to start from scratch")


def check_range(value: float | int | None, option: str, low: float | None = None, high: float | None = None,
                *, open_low: bool = False, open_high: bool = False) -> None:
    """Refuse a number (``None`` = not given) that is not finite or outside ``low..high`` (each end
    closed unless ``open_low`` / ``open_high``), naming the option."""
    import math

    if value is None:
        return
    lo = "" if low is None else ("(" if open_low else "[") + f"{low:g}"
    hi = "" if high is None else f"{high:g}" + (")" if open_high else "]")
    want = f"a number in {lo}, {hi}" if low is not None and high is not None else \
        f"a number {'>' if open_low else '>='} {low:g}" if low is not None else \
        f"a number {'<' if open_high else '<='} {high:g}" if high is not None else "a finite number"
    if (isinstance(value, bool) or not math.isfinite(value)
            or low is not None and (value <= low if open_low else value < low)
            or high is not None and (value >= high if open_high else value > high)):
        fail(f"{option}: expected {want}, got {value!r}")


def check_positive(value: float | int | None, option: str, allow_zero: bool = False) -> None:
    """Refuse a non-positive number (``None`` = not given) for an option typer cannot bound."""
    check_range(value, option, 0, open_low=not allow_zero)


# --- the grammar every job shares -------------------------------------------------------------
#
# ``graspkit <job> simulate --n N --out DIR``, ``train DATA... --out MODEL``, ``eval DATA...``,
# ``predict INPUTS...`` and ``export --out FILE.onnx``, with the same option names everywhere:
# ``--model`` (a shipped model's name or a bundle folder, passed as given to ``Predictor.load``),
# ``--device``, ``--backend torch|onnx``, ``--batch-size``, ``--json`` (parameter ``as_json``) and
# ``--out``. The options below are shared so that their names and help cannot drift apart.

DEVICE_HELP = "auto | cpu | cuda[:N] for this command (default: graspkit --device)."
BACKEND_HELP = "torch | onnx: which runtime runs the network."


def model_option(help: str = "A shipped model's name (`graspkit models list`) or a bundle folder "
                             "(default: the job's shipped model).") -> Any:
    return typer.Option(None, "--model", help=help)


def device_option() -> Any:
    return typer.Option(None, "--device", help=DEVICE_HELP)


def backend_option(help: str = BACKEND_HELP) -> Any:
    return typer.Option("torch", "--backend", help=help)


def json_option(help: str = "Print the result as JSON.") -> Any:
    return typer.Option(False, "--json", help=help)


def data_alias_option() -> Any:
    """The old ``--data DIR`` spelling, hidden but still working: recorded commands keep running."""
    return typer.Option(None, "--data", hidden=True, help="Old spelling of the DATA argument.")


def check_device(value: str, hint: str = "--device") -> str:
    if value not in ("auto", "cpu") and not value.startswith("cuda"):
        raise typer.BadParameter(f"expected auto, cpu or cuda[:N], got {value!r}", param_hint=hint)
    return value


def device(option: str | None = None) -> str:
    """The device of a command: its own ``--device`` if given, else the global ``graspkit --device``.

    The one place the CLI decides a device; it stays a name (``auto`` included) for
    ``Predictor.load(device=...)`` and the trainers, which resolve it themselves.
    """
    if option is None:
        return _settings.device
    try:
        return check_device(option)
    except typer.BadParameter as exc:
        fail(f"--device: {exc.message}")
        raise  # pragma: no cover - fail raised


def backend(value: str) -> str:
    if value not in ("torch", "onnx"):
        fail(f"--backend must be torch or onnx, got {value!r}")
    return value


def data_paths(positional: Any, alias: Any, what: str = "DATA", single: bool = False) -> Any:
    """The DATA argument merged with its hidden ``--data`` alias; a clear error when neither is given.

    ``single``: the command takes one folder (returned as a path, not a list)."""
    def as_list(v: Any) -> list:
        return [] if v is None else list(v) if isinstance(v, (list, tuple)) else [v]

    paths = as_list(positional) + as_list(alias)
    if not paths:
        fail(f"missing argument {what}: give the data folder(s) (see --help)")
    if single:
        if len(paths) > 1:
            fail(f"expected one {what} folder, got {len(paths)}: {', '.join(map(str, paths))}")
        return paths[0]
    return paths


#: Options left out of a recorded command line: they change what is shown, never what is made.
_NOT_RECORDED = {"verbose", "version", "as_json"}


def command_line(ctx: Any = None) -> str:
    """The canonical command line of the running command, shell-quoted: what a model card records.

    Rebuilt from the click context (not ``sys.argv``), so that it is the same whichever spelling
    was typed: ``graspkit``, the global options (``--seed`` always), the sub-commands, then every
    parameter given (not left at its default; ``--quiet``/``--verbose`` and ``--json`` only change
    what is shown and are left out) in declaration order; flags by their flag name,
    repeated options repeated, arguments in place; a hidden ``--data`` alias is written as the DATA
    argument it stands for, other hidden (old) spellings are left out.
    """
    import shlex

    ctx = ctx or _current_context()
    chain = []
    while ctx is not None:
        chain.append(ctx)
        ctx = ctx.parent
    parts = ["graspkit"]
    for depth, c in enumerate(reversed(chain)):
        if depth:
            parts.append(c.info_name)
        params = c.command.params
        has_alias = any(p.name == "data_alias" for p in params)
        for p in params:
            if p.name in _NOT_RECORDED or getattr(p, "hidden", False):
                continue
            value = c.params.get(p.name)
            given = _given(c, p.name)
            if p.name == "data" and has_alias:
                extra = c.params.get("data_alias")
                if extra is not None and _given(c, "data_alias"):
                    value = [*(_as_list(value) if given else []), *_as_list(extra)]
                    given = True
            if not given and not (depth == 0 and p.name == "seed"):
                continue
            parts += _render(p, value)
    return " ".join(shlex.quote(a) for a in parts)


def _current_context() -> Any:
    try:  # typer >= 0.22 runs its own (vendored) click
        from typer._click.globals import get_current_context
    except ImportError:  # pragma: no cover - older typer on the click package
        from click import get_current_context
    return get_current_context()


def _given(ctx: Any, name: str) -> bool:
    """Whether parameter ``name`` was given (command line, environment, prompt), not left at its default."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name != "DEFAULT"


def _as_list(value: Any) -> list:
    return [] if value is None else list(value) if isinstance(value, (list, tuple)) else [value]


def _render(param: Any, value: Any) -> list[str]:
    if param.param_type_name == "argument":
        return [_text(v) for v in _as_list(value)]
    name = next((o for o in param.opts if o.startswith("--")), param.opts[0])
    if param.is_flag and not param.count:
        if value:
            return [name]
        off = next((o for o in param.secondary_opts if o.startswith("--")), None)
        return [off] if off else []
    if value is None:
        return []
    if param.multiple:  # repeated: --data A --data B
        return [a for v in value for a in (name, *(_text(x) for x in _as_list(v)))]
    if param.nargs != 1:
        return [name, *(_text(x) for x in value)]
    return [name, _text(value)]


def _text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def add_export_command(app: typer.Typer, predictor: str, what: str) -> None:
    """``export --out FILE.onnx [--model M] [--device D] [--json]`` for a job whose predictor
    (``"module:Class"``, a :class:`graspkit.nn.contract.Predictor`) loads from ``--model`` alone;
    the one definition of the command (points adds ``--kind`` and writes its own)."""
    import importlib

    def export(
        out: Path = typer.Option(..., "--out", help="ONNX file to write."),
        model: Optional[str] = model_option(),
        device_: Optional[str] = typer.Option(None, "--device", help=DEVICE_HELP),
        as_json: bool = json_option(),
        onnx: bool = typer.Option(False, "--onnx", hidden=True, help="Accepted for compatibility (ONNX is the format)."),
    ) -> None:
        module, name = predictor.split(":")
        check_out_file(out, "--out")
        with user_errors():
            cls = getattr(importlib.import_module(module), name)
            path = cls.load(model, device=device(device_)).export_onnx(out)
        emit({"onnx": str(path)}, as_json, lambda: f"wrote {path}")

    export.__doc__ = f"Export {what} to ONNX (checked against torch) for ``--backend onnx`` or other runtimes."
    app.command("export")(export)
