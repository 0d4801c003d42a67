"""Keyframe tracks: flat ``times (K,)`` and ``values (K, ...)``, as three.js and glTF store them.

A track knows its interpolation; what the values mean (a vector, a rotation, morph weights)
is the business of the clip channel that binds it.

Interpolations:

- ``step``: hold the previous key (glTF STEP).
- ``linear``: lerp, or slerp on the short arc for rotations (glTF LINEAR). With ``easing``
  (one name per segment, ``None`` for plain), the segment fraction goes through that easing
  curve first (:mod:`armatura.anim.curves.easing`).
- ``cubicspline``: glTF CUBICSPLINE, ``values (K, 3, ...)`` = in-tangent, value, out-tangent;
  tangents are time derivatives. Cubic Hermite, Catmull-Rom, cardinal and Kochanek-Bartels
  tracks are built as this (:mod:`armatura.anim.curves.tangents`).
- ``bezier``: Blender F-curve keys with 2-D handles ``handles (K, 2, 2, ...)``:
  ``handles[k, 0]`` is key ``k``'s left handle, ``handles[k, 1]`` its right one, each as
  ``(time, value)`` per component (:mod:`armatura.anim.curves.bezier`).
- ``rotation_spline``: a C1 quaternion spline through rotation keys (cumulative cubic form,
  :mod:`armatura.anim.curves.rotation_spline`); only for rotation channels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["Interpolation", "Track", "locate"]

Interpolation = Literal["step", "linear", "cubicspline", "bezier", "rotation_spline"]
INTERPOLATIONS: tuple[str, ...] = get_args(Interpolation)


@dataclass(frozen=True, slots=True)
class Track:
    """Keys at strictly increasing ``times (K,)`` (seconds) with ``values (K, ...)``.

    ``cubicspline`` (glTF) stores ``values (K, 3, ...)``: in-tangent, value, out-tangent per key.
    """

    times: Float
    values: Float
    interpolation: Interpolation = "linear"
    handles: Float | None = None
    easing: tuple[str | None, ...] | None = None

    def __post_init__(self) -> None:
        times = as_float(self.times, "times")
        values = as_float(self.values, "values")
        if times.ndim != 1 or times.size == 0:
            raise ValidationError(f"times: expected a non-empty 1-D array, got shape {times.shape}")
        if self.interpolation not in INTERPOLATIONS:
            raise ValidationError(
                f"interpolation: expected one of {', '.join(INTERPOLATIONS)}, "
                f"got {self.interpolation!r}"
            )
        if not np.all(np.isfinite(times)):
            k = int(np.flatnonzero(~np.isfinite(times))[0])
            raise ValidationError(f"times: key {k} is {float(times[k])}, expected a finite number")
        step = np.diff(times)
        if np.any(step <= 0):
            k = int(np.flatnonzero(step <= 0)[0]) + 1
            raise ValidationError(
                f"times: key {k} at {float(times[k])!r} s is not after key {k - 1} at "
                f"{float(times[k - 1])!r} s "
                "(times must be strictly increasing)"
            )
        if values.ndim == 0 or values.shape[0] != times.size:
            raise ValidationError(
                f"values: expected {times.size} keys along the first axis, got shape {values.shape}"
            )
        if self.interpolation == "cubicspline" and (values.ndim < 2 or values.shape[1] != 3):
            raise ValidationError(
                "values: cubicspline keys need shape (K, 3, ...) (in-tangent, value, out-tangent), "
                f"got {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            raise ValidationError("values: expected finite numbers, got NaN or inf")
        if self.interpolation == "rotation_spline" and values.shape[1:] != (4,):
            raise ValidationError(
                f"values: rotation_spline keys are quaternions (K, 4), got {values.shape}"
            )
        self._check_handles(times, values)
        self._check_easing(times)
        times.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    def _check_handles(self, times: Float, values: Float) -> None:
        if self.interpolation != "bezier":
            if self.handles is not None:
                raise ValidationError("handles: only bezier tracks take handles")
            return
        if self.handles is None:
            raise ValidationError(
                "handles: bezier tracks need handles (K, 2, 2, ...); "
                "armatura.anim.curves.bezier.auto_handles computes Blender's automatic ones"
            )
        handles = as_float(self.handles, "handles")
        want = (times.size, 2, 2, *values.shape[1:])
        if handles.shape != want:
            raise ValidationError(f"handles: expected shape {want}, got {handles.shape}")
        if not np.all(np.isfinite(handles)):
            raise ValidationError("handles: expected finite numbers, got NaN or inf")
        handles.setflags(write=False)
        object.__setattr__(self, "handles", handles)

    def _check_easing(self, times: Float) -> None:
        if self.easing is None:
            return
        from armatura.anim.curves.easing import EASINGS

        easing = tuple(self.easing)
        if self.interpolation != "linear":
            raise ValidationError("easing: only linear tracks take per-segment easing")
        if len(easing) != max(times.size - 1, 0):
            raise ValidationError(
                f"easing: expected one name (or None) per segment, {times.size - 1}, "
                f"got {len(easing)}"
            )
        for k, name in enumerate(easing):
            if name is not None and name.replace("-", "_") not in EASINGS:
                raise ValidationError(
                    f"easing: segment {k} has unknown easing {name!r}; expected one of "
                    f"{', '.join(EASINGS)}"
                )
        object.__setattr__(self, "easing", easing)

    @property
    def key_count(self) -> int:
        return int(self.times.size)

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    @property
    def element_shape(self) -> tuple[int, ...]:
        """Shape of one sampled value."""
        return tuple(
            self.values.shape[2:] if self.interpolation == "cubicspline" else self.values.shape[1:]
        )

    @property
    def key_values(self) -> Float:
        """The values at the keys (the middle entry of cubicspline triplets)."""
        return self.values[:, 1] if self.interpolation == "cubicspline" else self.values


def locate(times: Float, t: ArrayLike) -> tuple[np.ndarray, Float]:
    """Interval search: ``(k, alpha)`` with ``times[k] <= t < times[k + 1]`` and ``alpha`` the
    fraction through that interval; ``t`` is clamped to ``[times[0], times[-1]]``.

    One search serves every track that shares ``times``.
    """
    t = np.clip(as_float(t, "t"), times[0], times[-1])
    if times.size == 1:
        return np.zeros(t.shape, dtype=np.intp), np.zeros(t.shape)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    t0 = times[k]
    alpha = (t - t0) / (times[k + 1] - t0)
    return k, alpha
