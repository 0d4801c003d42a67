"""Seeded mutators for the fuzz harness (``tests/fuzz/runner.py``); not a test module.

Every mutator takes ``(data, rng)`` (plus the other seeds for :func:`splice`) and returns new
bytes; all randomness comes from the ``random.Random`` passed in, so a mutant is a pure
function of its seed file and its seed (:func:`mutate`). Byte-level mutators (flip, insert,
delete, duplicate a chunk, splice, interesting values, little-endian integers for binary
headers) work on any format; the structure-aware ones (a number token, a line dropped,
duplicated or swapped) keep text formats (JSON, TOML, CSV, BVH, TextGrid) mostly well-formed,
so a mutant reaches the checks behind the tokenizer.
"""

from __future__ import annotations

import random
import re
import struct
from collections.abc import Callable, Sequence

__all__ = ["BINARY", "TEXT", "mutate"]

# Values that break parsers that trust their numbers: huge, tiny, negative, zero, NaN, 2**63,
# a 5000-digit integer, deep brackets, empty strings, control bytes.
INTERESTING: tuple[bytes, ...] = (
    b"1e308",
    b"-1e308",
    b"1e309",
    b"5e-324",
    b"-1",
    b"0",
    b"-0",
    b"NaN",
    b"nan",
    b"inf",
    b"-inf",
    b"Infinity",
    str(2**63).encode(),
    str(2**64 + 1).encode(),
    str(-(2**63) - 1).encode(),
    b"2147483648",
    b"4294967295",
    b"9" * 5000,
    b"1" + b"0" * 400,
    b"0." + b"0" * 400 + b"1",
    b"1e99999",
    b"[" * 3000,
    b"{" * 3000,
    b'{"a":' * 3000,
    b"[" * 3000 + b"]" * 3000,
    b"a = [" * 500,
    b"{ " * 100 + b"}" * 100,
    b"\x00",
    b"\xff\xfe",
    b"\xef\xbb\xbf",
    b"\r",
    b"\t",
    b'"',
    b'""',
    b"\\",
    b"\n\n\n",
    b"x" * 70000,
    b"null",
    b"true",
    b"[]",
    b"{}",
    b"1.5",
    b"3",
)

# 32-bit and 16-bit little-endian values for binary headers (WAV chunk sizes, GLB lengths).
_INTS = (
    0,
    1,
    2,
    3,
    7,
    8,
    0x7F,
    0x80,
    0xFF,
    0x7FFF,
    0x8000,
    0xFFFF,
    0x7FFFFFFF,
    0x80000000,
    0xFFFFFFFF,
    0xFFFFFFFE,
    44,
    64,
    1 << 20,
    1 << 30,
)

_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _span(data: bytes, rng: random.Random, most: int = 64) -> tuple[int, int]:
    """A random ``[start, end)`` of at most ``most`` bytes inside ``data`` (may be empty)."""
    if not data:
        return 0, 0
    start = rng.randrange(len(data))
    return start, min(len(data), start + rng.randint(1, most))


def flip(data: bytes, rng: random.Random) -> bytes:
    """Flip one to eight random bits."""
    if not data:
        return bytes([rng.randrange(256)])
    out = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        i = rng.randrange(len(out))
        out[i] ^= 1 << rng.randrange(8)
    return bytes(out)


def insert(data: bytes, rng: random.Random) -> bytes:
    """Insert up to 16 random bytes."""
    i = rng.randint(0, len(data))
    return data[:i] + bytes(rng.randrange(256) for _ in range(rng.randint(1, 16))) + data[i:]


