"""Robert Penner's easing curves as Blender evaluates them (``BLI_easing``).

``ease(name, alpha)`` maps the fraction ``alpha`` of the way through a key interval (``[0, 1]``,
clipped) to the fraction of the way from the first key's value to the second's: Blender's
``value = begin + change * ease(name, time / duration)``. Names are ``<family>_<mode>`` with the
families ``sine quad cubic quart quint expo circ back elastic bounce`` and the modes ``in``,
``out``, ``in_out`` (``'sine-in'`` is accepted too); :data:`EASINGS` lists them all.

What Blender does, and so what this module does (see ``docs/conventions.md`` for units):

- ``expo`` is rescaled so that it starts at exactly 0 and ends at exactly 1
  (``(2^(10 (a - 1)) - 2^-10) / (1 - 2^-10)``), unlike Penner's original which jumps at an end.
- ``back`` overshoots by ``back`` (1.70158, about 10 %); ``back_in_out`` uses ``back * 1.525``.
- ``elastic`` takes ``amplitude`` and ``period``. ``period == 0`` means automatic: 0.3 of the
  interval (0.45 for ``in_out``). An ``amplitude`` at least ``|change|`` sets the swing; a smaller
  one (including the automatic ``0``) damps the oscillation towards ``amplitude / |change|`` of
  the full swing, blended back to a full swing over the quarter period next to the moving end
  (Blender's ``elastic_blend``), so ``amplitude == 0`` gives almost no wobble. Amplitude is in
  value units and period in time units: pass the interval's value ``change`` and ``duration``
  (seconds), or leave both at 1 to give amplitude as a fraction of the change and period as a
  fraction of the interval. Only elastic with an explicit amplitude depends on the sign of
  ``change`` (Blender's ``asin(change / amplitude)``). ``change == 0`` is taken as a unit change
  (Blender wobbles by ``amplitude`` around the flat value there, which no fraction can express).
- Keys Blender inserts carry ``back = 1.70158``, ``amplitude = 0.8`` (value units) and
  ``period = 4.1`` frames (:data:`BLENDER_KEY_AMPLITUDE`, :data:`BLENDER_KEY_PERIOD_FRAMES`);
  keys made with ``keyframe_points.add`` carry zeros.
- Blender's ``AUTO`` easing is ``in`` for every family except ``back``, ``bounce`` and
  ``elastic``, where it is ``out`` (:func:`blender_easing`).

Blender computes in float32; this module in float64.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = [
    "BLENDER_BACK",
    "BLENDER_KEY_AMPLITUDE",
    "BLENDER_KEY_PERIOD_FRAMES",
    "EASINGS",
    "FAMILIES",
    "blender_easing",
    "ease",
]

FAMILIES: tuple[str, ...] = (
    "sine",
    "quad",
    "cubic",
    "quart",
    "quint",
    "expo",
    "circ",
    "back",
    "elastic",
    "bounce",
)
MODES: tuple[str, ...] = ("in", "out", "in_out")
EASINGS: tuple[str, ...] = tuple(f"{f}_{m}" for f in FAMILIES for m in MODES)

BLENDER_BACK = 1.70158
BLENDER_KEY_AMPLITUDE = 0.8
BLENDER_KEY_PERIOD_FRAMES = 4.1

_AUTO_OUT = ("back", "bounce", "elastic")
_BLENDER_MODES = {"AUTO": "", "EASE_IN": "in", "EASE_OUT": "out", "EASE_IN_OUT": "in_out"}
_EXPO_MIN = 2.0**-10


def _in_out(ease_in: Callable[[Float], Float], ease_out: Callable[[Float], Float]) -> Callable:
    """Penner's in_out built from the in half and the out half."""

    def f(a: Float) -> Float:
        return np.where(a < 0.5, 0.5 * ease_in(2 * a), 0.5 + 0.5 * ease_out(2 * a - 1))

    return f


def _power(n: int) -> tuple[Callable, Callable, Callable]:
    def ease_in(a: Float) -> Float:
        return a**n

    def ease_out(a: Float) -> Float:
        return 1 - (1 - a) ** n

    return ease_in, ease_out, _in_out(ease_in, ease_out)


