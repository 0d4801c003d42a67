"""Tracking input: what a VR runtime reports for the headset and the two hand controllers.

A :class:`Trace` holds ``T`` samples of three devices, in the order of :data:`DEVICES`
(``head``, ``left``, ``right``): ``positions (T, 3, 3)`` in meters and ``rotations (T, 3, 4)``
(unit quaternions ``x, y, z, w``, the device's orientation in the world), world space with +Y up
and +Z forward (see ``docs/conventions.md``), at strictly increasing ``times (T,)`` in seconds.
``valid (T, 3)`` says which samples hold data: a controller that loses tracking, a headset
that froze, or a device with no sample at that time in a file is invalid there, and its
position and rotation may be anything (NaN by convention); they are never read.

:func:`resample` evaluates a trace at other times: positions are interpolated linearly and
rotations by slerp between the two samples around each time, times outside the trace hold the
first or last sample, and a result is valid only where every sample it is made of is valid.

The file formats live in :mod:`armatura.io.trace_files`; simulated traces derived from motion
capture in :mod:`armatura.vr.simulate`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import quat

__all__ = ["DEVICES", "Trace", "device_index", "evaluate", "resample"]

#: The tracked devices, in the order of the device axis.
DEVICES: tuple[str, str, str] = ("head", "left", "right")
_UNIT_TOLERANCE = 1e-6


def device_index(name: str) -> int:
    """The position of device ``name`` on the device axis; ValidationError if unknown."""
    if name not in DEVICES:
        raise ValidationError(f"device: expected one of {', '.join(DEVICES)}, got {name!r}")
    return DEVICES.index(name)


def _bool_array(valid: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    arr = np.asarray(valid)
    if arr.dtype != np.bool_:
        raise ValidationError(f"valid: expected a bool array, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValidationError(f"valid: expected shape {shape}, got {arr.shape}")
    return arr.copy()


@dataclass(frozen=True, slots=True)
class Trace:
    """Samples of the head, left and right devices (see the module docstring).

    Checked on construction: shapes, finite strictly increasing times, finite positions and
    rotations wherever ``valid``, unit quaternions (off by more than 1e-6: renormalized with an
    :class:`~armatura.errors.ArmaturaWarning`; zero: an error). The arrays are copies.
    """

    times: Float
    positions: Float
    rotations: Float
    valid: NDArray[np.bool_]

    def __post_init__(self) -> None:
        times = as_float(self.times, "times").copy()
        if times.ndim != 1 or times.size == 0:
            raise ValidationError(f"times: expected a non-empty 1-D array, got shape {times.shape}")
        count = times.size
        positions = as_float(self.positions, "positions", (3,)).copy()
        rotations = as_float(self.rotations, "rotations", (4,)).copy()
        for name, arr, width in (("positions", positions, 3), ("rotations", rotations, 4)):
            if arr.shape != (count, 3, width):
                raise ValidationError(
                    f"{name}: expected shape ({count}, 3, {width}) (times, devices, "
                    f"{'xyz' if width == 3 else 'xyzw'}), got {arr.shape}"
                )
        valid = _bool_array(self.valid, (count, 3))
        if not np.all(np.isfinite(times)):
            k = int(np.flatnonzero(~np.isfinite(times))[0])
            raise ValidationError(
                f"times: sample {k} is {float(times[k])}, expected a finite number"
            )
        step = np.diff(times)
        if np.any(step <= 0):
            k = int(np.flatnonzero(step <= 0)[0]) + 1
            raise ValidationError(
                f"times: sample {k} at {float(times[k])!r} s is not after sample {k - 1} at "
                f"{float(times[k - 1])!r} s (times must be strictly increasing)"
            )
        for name, arr in (("positions", positions), ("rotations", rotations)):
            bad = valid & ~np.all(np.isfinite(arr), axis=-1)
            if np.any(bad):
                k, d = (int(i) for i in np.argwhere(bad)[0])
                raise ValidationError(
                    f"{name}: sample {k} of {DEVICES[d]} is {arr[k, d].tolist()}, expected finite "
                    "numbers where valid"
                )
        norms = np.where(
            valid, np.linalg.norm(np.where(valid[..., None], rotations, 1.0), axis=-1), 1
        )
        if np.any(norms < 1e-12):
            k, d = (int(i) for i in np.argwhere(norms < 1e-12)[0])
            raise ValidationError(
                f"rotations: sample {k} of {DEVICES[d]} is a zero quaternion, expected a unit "
                "quaternion (x, y, z, w)"
            )
        off = np.abs(norms - 1.0) > _UNIT_TOLERANCE
        if np.any(off):
            k, d = (int(i) for i in np.argwhere(off)[0])
            warnings.warn(
                f"rotations: {int(off.sum())} quaternion(s) are not unit (sample {k} of "
                f"{DEVICES[d]} has norm {float(norms[k, d])!r}); renormalized",
                ArmaturaWarning,
                stacklevel=3,
            )
            rotations[off] = rotations[off] / norms[off][:, None]
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "rotations", rotations)
        object.__setattr__(self, "valid", valid)

    def __len__(self) -> int:
        return int(self.times.size)

    @property
    def frame_count(self) -> int:
        """The number of samples ``T``."""
        return int(self.times.size)

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.times[-1] - self.times[0])

    @property
    def fps(self) -> float:
        """The sample rate in Hz: one over the median interval between samples."""
        if self.times.size < 2:
            raise ValidationError("trace: a sample rate needs at least 2 samples, got 1")
        return float(1.0 / np.median(np.diff(self.times)))

    def device(self, name: str) -> tuple[Float, Float, NDArray[np.bool_]]:
        """``(positions (T, 3), rotations (T, 4), valid (T,))`` of device ``name``."""
        d = device_index(name)
        return self.positions[:, d], self.rotations[:, d], self.valid[:, d]


def evaluate(trace: Trace, times: ArrayLike) -> tuple[Float, Float, NDArray[np.bool_]]:
    """``(positions (N, 3, 3), rotations (N, 3, 4), valid (N, 3))`` of ``trace`` at any 1-D
    ``times`` (any order, repeats allowed), interpolated as :func:`resample` describes."""
    if not isinstance(trace, Trace):
        raise ValidationError(f"trace: expected a Trace, got {type(trace).__name__}")
    t = as_float(times, "times")
    if t.ndim != 1:
        raise ValidationError(f"times: expected a 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValidationError("times: expected finite numbers, got NaN or infinity")
    source = trace.times
    if source.size == 1:
        lower = np.zeros(t.size, dtype=np.intp)
        upper = lower
        weight = np.zeros(t.size)
    else:
        lower = np.clip(np.searchsorted(source, t, side="right") - 1, 0, source.size - 2)
        upper = lower + 1
        weight = np.clip((t - source[lower]) / (source[upper] - source[lower]), 0.0, 1.0)
    w = weight[:, None]
    at_lower, at_upper = w == 0.0, w == 1.0
    valid = np.where(
        at_lower,
        trace.valid[lower],
        np.where(at_upper, trace.valid[upper], trace.valid[lower] & trace.valid[upper]),
    )
    # invalid samples may hold NaN: replace them before interpolating, mask the result after
    p = np.where(trace.valid[..., None], trace.positions, 0.0)
    q = np.where(trace.valid[..., None], trace.rotations, quat.identity())
    a, b = at_lower[..., None], at_upper[..., None]
    positions = np.where(
        a, p[lower], np.where(b, p[upper], p[lower] + w[..., None] * (p[upper] - p[lower]))
    )
    rotations = np.where(a, q[lower], np.where(b, q[upper], quat.slerp(q[lower], q[upper], w)))
    positions[~valid] = np.nan
    rotations[~valid] = np.nan
    return positions, rotations, valid


def resample(trace: Trace, times: ArrayLike) -> Trace:
    """``trace`` evaluated at strictly increasing ``times`` (see the module docstring).

    Between samples ``k`` and ``k + 1`` positions are lerped and rotations slerped (short
    arc); the result is valid where both are valid, or where the time falls exactly on a valid
    sample. Before the first sample and after the last, the end samples are held. Invalid
    results are NaN.
    """
    positions, rotations, valid = evaluate(trace, times)
    return Trace(as_float(times, "times"), positions, rotations, valid)
