"""Reading and writing whole files: the error messages and the atomic write every writer uses.

A writer writes to a temporary file beside the target and renames it over the target only when
complete (``os.replace``), so a failed or interrupted run never leaves half a file over a good
one. Operating-system failures become :class:`~armatura.errors.ArmaturaError` with the path.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from armatura.errors import ArmaturaError, ParseError

__all__ = [
    "decode_text",
    "parse_json",
    "read_bytes",
    "replacing",
    "resolve_inside",
    "split_fields",
    "write_bytes",
]


def read_bytes(path: str | os.PathLike[str], what: str, *, limit: int | None = None) -> bytes:
    """The bytes of the regular file ``path``; ``ParseError`` naming the path otherwise.

    ``what`` names the expected kind of file in the messages (``"a BVH file"``). Only a regular
    file is read: a directory, a FIFO, a socket or a device (``/dev/zero``) is refused without
    waiting on it (the file is opened non-blocking and checked before a byte is read). With
    ``limit``, at most ``limit`` bytes are read.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise ParseError(path, "no such file") from None
    except IsADirectoryError:
        raise ParseError(path, f"is a directory, expected {what}") from None
    except PermissionError:
        raise ParseError(path, "permission denied") from None
    except OSError as exc:
        raise ParseError(path, f"cannot read the file ({exc.strerror or exc})") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise ParseError(path, f"is a directory, expected {what}")
        if not stat.S_ISREG(mode):
            raise ParseError(
                path, f"is not a regular file (a device, FIFO or socket), expected {what}"
            )
        with os.fdopen(fd, "rb", closefd=False) as f:
            return f.read() if limit is None else f.read(max(limit, 0))
    except OSError as exc:
        raise ParseError(path, f"cannot read the file ({exc.strerror or exc})") from None
    finally:
        os.close(fd)


def resolve_inside(folder: str | os.PathLike[str], name: str) -> Path | None:
    """The file that the relative path ``name`` names inside ``folder``, with ``..`` and
    symbolic links resolved; ``None`` when it is absolute or resolves outside ``folder``.

    This is how files named by other files are confined (glTF buffer URIs, the BVH files of
    a state machine): a stranger's asset can name only files beside it."""
    if not name or Path(name).is_absolute() or name.startswith(("/", "\\")) or ":" in name[:3]:
        return None
    root = Path(folder).resolve()
    target = (root / name).resolve()
    return target if target.is_relative_to(root) and target != root else None


def decode_text(data: bytes, path: str | os.PathLike[str], what: str) -> str:
    """``data`` as text: UTF-8 (a byte-order mark allowed) or UTF-16 with its byte-order mark;
    ``ParseError`` with the line and column of a bad byte or a NUL character, or when the file
    holds nothing but whitespace (``what`` names what was expected)."""
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            text = data.decode("utf-16")
        except UnicodeDecodeError:
            raise ParseError(path, "expected UTF-16 text after its byte-order mark") from None
    else:
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            line = data.count(b"\n", 0, exc.start) + 1
            col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
            raise ParseError(
                path, f"expected UTF-8 text, got byte 0x{data[exc.start]:02x}", line=line, col=col
            ) from None
    nul = text.find("\x00")
    if nul >= 0:
        line = text.count("\n", 0, nul) + 1
        raise ParseError(
            path, "NUL character in a text file", line=line, col=nul - text.rfind("\n", 0, nul)
        )
    if not text.strip():
        raise ParseError(path, f"empty file, expected {what}")
    return text


def split_fields(line: str) -> list[tuple[str, int]]:
    """The comma-separated fields of a CSV ``line`` (no quoting), stripped, each with the
    1-based column it starts at (after its leading spaces): for errors that name the column."""
    out = []
    start = 0
    for part in line.split(","):
        lead = len(part) - len(part.lstrip())
        out.append((part.strip(), start + lead + 1))
        start += len(part) + 1
    return out


def parse_json(text: str, path: str | os.PathLike[str]) -> Any:
    """``text`` as JSON, ``NaN`` and ``Infinity`` refused; ``ParseError`` naming the line and
    column of a syntax error, or saying the document nests too deeply."""

    def bad_constant(name: str) -> None:
        raise ValueError(f"{name} is not a number")

    try:
        return json.loads(text, parse_constant=bad_constant)
    except json.JSONDecodeError as exc:
        raise ParseError(
            path, f"malformed JSON: {exc.msg}", line=exc.lineno, col=exc.colno
        ) from None
    except ValueError as exc:  # a refused constant, or an integer with too many digits
        raise ParseError(path, f"malformed JSON: {exc}") from None
    except RecursionError:
        raise ParseError(path, "malformed JSON: nested too deeply") from None


@contextlib.contextmanager
def replacing(target: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``target`` (same suffix, lower case, so encoders pick the same
    format), renamed over ``target`` when the block completes and removed whatever happens.

    The result keeps the permissions of the file it replaces (0644 for a new file).
    """
    target = Path(target)
    temporary = target.with_name(
        f".{target.name}.{uuid.uuid4().hex[:8]}.tmp{target.suffix.lower()}"
    )
    try:
        try:
            yield temporary
            mode = target.stat().st_mode & 0o7777 if target.exists() else 0o644
            os.chmod(temporary, mode)
            os.replace(temporary, target)
        except OSError as exc:
            raise ArmaturaError(
                f"{target}: cannot write the file ({exc.strerror or exc})"
            ) from None
    finally:
        temporary.unlink(missing_ok=True)


def write_bytes(path: str | os.PathLike[str], payload: bytes) -> Path:
    """Write ``payload`` to ``path`` atomically (see :func:`replacing`)."""
    with replacing(path) as temporary:
        temporary.write_bytes(payload)
    return Path(path)