def _expo_in(a: Float) -> Float:
    return (2.0 ** (10 * (a - 1)) - _EXPO_MIN) / (1 - _EXPO_MIN)


def _expo_out(a: Float) -> Float:
    return 1 - (2.0 ** (-10 * a) - _EXPO_MIN) / (1 - _EXPO_MIN)


def _circ_in(a: Float) -> Float:
    return 1 - np.sqrt(np.maximum(1 - a * a, 0.0))


def _circ_out(a: Float) -> Float:
    return np.sqrt(np.maximum(1 - (a - 1) ** 2, 0.0))


def _bounce_out(a: Float) -> Float:
    k = 7.5625
    # each bounce is a parabola through its landing points, as in Penner's original
    return np.select(
        [a < 1 / 2.75, a < 2 / 2.75, a < 2.5 / 2.75],
        [k * a * a, k * (a - 1.5 / 2.75) ** 2 + 0.75, k * (a - 2.25 / 2.75) ** 2 + 0.9375],
        k * (a - 2.625 / 2.75) ** 2 + 0.984375,
    )


def _bounce_in(a: Float) -> Float:
    return 1 - _bounce_out(1 - a)


def _back(a: Float, name: str, s: Float) -> Float:
    if name == "back_in":
        return a * a * ((s + 1) * a - s)
    if name == "back_out":
        b = a - 1
        return b * b * ((s + 1) * b + s) + 1
    s = s * 1.525
    x = 2 * a
    y = x - 2
    return np.where(x < 1, 0.5 * x * x * ((s + 1) * x - s), 0.5 * (y * y * ((s + 1) * y + s) + 2))


def _elastic(
    a: Float, mode: str, amplitude: Float, period: Float, change: Float, duration: Float
) -> Float:
    """Blender's elastic as a fraction of ``change`` (value units: amplitude; time: period)."""
    if mode == "in_out":
        tau = 2 * a - 1  # time in half intervals, relative to the middle
        period = np.where(period == 0, duration * 0.45, period)
    else:
        tau = a - 1 if mode == "in" else -a
        period = np.where(period == 0, duration * 0.3, period)
    change = np.where(change == 0, 1.0, change)  # a fraction of nothing: use a unit change
    magnitude = np.abs(change)
    small = (amplitude == 0) | (amplitude < magnitude)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        phase = np.where(
            small,
            period / 4,
            period / (2 * np.pi) * np.arcsin(np.clip(change / amplitude, -1.0, 1.0)),
        )
        # elastic_blend: damp to amplitude / |change|, back to 1 within |phase| of the crossing
        damp = np.where(amplitude == 0, 0.0, amplitude / magnitude)
        near = np.abs(tau * duration) / np.abs(phase)
        damp = np.where(near < 1, damp * near + (1 - near), damp)
    weight = np.where(small, damp, 1.0)
    swing = np.where(small, change, amplitude)
    if mode == "in_out":
        weight = np.where(tau < 0, -0.5 * weight, 0.5 * weight)
        tau = np.where(tau < 0, tau, -tau)
    elif mode == "in":
        weight = -weight
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # extreme parameters
        angle = (tau * duration - phase) * (2 * np.pi) / period
        wave = swing * 2.0 ** (10 * tau) * np.sin(angle)
        rises = (mode == "out") | ((mode == "in_out") & (2 * a - 1 >= 0))
        out = weight * wave / change + rises
    return np.where(a == 0, 0.0, np.where(a == 1, 1.0, out))


