"""Head-tracker sensor fusion after LaValle, Yershova, Katsev and Antonov (2014), "Head
Tracking for the Oculus Rift" (ICRA): the orientation of a headset from its IMU.

:func:`fuse` runs one complementary filter per headset, vectorized over headsets (the Python
loop is over time steps only: the filter is recursive). From sample ``k`` to ``k + 1``:

1. **Gyro integration.** ``q <- q * exp((gyro_k - bias) dt)``: the body rate, less the
   estimated bias, applied in the body frame (exact for a constant rate).
2. **Tilt correction.** The accelerometer turned into the world, ``u = q accel``, should point
   up (+Y) when the head is not accelerating. The rotation taking ``u`` to up, about the
   horizontal axis ``u x up`` by the angle between them, is the tilt error ``e_tilt``; a share
   ``tilt_gain * dt`` of it is applied in the world frame (``q <- exp(...) q``). A sample whose
   ``|accel|`` is off ``g`` by more than ``accel_gate`` (a share of g) is skipped.
3. **Yaw correction.** The magnetometer in the world, ``m = q magnet``, projected on the
   horizontal plane should point north (-Z); the rotation about +Y that takes it there is the
   yaw error, of which ``yaw_gain * dt`` is applied. Unlike the Rift (which learns reference
   points because its field is unknown), the field is known: :attr:`FusionSettings.field`, a
   stated inclination and strength. A sample whose strength is off by more than
   ``magnet_gate`` (a share) or whose inclination is off by more than ``inclination_gate`` rad
   is a disturbance and skipped, so a speaker next to the desk does not turn the view.
4. **Bias.** The error of steps 2 and 3, in the body frame, feeds the bias estimate as an
   integral term, ``bias <- bias - bias_gain * e_body * dt`` (Mahony et al. 2008): a constant
   gyro bias is learnt and removed, and what is left of the tilt and yaw error goes to zero.

The first orientation comes from the first accelerometer and magnetometer samples (TRIAD:
up from gravity, north from the field's horizontal part; the first sample whose accelerometer
passes the gate, carried back by the gyro) unless ``initial=`` gives it; for the
first ``settle`` seconds the tilt and yaw gains are ``boost`` times larger, so a start in
motion (a wrong first tilt) is corrected within a fraction of a second.

The defaults trade the two errors a complementary filter balances: a low tilt gain averages
the head's linear acceleration away (what the accelerometer reads besides gravity; a walk's
head bobs at 1-3 m/s²), a high one follows the gyro's bias and drift. With the bias learnt,
0.3/s was best on the shared captures.

:func:`predict` looks ahead by a latency ``dt``: ``q * exp(rate dt)``, the bias-corrected
rate held constant (the Rift's constant-rate prediction), so what is rendered ``dt`` later
matches where the head is then. :func:`latency_error` measures the angle between an estimate at
``t`` and the true orientation at ``t + latency``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, positive
from armatura.capture.imu import GRAVITY, ImuReadings, _vector3, magnetic_field
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = [
    "Fusion", "FusionSettings", "fuse", "initial_orientation", "latency_error", "predict",
]  # fmt: skip

_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True, slots=True)
class FusionSettings:
    """Gains (1/s; ``bias_gain`` 1/s²) and gates of :func:`fuse` (see the module docstring);
    ``field`` the world magnetic field in µT (default :func:`magnetic_field`)."""

    tilt_gain: float = 0.3
    yaw_gain: float = 0.3
    bias_gain: float = 0.1
    accel_gate: float = 0.2
    magnet_gate: float = 0.1
    inclination_gate: float = float(np.radians(5.0))
    settle: float = 1.0
    boost: float = 10.0
    field: Float = field(default_factory=magnetic_field)

    def __post_init__(self) -> None:
        for name in ("tilt_gain", "yaw_gain", "bias_gain", "accel_gate", "magnet_gate",
                     "inclination_gate", "settle", "boost"):  # fmt: skip
            object.__setattr__(self, name, positive(getattr(self, name), name, zero=True))
        value = _vector3(self.field, "field")
        if np.hypot(value[0], value[2]) < 1e-9:
            raise ValidationError(
                f"field: expected a field with a horizontal part, got {value.tolist()}"
            )
        object.__setattr__(self, "field", value)


@dataclass(frozen=True, slots=True)
class Fusion:
    """What :func:`fuse` estimated at each sample: ``rotations (..., T, 4)``, the
    bias-corrected body ``rates (..., T, 3)`` rad/s, the gyro ``bias (..., T, 3)``, and
    whether the tilt and yaw corrections were applied (``tilt``, ``yaw``: ``(..., T)`` bool)."""

    times: Float
    rotations: Float
    rates: Float
    bias: Float
    tilt: np.ndarray
    yaw: np.ndarray


def _unit(v: Float) -> Float:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))
    return v / np.maximum(n, 1e-300)[..., None]


def initial_orientation(accel: ArrayLike, magnet: ArrayLike) -> Float:
    """The orientation ``(..., 4)`` whose up is the specific force ``accel (..., 3)`` and whose
    north (-Z) is the horizontal part of ``magnet (..., 3)`` (TRIAD)."""
    a = as_float(accel, "accel", (3,))
    m = as_float(magnet, "magnet", (3,))
    up = _unit(a)
    back = -(m - np.einsum("...i,...i->...", m, up)[..., None] * up)  # +Z is south
    back = _unit(back)
    right = np.cross(up, back)
    rows = np.stack(np.broadcast_arrays(right, up, back), axis=-2)  # R^T's columns = R's rows
    return quat.from_matrix(rows)


def _first_orientation(readings: ImuReadings, tilt_ok: np.ndarray, settle: float) -> Float:
    """TRIAD at each headset's first sample within ``settle`` s whose accelerometer reads
    about g (the first sample when none does), carried back to the first time by the gyro."""
    times = readings.times
    count = max(1, int(np.searchsorted(times, times[0] + settle, side="right")))
    good = tilt_ok[..., :count]
    first = np.where(good.any(axis=-1), np.argmax(good, axis=-1), 0)
    pick = first[..., None, None]
    accel = np.take_along_axis(readings.accel, pick, axis=-2)[..., 0, :]
    magnet = np.take_along_axis(readings.magnet, pick, axis=-2)[..., 0, :]
    at = initial_orientation(accel, magnet)
    turned = quat.identity(first.shape)  # the body's turn from the first sample to `first`
    dts = np.diff(times)
    for k in range(int(first.max(initial=0))):
        step = quat.multiply(turned, quat.from_rotvec(readings.gyro[..., k, :] * dts[k]))
        turned = np.where((k < first)[..., None], step, turned)
    return quat.normalize(quat.multiply(at, quat.conjugate(turned)))


def _yaw_error(m_world: Float, north: Float) -> Float:
    """The angle about +Y turning the horizontal part of ``m_world`` onto ``north`` (unit)."""
    cross_y = m_world[..., 2] * north[0] - m_world[..., 0] * north[2]
    dot = m_world[..., 0] * north[0] + m_world[..., 2] * north[2]
    return np.arctan2(cross_y, dot)


def fuse(
    readings: ImuReadings,
    *,
    settings: FusionSettings | None = None,
    initial: ArrayLike | None = None,
    initial_bias: ArrayLike | None = None,
    reference: bool = False,
) -> Fusion:
    """Fuse ``readings`` (``(..., T, 3)``, any number of headsets) into orientations (see the
    module docstring). ``initial (..., 4)`` and ``initial_bias (..., 3)`` start the filter
    (default: TRIAD of the first sample, zero bias). ``reference=True`` runs the plain
    quaternion-array loop the fast one (scalar components, Python floats for one headset) is
    tested against; both give the same result to rounding."""
    if not isinstance(readings, ImuReadings):
        raise ValidationError(f"readings: expected ImuReadings, got {type(readings).__name__}")
    s = FusionSettings() if settings is None else settings
    if not isinstance(s, FusionSettings):
        raise ValidationError(f"settings: expected FusionSettings, got {type(s).__name__}")
    batch = readings.gyro.shape[:-2]
    g = float(np.linalg.norm(GRAVITY))
    tilt_ok = np.abs(np.linalg.norm(readings.accel, axis=-1) - g) <= s.accel_gate * g
    if initial is None:
        q = _first_orientation(readings, tilt_ok, s.settle)
    else:
        q = np.broadcast_to(quat.normalize(as_float(initial, "initial", (4,))), (*batch, 4)).copy()
    b = np.zeros((*batch, 3))
    if initial_bias is not None:
        b = b + as_float(initial_bias, "initial_bias", (3,))
    strength = float(np.linalg.norm(s.field))
    m_norm = np.linalg.norm(readings.magnet, axis=-1)
    strength_ok = np.abs(m_norm - strength) <= s.magnet_gate * strength
    gains = np.where(readings.times[1:] - readings.times[0] < s.settle, s.boost, 1.0)
    gains = gains * np.diff(readings.times)
    loop = _steps_reference if reference else _steps
    rotations, biases, yaw_used = loop(readings, q, b, tilt_ok, strength_ok, gains, s)
    rates = readings.gyro - np.moveaxis(biases, 0, -2)
    return Fusion(
        readings.times, np.moveaxis(rotations, 0, -2), rates, np.moveaxis(biases, 0, -2),
        tilt_ok, np.moveaxis(yaw_used, 0, -1),
    )  # fmt: skip


def _field(s: FusionSettings) -> tuple[float, float, float]:
    """The field's inclination (rad) and its horizontal direction (north) ``x, z``."""
    incline = float(np.arctan2(-s.field[1], np.hypot(s.field[0], s.field[2])))
    horizontal = float(np.hypot(s.field[0], s.field[2]))
    return incline, float(s.field[0]) / horizontal, float(s.field[2]) / horizontal


