"""graspkit: the perception of a robotic picking cell.

Importing the package is cheap: it pulls in no torch, open3d or other heavy dependency. Each job
(``verify``, ``grasp``, ``points``, ``scene``, ``material``) lives in its own sub-package and imports
what it needs when used.
"""

from graspkit._version import __version__


def load(name_or_path, **options):
    """A ready predictor of any job: a shipped model's name (``"grasp-default"``) or a bundle folder.

    ``options``: ``device`` (auto | cpu | cuda[:N]), ``backend`` (torch | onnx), ``threads``,
    ``warmup``, and the job's own (e.g. ``views`` for grasp and points). The predictor's
    ``predict(inputs)`` returns the job's typed result; ``graspkit.models.list()`` lists what is shipped.
    """
    from graspkit.models.registry import load as _load

    return _load(name_or_path, **options)


def __getattr__(name):  # ``graspkit.models`` without an explicit import, still lazily
    if name == "models":
        import importlib

        return importlib.import_module("graspkit.models")
    raise AttributeError(f"module 'graspkit' has no attribute {name!r}")


__all__ = ["__version__", "load"]
