"""VR tracking traces on disk: the CSV and JSON forms of :class:`~armatura.vr.trace.Trace`.

Both forms hold one record per device sample; the suffix (``.csv`` / ``.json``) decides which.

- **CSV**: a header line that is exactly ``time,device,x,y,z,qx,qy,qz,qw`` or
  ``time,device,x,y,z,qx,qy,qz,qw,valid``, then one row per sample: time in seconds, the
  device (``head``, ``left`` or ``right``), the position in meters (world space, +Y up) and the
  orientation as a unit quaternion ``x, y, z, w``. ``valid`` is ``1`` / ``0`` / ``true`` /
  ``false`` (any case); without the column every row is valid. In a row with ``valid`` 0 the
  seven numbers may be empty or ``nan`` (they are ignored). Spaces around fields and blank
  lines are allowed; quoting is not (no field needs it).
- **JSON**: ``{"format": "armatura-trace", "version": 1, "samples": [{"time": s, "device":
  "head", "position": [x, y, z], "rotation": [x, y, z, w], "valid": true}, ...]}``;
  ``valid`` defaults to true, and an invalid sample may give ``null`` (or nothing) for its
  position and rotation. Other keys are ignored.

The devices need not be sampled together: the trace's times are the union of every sample
time (exact values as written), and a device with no sample at one of those times is invalid
there. Per device the times must increase strictly in file order. Errors are
:class:`~armatura.errors.ParseError` with ``file:line:col`` (CSV) or a JSON pointer
(``/samples/3/rotation``): undecodable bytes, NUL characters, an empty file, a wrong header, a
wrong field count, an unknown device, a field that is not a number (or NaN / infinite in a
valid row), a position farther than ``armatura.limits.MAX_COORDINATE`` (1,000 km) from the
origin on any axis, a zero quaternion, a duplicate or out-of-order sample. A quaternion that
is not of unit length is renormalized by :class:`~armatura.vr.trace.Trace` with a warning.

:func:`write_trace` writes every sample of every device (invalid ones with empty numbers or
``null``), numbers in ``repr`` precision, atomically; a write-read round trip is exact.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from armatura.errors import ParseError, ValidationError
from armatura.io.bvh.tokens import NUMBER, show
from armatura.io.files import decode_text, parse_json, read_bytes, split_fields, write_bytes
from armatura.limits import MAX_COORDINATE
from armatura.vr.trace import DEVICES, Trace

__all__ = ["read_trace", "write_trace"]

_COLUMNS = ("time", "device", "x", "y", "z", "qx", "qy", "qz", "qw")
_HEADER = ",".join(_COLUMNS)
_VALID = {"1": True, "0": False, "true": True, "false": False}
_FORMAT = "armatura-trace"


def _text(data: bytes, path: str) -> str:
    return decode_text(data, path, f"a trace (CSV header {_HEADER},valid)")


class _Samples:
    """Samples as read, in file order, with where each came from (for the messages)."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.devices: list[int] = []
        self.values: list[list[float]] = []  # 7 numbers: position then rotation
        self.valid: list[bool] = []
        self.where: list[Any] = []  # the place of each sample's time, for fail()

    def add(self, time: float, device: int, values: list[float], valid: bool, where: Any) -> None:
        self.times.append(time)
        self.devices.append(device)
        self.values.append(values)
        self.valid.append(valid)
        self.where.append(where)

    def trace(self, fail: Callable[[Any, str], ParseError], empty: Any) -> Trace:
        """Check the order per device and build the Trace on the union of the times."""
        if not self.times:
            raise fail(empty, "no samples")
        times = np.array(self.times)
        devices = np.array(self.devices, dtype=np.intp)
        for d, name in enumerate(DEVICES):
            rows = np.flatnonzero(devices == d)
            step = np.diff(times[rows])
            bad = np.flatnonzero(step <= 0)
            if bad.size:
                k, previous = int(rows[bad[0] + 1]), int(rows[bad[0]])
                if step[bad[0]] == 0:
                    message = f"duplicate sample of {name} at time {float(times[k])!r} s"
                else:
                    message = (
                        f"{name} sample at {float(times[k])!r} s comes after its sample at "
                        f"{float(times[previous])!r} s (times must increase per device)"
                    )
                raise fail(self.where[k], message)
        union = np.unique(times)
        frame = np.searchsorted(union, times)
        values = np.full((union.size, 3, 7), np.nan)
        valid = np.zeros((union.size, 3), dtype=bool)
        flags = np.array(self.valid, dtype=bool)
        values[frame, devices] = np.array(self.values, dtype=np.float64).reshape(-1, 7)
        valid[frame, devices] = flags
        values[~valid] = np.nan
        return Trace(union, values[..., :3], values[..., 3:], valid)


