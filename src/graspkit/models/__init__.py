"""The models shipped with graspkit (one bundle folder each) and the registry that lists and loads them.

>>> import graspkit.models
>>> graspkit.models.list()          # ModelInfo of every shipped bundle
>>> graspkit.models.load("verify-default", device="auto")
"""

from __future__ import annotations

from typing import Any


def list():  # noqa: A001 - the registry's public name, as the API promises (graspkit.models.list())
    """Every shipped bundle: name, job, architecture, input shape, parameters, headline metrics."""
    from graspkit.models.registry import list_models

    return list_models()


def load(name_or_path, **options: Any):
    """A ready predictor (see :func:`graspkit.models.registry.load`)."""
    from graspkit.models.registry import load as _load

    return _load(name_or_path, **options)


def info(name_or_path):
    """What one bundle is, without loading its network."""
    from graspkit.models.registry import info as _info

    return _info(name_or_path)
