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

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float, sample_times
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = [
    "Derivative",
    "EuroState",
    "latency_estimate",
    "one_euro",
    "one_euro_quat",
    "one_euro_quat_step",
    "one_euro_step",
]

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
    t = sample_times(times, values, element)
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
    state = EuroState.start(x[0], mask[0])
    out[0] = state.value
    for i in range(1, x.shape[0]):  # causal recursion: the time loop is inherent
        out[i] = one_euro_step(state, x[i], mask[i], te[i - 1], ad[i - 1], f_min, slope,
                               derivative)  # fmt: skip
    return out


@dataclass(slots=True)
class EuroState:
    """The running state of one-euro filters over a batch of channels: the output ``value``
    (NaN before any valid sample), the filtered derivative, the last raw sample, whether the
    derivative filter has its first value and whether the last sample was valid."""

    value: Float
    derivative: Float
    raw: Float
    primed: NDArray[np.bool_]
    live: NDArray[np.bool_]

    @classmethod
    def start(cls, x: Float, live: NDArray[np.bool_], *, rotation: bool = False) -> EuroState:
        """The state after the first sample ``x`` (valid where ``live``)."""
        mask = live[..., None] if rotation else live
        shape = (*x.shape[:-1], 3) if rotation else x.shape
        return cls(np.where(mask, x, np.nan), np.zeros(shape), x.copy(),
                   np.zeros(live.shape, dtype=bool), live.copy())  # fmt: skip


def one_euro_step(
    state: EuroState,
    x: Float,
    live: NDArray[np.bool_],
    te: Float | float,
    ad: Float | float,
    f_min: float,
    slope: float,
    derivative: str,
) -> Float:
    """One sample of :func:`one_euro` (``x`` zero where not ``live``; ``te`` the step, ``ad``
    the derivative filter's alpha, broadcastable to ``x``): updates ``state``, returns the
    output. :class:`armatura.vr.live.LiveAvatar` steps it once a frame."""
    restart = live & ~state.live
    ref = state.value if derivative == "filtered" else state.raw
    rate = (x - ref) / te
    d = np.where(state.primed, ad * rate + (1.0 - ad) * state.derivative, rate)
    state.primed = np.where(live, ~restart, state.primed)
    a = _alpha(f_min + slope * np.abs(d), te)  # type: ignore[arg-type]
    filtered = a * x + (1.0 - a) * state.value
    state.value = np.where(live, np.where(restart, x, filtered), state.value)
    state.derivative = np.where(live, np.where(restart, 0.0, d), state.derivative)
    state.raw = np.where(live, x, state.raw)
    state.live = live
    return state.value


def one_euro_quat_step(
    state: EuroState,
    x: Float,
    live: NDArray[np.bool_],
    te: Float | float,
    ad: Float | float,
    f_min: float,
    slope: float,
    derivative: str,
) -> Float:
    """One sample of :func:`one_euro_quat` (``x`` unit, identity where not ``live``; ``te``
    and ``ad`` broadcastable to ``live``): updates ``state``, returns the output."""
    restart = live & ~state.live
    q_hat = state.value
    held = np.where(np.isnan(q_hat), quat.identity(), q_hat)  # NaN before any valid sample
    v = quat.as_rotvec(quat.multiply(x, quat.conjugate(held)))
    rate = v if derivative == "filtered" else quat.as_rotvec(
        quat.multiply(x, quat.conjugate(state.raw)))  # fmt: skip
    te3, ad3 = np.asarray(te)[..., None], np.asarray(ad)[..., None]
    d = np.where(state.primed[..., None], ad3 * (rate / te3) + (1.0 - ad3) * state.derivative,
                 rate / te3)  # fmt: skip
    state.primed = np.where(live, ~restart, state.primed)
    a = _alpha(f_min + slope * np.linalg.norm(d, axis=-1), te)  # type: ignore[arg-type]
    filtered = quat.multiply(quat.from_rotvec(a[..., None] * v), held)
    # a restart takes the sample, on the side of the held value (hemisphere continuity)
    side = np.where(np.einsum("...i,...i->...", x, held) < 0, -1.0, 1.0)[..., None]
    fresh = np.where(np.isnan(q_hat), x, side * x)
    state.value = np.where(live[..., None], np.where(restart[..., None], fresh, filtered), q_hat)
    state.derivative = np.where(live[..., None], np.where(restart[..., None], 0.0, d),
                                state.derivative)  # fmt: skip
    state.raw = np.where(live[..., None], x, state.raw)
    state.live = live
    return state.value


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
    state = EuroState.start(x[0], live_all[0], rotation=True)
    out[0] = state.value
    for i in range(1, x.shape[0]):  # causal recursion: the time loop is inherent
        out[i] = one_euro_quat_step(state, x[i], live_all[i], te[i - 1], ad[i - 1], f_min, slope,
                                    derivative)  # fmt: skip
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
