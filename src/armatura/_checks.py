"""The one set of argument checks and array types of every package (the door where caller
input is validated): messages say which argument, what was expected and what came in.

Arrays: :data:`Float`, :func:`as_float`, :func:`finite`, :func:`as_quat`, :func:`as_vec3`,
:func:`broadcast`, :func:`check_out` (a numpy-style ``out=`` buffer). Numbers:
:func:`positive` (arguments), :func:`number` (values of a parsed JSON or TOML document,
named by their JSON pointer; :class:`PointerError`). Poses and figures:
:func:`check_positions`, :func:`check_parents`, :func:`check_names`. Pictures and files:
:func:`check_size`, :func:`check_suffix`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, SupportsFloat, TypeGuard

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura.errors import ValidationError

Float = NDArray[np.float64]


def as_float(x: ArrayLike, name: str, trailing: tuple[int, ...] = ()) -> Float:
    """``x`` as a float64 array whose last axes are ``trailing``; ValidationError otherwise."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(
            f"{name}: expected an array of numbers, got {type(x).__name__}"
        ) from exc
    n = len(trailing)
    if n and (arr.ndim < n or arr.shape[arr.ndim - n :] != trailing):
        want = "(..., " + ", ".join(str(t) for t in trailing) + ")"
        raise ValidationError(f"{name}: expected shape {want}, got {arr.shape}")
    return arr


def finite(x: ArrayLike, name: str, trailing: tuple[int, ...] = ()) -> Float:
    """:func:`as_float`, and every value finite; ValidationError naming ``name`` otherwise."""
    arr = as_float(x, name, trailing)
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    return arr


def as_quat(q: ArrayLike, name: str = "quat") -> Float:
    return as_float(q, name, (4,))


def as_vec3(v: ArrayLike, name: str = "vector") -> Float:
    return as_float(v, name, (3,))


def broadcast(name: str, *arrays: Any) -> tuple[int, ...]:
    """The broadcast batch shape of ``arrays`` (already without their element axes)."""
    try:
        return tuple(np.broadcast_shapes(*(np.shape(a) for a in arrays)))
    except ValueError as exc:
        shapes = ", ".join(str(np.shape(a)) for a in arrays)
        raise ValidationError(f"{name}: batch shapes do not broadcast: {shapes}") from exc


def check_out(
    out: object,
    shape: tuple[int, ...],
    dtype: Any,
    inputs: Sequence[np.ndarray | None],
    apart: str = "the inputs (it overlaps one)",
) -> None:
    """An ``out=`` buffer: an ndarray of ``shape`` and ``dtype``, C-contiguous, writeable and
    sharing no memory with any of ``inputs`` (``apart`` ends that message);
    ValidationError otherwise."""
    kind = np.dtype(dtype)
    if not isinstance(out, np.ndarray):
        raise ValidationError(f"out: expected a numpy array, got {type(out).__name__}")
    if out.shape != shape or out.dtype != kind:
        raise ValidationError(
            f"out: expected a {kind} array of shape {shape}, got {out.dtype} {out.shape}"
        )
    if not out.flags.c_contiguous or not out.flags.writeable:
        raise ValidationError("out: expected a C-contiguous, writeable array")
    if any(x is not None and np.may_share_memory(out, x) for x in inputs):
        raise ValidationError(f"out: expected an array apart from {apart}")


def _is_number(value: object) -> TypeGuard[SupportsFloat]:
    """A real number: Python or numpy, a 0-d numeric array too; not a bool."""
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return not isinstance(value, bool) and isinstance(value, int | float | np.integer | np.floating)


def positive(value: object, name: str, *, zero: bool = False) -> float:
    """``value`` as a finite float ``> 0`` (``>= 0`` with ``zero=True``); ValidationError
    naming ``name`` otherwise (a bool or a string is not a number)."""
    want = "a number >= 0" if zero else "a positive number"
    if not _is_number(value):
        raise ValidationError(f"{name}: expected {want}, got {value!r}")
    out = float(value)
    if not (math.isfinite(out) and (out >= 0.0 if zero else out > 0.0)):
        want = "a number >= 0" if zero else "a positive finite number"
        raise ValidationError(f"{name}: expected {want}, got {out}")
    return out


