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
from typing import Any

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
        sys.stdout.write(json.dumps(data, indent=2, allow_nan=False, default=_json_default) + "\n")
        return
    if table is None:
        stdout.print_json(json.dumps(data, default=_json_default))
    else:
        stdout.print(table())


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "__fspath__"):
        return str(o)
    raise TypeError(f"cannot write {type(o).__name__} as JSON")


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


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn bad-input errors into clean CLI errors; programming errors keep their traceback."""
    from graspkit.io.errors import DataFormatError

    try:
        yield
    except (DataFormatError, FileNotFoundError, ValueError) as exc:
        if _settings.verbose:
            raise
        fail(str(exc))
