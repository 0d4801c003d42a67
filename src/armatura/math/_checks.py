"""Argument checks shared by the math modules (the door where caller input is validated)."""

from __future__ import annotations

from typing import Any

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