_FIXED: dict[str, Callable[[Float], Float]] = {
    "sine_in": lambda a: 1 - np.cos(a * np.pi / 2),
    "sine_out": lambda a: np.sin(a * np.pi / 2),
    "sine_in_out": lambda a: 0.5 * (1 - np.cos(np.pi * a)),
    "expo_in": _expo_in,
    "expo_out": _expo_out,
    "expo_in_out": lambda a: np.where(
        a <= 0.5, 0.5 * _expo_in(2 * a), 0.5 + 0.5 * _expo_out(2 * a - 1)
    ),
    "circ_in": _circ_in,
    "circ_out": _circ_out,
    "circ_in_out": _in_out(_circ_in, _circ_out),
    "bounce_in": _bounce_in,
    "bounce_out": _bounce_out,
    "bounce_in_out": _in_out(_bounce_in, _bounce_out),
}
for _n, _family in enumerate(("quad", "cubic", "quart", "quint"), start=2):
    _FIXED.update(zip((f"{_family}_{m}" for m in MODES), _power(_n), strict=True))


def _check_name(name: object) -> str:
    key = name.strip().lower().replace("-", "_") if isinstance(name, str) else None
    if key not in EASINGS:
        raise ValidationError(f"name: expected one of {', '.join(EASINGS)}, got {name!r}")
    return key


def ease(
    name: str,
    alpha: ArrayLike,
    *,
    back: ArrayLike = BLENDER_BACK,
    amplitude: ArrayLike = 0.0,
    period: ArrayLike = 0.0,
    change: ArrayLike = 1.0,
    duration: ArrayLike = 1.0,
) -> Float:
    """Eased fraction ``(*broadcast shape)`` for the interval fraction ``alpha`` (clipped to
    ``[0, 1]``); 0 at 0 and 1 at 1 for every easing.

    ``back`` is the overshoot of ``back_*``; ``amplitude`` (value units, ``0`` automatic),
    ``period`` (time units, ``0`` automatic), ``change`` (the interval's value change) and
    ``duration`` (its length) shape ``elastic_*`` only, as the module docstring explains. The
    parameters an easing uses broadcast against ``alpha``; the others are ignored.
    """
    key = _check_name(name)
    a = as_float(alpha, "alpha")
    params = {
        "back": as_float(back, "back"),
        "amplitude": as_float(amplitude, "amplitude"),
        "period": as_float(period, "period"),
        "change": as_float(change, "change"),
        "duration": as_float(duration, "duration"),
    }
    for label, value in {"alpha": a, **params}.items():
        if not np.all(np.isfinite(value)):
            raise ValidationError(f"{label}: expected finite numbers, got NaN or inf")
    for label in ("amplitude", "period"):
        if np.any(params[label] < 0):
            raise ValidationError(f"{label}: expected >= 0 (0 is automatic), got {params[label]}")
    if np.any(params["duration"] <= 0):
        raise ValidationError(f"duration: expected > 0, got {params['duration']}")
    a = np.clip(a, 0.0, 1.0)
    family, mode = key.split("_", 1)
    if key in _FIXED:
        out = _FIXED[key](a)
    elif family == "back":
        out = _back(a, key, params["back"])
    else:
        del params["back"]
        out = _elastic(a, mode, **params)
    # exact ends, as Blender's evaluation returns the keys themselves there
    return np.asarray(np.where(a == 0, 0.0, np.where(a == 1, 1.0, out)), dtype=np.float64)


def blender_easing(family: str, easing_mode: str = "AUTO") -> str:
    """The :data:`EASINGS` name Blender evaluates for a key's ``interpolation`` (``'SINE'``, ...)
    and ``easing`` (``'AUTO'``, ``'EASE_IN'``, ``'EASE_OUT'``, ``'EASE_IN_OUT'``).

    ``AUTO`` is ``in`` except for ``BACK``, ``BOUNCE`` and ``ELASTIC``, where it is ``out``.
    """
    fam = family.strip().lower() if isinstance(family, str) else None
    if fam not in FAMILIES:
        raise ValidationError(
            f"family: expected one of {', '.join(f.upper() for f in FAMILIES)}, got {family!r}"
        )
    em = easing_mode.strip().upper() if isinstance(easing_mode, str) else None
    if em not in _BLENDER_MODES:
        raise ValidationError(
            f"easing_mode: expected one of {', '.join(_BLENDER_MODES)}, got {easing_mode!r}"
        )
    mode = _BLENDER_MODES[em] or ("out" if fam in _AUTO_OUT else "in")
    return f"{fam}_{mode}"
