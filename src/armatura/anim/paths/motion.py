"""Motion along a :class:`~armatura.anim.paths.curve.SplinePath` in time: distance follows a
profile.

The travelled distance is ``s(t) = length * profile(t / duration)``: ``linear`` is constant
speed, the eased profiles start and/or end at rest. ``speed`` gives ``duration = length / speed``
(the average speed; the constant speed for ``linear``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.anim.paths.arclength import (
    arc_length_table,
    check_path,
    parameter_at_distance,
)
from armatura.anim.paths.curve import SplinePath, batch_broadcast, evaluate
from armatura.errors import ValidationError

__all__ = ["PROFILES", "Motion", "Profile", "profile_distance", "sample_motion"]

Profile = Literal["linear", "ease_in_out", "ease_in", "ease_out"]
PROFILES: tuple[str, ...] = get_args(Profile)
MotionExtrapolation = Literal["clamp", "loop", "pingpong"]
_EXTRAPOLATIONS: tuple[str, ...] = get_args(MotionExtrapolation)
_CHECK_GRID = np.linspace(0.0, 1.0, 1025)


@dataclass(frozen=True, slots=True)
class Motion:
    """Samples of a motion along a path, all of leading shape ``R`` (batch broadcast with times).

    ``distance`` is the arc length travelled, ``parameter`` the curve parameter ``u`` there,
    ``position (*R, 3)`` and ``velocity (*R, 3)`` (m/s, along the unit tangent), and
    ``duration`` the time of the whole path per batch item.
    """

    times: Float
    distance: Float
    parameter: Float
    position: Float
    velocity: Float
    duration: Float

    def __post_init__(self) -> None:
        shape = np.shape(self.distance)
        for name in ("times", "parameter"):
            if np.shape(getattr(self, name)) != shape:
                raise ValidationError(
                    f"{name}: expected shape {shape}, got {np.shape(getattr(self, name))}"
                )
        for name in ("position", "velocity"):
            if np.shape(getattr(self, name)) != (*shape, 3):
                raise ValidationError(
                    f"{name}: expected shape {(*shape, 3)}, got {np.shape(getattr(self, name))}"
                )


def _named(profile: str, tau: Float) -> tuple[Float, Float]:
    if profile == "linear":
        return tau.copy(), np.ones_like(tau)
    if profile == "ease_in_out":  # smoothstep: speed 6 tau (1 - tau), peak 1.5x the average
        return tau * tau * (3.0 - 2.0 * tau), 6.0 * tau * (1.0 - tau)
    if profile == "ease_in":  # from rest, accelerating uniformly
        return tau * tau, 2.0 * tau
    return tau * (2.0 - tau), 2.0 * (1.0 - tau)  # ease_out: decelerating uniformly to rest


def _called(profile: Callable[[Float], ArrayLike], tau: Float) -> Float:
    try:
        out = np.asarray(profile(tau), dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"profile: calling it on normalized times failed: {exc}") from exc
    if out.shape != tau.shape:
        raise ValidationError(
            f"profile: expected an array of shape {tau.shape} (one value per time), got {out.shape}"
        )
    if not np.all(np.isfinite(out)):
        raise ValidationError("profile: expected finite values, got NaN or inf")
    if np.any(out < -1e-9) or np.any(out > 1.0 + 1e-9):
        raise ValidationError(
            f"profile: expected normalized distances in [0, 1], got values in "
            f"[{float(out.min())}, {float(out.max())}]"
        )
    return np.clip(out, 0.0, 1.0)


def profile_distance(
    profile: Profile | Callable[[Float], ArrayLike], tau: ArrayLike
) -> tuple[Float, Float]:
    """Normalized distance ``sigma(tau)`` and its rate ``d sigma / d tau`` for ``tau`` in [0, 1].

    A callable maps an array of normalized times to normalized distances, element-wise; it is
    checked to stay in ``[0, 1]`` and never decrease (on a grid of 1025 times and on ``tau``).
    Its rate is taken by central differences.
    """
    tau = np.clip(as_float(tau, "tau"), 0.0, 1.0)
    if isinstance(profile, str):
        if profile not in PROFILES:
            raise ValidationError(
                f"profile: expected one of {', '.join(PROFILES)} or a callable, got {profile!r}"
            )
        return _named(profile, tau)
    if not callable(profile):
        raise ValidationError(
            f"profile: expected one of {', '.join(PROFILES)} or a callable, "
            f"got {type(profile).__name__}"
        )
    grid = np.unique(np.concatenate([_CHECK_GRID, tau.ravel()]))
    values = _called(profile, grid)
    drop = np.diff(values)
    if np.any(drop < -1e-12):
        k = int(np.flatnonzero(drop < -1e-12)[0])
        raise ValidationError(
            f"profile: expected a non-decreasing function of normalized time, got "
            f"{values[k]} at {grid[k]} then {values[k + 1]} at {grid[k + 1]}"
        )
    sigma = _called(profile, tau)
    h = 1e-6
    lo, hi = np.clip(tau - h, 0.0, 1.0), np.clip(tau + h, 0.0, 1.0)
    rate = (_called(profile, hi) - _called(profile, lo)) / (hi - lo)
    return sigma, rate


def _positive(x: ArrayLike, name: str, unit: str) -> Float:
    arr = as_float(x, name)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        bad = arr[~(np.isfinite(arr) & (arr > 0))].ravel()[0] if arr.ndim else arr
        raise ValidationError(f"{name}: expected a positive number ({unit}), got {float(bad)}")
    return arr


def _wrap(tau: Float, mode: str) -> tuple[Float, Float]:
    """Normalized time folded into [0, 1] and its rate (0 where clamped, -1 going back)."""
    if mode == "clamp":
        inside = (tau >= 0.0) & (tau <= 1.0)
        return np.clip(tau, 0.0, 1.0), inside.astype(float)
    if mode == "loop":
        w = np.mod(tau, 1.0)
        return np.where((w == 0.0) & (tau > 0.0), 1.0, w), np.ones_like(tau)
    w = np.mod(tau, 2.0)
    back = w > 1.0
    return np.where(back, 2.0 - w, w), np.where(back, -1.0, 1.0)


def sample_motion(
    path: SplinePath,
    times: ArrayLike,
    *,
    speed: ArrayLike | None = None,
    duration: ArrayLike | None = None,
    profile: Profile | Callable[[Float], ArrayLike] = "linear",
    extrapolation: MotionExtrapolation = "clamp",
) -> Motion:
    """Move along ``path`` from ``t = 0``: distance ``length * profile(t / duration)``.

    Give exactly one of ``speed`` (m/s; the average speed, constant for ``linear``) and
    ``duration`` (s). Times outside ``[0, duration]`` are clamped, looped or ping-ponged by
    ``extrapolation``. ``times`` broadcasts with the path batch shape (``R``, numpy rules).
    """
    path = check_path(path)
    times = as_float(times, "times")
    if not np.all(np.isfinite(times)):
        raise ValidationError("times: expected finite numbers (seconds), got NaN or inf")
    if extrapolation not in _EXTRAPOLATIONS:
        raise ValidationError(
            f"extrapolation: expected one of {', '.join(_EXTRAPOLATIONS)}, got {extrapolation!r}"
        )
    table = arc_length_table(path)
    total = table.total
    if speed is not None and duration is None:
        span = total / _positive(speed, "speed", "m/s")
    elif duration is not None and speed is None:
        span = np.broadcast_to(_positive(duration, "duration", "s"), np.shape(total)) + 0.0
    else:
        raise ValidationError(
            "speed, duration: expected exactly one of them, got "
            + ("neither" if speed is None else "both")
        )
    shape = batch_broadcast(path, np.broadcast_shapes(times.shape, np.shape(span)), "times")
    times_b = np.broadcast_to(times, shape)
    tau, rate = _wrap(times_b / span, extrapolation)
    sigma, dsigma = profile_distance(profile, tau)
    s = sigma * total
    u = parameter_at_distance(table, s)
    point = evaluate(path, u, 0)
    d = evaluate(path, u, 1)
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    unit = np.where(norm > 0, d / np.where(norm > 0, norm, 1.0), 0.0)
    velocity = unit * (total * dsigma * rate / span)[..., None]
    return Motion(
        times=np.array(times_b),
        distance=s,
        parameter=u,
        position=point,
        velocity=velocity,
        duration=np.asarray(span, dtype=float),
    )