def delete(data: bytes, rng: random.Random) -> bytes:
    """Delete a chunk (up to 64 bytes, sometimes up to half the file)."""
    most = max(1, len(data) // 2) if rng.random() < 0.2 else 64
    start, end = _span(data, rng, most)
    return data[:start] + data[end:]


def duplicate(data: bytes, rng: random.Random) -> bytes:
    """Repeat a chunk one to a hundred times in place."""
    start, end = _span(data, rng)
    return data[:end] + data[start:end] * rng.choice((1, 2, 10, 100)) + data[end:]


def truncate(data: bytes, rng: random.Random) -> bytes:
    """Cut the file short."""
    return data[: rng.randint(0, len(data))]


def interesting(data: bytes, rng: random.Random) -> bytes:
    """Replace a chunk (or insert, when the chunk is empty) with an interesting value."""
    start, end = _span(data, rng, 8)
    if rng.random() < 0.3:
        end = start
    return data[:start] + rng.choice(INTERESTING) + data[end:]


def splice(data: bytes, rng: random.Random, others: Sequence[bytes]) -> bytes:
    """The head of this file and the tail of another seed (or of itself)."""
    other = rng.choice(others) if others else data
    return data[: rng.randint(0, len(data))] + other[rng.randint(0, len(other)) :]


def integer(data: bytes, rng: random.Random) -> bytes:
    """Overwrite a 16- or 32-bit little-endian integer (binary headers: sizes, counts)."""
    if len(data) < 4:
        return interesting(data, rng)
    # Headers sit at the front: favour the first 64 bytes.
    limit = min(len(data) - 4, 64) if rng.random() < 0.7 else len(data) - 4
    i = rng.randint(0, limit)
    value = rng.choice(_INTS)
    packed = struct.pack("<I", value) if rng.random() < 0.6 else struct.pack("<H", value & 0xFFFF)
    return data[:i] + packed + data[i + len(packed) :]


def number(data: bytes, rng: random.Random) -> bytes:
    """Replace one number token with an interesting value (or another number token)."""
    found = list(_NUMBER.finditer(data))
    if not found:
        return interesting(data, rng)
    m = rng.choice(found)
    if rng.random() < 0.8:
        value = rng.choice((*INTERESTING[:21], b"2", b"1000000"))
    else:
        value = rng.choice(found).group()
    return data[: m.start()] + value + data[m.end() :]


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True) or [b""]


def drop_line(data: bytes, rng: random.Random) -> bytes:
    """Drop one line (sometimes a run of up to ten)."""
    lines = _lines(data)
    i = rng.randrange(len(lines))
    return b"".join(lines[:i] + lines[i + rng.choice((1, 1, 1, 10)) :])


def duplicate_line(data: bytes, rng: random.Random) -> bytes:
    """Repeat one line (once, or many times)."""
    lines = _lines(data)
    i = rng.randrange(len(lines))
    return b"".join(lines[: i + 1] + [lines[i]] * rng.choice((1, 1, 5, 200)) + lines[i + 1 :])


def swap_lines(data: bytes, rng: random.Random) -> bytes:
    """Exchange two lines."""
    lines = _lines(data)
    i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
    lines[i], lines[j] = lines[j], lines[i]
    return b"".join(lines)


Mutator = Callable[[bytes, random.Random], bytes]

_BYTES: tuple[Mutator, ...] = (flip, insert, delete, duplicate, truncate, interesting)
TEXT: tuple[Mutator, ...] = (*_BYTES, number, number, number, drop_line, duplicate_line, swap_lines)
BINARY: tuple[Mutator, ...] = (*_BYTES, integer, integer, integer)


def mutate(
    data: bytes, seed: int, *, text: bool, others: Sequence[bytes] = (), most: int = 3
) -> bytes:
    """One mutant of ``data``: one to ``most`` mutators chosen by ``random.Random(seed)``.

    ``text`` picks the structure-aware set (numbers and lines) over the binary one (integers);
    ``others`` are the format's other seeds, for :func:`splice`. Same inputs, same bytes.
    """
    rng = random.Random(seed)
    pool = TEXT if text else BINARY
    for _ in range(rng.randint(1, most)):
        if rng.random() < 0.05:
            data = splice(data, rng, others)
        else:
            data = rng.choice(pool)(data, rng)
    return data
