"""Readers and writers of the public on-disk formats, plus the helpers every format shares.

Each format is one reader module behind one interface; errors name the file, line and field.
"""

from graspkit.io.atomic import atomic_path, write_bytes, write_json, write_text
from graspkit.io.errors import DataFormatError

__all__ = ["DataFormatError", "atomic_path", "write_bytes", "write_json", "write_text"]
