"""The output paths of a job: checked before any work, and all or none of them at the end.

A job that writes files checks every path it was given first (:func:`check_outputs`), so a run
that cannot write its preview fails in a second, before it writes its motion; and it writes
inside :func:`all_or_none`, so a run that fails after writing its first file leaves no file of
its own behind (a file it replaced gets its old content back). Each writer still writes
atomically (:func:`armatura.io.files.replacing`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

from armatura._checks import check_suffix
from armatura.errors import ValidationError

__all__ = [
    "PREVIEW_SUFFIXES",
    "all_or_none",
    "check_folder",
    "check_output",
    "check_output_folder",
    "check_outputs",
    "creating_folder",
]

#: What every preview writer takes (:mod:`armatura.render.encode`).
PREVIEW_SUFFIXES = (".gif", ".mp4")

Spec = tuple[str | os.PathLike[str] | None, tuple[str, ...] | None]


def _name(flag: str, path: Path) -> str:
    """The start of an error message: ``flag PATH`` (the CLI turns ``flag`` into its option),
    or the path alone when no flag is given."""
    return f"{flag} {path}" if flag else str(path)


def check_folder(folder: str | os.PathLike[str], flag: str, *, path: Path | None = None) -> None:
    """ValidationError unless ``folder`` exists, is a folder and can be written in (``path``
    names the file meant to go there, for the message)."""
    where = _name(flag, path if path is not None else Path(folder))
    folder = Path(folder)
    if not folder.exists():
        raise ValidationError(f"{where}: no folder {str(folder)!r}; create it first")
    if not folder.is_dir():
        raise ValidationError(f"{where}: {str(folder)!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValidationError(f"{where}: cannot write in the folder {str(folder)!r}")


def check_output(
    path: str | os.PathLike[str], flag: str, suffixes: tuple[str, ...] | None = None
) -> Path:
    """``path`` as a Path once it can be written: its suffix (any case) is one of ``suffixes``
    (None: any), it is not a folder, and its folder exists and can be written in;
    ValidationError naming ``flag`` and the path otherwise."""
    p = Path(path)
    if suffixes is not None:
        check_suffix(p, suffixes, flag)
    if not p.name or p.is_dir():
        raise ValidationError(f"{_name(flag, p)}: is a folder, expected a file name")
    check_folder(p.parent, flag, path=p)
    return p


def check_outputs(**outputs: Spec) -> dict[str, Path]:
    """Check every given output (``name=(path or None, suffixes or None)``; see
    :func:`check_output`, ``name`` is the argument's name in the messages); returns
    ``{name: Path}`` for the paths given."""
    return {
        flag: check_output(path, flag, suffixes)
        for flag, (path, suffixes) in outputs.items()
        if path is not None
    }


def check_output_folder(
    folder: str | os.PathLike[str], flag: str, names: tuple[str, ...] = ()
) -> Path:
    """``folder`` as a Path once the job can write ``names`` in it: it is a folder, or can be
    made in its nearest existing parent; none of ``names`` in it is a folder."""
    out = Path(folder)
    where = _name(flag, out)
    if out.exists():
        if not out.is_dir():
            raise ValidationError(f"{where}: is a file, expected a folder")
        check_folder(out, flag)
        for name in names:
            if (out / name).is_dir():
                raise ValidationError(f"{_name(flag, out / name)}: is a folder, expected a file")
        return out
    parent = out.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    check_folder(parent, flag, path=out)
    return out


@contextlib.contextmanager
def creating_folder(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Make ``folder`` (and missing parents) for the block; when the block raises, the folders
    made here are removed again if they are empty."""
    out = Path(folder)
    made = []
    for p in (out, *out.parents):
        if p.exists():
            break
        made.append(p)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValidationError(f"{out}: cannot make the folder ({exc.strerror or exc})") from None
    try:
        yield out
    except BaseException:
        for p in made:  # deepest first
            with contextlib.suppress(OSError):
                p.rmdir()
        raise


def _backup(path: Path) -> Path | None:
    """A hidden copy of an existing file beside it (a hard link where the file system allows),
    or None when there is no file."""
    if not path.is_file():
        return None
    backup = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.bak")
    try:
        os.link(path, backup)
    except OSError:
        try:
            shutil.copy2(path, backup)
        except OSError:
            backup.unlink(missing_ok=True)
            return None
    return backup


@contextlib.contextmanager
def all_or_none(*paths: str | os.PathLike[str] | None) -> Iterator[None]:
    """Run the block that writes ``paths`` (None entries ignored); when it raises (anything,
    Ctrl-C included), every path it created is removed and every file it replaced gets its
    old content back, so a failed run leaves the outputs as they were."""
    targets = list(dict.fromkeys(Path(p) for p in paths if p is not None))
    existed = {p: p.exists() for p in targets}
    backups: dict[Path, Path | None] = {}
    try:
        for p in targets:
            backups[p] = _backup(p)
        yield
    except BaseException:
        for p in targets:
            backup = backups.get(p)
            with contextlib.suppress(OSError):
                if backup is not None:
                    os.replace(backup, p)
                elif not existed[p] and p.is_file():
                    p.unlink()
        raise
    finally:
        for backup in backups.values():
            if backup is not None:
                backup.unlink(missing_ok=True)
