"""`graspkit scene ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def scene() -> None:
    """Objects in a point cloud, the next target and the tool (paper 001)."""
