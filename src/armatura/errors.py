"""Exceptions and warnings shared by the whole package.

The CLI catches :class:`ArmaturaError` only; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os

__all__ = [
    "ArmaturaError",
    "ArmaturaWarning",
    "ParseError",
    "UnsupportedError",
    "ValidationError",
]


class ArmaturaError(Exception):
    """Base class of every error armatura raises on purpose."""


class ValidationError(ArmaturaError, ValueError):
    """A bad array or argument: says what was expected, what came in, and which argument."""


class UnsupportedError(ArmaturaError):
    """A well-formed input that uses a feature armatura does not handle."""


class ParseError(ArmaturaError):
    """A broken file. ``str(err)`` reads ``path:line:col: message`` (line and col when known).

    ``pointer`` carries a JSON pointer for JSON-based formats (glTF) instead of a line.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        message: str,
        *,
        line: int | None = None,
        col: int | None = None,
        pointer: str | None = None,
    ) -> None:
        self.path = os.fspath(path)
        self.message = message
        self.line = line
        self.col = col
        self.pointer = pointer
        where = self.path
        if line is not None:
            where += f":{line}"
            if col is not None:
                where += f":{col}"
        if pointer is not None:
            where += f":{pointer}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self) -> tuple[object, ...]:  # keep pickling (multiprocessing) working
        return (
            _rebuild_parse_error,
            (self.path, self.message, self.line, self.col, self.pointer),
        )


def _rebuild_parse_error(
    path: str, message: str, line: int | None, col: int | None, pointer: str | None
) -> ParseError:
    return ParseError(path, message, line=line, col=col, pointer=pointer)


class ArmaturaWarning(UserWarning):
    """A recoverable oddity in the input (renormalized quaternion, extra data lines, ...)."""
