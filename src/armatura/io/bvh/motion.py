"""BVH MOTION block: every number of every frame in one vectorized pass (internal).

A well-formed block (only number characters and whitespace, one frame per line, exactly the
declared number of frame lines) takes the fast path: numpy's C text reader (``np.loadtxt``).
Anything else, or anything that reader refuses, goes through the exact analysis below, which
names the offending line and column.

The bytes are viewed as a ``uint8`` array; a 256-entry class table marks whitespace, number
characters and everything else. Token starts and ends are the edges of the non-whitespace mask,
each token's line comes from a ``searchsorted`` over the newline positions and
``np.bincount`` counts the tokens of every line. Only after the per-line counts are checked
against the channel count and the declared ``Frames:`` (so a huge declared count never drives an
allocation) are the tokens gathered into a fixed-width ``S`` array and converted to float64 in
one ``astype``. Python loops run only on the error path, to name the offending token.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from armatura.errors import ArmaturaWarning, ParseError
from armatura.io.bvh.tokens import show

__all__ = ["parse_motion"]

_NONFINITE = {"nan", "inf", "infinity", "-nan", "+nan", "-inf", "+inf", "-infinity", "+infinity"}
_MAX_TOKEN = 64  # longest number accepted, in characters
_BLOCK = 1 << 15  # tokens converted per block
_FAST_DIGITS = 15  # an integer of up to 15 digits and 10**k (k <= 22) are exact in float64
_POW10 = np.append(10.0 ** np.arange(23), 0.0)  # the last entry weighs non-digit bytes
_POW10.setflags(write=False)


def _whitespace(buf: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Space, tab, LF, VT, FF, CR."""
    return (buf == 32) | ((buf - 9) <= 4)  # uint8 wraps: 9..13 -> 0..4


