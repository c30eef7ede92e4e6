"""``graspkit label serve DATA --db FILE`` and ``graspkit label export --db FILE --format F --out DIR``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from graspkit import console as common

app = typer.Typer(help="Label a cell's own data in the browser; export the labels in the formats graspkit trains on.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


@app.command()
def serve(
    data: Path = typer.Argument(..., metavar="DATA", show_default=False,
                                help="The folder to label: verify data (*.tsv), Cornell, Jacquard / "
                                "grasp simulate output, or a points folder (labels.json)."),
    db: Path = typer.Option(..., "--db", help="The label database (SQLite; made if missing, resumed if not)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on (loopback by default)."),
    port: int = typer.Option(8765, "--port", min=1, max=65535),
    annotator: Optional[str] = typer.Option(None, "--annotator", help="Who labels in this session (default: "
                                            "the login name); every event records it."),
    model: Optional[str] = common.model_option("A model name or bundle folder that guesses and orders the queue "
                                               "(default: the task's shipped model; 'none' for none)."),
    order: Optional[str] = typer.Option(None, "--order", help="uncertainty (the model's least sure first; "
                                        "the default with a model), disagreement (with DATA's own labels) or data."),
    classes: Optional[str] = typer.Option(None, "--classes", help="Grasp points on a folder of images without "
                                          "labels.json: the object types, comma-separated (kept in --db)."),
    centre_classes: Optional[str] = typer.Option(None, "--centre-classes", help="... and the types that also get "
                                                 "a centre of gravity, comma-separated."),
    device: Optional[str] = common.device_option(),
    max_body_kb: float = typer.Option(1024.0, "--max-body-kb", help="Larger requests get 413."),
) -> None:
    """Serve the labelling page for DATA on http://HOST:PORT (every label is committed when made)."""
    from graspkit.label.app import LabelSettings, Labeller, create_app

    common.check_out_file(db, "--db")
    with common.user_errors():
        settings = LabelSettings(data=data, db=db, annotator=annotator,
                                 model=None if model in ("none", "") else (model or "default"), order=order,
                                 device=common.device(device), max_body_kb=max_body_kb,
                                 classes=_names(classes), centre_classes=_names(centre_classes))
        with common.progress():
            labeller = Labeller(settings)
    import uvicorn

    p = labeller.progress()
    common.console.print(f"graspkit label: {labeller.task.kind} of {labeller.task.root} ({p['labelled']} of "
                         f"{p['total']} labelled) as {settings.annotator} on http://{host}:{port}/", highlight=False)
    try:
        uvicorn.run(create_app(labeller, host), host=host, port=port, log_level="warning")
    finally:
        labeller.close()


@app.command("export")
def export(
    db: Path = typer.Option(..., "--db", help="The label database that `label serve` wrote."),
    fmt: str = typer.Option(..., "--format", help="verify-labels, cornell, jacquard or points."),
    out: Path = typer.Option(..., "--out", help="Folder to write (replaced as a whole)."),
    as_json: bool = common.json_option(),
) -> None:
    """Write the labels in a format graspkit's readers (and `train`) take."""
    from graspkit.label.export import export_labels

    common.check_out_dir(out, "--out", replaced=True)
    with common.user_errors():
        summary = export_labels(db, fmt, out)
    common.emit(summary, as_json, lambda: common.make_table(
        f"label export {fmt} -> {out}", ["figure", "value"],
        [[k, v if isinstance(v, str) else json.dumps(v)] for k, v in summary.items() if k not in ("format", "out")]))


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [n.strip() for n in text.split(",") if n.strip()]