Steps = tuple[Float, Float, np.ndarray]


def _steps_reference(
    readings: ImuReadings, q: Float, b: Float, tilt_ok: np.ndarray, strength_ok: np.ndarray,
    gains: Float, s: FusionSettings,
) -> Steps:  # fmt: skip
    """The filter as quaternion arrays ``(..., 4)``: time-first results."""
    incline, nx, nz = _field(s)
    north = np.array([nx, 0.0, nz])
    gyro = np.moveaxis(readings.gyro, -2, 0)
    accel = np.moveaxis(readings.accel, -2, 0)
    magnet = np.moveaxis(readings.magnet, -2, 0)
    tilt_ok = np.moveaxis(tilt_ok, -1, 0)
    strength_ok = np.moveaxis(strength_ok, -1, 0)
    dts = np.diff(readings.times)
    count = readings.times.size
    rotations = np.empty((count, *q.shape))
    biases = np.empty((count, *b.shape))
    yaw_used = np.zeros((count, *q.shape[:-1]), dtype=bool)
    rotations[0], biases[0] = q, b
    for k in range(count - 1):
        dt = dts[k]
        q = quat.multiply(q, quat.from_rotvec((gyro[k] - b) * dt))
        u = quat.rotate(q, accel[k + 1])
        axis = np.cross(u, _UP)
        sin = np.linalg.norm(axis, axis=-1)
        angle = np.arctan2(sin, u[..., 1])
        e = axis * (tilt_ok[k + 1] * angle / np.maximum(sin, 1e-300))[..., None]
        m = quat.rotate(q, magnet[k + 1])
        dip = np.arctan2(-m[..., 1], np.hypot(m[..., 0], m[..., 2]))
        ok = strength_ok[k + 1] & (np.abs(dip - incline) <= s.inclination_gate)
        yaw = np.where(ok, _yaw_error(m, north), 0.0)
        yaw_used[k + 1] = ok
        correction = e * (s.tilt_gain * gains[k])
        correction[..., 1] += yaw * (s.yaw_gain * gains[k])
        q = quat.normalize(quat.multiply(quat.from_rotvec(correction), q))
        e[..., 1] += yaw
        b = b - (s.bias_gain * dt) * quat.rotate(quat.conjugate(q), e)
        rotations[k + 1], biases[k + 1] = q, b
    return rotations, biases, yaw_used


