"""`graspkit grasp ...` commands. Heavy imports (torch, open3d) stay inside the commands."""

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False)


@app.callback()
def grasp() -> None:
    """Where should a parallel gripper grasp? Antipodal grasps from RGB-D (paper 004)."""