def _numeric(buf: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Digits, ``+ - .`` and ``e E``."""
    return ((buf - 48) <= 9) | (buf == 43) | (buf == 45) | (buf == 46) | ((buf | 32) == 101)


class _Tokens:
    """Token boundaries of a motion block and the conversions to line / column numbers."""

    def __init__(self, buf: NDArray[np.uint8], first_line: int, path: str) -> None:
        self.buf = buf
        self.first_line = first_line
        self.path = path
        self.blank = _whitespace(buf)
        mask = np.zeros(buf.size + 2, dtype=bool)
        np.logical_not(self.blank, out=mask[1:-1])
        edges = np.flatnonzero(mask[1:] != mask[:-1])
        self.starts = edges[0::2]
        self.ends = edges[1::2]
        self.newlines = np.flatnonzero(buf == 10)
        self.line_of = np.searchsorted(self.newlines, self.starts)  # block line of each token
        self.counts = np.bincount(self.line_of, minlength=self.newlines.size + 1)

    def text(self, i: int) -> str:
        raw = self.buf[self.starts[i] : self.ends[i]].tobytes()
        return raw.decode("utf-8", "backslashreplace")

    def line_start(self, block_line: int) -> int:
        return 0 if block_line == 0 else int(self.newlines[block_line - 1]) + 1

    def error(self, message: str, block_line: int, byte: int | None = None) -> ParseError:
        col = None if byte is None else byte - self.line_start(block_line) + 1
        return ParseError(self.path, message, line=self.first_line + block_line, col=col)

    def token_error(self, message: str, i: int) -> ParseError:
        return self.error(message, int(self.line_of[i]), int(self.starts[i]))

    def bad_token(self, i: int) -> ParseError:
        tok = self.text(i)
        if tok.lower() in _NONFINITE:
            return self.token_error(f"expected a finite number, got {tok}", i)
        return self.token_error(f"expected a number, got {show(tok)}", i)


def _check_lines(
    tokens: _Tokens, data_lines: NDArray[np.intp], channel_count: int, declared: int
) -> None:
    """Each used line holds ``channel_count`` values; raise on the first that does not."""
    counts = tokens.counts[data_lines]
    wrong = np.flatnonzero(counts != channel_count)
    if not wrong.size:
        return
    k = int(wrong[0])
    line = int(data_lines[k])
    got = int(counts[k])
    first = int(np.searchsorted(tokens.line_of, line))  # first token of that line
    frame = f"frame {k + 1} of {declared}"
    if got < channel_count:
        last = first + got - 1
        raise tokens.error(
            f"expected {channel_count} values per frame, got {got} ({frame}: line too short, "
            "truncated file?)",
            line,
            int(tokens.ends[last]),
        )
    raise tokens.error(
        f"expected {channel_count} values per frame, got {got} ({frame}: too many values)",
        line,
        int(tokens.starts[first + channel_count]),
    )


def _token_of(starts: NDArray[np.intp], positions: NDArray[np.intp]) -> NDArray[np.intp]:
    """Index of the token each byte position belongs to."""
    return np.searchsorted(starts, positions, side="right") - 1


def _decimal(
    b: NDArray[np.uint8],
    blank: NDArray[np.bool_],
    starts: NDArray[np.intp],
    ends: NDArray[np.intp],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Values of plain decimals (``[+-]digits[.digits]``, at most 15 digits) and which tokens
    are plain; the others need the general conversion.

    The mantissa is summed exactly per token (``np.add.reduceat`` of digit * 10**k over the
    bytes, integers below 2**53) and divided by an exact power of ten: one correctly rounded
    operation, so the result is bit-identical to ``strtod`` (Clinger's fast path). Dots, signs
    and exponent letters are sparse, so they are handled through their positions.
    """
    first = int(starts[0])  # drop leading whitespace: every byte then belongs to a segment
    b, blank, starts, ends = b[first:], blank[first:], starts - first, ends - first
    digit = b - 48  # uint8 wraps: non-digits become > 9
    is_digit = digit <= 9
    before = np.zeros(b.size + 1, dtype=np.int32)  # digits strictly before each byte
    np.cumsum(is_digit, out=before[1:])
    digits_to_end = before[ends]
    token_digits = digits_to_end - before[starts]
    segment = np.diff(starts, append=b.size)  # token plus the whitespace that follows it
    after = np.repeat(digits_to_end, segment) - before[1:]  # digits after each byte, in its token
    power = _POW10[np.where(is_digit, np.minimum(after, _POW10.size - 2), _POW10.size - 1)]
    mantissa = np.add.reduceat(power * digit, starts)
    plain = (token_digits >= 1) & (token_digits <= _FAST_DIGITS)
    fraction = np.zeros(starts.size, dtype=np.int32)
    dots = np.flatnonzero(b == 46)
    if dots.size:
        owner = _token_of(starts, dots)
        fraction[owner] = digits_to_end[owner] - before[dots]
        plain[owner[1:][owner[1:] == owner[:-1]]] = False  # two dots
    signs = np.flatnonzero((b[1:] == 45) | (b[1:] == 43)) + 1
    inside = signs[~blank[signs - 1]]  # a sign not at the start of its token
    if inside.size:
        plain[_token_of(starts, inside)] = False
    letters = np.flatnonzero((b | 32) == 101)
    if letters.size:
        plain[_token_of(starts, letters)] = False  # exponents: the general path
    value = mantissa / _POW10[np.minimum(fraction, _POW10.size - 2)]
    return np.where(b[starts] == 45, -value, value), plain


def _general(tokens: _Tokens, which: NDArray[np.intp]) -> NDArray[np.float64]:
    """Tokens ``which`` converted by numpy's string parser (exponents, long mantissas)."""
    starts, ends = tokens.starts[which], tokens.ends[which]
    lengths = ends - starts
    longest = int(lengths.max())
    if longest > _MAX_TOKEN:
        i = int(which[np.argmax(lengths)])
        raise tokens.token_error(
            f"expected a number of at most {_MAX_TOKEN} characters, got {longest} characters", i
        )
    padded = np.zeros(tokens.buf.size + longest, dtype=np.uint8)
    padded[: tokens.buf.size] = tokens.buf
    rows = sliding_window_view(padded, longest)[starts]  # (len(which), longest) copy
    rows *= np.arange(longest) < lengths[:, None]
    try:
        return rows.view(f"S{longest}").ravel().astype(np.float64)
    except ValueError:
        for i in which:  # error path only: find the token numpy refused
            try:
                float(tokens.text(int(i)))
            except ValueError:
                raise tokens.bad_token(int(i)) from None
        raise  # pragma: no cover - numpy refused a token Python accepts


def _convert(tokens: _Tokens, count: int) -> NDArray[np.float64]:
    """The first ``count`` tokens as float64, validated, without a Python loop on success."""
    if count == 0:
        return np.empty(0)
    starts, ends = tokens.starts[:count], tokens.ends[:count]
    stop = int(ends[-1])
    b = tokens.buf[:stop]
    bad = np.flatnonzero(~(tokens.blank[:stop] | _numeric(b)))
    if bad.size:
        raise tokens.bad_token(int(np.searchsorted(starts, bad[0], side="right")) - 1)
    values = np.empty(count)
    plain = np.empty(count, dtype=bool)
    for lo in range(0, count, _BLOCK):  # blocks keep the per-byte temporaries in cache
        hi = min(lo + _BLOCK, count)
        begin, end = int(starts[lo]), int(ends[hi - 1])
        values[lo:hi], plain[lo:hi] = _decimal(
            b[begin:end], tokens.blank[begin:end], starts[lo:hi] - begin, ends[lo:hi] - begin
        )
    if not plain.all():
        other = np.flatnonzero(~plain)
        values[other] = _general(tokens, other)
    finite = np.isfinite(values)
    if not finite.all():
        i = int(np.argmin(finite))
        raise tokens.token_error(f"expected a finite number, got {tokens.text(i)}", i)
    return values


_NUMBER_BYTES = b"0123456789+-.eE \t\r\n"


def _warn_extra(path: str, declared: int, present: int, first: int, last: int) -> None:
    span = f"line {first}" if first == last else f"lines {first}-{last}"
    warnings.warn(
        f"{path}: Frames: declares {declared} frames but {present} lines of motion data "
        f"follow; reading the declared {declared} and ignoring {present - declared} extra "
        f"line(s) ({span})",
        ArmaturaWarning,
        stacklevel=4,
    )


def _fast_motion(
    data: bytes, start: int, first_line: int, channel_count: int, declared: int, path: str
) -> NDArray[np.float64] | None:
    """The motion values when the block is plainly well formed, else None (take the slow path).

    Never allocates from ``declared``: it is checked against the lines present first.
    """
    block = memoryview(data)[start:]
    if declared == 0 or channel_count == 0 or bytes(block).translate(None, _NUMBER_BYTES):
        return None  # letters (nan, inf, garbage) or odd bytes: let the analysis name them
    buf = np.frombuffer(block, dtype=np.uint8)
    newlines = np.flatnonzero(buf == 10)
    if newlines.size + 1 < declared:
        return None  # fewer lines than declared: the analysis reports it
    end = int(newlines[declared - 1]) + 1 if newlines.size >= declared else buf.size
    gaps = np.diff(np.flatnonzero(buf <= 32), prepend=-1, append=buf.size)  # only blanks are <= 32
    if gaps.size and int(gaps.max()) > _MAX_TOKEN + 1:
        return None  # an over-long number: the analysis rejects it
    tail = bytes(block[end:]).split(b"\n")
    extra = [k for k, line in enumerate(tail) if line.strip()]
    try:
        values = np.loadtxt(
            io.BytesIO(block[:end]), dtype=np.float64, comments=None, ndmin=2, max_rows=declared
        )
    except ValueError:
        return None
    if values.shape != (declared, channel_count) or not np.isfinite(values).all():
        return None
    if extra:  # whole extra lines after the declared frames: read the declared, warn
        if any(len(tail[k].split()) != channel_count for k in extra):
            return None  # let the analysis decide what a malformed extra line means
        _warn_extra(
            path,
            declared,
            declared + len(extra),
            first_line + declared + extra[0],
            first_line + declared + extra[-1],
        )
    return values


def parse_motion(
    data: bytes,
    start: int,
    first_line: int,
    channel_count: int,
    declared: int,
    frames_line: int,
    path: str,
) -> NDArray[np.float64]:
    """Motion values ``(declared, channel_count)`` from ``data[start:]``.

    Blank lines are skipped; every other line is one frame. Fewer frame lines than ``declared``
    is an error; more is an :class:`ArmaturaWarning` and only the first ``declared`` are read.
    """
    start = min(start, len(data))
    fast = _fast_motion(data, start, first_line, channel_count, declared, path)
    if fast is not None:
        return fast
    buf = np.frombuffer(data, dtype=np.uint8, offset=start)
    tokens = _Tokens(buf, first_line, path)
    data_lines = np.flatnonzero(tokens.counts)
    present = int(data_lines.size)
    if channel_count == 0:
        if present:
            line = int(data_lines[0])
            raise tokens.error(
                f"expected no motion values (the hierarchy has no channels), got "
                f"{int(tokens.counts[line])}",
                line,
            )
        return np.empty((declared, 0))
    used = min(declared, present)
    _check_lines(tokens, data_lines[:used], channel_count, declared)
    if present < declared:
        where = "no lines" if not present else f"only {present} lines"
        raise ParseError(
            path,
            f"Frames: declares {declared} frames, but {where} of motion data follow",
            line=frames_line,
        )
    if present > declared:
        _warn_extra(
            path,
            declared,
            present,
            first_line + int(data_lines[declared]),
            first_line + int(data_lines[-1]),
        )
    return _convert(tokens, used * channel_count).reshape(used, channel_count)