def _rotate(x: Any, y: Any, z: Any, w: Any, vx: Any, vy: Any, vz: Any) -> tuple[Any, Any, Any]:
    """``v`` turned by the unit quaternion ``(x, y, z, w)``, in components."""
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))  # fmt: skip


def _steps(
    readings: ImuReadings, q: Float, b: Float, tilt_ok: np.ndarray, strength_ok: np.ndarray,
    gains: Float, s: FusionSettings,
) -> Steps:  # fmt: skip
    """The filter in scalar components (Python floats for one headset, ``(...)`` arrays for
    many): the same arithmetic as :func:`_steps_reference`, without the array overhead."""
    incline, nx, nz = _field(s)
    one = q.ndim == 1
    sqrt, sin_, cos_, atan2, hypot = (
        (math.sqrt, math.sin, math.cos, math.atan2, math.hypot) if one
        else (np.sqrt, np.sin, np.cos, np.arctan2, np.hypot)
    )  # fmt: skip

    def columns(values: np.ndarray) -> list[Any]:
        moved = np.moveaxis(values, -2, 0)  # (T, ..., 3)
        return [moved[..., i].tolist() if one else moved[..., i] for i in range(3)]

    gx, gy, gz = columns(readings.gyro)
    ax, ay, az = columns(readings.accel)
    mx_, my_, mz_ = columns(readings.magnet)
    tilt = np.moveaxis(tilt_ok, -1, 0).astype(np.float64)
    strong = np.moveaxis(strength_ok, -1, 0)
    tilts = tilt.tolist() if one else tilt
    strongs = strong.tolist() if one else strong
    dts = np.diff(readings.times).tolist()
    step_gains = gains.tolist()
    qx, qy, qz, qw = (float(v) for v in q) if one else (q[..., i] for i in range(4))
    bx, by, bz = (float(v) for v in b) if one else (b[..., i] for i in range(3))
    gate, kt, ky, kb = s.inclination_gate, s.tilt_gain, s.yaw_gain, s.bias_gain
    start = False if one else np.zeros(q.shape[:-1], dtype=bool)
    rows: list[tuple[Any, ...]] = [(qx, qy, qz, qw, bx, by, bz, start)]
    for k in range(len(dts)):
        dt, j = dts[k], k + 1
        # 1. gyro: q <- q * exp(r), r = (gyro - bias) dt
        rx, ry, rz = (gx[k] - bx) * dt, (gy[k] - by) * dt, (gz[k] - bz) * dt
        angle = sqrt(rx * rx + ry * ry + rz * rz)
        half = 0.5 * angle
        zero = angle == 0.0
        sinc = sin_(half) / (angle + zero) + zero * 0.5  # sin(a/2)/a, 1/2 at 0
        px, py, pz, pw = rx * sinc, ry * sinc, rz * sinc, cos_(half)
        qx, qy, qz, qw = (qw * px + qx * pw + qy * pz - qz * py,
                          qw * py - qx * pz + qy * pw + qz * px,
                          qw * pz + qx * py - qy * px + qz * pw,
                          qw * pw - qx * px - qy * py - qz * pz)  # fmt: skip
        # 2. tilt: the rotation taking u = q accel to up, about u x up = (-uz, 0, ux)
        ux, uy, uz = _rotate(qx, qy, qz, qw, ax[j], ay[j], az[j])
        sin = hypot(ux, uz)
        c = tilts[j] * atan2(sin, uy) / (sin + 1e-300)
        ex, ez = -uz * c, ux * c
        # 3. yaw: the turn about +Y taking the field's horizontal part to north
        wx, wy, wz = _rotate(qx, qy, qz, qw, mx_[j], my_[j], mz_[j])
        dip = atan2(-wy, hypot(wx, wz))
        ok = strongs[j] & (abs(dip - incline) <= gate)
        yaw = ok * atan2(wz * nx - wx * nz, wx * nx + wz * nz)
        # q <- exp(c) q, c = (ex kt, yaw ky, ez kt) * gain
        g = step_gains[k]
        cx, cy, cz = ex * (kt * g), yaw * (ky * g), ez * (kt * g)
        angle = sqrt(cx * cx + cy * cy + cz * cz)
        half = 0.5 * angle
        zero = angle == 0.0
        sinc = sin_(half) / (angle + zero) + zero * 0.5
        px, py, pz, pw = cx * sinc, cy * sinc, cz * sinc, cos_(half)
        qx, qy, qz, qw = (pw * qx + px * qw + py * qz - pz * qy,
                          pw * qy - px * qz + py * qw + pz * qx,
                          pw * qz + px * qy - py * qx + pz * qw,
                          pw * qw - px * qx - py * qy - pz * qz)  # fmt: skip
        norm = sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
        # 4. bias: the error in the body frame, integrated
        fx, fy, fz = _rotate(-qx, -qy, -qz, qw, ex, yaw, ez)
        bx, by, bz = bx - kb * dt * fx, by - kb * dt * fy, bz - kb * dt * fz
        rows.append((qx, qy, qz, qw, bx, by, bz, ok))
    table = np.array(rows, dtype=np.float64)  # (T, 8, ...)
    table = np.moveaxis(table, 1, -1)  # (T, ..., 8)
    return table[..., :4], table[..., 4:7], table[..., 7] > 0.5


