"""Reading and writing whole files: the error messages and the atomic write every writer uses.

A writer writes to a temporary file beside the target and renames it over the target only when
complete (``os.replace``), so a failed or interrupted run never leaves half a file over a good
one. Operating-system failures become :class:`~armatura.errors.ArmaturaError` with the path.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

from armatura.errors import ArmaturaError, ParseError

__all__ = ["read_bytes", "replacing", "write_bytes"]


def read_bytes(path: str | os.PathLike[str], what: str) -> bytes:
    """The file's bytes; ``ParseError`` naming the path when it cannot be read.

    ``what`` names the expected kind of file in the messages (``"a BVH file"``).
    """
    try:
        with open(path, "rb") as f:
            return f.read()
    except FileNotFoundError:
        raise ParseError(path, "no such file") from None
    except IsADirectoryError:
        raise ParseError(path, f"is a directory, expected {what}") from None
    except PermissionError:
        raise ParseError(path, "permission denied") from None
    except OSError as exc:
        raise ParseError(path, f"cannot read the file ({exc.strerror or exc})") from None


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
