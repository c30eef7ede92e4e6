"""The one error type for bad input data."""

from __future__ import annotations

from os import PathLike


class DataFormatError(ValueError):
    """Input data that does not match its format.

    The message names where (file, line, field) and what was expected, so that a person can find
    and fix the offending record::

        scans/run3.tsv, line 12, field 'distances/mm': expected 6320 numbers (n_rows 80 x 79 yaws), found 6319
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | PathLike | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.field = field
        self.reason = message
        where = [p for p in (self.path, None if line is None else f"line {line}",
                             None if field is None else f"field {field!r}") if p]
        super().__init__(f"{', '.join(where)}: {message}" if where else message)
