"""Reading the text files graspkit is handed, with an error naming the file when they are not text.

Python's own ``'utf-8' codec can't decode byte 0xe9 in position 1234`` names neither the file nor
the line; :func:`read_text` says which file, which line, and what it looks like instead (binary
data, or text in another encoding such as Latin-1).
"""

from __future__ import annotations

import os
from pathlib import Path

from graspkit.io.errors import DataFormatError


def decode_text(data: bytes, path: str | os.PathLike | None, encoding: str = "utf-8") -> str:
    """``data`` decoded as ``encoding``; a :class:`DataFormatError` naming ``path`` and the line otherwise."""
    if b"\x00" in data[:65536] and encoding.lower().replace("-", "") in ("utf8", "ascii"):
        line = data.count(b"\n", 0, data.index(b"\x00")) + 1
        raise DataFormatError("binary data where text is expected (a NUL byte): not a text file", path=path,
                              line=line)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        byte = data[exc.start]
        hint = " (Latin-1 or another 8-bit encoding? save it as UTF-8)" if 0xA0 <= byte <= 0xFF else ""
        raise DataFormatError(f"not {encoding.upper()} text: byte 0x{byte:02x} at offset {exc.start}{hint}",
                              path=path, line=line) from None


def read_text(path: str | os.PathLike, encoding: str = "utf-8") -> str:
    """The text of ``path`` (universal newlines, as ``Path.read_text``); a file that is binary or in
    another encoding is a :class:`DataFormatError` naming the file and line."""
    path = Path(path)
    text = decode_text(path.read_bytes(), path, encoding)
    return text.replace("\r\n", "\n").replace("\r", "\n")


def read_text_exact(path: str | os.PathLike, encoding: str = "utf-8") -> str:
    """As :func:`read_text`, newlines kept as they are (``open(..., newline="")``)."""
    path = Path(path)
    return decode_text(path.read_bytes(), path, encoding)
