"""Reading the JSON files graspkit is handed (configs, camera poses, scene descriptions, bundles)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from graspkit.io.errors import DataFormatError
from graspkit.io.textfile import read_text


def read_json_file(path: str | Path, what: str) -> Any:
    """Parse a JSON file (a camera pose, a scene description, a config, a bundle's config.json).

    A missing file is a ``FileNotFoundError`` naming ``what``; bad JSON a ``DataFormatError`` with its line.
    """
    import json

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such {what}")
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"invalid JSON ({exc.msg})", path=path, line=exc.lineno) from None
