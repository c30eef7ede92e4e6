"""`graspkit verify ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def verify() -> None:
    """Did the grasp succeed? Before/after laser scans of a container (paper 000)."""
