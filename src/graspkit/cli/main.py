"""``graspkit``: the command-line entry point.

Each job's sub-app (``graspkit.<job>.cli``) is imported only when that sub-command runs, so
``graspkit --help`` answers quickly and imports neither torch nor open3d.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Optional

import click
import typer
from typer.core import TyperGroup

from graspkit._version import __version__
from graspkit import console as common

#: job name -> (module holding its Typer ``app``, one-line help shown by ``graspkit --help``)
JOBS: dict[str, tuple[str, str]] = {
    "verify": ("graspkit.verify.cli", "Did the grasp succeed? Before/after laser scans of a container (paper 000)."),
    "grasp": ("graspkit.grasp.cli", "Where should a parallel gripper grasp? Antipodal grasps from RGB-D (paper 004)."),
    "points": ("graspkit.points.cli", "Grasp points of known object types as heatmaps (papers 002, 003)."),
    "scene": ("graspkit.scene.cli", "Objects in a point cloud, the next target and the tool (paper 001)."),
    "material": ("graspkit.material.cli", "What is the picked object made of? Carton/plastic classifier (paper 001)."),
    "cell": ("graspkit.cell.cli", "The whole pick cycle in MuJoCo physics driven by graspkit's perception (issue 16)."),
    "label": ("graspkit.label.cli", "Label a cell's own data in the browser (pairs, rectangles, points); export it."),
    "models": ("graspkit.cli.models", "The shipped models: job, architecture, input, parameters, headline metrics."),
}


class LazyJobGroup(TyperGroup):
    """A group whose job sub-commands are imported on first use, not to list them in help."""

    _listing = False

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(super().list_commands(ctx)) + [j for j in JOBS if j not in self.commands]

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in JOBS or name in self.commands:
            return super().get_command(ctx, name)
        module, help_text = JOBS[name]
        if self._listing:  # listing for --help: a placeholder carrying the help line is enough
            return click.Group(name=name, help=help_text)
        sub = typer.main.get_command(importlib.import_module(module).app)
        sub.name = name
        sub.help = sub.help or help_text
        self.commands[name] = sub
        return sub

    def invoke(self, ctx: click.Context):
        """Ctrl-C anywhere (a command's set-up included): one line and exit code 130, no traceback
        (click would print 'Aborted!' and exit 1); with --verbose the traceback shows where it stopped."""
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            if common.settings().verbose:
                raise
            common.interrupted()

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


app = typer.Typer(
    cls=LazyJobGroup,
    name="graspkit",
    help="graspkit: the eyes of a robotic picking cell (where to grasp, with which tool, what it is, did it work).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"graspkit {__version__}")
        raise typer.Exit()


@app.callback()
def main_callback(
    device: str = typer.Option("auto", help="auto | cpu | cuda[:N]: where models run (auto = CUDA when present)."),
    seed: int = typer.Option(0, help="Seed for every simulator, split and training run."),
    verbose: Optional[bool] = typer.Option(None, "--verbose/--quiet", help="More logging / no logging or progress bars."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    common.check_device(device)
    common.configure(device=device, seed=seed, verbose=verbose)


@app.command()
def demo(
    out: str = typer.Option("graspkit-demo", "--out", help="Folder for the HTML report and its pictures."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary of every step."),
) -> None:
    """Run every capability end to end on simulated data and write an HTML report."""
    from graspkit.cli.demo import run_demo

    common.check_out_dir(out)
    with common.user_errors():
        summary = run_demo(out)
    common.emit(summary, as_json, lambda: common.make_table(
        f"graspkit demo -> {summary['report']}", ["step", "seconds", "result"],
        [[s["step"], s["seconds"], s["result"]] for s in summary["steps"]]))


@app.command()
def serve(
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on (loopback by default)."),
    port: int = typer.Option(8000, "--port", min=1, max=65535),
    models: Optional[list[str]] = typer.Option(None, "--models", help="Model names or bundle folders to serve, one "
                                               "per job (repeat, or comma-separated); default: the shipped ones."),
    token: Optional[Path] = typer.Option(None, "--token", help="File holding a bearer token that every /v1 call must send."),
    workers: int = typer.Option(1, "--workers", min=1, max=64, help="Worker processes (each loads the models); "
                                "with 2 or more a supervisor starts a new worker when one dies."),
    max_batch: int = typer.Option(8, "--max-batch", min=1, help="Requests one model answers together at most."),
    max_wait_ms: float = typer.Option(5.0, "--max-wait-ms", min=0, help="How long a model waits for more requests."),
    queue_size: int = typer.Option(32, "--queue", min=1, help="Requests waiting per model before 503 + Retry-After."),
    timeout_s: float = typer.Option(10.0, "--timeout", min=0.001, help="Longest wait for an answer (504)."),
    max_body_mb: float = typer.Option(32.0, "--max-body-mb", min=0.001, help="Larger uploads get 413."),
    upload_timeout_s: float = typer.Option(10.0, "--upload-timeout", min=0.001,
                                           help="A request body that takes longer to arrive gets 408."),
    max_connections: int = typer.Option(128, "--max-connections", min=1,
                                        help="Open connections per worker beyond which new ones get 503."),
    device: Optional[str] = common.device_option(),
    backend: str = typer.Option("auto", "--backend", help="auto (onnxruntime on the CPU, torch on CUDA), torch or onnx."),
) -> None:
    """graspkit as an HTTP service for a cell controller (docs/serve.md): models loaded once."""
    import os

    from graspkit.serve.app import (DEFAULT_MODELS, SETTINGS_ENV, ServeSettings, create_app, load_models,
                                    settings_to_environment)

    with common.user_errors():
        names = tuple(n.strip() for m in (models or DEFAULT_MODELS) for n in m.split(",") if n.strip())
        secret = None
        if token is not None:
            from graspkit.io.textfile import read_text

            secret = read_text(token).strip()
            if not secret or any(c.isspace() for c in secret):
                raise ValueError(f"{token}: expected one token (no spaces) in the file")
        # N workers share the cores: one intra-op thread each beyond the first
        threads = None if workers == 1 else max(1, (os.cpu_count() or 1) // workers)
        settings = ServeSettings(models=names, max_batch=max_batch, max_wait_ms=max_wait_ms, queue_size=queue_size,
                                 timeout_s=timeout_s, max_body_mb=max_body_mb, upload_timeout_s=upload_timeout_s,
                                 token=secret, device=common.device(device), backend=backend, threads=threads)
        if workers == 1:
            application = create_app(settings)
        else:  # every model is loaded once here, so that a bad one is a clear error, not N dead workers
            load_models(settings)
            os.environ[SETTINGS_ENV] = settings_to_environment(settings, str(token.resolve()) if token else None)
            application = "graspkit.serve.app:app_from_environment"
    import uvicorn

    common.console.print(f"graspkit serve: {', '.join(names)} on http://{host}:{port} (docs at /docs)"
                         + (f", {workers} workers" if workers > 1 else ""))
    uvicorn.run(application, host=host, port=port, log_level="warning" if workers == 1 else "info",
                access_log=False, factory=workers > 1, workers=workers, limit_concurrency=max_connections,
                timeout_graceful_shutdown=int(timeout_s) + 1)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