def _check_rotation(values: list[float], valid: bool) -> bool:
    """False when a valid sample's rotation is the zero quaternion."""
    return not valid or math.hypot(*values[3:]) > 1e-12


def _read_csv(path: str, text: str) -> Trace:
    def fail(where: tuple[int, int], message: str) -> ParseError:
        return ParseError(path, message, line=where[0], col=where[1])

    lines = text.split("\n")
    header = [f.strip() for f in lines[0].rstrip("\r").split(",")]
    with_valid = header == [*_COLUMNS, "valid"]
    if header != list(_COLUMNS) and not with_valid:
        expected = [*_COLUMNS, "valid"]
        k = next((i for i, (a, b) in enumerate(zip(header, expected, strict=False)) if a != b), 0)
        col = sum(len(f) + 1 for f in lines[0].split(",")[:k]) + 1
        raise fail(
            (1, col),
            f"expected the header {_HEADER} (optionally ,valid), got {show(lines[0].strip(), 80)}",
        )
    width = len(header)
    samples = _Samples()
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.rstrip("\r")
        if not line.strip():
            continue
        fields = split_fields(line)
        if len(fields) != width:
            col = fields[width][1] if len(fields) > width else len(line) + 1
            raise fail(
                (number, col),
                f"expected {width} comma-separated fields ({','.join(header)}), got {len(fields)}",
            )
        valid = True
        if with_valid:
            flag, col = fields[9]
            if flag.lower() not in _VALID:
                raise fail((number, col), f"valid: expected 1, 0, true or false, got {show(flag)}")
            valid = _VALID[flag.lower()]
        time_text, time_col = fields[0]
        if not NUMBER.fullmatch(time_text) or not math.isfinite(float(time_text)):
            raise fail(
                (number, time_col), f"time: expected a number of seconds, got {show(time_text)}"
            )
        device, col = fields[1]
        if device not in DEVICES:
            raise fail((number, col), f"device: expected head, left or right, got {show(device)}")
        values = []
        for (field, col), name in zip(fields[2:9], _COLUMNS[2:], strict=True):
            if NUMBER.fullmatch(field) and math.isfinite(float(field)):
                values.append(float(field))
                if len(values) <= 3 and abs(values[-1]) > MAX_COORDINATE:
                    raise fail((number, col), f"{name}: {_far(values[-1])}")
            elif not valid and (field == "" or field.lower() == "nan"):
                values.append(math.nan)
            else:
                kind = "a finite number" if valid else "a number, nan or nothing"
                raise fail(
                    (number, col), f"{name}: expected {kind}, got {show(field) or 'nothing'}"
                )
        if not _check_rotation(values, valid):
            raise fail((number, fields[5][1]), "qx,qy,qz,qw: zero quaternion, expected a unit one")
        samples.add(float(time_text), DEVICES.index(device), values, valid, (number, time_col))
    return samples.trace(fail, (len(lines), 1))


def _far(value: float) -> str:
    return (
        f"expected a coordinate within {MAX_COORDINATE:,.0f} m (armatura.limits.MAX_COORDINATE), "
        f"got {value:g}"
    )


