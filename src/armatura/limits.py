"""The limits on what a file or a flag may ask for: one place, checked at the door.

A hostile or broken input must fail with one clear error, not hang, exhaust memory or end in a
traceback (DESIGN.md, Errors). Every reader checks the values it parses against these limits
before it allocates from them; the job functions take ``max_frames=`` to raise the one limit a
real input can reach (a long recording at a high frame rate). There is no global state: a
caller that needs more passes more.

==================== =============== ========================================================
constant             value           what it bounds
==================== =============== ========================================================
``MAX_FRAMES``       1,000,000       frames of a sampled result (duration x fps + 1; crowd
                                     steps = duration / dt): 9 h 15 min at 30 fps
``MAX_DURATION``     86,400 s        a time in a timing file, script or scene (one day)
``MAX_FPS``          1,000           a frame rate given by a flag or a file
``MIN_FRAME_TIME``   0.00001 s       a BVH ``Frame Time`` (100 kHz; glTF's float32 key times
                                     stop increasing at shorter steps)
``MAX_COORDINATE``   1,000,000 m     a position in a scene file (agents, goals, obstacles)
``MAX_AGENTS``       100,000         agents of one crowd scene
``MAX_AGENT_STEPS``  50,000,000      agents x steps of one crowd run (its recorded
                                     trajectories: 36 bytes each, 1.8 GB)
``MAX_GRID_CELLS``   4,000,000       cells of a path-planning grid over a walkable area
``MAX_NESTING``      64              depth of arrays and tables in a JSON or TOML document
``MAX_FIELD``        131,072         characters of one CSV field or one JSON / TOML string
                                     or key (the ``csv`` module's own default limit)
``MAX_INT_DIGITS``   100             decimal digits of an integer in a JSON or TOML document
``MAX_FILE_BYTES``   16 MiB          a text input read whole (timings, scripts, machines,
                                     behaviours, scenes)
==================== =============== ========================================================

:func:`check_frames` checks a frame count before a grid is allocated; its message, like every
frame cap's, ends with :data:`RAISE_FRAMES`, whose backticked ``max_frames`` a command shows as
its flag ("pass --max-frames to raise it"); :func:`check_max_frames` checks a ``max_frames=``
argument. :func:`check_document` walks a parsed JSON or TOML document (iteratively) for depth,
long strings and long integers; :func:`parse_failure` turns what ``json`` and ``tomllib`` raise
for input they cannot hold (nesting too deep for the parser, an integer over Python's 4,300
digits) into a :class:`~armatura.errors.ParseError`; :func:`check_file_size` refuses a file too
large to read whole. Conventions: see ``docs/conventions.md`` (Limits).
"""

from __future__ import annotations

import math
import operator
import os
import re
import stat
import sys
from collections.abc import Callable
from typing import Any

from armatura.errors import ParseError, ValidationError

__all__ = [
    "MAX_AGENTS",
    "MAX_AGENT_STEPS",
    "MAX_COORDINATE",
    "MAX_DURATION",
    "MAX_FIELD",
    "MAX_FILE_BYTES",
    "MAX_FPS",
    "MAX_FRAMES",
    "MAX_GRID_CELLS",
    "MAX_INT_DIGITS",
    "MAX_NESTING",
    "MIN_FRAME_TIME",
    "RAISE_FRAMES",
    "check_document",
    "check_file_size",
    "check_frames",
    "check_max_frames",
    "parse_failure",
]

#: Frames of one sampled result (``duration * fps + 1``), or steps of one crowd run.
MAX_FRAMES = 1_000_000
#: Seconds: the latest time a timing file, machine script or crowd scene may name.
MAX_DURATION = 86_400.0
MIN_FRAME_TIME = 1e-5
#: Frames per second a flag or a file may ask for.
MAX_FPS = 1_000.0
#: Meters: the largest coordinate a scene file may give a position (1,000 km).
MAX_COORDINATE = 1_000_000.0
#: Agents of one crowd scene.
MAX_AGENTS = 100_000
#: Agents times steps of one crowd run: the size of its recorded trajectories.
MAX_AGENT_STEPS = 50_000_000
#: Cells of one path-planning grid.
MAX_GRID_CELLS = 4_000_000
#: Depth of nested arrays and tables (objects) in a JSON or TOML document.
MAX_NESTING = 64
#: Characters of one CSV field, or of one string or key in a JSON or TOML document.
MAX_FIELD = 131_072
#: Decimal digits of one integer in a JSON or TOML document.
MAX_INT_DIGITS = 100
#: Bytes of a text input that is read whole.
MAX_FILE_BYTES = 16 * 1024 * 1024

_BIG_INT = 10**MAX_INT_DIGITS


def _real(value: object) -> float | None:
    """``value`` as a float when it is a real number (not a bool or a string), else None."""
    if isinstance(value, bool | str | bytes):
        return None
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return None


#: The end of every message of a frame cap: the CLI reads the backticked name as its flag
#: (``--max-frames``, :mod:`armatura.cli._command`).
RAISE_FRAMES = "(armatura.limits.MAX_FRAMES; pass `max_frames` to raise it)"


def check_max_frames(max_frames: object) -> int:
    """``max_frames`` as an int when it is a positive whole number (not a bool);
    ValidationError otherwise. Every function that takes ``max_frames=`` checks it here."""
    if not isinstance(max_frames, bool):
        try:
            count = operator.index(max_frames)  # type: ignore[arg-type]
        except TypeError:
            pass
        else:
            if count > 0:
                return int(count)
    raise ValidationError(
        f"max_frames: expected a positive whole number of frames, got {max_frames!r}"
    )