def predict(rotations: ArrayLike, rates: ArrayLike, latency: float) -> Float:
    """Orientations ``latency`` s ahead: ``rotations (..., 4) * exp(rates (..., 3) * latency)``,
    the body rate held constant."""
    q = as_float(rotations, "rotations", (4,))
    w = as_float(rates, "rates", (3,))
    dt = positive(latency, "latency", zero=True)
    return quat.multiply(q, quat.from_rotvec(w * dt))


def latency_error(
    times: ArrayLike, estimate: ArrayLike, truth: ArrayLike, latency: float = 0.0
) -> Float:
    """The angle (rad) between ``estimate (..., T, 4)`` at each time of ``times (T,)`` and
    ``truth (..., T, 4)`` at that time plus ``latency`` (slerped between samples); ``(..., T')``
    for the times ``T'`` whose ``t + latency`` is inside the samples."""
    t = as_float(times, "times")
    est = as_float(estimate, "estimate", (4,))
    tru = as_float(truth, "truth", (4,))
    if t.ndim != 1 or est.shape[-2:] != (t.size, 4) or tru.shape[-2:] != (t.size, 4):
        raise ValidationError(
            f"estimate, truth: expected shapes (..., {t.size}, 4), got {est.shape}, {tru.shape}"
        )
    dt = positive(latency, "latency", zero=True)
    keep = t + dt <= t[-1] + 1e-12
    when = np.minimum(t[keep] + dt, t[-1])
    k = np.clip(np.searchsorted(t, when, side="right") - 1, 0, t.size - 2)
    w = np.clip((when - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0)
    target = quat.slerp(tru[..., k, :], tru[..., k + 1, :], w)
    return quat.angle_between(est[..., keep, :], target)
