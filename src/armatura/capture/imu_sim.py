"""Simulated IMU readings of a moving headset: bias, noise, drift and magnetic disturbance.

:func:`head_motion` turns a captured head (orientations and positions at the capture's frames)
into the motion an IMU samples: resampled at ``rate`` Hz (orientations by slerp, positions
linearly) and, when ``duration`` is longer than the capture, played forward then backward
(ping-pong) until it is long enough, so the orientation never jumps (a loop would jump from the
last frame to the first). The linear acceleration is the second difference of the positions
(one-sided at the ends), smoothed by a Gaussian of ``smoothing`` s (capture noise
differentiated twice at 120 Hz would read metres per second squared). Played backward, a
motion has the same acceleration, so the accelerations ping-pong with it (the velocity's flip
at a turn is not in them: the accelerometer sees no impulse there).

:func:`simulate_imu` makes the readings (:mod:`armatura.capture.imu`) of that motion, with the
errors of :class:`ImuErrors`:

- gyro: the true body rate (``as_rotvec(q_k^-1 q_k+1) / dt``) plus a constant ``gyro_bias``,
  a bias random walk (``bias_drift`` rad/s per √s) and white noise (``gyro_noise`` rad/s std);
- accel: ``R^T (a - GRAVITY)`` plus white noise (``accel_noise`` m/s² std);
- magnet: ``R^T (field + disturbance)`` plus white noise (``magnet_noise`` µT std), where the
  disturbance (a world-fixed ``disturbance`` µT: a speaker, a steel desk) is present from
  ``disturbance_start`` to ``disturbance_end`` s.

Every noise is drawn from ``rng`` (a ``np.random.Generator``), independently per headset.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, positive
from armatura.capture.imu import GRAVITY, ImuReadings, _vector3, magnetic_field
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["ImuErrors", "head_motion", "simulate_imu"]


@dataclass(frozen=True, slots=True)
class ImuErrors:
    """The sensor errors :func:`simulate_imu` adds (see the module docstring). The defaults are
    a consumer MEMS IMU before calibration: 0.5-0.7 deg/s of gyro bias."""

    gyro_bias: Float = field(default_factory=lambda: np.array([0.012, -0.009, 0.007]))
    bias_drift: float = 2e-4
    gyro_noise: float = 0.005
    accel_noise: float = 0.05
    magnet_noise: float = 0.5
    disturbance: Float = field(default_factory=lambda: np.array([25.0, 0.0, 0.0]))
    disturbance_start: float = 30.0
    disturbance_end: float = 35.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gyro_bias", _vector3(self.gyro_bias, "gyro_bias"))
        object.__setattr__(self, "disturbance", _vector3(self.disturbance, "disturbance"))
        for name in ("bias_drift", "gyro_noise", "accel_noise", "magnet_noise"):
            object.__setattr__(self, name, positive(getattr(self, name), name, zero=True))
        for name in ("disturbance_start", "disturbance_end"):
            value = getattr(self, name)
            if not np.isfinite(float(value)):
                raise ValidationError(f"{name}: expected a finite number of seconds, got {value!r}")

    @classmethod
    def none(cls) -> ImuErrors:
        """A perfect IMU: no bias, no drift, no noise, no disturbance."""
        return cls(np.zeros(3), 0.0, 0.0, 0.0, 0.0, np.zeros(3))


def _smooth(values: Float, sigma_frames: float) -> Float:
    if sigma_frames <= 0:
        return values
    from scipy.ndimage import gaussian_filter1d

    return np.asarray(gaussian_filter1d(values, sigma_frames, axis=-2, mode="nearest"))


def head_motion(
    times: ArrayLike,
    rotations: ArrayLike,
    positions: ArrayLike,
    *,
    rate: float = 500.0,
    duration: float | None = None,
    smoothing: float = 0.05,
) -> tuple[Float, Float, Float]:
    """``(times (S,), rotations (S, 4), accelerations (S, 3))`` of a captured head moving at
    ``times (T,)`` with ``rotations (T, 4)`` and ``positions (T, 3)`` (meters, world), sampled
    at ``rate`` Hz over ``duration`` s (default: the capture's; longer: ping-pong)."""
    t = as_float(times, "times")
    q = quat.normalize(as_float(rotations, "rotations", (4,)))
    p = as_float(positions, "positions", (3,))
    if t.ndim != 1 or t.size < 3 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise ValidationError(f"times: expected 3 or more increasing seconds, got shape {t.shape}")
    if q.shape != (t.size, 4) or p.shape != (t.size, 3):
        raise ValidationError(
            f"rotations, positions: expected shapes ({t.size}, 4), ({t.size}, 3), got "
            f"{q.shape}, {p.shape}"
        )
    rate = positive(rate, "rate")
    span = float(t[-1] - t[0])
    length = span if duration is None else positive(duration, "duration")
    dt = float(np.median(np.diff(t)))
    accel = np.gradient(np.gradient(p, t, axis=0), t, axis=0)
    accel = _smooth(accel, positive(smoothing, "smoothing", zero=True) / dt)
    out = np.arange(int(np.floor(length * rate + 1e-9)) + 1) / rate
    phase = np.mod(out, 2.0 * span)
    local = t[0] + np.where(phase <= span, phase, 2.0 * span - phase)  # ping-pong
    k = np.clip(np.searchsorted(t, local, side="right") - 1, 0, t.size - 2)
    w = ((local - t[k]) / (t[k + 1] - t[k]))[:, None]
    rot = quat.slerp(q[k], q[k + 1], w[:, 0])
    acc = accel[k] * (1.0 - w) + accel[k + 1] * w
    return out, rot, acc


def simulate_imu(
    times: ArrayLike,
    rotations: ArrayLike,
    accelerations: ArrayLike | None = None,
    *,
    errors: ImuErrors | None = None,
    field_world: ArrayLike | None = None,
    rng: np.random.Generator | None = None,
) -> ImuReadings:
    """IMU readings of a device with orientations ``rotations (..., T, 4)`` and world linear
    accelerations ``accelerations (..., T, 3)`` (default: at rest) at ``times (T,)``.

    ``errors`` default to ``ImuErrors()``; ``field_world`` to :func:`magnetic_field`;
    ``rng`` to ``np.random.default_rng()``.
    """
    t = as_float(times, "times")
    q = quat.normalize(as_float(rotations, "rotations", (4,)))
    if t.ndim != 1 or t.size < 2 or q.ndim < 2 or q.shape[-2] != t.size:
        raise ValidationError(
            f"rotations: expected shape (..., {t.size if t.ndim == 1 else 'T'}, 4), got {q.shape}"
        )
    a = (
        np.zeros((*q.shape[:-1], 3))
        if accelerations is None
        else as_float(accelerations, "accelerations", (3,))
    )
    if a.shape != (*q.shape[:-1], 3):
        raise ValidationError(f"accelerations: expected shape {(*q.shape[:-1], 3)}, got {a.shape}")
    errors = ImuErrors() if errors is None else errors
    if not isinstance(errors, ImuErrors):
        raise ValidationError(f"errors: expected ImuErrors, got {type(errors).__name__}")
    world_field = magnetic_field() if field_world is None else _vector3(field_world, "field_world")
    rng = np.random.default_rng() if rng is None else rng
    dt = np.diff(t)
    rate = quat.as_rotvec(quat.multiply(quat.inverse(q[..., :-1, :]), q[..., 1:, :]))
    rate = rate / dt[:, None]
    rate = np.concatenate([rate, rate[..., -1:, :]], axis=-2)
    shape = rate.shape
    walk = rng.standard_normal(shape) * errors.bias_drift * np.sqrt(np.append(dt, dt[-1]))[:, None]
    bias = errors.gyro_bias + np.cumsum(walk, axis=-2) - walk
    gyro = rate + bias + rng.standard_normal(shape) * errors.gyro_noise
    inverse = quat.inverse(q)
    accel = quat.rotate(inverse, a - GRAVITY) + rng.standard_normal(shape) * errors.accel_noise
    on = (t >= errors.disturbance_start) & (t < errors.disturbance_end)
    world = world_field + on[:, None] * errors.disturbance
    magnet = quat.rotate(inverse, world) + rng.standard_normal(shape) * errors.magnet_noise
    return ImuReadings(t, gyro, accel, magnet)