def check_frames(
    duration: float, fps: float, *, name: str = "frames", max_frames: int = MAX_FRAMES
) -> int:
    """The frame count ``ceil(duration * fps) + 1`` of ``duration`` seconds at ``fps``;
    ValidationError naming ``name`` when it is over ``max_frames`` (or ``duration`` and ``fps``
    are not finite, ``fps > 0``, ``duration >= 0``, or ``max_frames`` is not a positive int:
    :func:`check_max_frames`)."""
    max_frames = check_max_frames(max_frames)
    rate, seconds = _real(fps), _real(duration)
    if rate is None or not (math.isfinite(rate) and rate > 0):
        raise ValidationError(f"fps: expected a positive frame rate, got {fps!r}")
    if seconds is None or not (math.isfinite(seconds) and seconds >= 0):
        raise ValidationError(f"duration: expected seconds >= 0, got {duration!r}")
    product = seconds * rate  # finite or inf, never an error
    frames = math.ceil(product - 1e-9) + 1 if product < max_frames else max_frames + 1
    if frames > max_frames:
        count = f"{product + 1:,.0f}" if product < 1e15 else f"{product:.3g}"
        raise ValidationError(
            f"{name}: {seconds:g} s at {rate:g} fps is {count} frames, over the limit "
            f"of {max_frames:,} {RAISE_FRAMES}"
        )
    return frames


def check_document(
    data: Any,
    path: str | os.PathLike[str],
    *,
    line_of: Callable[[str], int | None] | None = None,
) -> None:
    """ParseError naming ``path`` and the JSON pointer of the first value of the parsed JSON
    or TOML ``data`` that is nested deeper than :data:`MAX_NESTING`, a string or key longer
    than :data:`MAX_FIELD` or an integer of more than :data:`MAX_INT_DIGITS` digits.

    The walk is iterative, so it never recurses however deep ``data`` is. ``line_of`` maps a
    pointer to its line in the file, when the caller can tell.
    """
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, pointer, depth = stack.pop()
        problem = None
        if isinstance(value, dict | list):
            if depth >= MAX_NESTING:
                problem = f"nested deeper than {MAX_NESTING} levels (armatura.limits.MAX_NESTING)"
            elif isinstance(value, dict):
                for key, item in value.items():
                    key_text = str(key)
                    if len(key_text) > MAX_FIELD:
                        problem = (
                            f"a key of {len(key_text):,} characters, over the limit of "
                            f"{MAX_FIELD:,} (armatura.limits.MAX_FIELD)"
                        )
                        break
                    stack.append((item, f"{pointer}/{key_text}", depth + 1))
            else:
                stack.extend((item, f"{pointer}/{k}", depth + 1) for k, item in enumerate(value))
        elif isinstance(value, str) and len(value) > MAX_FIELD:
            problem = (
                f"a string of {len(value):,} characters, over the limit of {MAX_FIELD:,} "
                "(armatura.limits.MAX_FIELD)"
            )
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) >= _BIG_INT:
            problem = (
                f"an integer of more than {MAX_INT_DIGITS} digits (armatura.limits.MAX_INT_DIGITS)"
            )
        if problem is not None:
            where = pointer or "/"
            line = line_of(where) if line_of is not None else None
            raise ParseError(path, problem, line=line, pointer=where)


def parse_failure(
    exc: ValueError | RecursionError, text: str, path: str | os.PathLike[str]
) -> ParseError:
    """The ParseError for what ``json.loads`` or ``tomllib.loads`` raised on ``text`` besides
    a syntax error: a RecursionError (nested too deeply to parse) or a ValueError (an integer
    over Python's digit limit, with the line where it is; or another refused value)."""
    if isinstance(exc, RecursionError):
        return ParseError(
            path, f"nested deeper than {MAX_NESTING} levels (armatura.limits.MAX_NESTING)"
        )
    limit = sys.get_int_max_str_digits() or 4300
    if "integer string conversion" in str(exc) or "int_max_str_digits" in str(exc):
        line = None
        for m in re.finditer(f"[0-9_]{{{limit + 1},}}", text):
            if len(m.group().replace("_", "")) > limit:
                line = text.count("\n", 0, m.start()) + 1
                break
        return ParseError(
            path,
            f"an integer of more than {MAX_INT_DIGITS} digits (armatura.limits.MAX_INT_DIGITS)",
            line=line,
        )
    return ParseError(path, str(exc).splitlines()[0] if str(exc) else type(exc).__name__)


def check_file_size(path: str | os.PathLike[str], *, limit: int = MAX_FILE_BYTES) -> None:
    """ParseError naming ``path`` when it is not a regular file (a FIFO or a device would make
    a reader wait or never end) or is larger than ``limit`` bytes; a file that cannot be
    examined passes (reading it reports why)."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return
    if stat.S_ISDIR(info.st_mode):
        return  # reading it reports "is a directory"
    if not stat.S_ISREG(info.st_mode):
        raise ParseError(path, "is not a regular file (a device, FIFO or socket)")
    if info.st_size > limit:
        raise ParseError(
            path,
            f"{info.st_size:,} bytes, over the limit of {limit:,} for a file read whole "
            "(armatura.limits.MAX_FILE_BYTES)",
        )
