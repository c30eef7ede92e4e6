"""`graspkit points ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def points() -> None:
    """Grasp points of known object types as heatmaps (papers 002, 003)."""
