"""IMU readings of a headset, and the world they measure (see ``docs/capture.md``, section
"Head-tracker fusion", and ``docs/conventions.md``).

An inertial measurement unit reports, in the **device's body frame**, three vectors per sample:

- ``gyro``: angular velocity in rad/s. Sample ``k`` is the mean rate over ``[t_k, t_k+1)`` (an
  IMU integrates between reads), so ``q_k+1 = q_k * exp(gyro_k * (t_k+1 - t_k))`` exactly for
  a perfect gyro (the last sample holds the rate before it).
- ``accel``: specific force in m/s², acceleration minus gravity, rotated into the body:
  ``R^T (a_world - GRAVITY)``; a resting device reads ``R^T (0, 9.81, 0)``, "up".
- ``magnet``: the magnetic field in microtesla, ``R^T field_world``.

The world is armatura's: +Y up, gravity :data:`GRAVITY` ``(0, -9.81, 0)`` m/s², magnetic north
along -Z. :func:`magnetic_field` is the Earth's field there for a stated inclination (the dip
below the horizon; 60 degrees and 50 µT by default, mid-latitude Europe). A device's
orientation ``q`` (x, y, z, w) is active: it turns body vectors into world vectors.

:class:`ImuReadings` holds ``times (T,)`` and the three ``(..., T, 3)`` arrays, the leading axes
being headsets (``N`` IMUs sampled at the same times are fused at once).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["FIELD_STRENGTH", "GRAVITY", "INCLINATION", "ImuReadings", "magnetic_field"]

#: Gravity in the world, m/s² (+Y up).
GRAVITY: Float = np.array([0.0, -9.81, 0.0])
#: Default magnetic inclination (dip below the horizon), radians.
INCLINATION = float(np.radians(60.0))
#: Default magnetic field strength, microtesla.
FIELD_STRENGTH = 50.0


def magnetic_field(inclination: float = INCLINATION, strength: float = FIELD_STRENGTH) -> Float:
    """The world magnetic field ``(3,)`` in µT: north along -Z, dipping ``inclination`` rad
    below the horizon (northern hemisphere: down), ``strength`` µT long."""
    i, s = float(inclination), float(strength)
    if not (np.isfinite(i) and -np.pi / 2 <= i <= np.pi / 2):
        raise ValidationError(
            f"inclination: expected radians in [-pi/2, pi/2], got {inclination!r}"
        )
    if not (np.isfinite(s) and s > 0):
        raise ValidationError(f"strength: expected a positive number of µT, got {strength!r}")
    return s * np.array([0.0, -np.sin(i), -np.cos(i)])


@dataclass(frozen=True, slots=True)
class ImuReadings:
    """``times (T,)`` s, strictly increasing; ``gyro``, ``accel``, ``magnet`` ``(..., T, 3)``
    (rad/s, m/s², µT) in the body frame, the same shape, finite. The arrays are copies."""

    times: Float
    gyro: Float
    accel: Float
    magnet: Float

    def __post_init__(self) -> None:
        times = as_float(self.times, "times").copy()
        if times.ndim != 1 or times.size < 2:
            raise ValidationError(
                f"times: expected a 1-D array of 2 or more, got shape {times.shape}"
            )
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValidationError("times: expected finite, strictly increasing seconds")
        object.__setattr__(self, "times", times)
        shape = None
        for name in ("gyro", "accel", "magnet"):
            arr = as_float(getattr(self, name), name, (3,)).copy()
            if arr.ndim < 2 or arr.shape[-2] != times.size:
                raise ValidationError(
                    f"{name}: expected shape (..., {times.size}, 3) (one row per time), "
                    f"got {arr.shape}"
                )
            if shape is not None and arr.shape != shape:
                raise ValidationError(f"{name}: expected shape {shape} (as gyro), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
            shape = arr.shape
            object.__setattr__(self, name, arr)

    @property
    def rate(self) -> float:
        """The mean sample rate, Hz."""
        return float((self.times.size - 1) / (self.times[-1] - self.times[0]))


def _vector3(value: ArrayLike, name: str) -> Float:
    arr = as_float(value, name)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValidationError(
            f"{name}: expected 3 finite numbers, got {np.asarray(value).tolist()}"
        )
    return arr.copy()