def _number(value: Any) -> TypeGuard[int | float]:
    """A finite JSON number (not a bool; an integer too large for a float is not finite)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _read_json(path: str, text: str) -> Trace:
    def fail(pointer: str, message: str) -> ParseError:
        return ParseError(path, message, pointer=pointer or "/")

    doc = parse_json(text, path)
    if not isinstance(doc, dict):
        raise fail("", f'expected an object with "format": "{_FORMAT}", got {type(doc).__name__}')
    if doc.get("format") != _FORMAT:
        raise fail("/format", f"expected {_FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("version") != 1 or isinstance(doc.get("version"), bool):
        raise fail("/version", f"expected version 1, got {doc.get('version')!r}")
    entries = doc.get("samples")
    if not isinstance(entries, list):
        raise fail("/samples", f"expected an array of samples, got {type(entries).__name__}")
    samples = _Samples()
    for k, entry in enumerate(entries):
        at = f"/samples/{k}"
        if not isinstance(entry, dict):
            raise fail(at, f"expected an object, got {type(entry).__name__}")
        valid = entry.get("valid", True)
        if not isinstance(valid, bool):
            raise fail(f"{at}/valid", f"expected true or false, got {valid!r}")
        time = entry.get("time")
        if not _number(time):
            raise fail(f"{at}/time", f"expected a finite number of seconds, got {time!r}")
        device = entry.get("device")
        if device not in DEVICES:
            raise fail(f"{at}/device", f"expected 'head', 'left' or 'right', got {device!r}")
        values: list[float] = []
        for key, size in (("position", 3), ("rotation", 4)):
            value = entry.get(key)
            if value is None and not valid:
                values.extend([math.nan] * size)
                continue
            if not isinstance(value, list) or len(value) != size:
                raise fail(f"{at}/{key}", f"expected an array of {size} numbers, got {value!r}")
            for i, v in enumerate(value):
                if not _number(v):
                    raise fail(f"{at}/{key}/{i}", f"expected a finite number, got {v!r}")
                if key == "position" and abs(float(v)) > MAX_COORDINATE:
                    raise fail(f"{at}/{key}/{i}", _far(float(v)))
            values.extend(float(v) for v in value)
        if not _check_rotation(values, valid):
            raise fail(f"{at}/rotation", "zero quaternion, expected a unit one")
        samples.add(float(time), DEVICES.index(device), values, valid, f"{at}/time")
    return samples.trace(fail, "/samples")


def read_trace(path: str | os.PathLike[str]) -> Trace:
    """The trace in a ``.csv`` or ``.json`` file (see the module docstring)."""
    name = os.fspath(path)
    suffix = Path(name).suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ParseError(name, f"expected a .csv or .json trace file, got suffix {suffix!r}")
    text = _text(read_bytes(path, "a trace file"), name)
    return _read_csv(name, text) if suffix == ".csv" else _read_json(name, text)


def _rows(trace: Trace) -> list[tuple[float, str, list[float] | None]]:
    """``(time, device, 7 numbers or None when invalid)`` in time then device order."""
    values = np.concatenate([trace.positions, trace.rotations], axis=-1).tolist()
    flags = trace.valid.tolist()
    return [
        (t, name, values[k][d] if flags[k][d] else None)
        for k, t in enumerate(trace.times.tolist())
        for d, name in enumerate(DEVICES)
    ]


def write_trace(path: str | os.PathLike[str], trace: Trace) -> Path:
    """Write ``trace`` as CSV or JSON (by suffix) atomically; returns the path."""
    if not isinstance(trace, Trace):
        raise ValidationError(f"trace: expected a Trace, got {type(trace).__name__}")
    suffix = Path(os.fspath(path)).suffix.lower()
    if suffix == ".csv":
        lines = [f"{_HEADER},valid"]
        for t, device, numbers in _rows(trace):
            body = ",".join(repr(v) for v in numbers) if numbers else ",,,,,,"
            lines.append(f"{t!r},{device},{body},{1 if numbers else 0}")
        return write_bytes(path, ("\n".join(lines) + "\n").encode("utf-8"))
    if suffix == ".json":
        samples = [
            {
                "time": t,
                "device": device,
                "position": numbers[:3] if numbers else None,
                "rotation": numbers[3:] if numbers else None,
                "valid": numbers is not None,
            }
            for t, device, numbers in _rows(trace)
        ]
        doc = {"format": _FORMAT, "version": 1, "samples": samples}
        body = json.dumps(doc, indent=None, separators=(",", ":"), allow_nan=False)
        body = body.replace('},{"time"', '},\n{"time"')
        return write_bytes(path, (body + "\n").encode("utf-8"))
    raise ValidationError(f"path: expected a .csv or .json file name, got {os.fspath(path)!r}")