class PointerError(ValidationError):
    """A bad value in a parsed JSON or TOML document: ``str(err)`` is ``pointer: message``.

    Readers catch it and raise :class:`~armatura.errors.ParseError` naming the file, the
    ``pointer`` and the ``message``.
    """

    def __init__(self, pointer: str, message: str) -> None:
        super().__init__(f"{pointer}: {message}")
        self.pointer, self.message = pointer, message


def number(value: object, name: str, *, low: float | None = None, strict: bool = False) -> float:
    """A finite JSON or TOML number (not a bool) ``>= low`` (``> low`` when ``strict``) as a
    float; :class:`PointerError` with ``name`` (the value's JSON pointer) otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PointerError(name, f"expected a finite number, got {value!r}")
    try:
        out = float(value)
    except OverflowError:  # an integer too large for a float
        out = math.inf
    if not math.isfinite(out):
        raise PointerError(name, f"expected a finite number, got {value!r}")
    if low is not None and (value < low or (strict and value == low)):
        raise PointerError(
            name, f"expected a number {'>' if strict else '>='} {low:g}, got {value!r}"
        )
    return out


def sample_times(times: ArrayLike, values: Float, element: int) -> Float:
    """``times`` checked as one finite, strictly increasing time per sample (the first axis)
    of ``values``, whose last ``element`` axes are one element."""
    t = as_float(times, "times")
    if values.ndim < 1 + element or t.shape != values.shape[:1]:
        raise ValidationError(
            f"times: expected shape ({values.shape[0] if values.ndim else '?'},) (one per "
            f"sample of values {values.shape}), got {t.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError("times: expected finite, strictly increasing seconds")
    return t


def check_positions(positions: ArrayLike) -> Float:
    """Joint positions ``(F >= 1, J >= 1, 3)`` as finite float64."""
    try:
        arr = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        kind = type(positions).__name__
        raise ValidationError(f"positions: expected an array of numbers, got {kind}") from exc
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValidationError(f"positions: expected shape (F >= 1, J >= 1, 3), got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        frame, joint, _ = np.argwhere(bad)[0]
        value = arr[frame, joint].tolist()
        raise ValidationError(
            f"positions: expected finite values, got {value} at frame {frame}, joint {joint}"
        )
    return arr


def check_parents(parents: ArrayLike, joints: int) -> NDArray[np.int32]:
    """``parents (J,)`` integers with ``-1 <= parents[j] < j``."""
    arr = np.asarray(parents)
    if arr.dtype.kind not in "iu":
        raise ValidationError(f"parents: expected an integer array, got dtype {arr.dtype}")
    if arr.shape != (joints,):
        raise ValidationError(
            f"parents: expected shape ({joints},) to match positions' {joints} joints, "
            f"got {arr.shape}"
        )
    bad = np.flatnonzero((arr < -1) | (arr >= np.arange(joints)))
    if bad.size:
        j = int(bad[0])
        raise ValidationError(
            f"parents[{j}]: expected -1 or a joint index below {j}, got {int(arr[j])}"
        )
    return arr.astype(np.int32)


def check_size(size: Any) -> tuple[int, int]:
    """An image size ``(width, height)`` of integers in ``[8, 8192]``."""
    try:
        width, height = (int(v) for v in size)
        ok = (width, height) == tuple(size) and 8 <= width <= 8192 and 8 <= height <= 8192
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValidationError(f"size: expected (width, height) integers in [8, 8192], got {size!r}")
    return width, height


def check_names(names: Sequence[str] | None, joints: int) -> tuple[str, ...] | None:
    """``None`` or one string per joint."""
    if names is None:
        return None
    if (
        not isinstance(names, Sequence)
        or isinstance(names, str)
        or not all(isinstance(n, str) for n in names)
    ):
        raise ValidationError(f"names: expected a sequence of {joints} strings, got {names!r}")
    if len(names) != joints:
        raise ValidationError(f"names: expected {joints} names (one per joint), got {len(names)}")
    return tuple(names)


def check_suffix(
    path: str | os.PathLike[str] | None, suffixes: tuple[str, ...], flag: str
) -> Path | None:
    """``path`` as a Path (None stays None); ValidationError naming ``flag`` unless its suffix
    (any case) is one of ``suffixes``."""
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ValidationError(
            f"{flag} {p}: expected a {' or '.join(suffixes)} file, got {p.suffix!r}"
        )
    return p
