"""``graspkit models ...``: the shipped model bundles (the registry, :mod:`graspkit.models.registry`)."""

from __future__ import annotations

from pathlib import Path

import typer

from graspkit import console as common

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


@app.callback()
def models() -> None:
    """The shipped models: job, architecture, input, parameters, headline metrics."""


def _metrics_text(metrics: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in metrics.items())


@app.command("list")
def list_cmd(as_json: bool = typer.Option(False, "--json", help="Print the list as JSON.")) -> None:
    """Every shipped bundle (load one with `graspkit.load(NAME)` or `--model NAME`)."""
    from graspkit.models.registry import list_models

    with common.user_errors():
        rows = list_models()
    common.emit([m.to_dict() for m in rows], as_json, lambda: common.make_table(
        "shipped models", ["name", "job", "architecture", "input (C, H, W)", "parameters", "headline metrics"],
        [[m.name, m.job, m.architecture, "x".join(map(str, m.input_shape)), f"{m.parameters:,}",
          _metrics_text(m.metrics)] for m in rows]))


@app.command("show")
def show(model: str = typer.Argument(..., help="A shipped model's name or a bundle folder."),
         as_json: bool = typer.Option(False, "--json", help="Print it as JSON.")) -> None:
    """One bundle: what `models list` says of it, and the path of its model card."""
    from graspkit.models.registry import info

    with common.user_errors():
        m = info(model)
    d = {**m.to_dict(), "card": str(Path(m.path) / "card.md")}
    common.emit(d, as_json, lambda: common.make_table(m.name, ["field", "value"], [[k, v] for k, v in d.items()]))
