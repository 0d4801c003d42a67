"""IMU readings on disk: the ``imu.csv`` form of :class:`~armatura.capture.imu.ImuReadings`.

A header line that is exactly ``time,gx,gy,gz,ax,ay,az,mx,my,mz``, then one row per sample:
time in seconds (strictly increasing), the gyro in rad/s, the accelerometer's specific force in
m/s² and the magnetometer in µT, all in the device's body frame (``docs/capture.md``,
"Head-tracker fusion"). Spaces around fields and blank lines are allowed; quoting is not.
One headset per file.

Errors are :class:`~armatura.errors.ParseError` with ``file:line:col``: undecodable bytes, an
empty file, a wrong header, a wrong field count, a field that is not a finite number, a time
that does not increase, fewer than two samples, a value beyond ``armatura.limits
.MAX_COORDINATE``. :func:`write_imu` writes numbers in ``repr`` precision, atomically; a
write-read round trip is exact.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from armatura.capture.imu import ImuReadings
from armatura.errors import ParseError, ValidationError
from armatura.io.bvh.tokens import NUMBER, show
from armatura.io.files import decode_text, read_bytes, split_fields, write_bytes
from armatura.limits import MAX_COORDINATE

__all__ = ["read_imu", "write_imu"]

_COLUMNS = ("time", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz")
_HEADER = ",".join(_COLUMNS)


def read_imu(path: str | os.PathLike[str]) -> ImuReadings:
    """The readings in an ``imu.csv`` file (see the module docstring)."""
    name = os.fspath(path)
    text = decode_text(
        read_bytes(path, "an IMU file"), name, f"IMU readings (CSV header {_HEADER})"
    )
    lines = text.split("\n")
    header = [f.strip() for f in lines[0].rstrip("\r").split(",")]
    if header != list(_COLUMNS):
        k = next(
            (i for i, (a, b) in enumerate(zip(header, _COLUMNS, strict=False)) if a != b),
            min(len(header), len(_COLUMNS)),
        )
        col = sum(len(f) + 1 for f in lines[0].split(",")[:k]) + 1
        col = min(col, len(lines[0].rstrip("\r")) + 1)  # a missing column: past the end
        raise ParseError(
            name,
            f"expected the header {_HEADER}, got {show(lines[0].strip(), 80)}",
            line=1,
            col=col,
        )
    rows: list[list[float]] = []
    previous = -math.inf
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.rstrip("\r")
        if not line.strip():
            continue
        fields = split_fields(line)
        if len(fields) != len(_COLUMNS):
            col = fields[len(_COLUMNS)][1] if len(fields) > len(_COLUMNS) else len(line) + 1
            raise ParseError(
                name, f"expected {len(_COLUMNS)} comma-separated fields ({_HEADER}), got "
                f"{len(fields)}", line=number, col=col,
            )  # fmt: skip
        values = []
        for (field, col), column in zip(fields, _COLUMNS, strict=True):
            if not NUMBER.fullmatch(field) or not math.isfinite(float(field)):
                got = show(field) if field else "nothing"
                raise ParseError(
                    name, f"{column}: expected a finite number, got {got}",
                    line=number, col=col,
                )  # fmt: skip
            value = float(field)
            if abs(value) > MAX_COORDINATE:
                raise ParseError(
                    name, f"{column}: expected a value within {MAX_COORDINATE:g}, got {value:g}",
                    line=number, col=col,
                )  # fmt: skip
            values.append(value)
        if values[0] <= previous:
            raise ParseError(
                name, f"time: expected a time after {previous!r} s (times must increase), got "
                f"{values[0]!r}", line=number, col=fields[0][1],
            )  # fmt: skip
        previous = values[0]
        rows.append(values)
    if len(rows) < 2:
        raise ParseError(
            name, f"expected 2 or more samples, got {len(rows)}", line=len(lines), col=1
        )
    data = np.array(rows)
    return ImuReadings(data[:, 0], data[:, 1:4], data[:, 4:7], data[:, 7:10])


def write_imu(path: str | os.PathLike[str], readings: ImuReadings) -> Path:
    """Write one headset's ``readings`` (``(T, 3)`` arrays) as ``imu.csv``, atomically."""
    if not isinstance(readings, ImuReadings):
        raise ValidationError(f"readings: expected ImuReadings, got {type(readings).__name__}")
    if readings.gyro.ndim != 2:
        raise ValidationError(
            f"readings: expected one headset ((T, 3) arrays), got gyro {readings.gyro.shape}"
        )
    if Path(os.fspath(path)).suffix.lower() != ".csv":
        raise ValidationError(f"path: expected a .csv file name, got {os.fspath(path)!r}")
    table = np.column_stack([readings.times, readings.gyro, readings.accel, readings.magnet])
    lines = [_HEADER, *(",".join(repr(v) for v in row) for row in table.tolist())]
    return write_bytes(path, ("\n".join(lines) + "\n").encode("utf-8"))
