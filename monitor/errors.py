"""The one exception type for bad user input (files, fields), shared by every command."""

from __future__ import annotations


class InputError(ValueError):
    """A malformed input file or field: the message is one line naming file, line and field.

    The command line prints it without a traceback and exits with code 2.
    """

    def __init__(self, message: str, *, path: object = None, line: int | None = None,
                 field: str | None = None) -> None:
        parts = []
        if path is not None:
            parts.append(f"{path}:{line}" if line is not None else f"{path}")
        if field is not None:
            parts.append(f"'{field}'")
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.path = path
        self.line = line
        self.field = field
