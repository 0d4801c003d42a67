"""BVH header tokens: one line at a time, with 1-based line and column numbers (internal).

``{`` and ``}`` are tokens of their own even when written against a word; bytes that are not
UTF-8 are a :class:`~armatura.errors.ParseError` naming the line and column.
"""

from __future__ import annotations

import re

from armatura.errors import ParseError

__all__ = ["CHANNEL_NAMES", "NUMBER", "Lines", "canonical_channel", "show"]

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CANONICAL = {n.lower(): n for n in CHANNEL_NAMES}
_TOKEN = re.compile(r"[{}]|[^\s{}]+")
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def show(token: str, limit: int = 40) -> str:
    """A token as it appears in messages: bare when printable, ``repr`` otherwise, shortened."""
    text = token if token.isprintable() and token.strip() == token and token else repr(token)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def canonical_channel(name: str) -> str | None:
    """``'Xposition'`` etc. for any capitalization of a channel name, None if unknown."""
    return _CANONICAL.get(name.lower())


class Lines:
    """Tokens of a byte buffer, one line at a time, with 1-based line and column numbers."""

    def __init__(self, data: bytes, path: str) -> None:
        self.data = data
        self.path = path
        self.pos = 0  # byte offset of the next unread line
        self.line = 0  # number of the current line
        self.text = ""
        self.tokens: list[tuple[str, int]] = []  # (token, column) of the current line
        self.index = 0

    def error(self, message: str, line: int | None = None, col: int | None = None) -> ParseError:
        return ParseError(
            self.path, message, line=max(self.line if line is None else line, 1), col=col
        )

    def read_line(self) -> bool:
        """Load the next line; False at end of file."""
        if self.pos >= len(self.data):
            return False
        end = self.data.find(b"\n", self.pos)
        end = len(self.data) if end < 0 else end
        raw = self.data[self.pos : end]
        self.pos = end + 1
        self.line += 1
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            col = len(raw[: exc.start].decode("utf-8", "replace")) + 1
            raise self.error(
                f"expected UTF-8 text, got byte 0x{raw[exc.start]:02x}", col=col
            ) from None
        if self.line == 1 and text.startswith("\ufeff"):
            text = " " + text[1:]  # byte-order mark: keep the columns
        self.text = text
        self.tokens = [(m.group(), m.start() + 1) for m in _TOKEN.finditer(text)]
        self.index = 0
        return True

    def next(self) -> tuple[str, int, int] | None:
        """The next token ``(text, line, col)``, crossing lines; None at end of file."""
        while self.index >= len(self.tokens):
            if not self.read_line():
                return None
        tok, col = self.tokens[self.index]
        self.index += 1
        return tok, self.line, col

    def expect(self, what: str) -> tuple[str, int, int]:
        """The next token; end of file is an error saying ``what`` was expected."""
        got = self.next()
        if got is None:
            raise self.error(f"expected {what}, got end of file")
        return got

    def rest(self) -> list[tuple[str, int]]:
        """Consume the remaining tokens of the current line, up to (not including) a brace."""
        out: list[tuple[str, int]] = []
        while self.index < len(self.tokens) and self.tokens[self.index][0] not in "{}":
            out.append(self.tokens[self.index])
            self.index += 1
        return out

    def end_col(self) -> int:
        return len(self.text.rstrip("\r\n")) + 1

    def end_of_line(self, after: str) -> None:
        if self.index < len(self.tokens):
            tok, col = self.tokens[self.index]
            raise self.error(f"expected end of line after {after}, got {show(tok)}", col=col)

    def text_line(self, what: str) -> str:
        """The next non-blank line as text (after the current one)."""
        while True:
            if not self.read_line():
                raise self.error(f"expected {what}, got end of file")
            if self.tokens:
                self.index = len(self.tokens)
                return self.text
