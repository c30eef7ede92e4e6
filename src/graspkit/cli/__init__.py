"""The ``graspkit`` command line: one Typer app, a lazily imported sub-app per job."""
