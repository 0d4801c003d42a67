"""The 1€ ("one euro") filter for tracking input: jitter removal with a stated latency.

Casiez, Roussel and Vogel, "1€ Filter: A Simple Speed-based Low-pass Filter for Noisy Input
in Interactive Systems", CHI 2012. A first-order low-pass whose cutoff rises with speed: at
rest a low cutoff removes jitter, when moving a higher cutoff removes lag. Per sample ``i``
with ``Te = t[i] - t[i-1]`` and ``alpha(fc) = 1 / (1 + tau / Te)``, ``tau = 1 / (2 pi fc)``::

    dx    = (x[i] - xhat[i-1]) / Te                    # the paper's pseudo-code
    dxhat = alpha(d_cutoff) * dx + (1 - alpha(d_cutoff)) * dxhat[i-1]
    fc    = min_cutoff + beta * |dxhat|
    xhat  = alpha(fc) * x[i] + (1 - alpha(fc)) * xhat[i-1]

and at the first sample ``xhat = x[0]``; the derivative filter takes its first value as it comes
(``dxhat = dx`` on the second sample, not a blend with zero), so a hand that is already moving
when tracking starts gets the high cutoff at once instead of lagging for the derivative filter's
start-up (``1 / (2 pi d_cutoff)``, 159 ms at 1 Hz). The paper's pseudo-code takes the derivative
against the previous *filtered* value (``derivative="filtered"``, the default); the authors'
later reference implementations take it against the previous *raw* value (``derivative="raw"``),
which makes ``dxhat`` the signal's speed and ``beta`` a cutoff per unit of speed. Timestamps may
be irregular: ``Te`` is taken per step.

:func:`one_euro` filters every scalar channel of ``values (T, ...)`` independently (each has its
own cutoff). :func:`one_euro_quat` filters orientations ``(T, ..., 4)`` on the rotation group:
the innovation is the rotation vector ``v = log(q[i] * inverse(qhat[i-1]))``, its rate ``v / Te``
is the angular velocity the derivative filter smooths, the cutoff uses the angular speed
``|dxhat|`` (rad/s), and the update is ``qhat = exp(alpha * v) * qhat[i-1]`` (slerp by
``alpha`` toward the sample, short arc). The output is unit and hemisphere-continuous.

Tracking loss: where ``valid`` is False the output holds the last filtered value (NaN before
any valid sample); the first valid sample after a gap restarts the filter (``xhat = x``,
``dxhat = 0``), so a returning controller is not dragged from where it was lost.

Latency: for a ramp of speed ``v`` the discrete filter settles to a lag of exactly
``tau = 1 / (2 pi fc)`` seconds (:func:`latency_estimate`). With ``min_cutoff = 1 Hz`` that is
159 ms at rest and for slow motion; when moving, ``fc`` rises with ``beta`` and the lag
shrinks. Stated figures at 90 Hz, ``min_cutoff = 1``: ``beta = 0.007`` at 0.5 m/s, 151 ms
(paper's derivative; 158.6 ms with the raw one); ``beta = 0.5`` at 1 m/s, 45 ms (106 ms raw).

The filter is causal and recursive, so the loop over time is inherent; every other axis (the
channels, devices and avatars) is an array axis, and each step is a few numpy operations.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["Derivative", "latency_estimate", "one_euro", "one_euro_quat"]

Derivative = Literal["filtered", "raw"]


def _positive(value: float, name: str, *, zero: bool = False) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not zero):
        raise ValidationError(
            f"{name}: expected a {'non-negative' if zero else 'positive'} number, got {value!r}"
        )
    return v


def _inputs(
    values: Float, times: ArrayLike, valid: ArrayLike | None, element: int, derivative: str
) -> tuple[Float, NDArray[np.bool_] | None]:
    """Checked ``times`` and ``valid`` broadcast to the batch axes of ``values``."""
    if derivative not in ("filtered", "raw"):
        raise ValidationError(f"derivative: expected 'filtered' or 'raw', got {derivative!r}")
    t = as_float(times, "times")
    if values.ndim < 1 + element or t.shape != values.shape[:1]:
        raise ValidationError(
            f"times: expected shape ({values.shape[0] if values.ndim else '?'},) (one per "
            f"sample of values {values.shape}), got {t.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError("times: expected finite, strictly increasing seconds")
    batch = values.shape[: values.ndim - element]
    if valid is None:
        if not np.all(np.isfinite(values)):
            raise ValidationError("values: expected finite numbers (mark gaps with valid=)")
        return t, None
    mask = np.asarray(valid)
    if mask.dtype != np.bool_ or mask.ndim < 1 or mask.shape != batch[: mask.ndim]:
        raise ValidationError(
            f"valid: expected a bool array whose shape starts {batch[:1]} and is a prefix of "
            f"{batch}, got {mask.dtype} {mask.shape}"
        )
    mask = np.broadcast_to(mask.reshape(mask.shape + (1,) * (len(batch) - mask.ndim)), batch)
    inside = np.all(np.isfinite(values), axis=tuple(range(len(batch), values.ndim)))
    if np.any(mask & ~inside):
        raise ValidationError("values: expected finite numbers where valid")
    return t, mask


def _alpha(cutoff: Float | float, te: float) -> Float:
    return np.asarray(1.0 / (1.0 + 1.0 / (2.0 * np.pi * np.asarray(cutoff) * te)))


def _settings(
    t: Float, min_cutoff: float, beta: float, d_cutoff: float
) -> tuple[Float, Float, float, float]:
    """Checked options and the per-interval terms: ``(te, derivative alphas, f_min, beta)``."""
    f_min = _positive(min_cutoff, "min_cutoff")
    slope = _positive(beta, "beta", zero=True)
    f_d = _positive(d_cutoff, "d_cutoff")
    te = np.diff(t)
    return te, 1.0 / (1.0 + 1.0 / (2 * np.pi * f_d * te)), f_min, slope


def one_euro(
    values: ArrayLike,
    times: ArrayLike,
    *,
    min_cutoff: float = 1.0,
    beta: float = 0.007,
    d_cutoff: float = 1.0,
    valid: ArrayLike | None = None,
    derivative: Derivative = "filtered",
) -> Float:
    """``values (T, ...)`` filtered along the first axis (see the module docstring).

    ``min_cutoff`` and ``d_cutoff`` are in Hz; ``beta`` in Hz per unit of speed. ``valid``
    (bool, shape a prefix of ``values.shape``, e.g. ``(T, 3)`` for ``(T, 3, 3)``) marks the
    samples to use; the others hold the last output.
    """
    x = as_float(values, "values")
    t, mask = _inputs(x, times, valid, 0, derivative)
    te, ad, f_min, slope = _settings(t, min_cutoff, beta, d_cutoff)
    out = np.empty_like(x)
    if mask is None:
        mask = np.ones(x.shape, dtype=bool)
    x = np.where(mask, x, 0.0)
    x_hat = np.where(mask[0], x[0], np.nan)
    dx_hat = np.zeros(x.shape[1:])
    raw = x[0].copy()
    primed = np.zeros(x.shape[1:], dtype=bool)  # the derivative filter has its first value
    out[0] = x_hat
    for i in range(1, x.shape[0]):  # causal recursion: the time loop is inherent
        live, restart = mask[i], mask[i] & ~mask[i - 1]
        ref = x_hat if derivative == "filtered" else raw
        rate = (x[i] - ref) / te[i - 1]
        d = np.where(primed, ad[i - 1] * rate + (1.0 - ad[i - 1]) * dx_hat, rate)
        primed = np.where(live, ~restart, primed)
        a = _alpha(f_min + slope * np.abs(d), te[i - 1])
        filtered = a * x[i] + (1.0 - a) * x_hat
        x_hat = np.where(live, np.where(restart, x[i], filtered), x_hat)
        dx_hat = np.where(live, np.where(restart, 0.0, d), dx_hat)
        raw = np.where(live, x[i], raw)
        out[i] = x_hat
    return out


def one_euro_quat(
    q: ArrayLike,
    times: ArrayLike,
    *,
    min_cutoff: float = 1.0,
    beta: float = 0.007,
    d_cutoff: float = 1.0,
    valid: ArrayLike | None = None,
    derivative: Derivative = "filtered",
) -> Float:
    """Orientations ``(T, ..., 4)`` (x, y, z, w) filtered on the rotation group (see the module
    docstring); ``beta`` is in Hz per rad/s; ``valid`` has a shape prefix of ``(T, ...)``."""
    rotations = as_float(q, "q", (4,))
    t, mask = _inputs(rotations, times, valid, 1, derivative)
    te, ad, f_min, slope = _settings(t, min_cutoff, beta, d_cutoff)
    batch = rotations.shape[:-1]
    live_all = np.ones(batch, dtype=bool) if mask is None else mask
    norms = np.linalg.norm(np.where(live_all[..., None], rotations, 1.0), axis=-1)
    if np.any(norms < 1e-12):
        raise ValidationError("q: expected unit quaternions, got a zero quaternion")
    x = np.where(live_all[..., None], rotations / norms[..., None], quat.identity())
    out = np.empty_like(x)
    q_hat = np.where(live_all[0][..., None], x[0], np.nan)
    dx_hat = np.zeros((*batch[1:], 3))
    raw = x[0].copy()
    primed = np.zeros(batch[1:], dtype=bool)  # the derivative filter has its first value
    out[0] = q_hat
    for i in range(1, x.shape[0]):  # causal recursion: the time loop is inherent
        live, restart = live_all[i], live_all[i] & ~live_all[i - 1]
        held = np.where(np.isnan(q_hat), quat.identity(), q_hat)  # NaN before any valid sample
        v = quat.as_rotvec(quat.multiply(x[i], quat.conjugate(held)))
        rate = (
            v
            if derivative == "filtered"
            else quat.as_rotvec(quat.multiply(x[i], quat.conjugate(raw)))
        )
        d = np.where(primed[..., None], ad[i - 1] * (rate / te[i - 1]) + (1.0 - ad[i - 1]) * dx_hat,
                     rate / te[i - 1])  # fmt: skip
        primed = np.where(live, ~restart, primed)
        a = _alpha(f_min + slope * np.linalg.norm(d, axis=-1), te[i - 1])
        filtered = quat.multiply(quat.from_rotvec(a[..., None] * v), held)
        # a restart takes the sample, on the side of the held value (hemisphere continuity)
        side = np.where(np.einsum("...i,...i->...", x[i], held) < 0, -1.0, 1.0)[..., None]
        fresh = np.where(np.isnan(q_hat), x[i], side * x[i])
        q_hat = np.where(live[..., None], np.where(restart[..., None], fresh, filtered), q_hat)
        dx_hat = np.where(live[..., None], np.where(restart[..., None], 0.0, d), dx_hat)
        raw = np.where(live[..., None], x[i], raw)
        out[i] = q_hat
    return out


def latency_estimate(
    min_cutoff: float = 1.0,
    *,
    beta: float = 0.0,
    speed: float = 0.0,
    rate: float | None = None,
    derivative: Derivative = "filtered",
) -> float:
    """The lag in seconds of the 1€ filter behind a ramp of ``speed`` (units/s; rad/s for
    :func:`one_euro_quat`), once settled: ``1 / (2 pi fc)`` with ``fc = min_cutoff + beta *
    |dxhat|``. At rest (``speed = 0``) it is ``1 / (2 pi min_cutoff)``: 159 ms at 1 Hz.

    With the raw derivative ``dxhat`` settles to ``speed``. With the paper's filtered
    derivative it settles to ``speed * (lag + Te) / Te`` (the sample minus the lagging output),
    so the lag solves a quadratic that needs the sample ``rate`` in Hz.
    """
    f_min = _positive(min_cutoff, "min_cutoff")
    b = _positive(beta, "beta", zero=True) * abs(float(speed))
    if not np.isfinite(b):
        raise ValidationError(f"speed: expected a finite number, got {speed!r}")
    if derivative not in ("filtered", "raw"):
        raise ValidationError(f"derivative: expected 'filtered' or 'raw', got {derivative!r}")
    if derivative == "raw" or b == 0.0:
        return float(1.0 / (2.0 * np.pi * (f_min + b)))
    if rate is None:
        raise ValidationError("rate: the filtered derivative's lag depends on the sample rate (Hz)")
    te = 1.0 / _positive(rate, "rate")
    # lag * 2 pi * (f_min + b * (lag + te) / te) = 1, a quadratic in lag
    qa, qb, qc = 2.0 * np.pi * b / te, 2.0 * np.pi * (f_min + b), -1.0
    return float((-qb + np.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa))
