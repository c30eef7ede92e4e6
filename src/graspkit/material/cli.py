"""`graspkit material ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def material() -> None:
    """What is the picked object made of? Carton/plastic classifier (paper 001)."""
