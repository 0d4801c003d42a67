"""Phoneme and mouth-shape timing files: JSON, Rhubarb Lip Sync TSV and Praat TextGrid.

:func:`read_timings` reads any of them into :class:`~armatura.face.timings.Timings`, chosen by
suffix (``.json``; ``.tsv`` / ``.txt``; ``.TextGrid``) or, for other names, by content:

- **JSON**: an array of ``{"phoneme" | "label": str, "start": s, "end": s}`` objects, or that
  array under ``"phonemes"`` (with an optional ``"alphabet"``: ``"arpabet"`` or
  ``"rhubarb"``); entries that carry only a ``"word"`` are skipped. Rhubarb's JSON export
  (``{"metadata": {...}, "mouthCues": [{"start", "end", "value"}]}``) reads as the
  ``"rhubarb"`` alphabet. Errors name the JSON pointer (``/phonemes/3/start``).
- **Rhubarb TSV** (its default ``tsv`` output): one ``time<TAB>shape`` line per mouth cue, each
  lasting until the next cue starts. Rhubarb closes the file with a cue (normally ``X``) at the
  end of the recording; that last cue has zero duration here (start == end), so the timings end
  where Rhubarb says the sound ends. Errors name line and column.
- **Praat TextGrid**, long and short text formats (UTF-8 or Praat's UTF-16). Following Praat's
  own reader, only numbers, ``"strings"`` (``""`` escapes a quote) and ``<flags>`` count; the
  ``name =`` labels, ``[n]`` indices and ``!`` comments between them are skipped, so both
  formats read with one grammar. The tier used is the ``tier=`` argument, else the first
  IntervalTier named ``phones`` / ``phonemes`` / ``phone`` (what the Montreal Forced Aligner and
  Gentle-derived grids write), else the first IntervalTier. Empty texts are silence. Every
  count is checked against the values present before anything is allocated.

Every time must be finite and at most :data:`armatura.limits.MAX_DURATION` (a day), so no
file can ask a frame grid for more than a day of frames; a JSON document is held to the
nesting, string and integer limits of :func:`armatura.limits.check_document`.

Labels are normalized by :class:`Timings` (``AH0`` -> ``AH``, ``sp`` / ``spn`` / ``""`` ->
``sil``) and must then be ARPAbet phonemes or ``sil`` (Rhubarb: ``A``-``H``, ``X``). Broken
files raise :class:`~armatura.errors.ParseError`; :func:`write_timings_json` writes the JSON
form atomically (Rhubarb's ``mouthCues`` layout for the rhubarb alphabet) with ``repr``
precision, so a write-read round trip is exact.

Sources: Praat's TextGrid file formats (praat.org, ``TextGrid file formats``), Rhubarb Lip Sync's
README (output formats), Montreal Forced Aligner's TextGrid output (tiers ``words``, ``phones``).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from armatura.errors import ParseError, ValidationError
from armatura.face.timings import SILENCE, Alphabet, Timings, normalize_label
from armatura.face.visemes import ARPABET, VISEME_SETS
from armatura.io.files import decode_text, parse_json, read_bytes, write_bytes
from armatura.limits import MAX_DURATION, check_document, check_file_size

__all__ = ["read_timings", "write_timings_json"]

_PHONE_TIERS = ("phones", "phonemes", "phone")
_KNOWN = {"arpabet": {*ARPABET, SILENCE}, "rhubarb": set(VISEME_SETS["rhubarb"])}
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_TOKEN = re.compile(
    rf'(?P<str>"(?:[^"]|"")*")|(?P<flag><\w+>)|(?P<num>{_NUMBER})|\[[^\]\n]*\]|![^\n]*'
    r'|[A-Za-z_][\w?]*|"'
)


def _too_late(seconds: float) -> str | None:
    """Why the time ``seconds`` is refused (past :data:`~armatura.limits.MAX_DURATION`)."""
    if abs(seconds) <= MAX_DURATION:
        return None
    return (f"time {seconds:g} s is past the limit of {MAX_DURATION:,.0f} s "
            "(armatura.limits.MAX_DURATION)")  # fmt: skip


def _text(data: bytes, path: str) -> str:
    return decode_text(data, path, "phoneme timings")


def _finish(rows: list[tuple[str, float, float, Any]], alphabet: Alphabet, fail: Any) -> Timings:
    """Check labels and order (``fail(where, message)`` builds the error), build Timings."""
    previous_end = 0.0
    labels = []
    for label, start, end, where in rows:
        canonical = normalize_label(label, alphabet)
        if canonical not in _KNOWN[alphabet]:
            kind = "an ARPAbet phoneme or silence" if alphabet == "arpabet" else "A-H or X"
            raise fail(where, f"expected {kind}, got {label!r}")
        if start < 0:
            raise fail(where, f"negative start time {start!r}")
        late = _too_late(start) or _too_late(end)
        if late:
            raise fail(where, late)
        if end < start:
            raise fail(where, f"ends at {end!r} s before it starts at {start!r} s")
        if start < previous_end - 1e-9:
            raise fail(where, f"starts at {start!r} s, before the previous interval ends at "
                       f"{previous_end!r} s (overlapping or out of order)")  # fmt: skip
        previous_end = end
        labels.append(canonical)
    starts = np.array([r[1] for r in rows], dtype=np.float64)
    ends = np.array([r[2] for r in rows], dtype=np.float64)
    return Timings(tuple(labels), starts, ends, alphabet)


def _read_json(path: str, text: str) -> Timings:
    doc = parse_json(text, path)
    check_document(doc, path)

    def fail(pointer: str, message: str) -> ParseError:
        return ParseError(path, message, pointer=pointer or "/")

    alphabet: Alphabet = "arpabet"
    keys: tuple[str, ...] = ("phoneme", "label")
    if isinstance(doc, list):
        entries, at = doc, ""
    elif isinstance(doc, dict) and "mouthCues" in doc:
        entries, at, alphabet, keys = doc["mouthCues"], "/mouthCues", "rhubarb", ("value",)
    elif isinstance(doc, dict) and "phonemes" in doc:
        entries, at = doc["phonemes"], "/phonemes"
        alphabet = doc.get("alphabet", "arpabet")
        if alphabet not in ("arpabet", "rhubarb"):
            raise fail("/alphabet", f"expected 'arpabet' or 'rhubarb', got {alphabet!r}")
    else:
        raise fail("", 'expected an array of intervals or an object with "phonemes" or "mouthCues"')
    if not isinstance(entries, list):
        raise fail(at, "expected an array of intervals")
    rows: list[tuple[str, float, float, Any]] = []
    for k, entry in enumerate(entries):
        where = f"{at}/{k}"
        if not isinstance(entry, dict):
            raise fail(where, f"expected an object, got {type(entry).__name__}")
        key = next((name for name in keys if name in entry), None)
        if key is None:
            if "word" in entry:
                continue
            raise fail(where, f"missing field {keys[0]!r}")
        if not isinstance(entry[key], str):
            raise fail(f"{where}/{key}", f"expected a string, got {entry[key]!r}")
        times = []
        for name in ("start", "end"):
            if name not in entry:
                raise fail(where, f"missing field {name!r}")
            value = entry[name]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise fail(f"{where}/{name}", f"expected a number of seconds, got {value!r}")
            if not math.isfinite(value):
                raise fail(f"{where}/{name}", f"expected a finite number, got {value!r}")
            late = _too_late(float(value))
            if late:
                raise fail(f"{where}/{name}", late)
            times.append(float(value))
        rows.append((entry[key], times[0], times[1], f"{where}/start"))
    return _finish(rows, alphabet, fail)


def _read_tsv(path: str, text: str) -> Timings:
    def fail(where: tuple[int, int], message: str) -> ParseError:
        return ParseError(path, message, line=where[0], col=where[1])

    cues: list[tuple[str, float, tuple[int, int]]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = [(m.group(), m.start() + 1) for m in re.finditer(r"\S+", line)]
        if not fields:
            continue
        if len(fields) != 2:
            col = fields[min(2, len(fields) - 1)][1]
            raise fail((number, col), f"expected 'time<TAB>mouth shape', got {line.strip()!r}")
        (time, tcol), (shape, scol) = fields
        if not re.fullmatch(_NUMBER, time) or not math.isfinite(float(time)):
            raise fail((number, tcol), f"expected a time in seconds, got {time!r}")
        late = _too_late(float(time))
        if late:
            raise fail((number, tcol), late)
        if cues and float(time) < cues[-1][1]:
            raise fail((number, tcol), f"time {time} s is before the previous cue at "
                       f"{cues[-1][1]!r} s (cues must be in time order)")  # fmt: skip
        cues.append((shape, float(time), (number, scol)))
    rows = [
        (shape, start, cues[k + 1][1] if k + 1 < len(cues) else start, where)
        for k, (shape, start, where) in enumerate(cues)
    ]
    return _finish(rows, "rhubarb", fail)


class _Praat:
    """The values of a Praat text file in order: ('num' | 'str' | 'flag', value, line)."""

    def __init__(self, path: str, text: str) -> None:
        self.path = path
        self.tokens: list[tuple[str, str, int]] = []
        line, pos = 1, 0
        for m in _TOKEN.finditer(text):
            line += text.count("\n", pos, m.start())
            pos = m.start()
            kind = m.lastgroup
            if m.group() == '"':
                raise ParseError(path, "unterminated string", line=line)
            if kind is not None:
                value = m.group()
                self.tokens.append(
                    (kind, value[1:-1].replace('""', '"') if kind == "str" else value, line)
                )
        self.index = 0
        self.last_line = line + text.count("\n", pos)

    def left(self) -> int:
        return len(self.tokens) - self.index

    def take(self, kind: str, what: str) -> tuple[str, int]:
        if self.index >= len(self.tokens):
            raise ParseError(
                self.path, f"unexpected end of file, expected {what}", line=self.last_line
            )
        got, value, line = self.tokens[self.index]
        if got != kind:
            raise ParseError(self.path, f"expected {what}, got {value!r}", line=line)
        self.index += 1
        return value, line

    def number(self, what: str) -> float:
        """A time in seconds: finite and within :data:`~armatura.limits.MAX_DURATION`."""
        text, line = self.take("num", what)
        value = float(text)
        if not math.isfinite(value):
            raise ParseError(self.path, f"{what}: expected a finite number, got {text}", line=line)
        late = _too_late(value)
        if late:
            raise ParseError(self.path, f"{what}: {late}", line=line)
        return value

    def count(self, what: str, per_item: int) -> int:
        value, line = self.take("num", what)
        if not re.fullmatch(r"\+?\d+", value):
            raise ParseError(self.path, f"expected a count for {what}, got {value}", line=line)
        if len(value.lstrip("+0")) > 18:  # more than any file holds; int() refuses 4,300 digits
            raise ParseError(self.path, f"{what}: a count of {len(value)} digits, but the file "
                             f"holds at most {self.left() // per_item}", line=line)  # fmt: skip
        n = int(value)
        if n * per_item > self.left():
            raise ParseError(self.path, f"{what} = {n}, but the file holds at most "
                             f"{self.left() // per_item}", line=line)  # fmt: skip
        return n


def _read_textgrid(path: str, text: str, tier: str | None) -> Timings:
    grid = _Praat(path, text)
    kind, line = grid.take("str", '"ooTextFile"')
    if kind == "ooBinaryFile" or kind != "ooTextFile":
        raise ParseError(path, f'expected File type = "ooTextFile", got {kind!r}', line=line)
    kind, line = grid.take("str", '"TextGrid"')
    if kind != "TextGrid":
        raise ParseError(path, f'expected Object class = "TextGrid", got {kind!r}', line=line)
    grid.number("the grid's xmin")
    grid.number("the grid's xmax")
    flag, line = grid.take("flag", "<exists> or <absent>")
    count = grid.count("the number of tiers", 5) if flag == "<exists>" else 0
    tiers: list[tuple[str, list[tuple[str, float, float, Any]]]] = []
    for _ in range(count):
        kind, line = grid.take("str", '"IntervalTier" or "TextTier"')
        name, _line = grid.take("str", "the tier's name")
        grid.number("the tier's xmin")
        grid.number("the tier's xmax")
        if kind == "IntervalTier":
            rows = []
            for _k in range(grid.count(f"intervals: size (tier {name!r})", 3)):
                start = grid.number("an interval's xmin")
                end = grid.number("an interval's xmax")
                label, at = grid.take("str", "an interval's text")
                rows.append((label, start, end, at))
            tiers.append((name, rows))
        elif kind == "TextTier":
            for _k in range(grid.count(f"points: size (tier {name!r})", 2)):
                grid.number("a point's time")
                grid.take("str", "a point's mark")
        else:
            raise ParseError(
                path, f'expected "IntervalTier" or "TextTier", got {kind!r}', line=line
            )
    names = [name for name, _rows in tiers]
    if tier is not None:
        chosen = [rows for name, rows in tiers if name == tier]
        if not chosen:
            raise ParseError(path, f"no IntervalTier named {tier!r} (interval tiers: {names})")
    else:
        chosen = [rows for name, rows in tiers if name.lower() in _PHONE_TIERS] or [
            r for _n, r in tiers
        ]
        if not chosen:
            raise ParseError(path, "no IntervalTier in the TextGrid")

    def fail(at: int, message: str) -> ParseError:
        return ParseError(path, message, line=at)

    return _finish(chosen[0], "arpabet", fail)


def read_timings(path: str | os.PathLike[str], *, tier: str | None = None) -> Timings:
    """The timings in a JSON, Rhubarb TSV or Praat TextGrid file (see the module docstring).

    ``tier`` names the TextGrid tier to read (default: the phone tier, else the first).
    """
    name = os.fspath(path)
    check_file_size(name)
    text = _text(read_bytes(path, "a phoneme timing file"), name)
    suffix = Path(name).suffix.lower()
    head = text.lstrip()[:200]
    if suffix == ".textgrid" or (suffix not in (".json", ".tsv", ".txt") and "ooTextFile" in head):
        return _read_textgrid(name, text, tier)
    if suffix == ".json" or (suffix not in (".tsv", ".txt") and head[:1] in "[{"):
        return _read_json(name, text)
    return _read_tsv(name, text)


def write_timings_json(path: str | os.PathLike[str], timings: Timings) -> Path:
    """Write ``timings`` as JSON atomically; ``{"alphabet", "phonemes": [{"phoneme", "start",
    "end"}]}`` for ARPAbet, Rhubarb's ``{"metadata", "mouthCues"}`` for mouth shapes."""
    if not isinstance(timings, Timings):
        raise ValidationError(f"timings: expected Timings, got {type(timings).__name__}")
    spans = zip(timings.labels, timings.starts.tolist(), timings.ends.tolist(), strict=True)
    if timings.alphabet == "rhubarb":
        cues = [{"start": s, "end": e, "value": v} for v, s, e in spans]
        doc: dict[str, Any] = {"metadata": {"duration": timings.duration}, "mouthCues": cues}
    else:
        rows = [{"phoneme": p, "start": s, "end": e} for p, s, e in spans]
        doc = {"alphabet": timings.alphabet, "phonemes": rows}
    body = json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False)
    return write_bytes(path, (body + "\n").encode("utf-8"))
