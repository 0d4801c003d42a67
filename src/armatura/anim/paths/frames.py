"""Orientation along sampled curves: rotation-minimizing frames and look-ahead frames.

Frames are unit quaternions ``(x, y, z, w)`` whose local +Y is up and whose local +Z (or -Z,
``forward='-z'``, the glTF / three.js camera convention) points along the direction of travel.
Frames are propagated along the last sample axis ``N`` of ``(..., N, 3)`` inputs; leading axes
are independent rows. Every chain of per-sample rotations is accumulated with a parallel prefix
scan (``log2 N`` vectorized quaternion products), so no Python loop runs over samples.

- :func:`transport_frames`: parallel transport (rotation-minimizing frames) by the double
  reflection method (Wang, Juttler, Zheng, Liu 2008), starting from ``up`` at the first sample
  whose tangent is outside the cap around ``+-up`` (so a path that starts straight up takes its
  up from where it first leans over).
- :func:`look_at_frames`: aim along given directions and keep local +Y as close to ``up`` as
  possible. Within a cap around ``+-up`` (``sin(angle) < 0.25``, about 14.5 degrees), where the
  look-at up is ill-defined, the roll follows the transported frame, blended linearly from the
  cap's entry roll to its exit roll; leaving a cap on the far side (over the top of a loop)
  keeps the frame upside down rather than flipping it, and the next pass turns it back.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_vec3
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["Forward", "look_at_frames", "transport_frames"]

Forward = Literal["+z", "-z"]
_CAP_SIN = 0.25  # look-at roll is held (transported) where |direction x up| is below this
_AXES = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _dot(a: Float, b: Float) -> Float:
    return np.einsum("...i,...i->...", a, b)


def _normalize(v: Float) -> Float:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _perpendicular(v: Float, f: Float) -> Float:
    """``v`` made perpendicular to unit ``f`` and normalized (zero stays zero)."""
    return _normalize(v - _dot(v, f)[..., None] * f)


def fallback_axis(f: Float) -> Float:
    """The world axis (+Z, +X, +Y in that order of preference) least aligned with unit ``f``,
    made perpendicular to it: the up used when nothing else defines one."""
    k = np.argmin(np.abs(f @ _AXES.T) - np.array([2e-9, 1e-9, 0.0]), axis=-1)
    return _perpendicular(_AXES[k], f)


def _fill_index(valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the previous valid index (``-1`` if none) and the next (``N`` if none)."""
    n = valid.shape[-1]
    index = np.arange(n)
    prev = np.maximum.accumulate(np.where(valid, index, -1), axis=-1)
    following = np.where(valid, index, n)[..., ::-1]
    nxt = np.minimum.accumulate(following, axis=-1)[..., ::-1]
    return prev, nxt


def unit_directions(v: Float) -> Float:
    """Rows ``(B, N, 3)`` normalized; zero vectors take the nearest earlier (else later) valid
    direction of their row; rows without any take +Z."""
    norm = np.linalg.norm(v, axis=-1)
    scale = np.max(norm, axis=-1, keepdims=True)
    valid = norm > 1e-12 * scale
    prev, nxt = _fill_index(valid)
    n = v.shape[-2]
    src = np.where(prev >= 0, prev, nxt)
    unit = np.where(valid[..., None], v / np.where(valid, norm, 1.0)[..., None], 0.0)
    out = np.take_along_axis(unit, np.minimum(src, n - 1)[..., None], axis=-2)
    return np.where((src < n)[..., None], out, _AXES[0])


def _scan(steps: Float) -> Float:
    """Cumulative rotations ``(B, N, 4)``: ``C[0] = 1``, ``C[i + 1] = steps[i] * C[i]``."""
    out = steps.copy()
    d = 1
    while d < out.shape[-2]:
        out[:, d:] = quat.multiply(out[:, d:], out[:, :-d])
        d *= 2
    first = np.broadcast_to(quat.identity(), (out.shape[0], 1, 4))
    return quat.normalize(np.concatenate([first, out], axis=-2))


def _frames(forward: Float, up: Float, axis: Forward) -> Float:
    """Quaternions whose local +Y is ``up`` and local +Z (or -Z) is ``forward``, sign-continuous
    along the sample axis."""
    z = forward if axis == "+z" else -forward
    x = np.cross(up, z)
    q = quat.from_matrix(np.stack([x, up, z], axis=-1))
    if q.shape[-2] > 1:
        flip = _dot(q[..., 1:, :], q[..., :-1, :]) < 0
        sign = np.cumprod(np.where(flip, -1.0, 1.0), axis=-1)
        q[..., 1:, :] *= sign[..., None]
    return q


def _check_forward(forward: str) -> Forward:
    if forward not in ("+z", "-z"):
        raise ValidationError(f"forward: expected '+z' or '-z', got {forward!r}")
    return "+z" if forward == "+z" else "-z"


def _rows(x: Float, name: str) -> Float:
    if x.ndim < 2:
        raise ValidationError(f"{name}: expected shape (..., N, 3), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    return x.reshape(-1, *x.shape[-2:])


def _up_rows(up: ArrayLike, lead: tuple[int, ...]) -> Float:
    u = as_vec3(up, "up")
    if not np.all(np.isfinite(u)):
        raise ValidationError("up: expected finite numbers, got NaN or inf")
    try:
        u = np.broadcast_to(u, (*lead, 3)).reshape(-1, 3)
    except ValueError:
        raise ValidationError(
            f"up: expected shape (3,) or one broadcasting to {(*lead, 3)}, got {u.shape}"
        ) from None
    norm = np.linalg.norm(u, axis=-1)
    if np.any(norm == 0):
        raise ValidationError("up: expected a non-zero vector, got (0, 0, 0)")
    return u / norm[:, None]


def _reflections(x: Float, t: Float) -> Float:
    """Double-reflection step rotations ``(B, N - 1, 4)`` taking frame ``i`` to ``i + 1``.

    Reflection 1 is across the plane normal to the chord ``x[i+1] - x[i]``, reflection 2 across
    the plane normal to ``t[i+1] - R1 t[i]``; their product (``n2 * n1`` as quaternions) is a
    rotation that takes ``t[i]`` exactly to ``t[i+1]``.
    """
    chord = x[:, 1:] - x[:, :-1]
    length = np.linalg.norm(chord, axis=-1)
    extent = np.max(np.linalg.norm(x - x[:, :1], axis=-1), axis=-1, keepdims=True)
    ok1 = length > 1e-14 * np.maximum(extent, 1e-300)
    n1 = np.where(ok1[..., None], _normalize(chord), t[:, :-1])  # no chord: shortest arc
    t0, t1 = t[:, :-1], t[:, 1:]
    reflected = t0 - 2.0 * _dot(n1, t0)[..., None] * n1
    v2 = t1 - reflected
    ok2 = np.linalg.norm(v2, axis=-1) > 1e-12
    alt = n1 - _dot(n1, t1)[..., None] * t1  # any plane through t1 keeps it; prefer n1's
    alt = np.where((np.linalg.norm(alt, axis=-1) > 1e-6)[..., None], alt, fallback_axis(t1))
    n2 = np.where(ok2[..., None], _normalize(v2), _normalize(alt))
    return np.concatenate([np.cross(n2, n1), -_dot(n2, n1)[..., None]], axis=-1)


def transport_frames(
    positions: ArrayLike,
    tangents: ArrayLike,
    *,
    up: ArrayLike = (0.0, 1.0, 0.0),
    forward: Forward = "+z",
) -> Float:
    """Rotation-minimizing frames ``(..., N, 4)`` along samples ``positions (..., N, 3)``.

    Local forward is the unit tangent (zero tangents take a neighbour's). Local +Y is ``up``
    made perpendicular to the tangent at the first sample whose tangent is outside the cap
    around ``+-up`` (at least 14.5 degrees away from it; the sample most nearly perpendicular to
    ``up`` if none is), and transported from there to every other sample, backwards as well as
    forwards. A row parallel to ``up`` everywhere uses :func:`fallback_axis`.
    """
    axis = _check_forward(forward)
    x = np.asarray(positions, dtype=np.float64)
    t = np.asarray(tangents, dtype=np.float64)
    if x.shape != t.shape:
        raise ValidationError(f"tangents: expected the shape of positions {x.shape}, got {t.shape}")
    shape = x.shape
    x, t = _rows(x, "positions"), _rows(t, "tangents")
    ups = _up_rows(up, shape[:-2])
    t = unit_directions(t)
    b, n = t.shape[:2]
    c = _scan(_reflections(x, t)) if n > 1 else np.broadcast_to(quat.identity(), (b, 1, 4))
    sin = np.linalg.norm(np.cross(t, ups[:, None]), axis=-1)
    good = sin >= _CAP_SIN
    anchor = np.where(np.any(good, axis=-1), np.argmax(good, axis=-1), np.argmax(sin, axis=-1))
    rows = np.arange(b)
    t_a = t[rows, anchor]
    up_a = np.where(
        (sin[rows, anchor] > 1e-9)[:, None], _perpendicular(ups, t_a), fallback_axis(t_a)
    )
    start = quat.rotate(quat.conjugate(c[rows, anchor]), up_a)  # the up at sample 0
    ys = _perpendicular(quat.rotate(c, start[:, None]), t)
    return _frames(t, ys, axis).reshape(*shape[:-1], 4)


def look_at_frames(
    directions: ArrayLike, *, up: ArrayLike = (0.0, 1.0, 0.0), forward: Forward = "+z"
) -> Float:
    """Frames ``(..., N, 4)`` aiming along ``directions (..., N, 3)`` with local +Y near ``up``.

    Outside the cap around ``+-up`` the local +Y is ``up`` made perpendicular to the direction,
    or its opposite after the samples went over the top; inside the cap the roll is transported
    (see the module docstring), so the frames never flip.
    """
    axis = _check_forward(forward)
    d = np.asarray(directions, dtype=np.float64)
    shape = d.shape
    f = unit_directions(_rows(d, "directions"))
    ups = _up_rows(up, shape[:-2])[:, None]
    b, n = f.shape[:2]
    if n > 1:
        c = _scan(quat.from_two_vectors(f[:, :-1], f[:, 1:]))
    else:
        c = np.broadcast_to(quat.identity(), (b, 1, 4))
    sin = np.linalg.norm(np.cross(f, ups), axis=-1)
    f0 = f[:, 0]
    r0 = np.where((sin[:, :1] > 1e-6), _perpendicular(ups[:, 0], f0), fallback_axis(f0))
    r = _perpendicular(quat.rotate(c, r0[:, None]), f)
    good = sin >= _CAP_SIN
    w = _perpendicular(np.broadcast_to(ups, f.shape), f)
    raw = np.arctan2(_dot(np.cross(r, w), f), _dot(r, w))
    prev, nxt = _fill_index(good)
    src = np.minimum(np.where(prev >= 0, prev, nxt), n - 1)
    # roll relative to the transported frame; a line (+-w) is defined modulo pi
    phi = np.unwrap(np.take_along_axis(raw, src, axis=-1), period=np.pi, axis=-1)
    a = np.take_along_axis(phi, np.maximum(prev, 0), axis=-1)
    z = np.take_along_axis(phi, np.minimum(nxt, n - 1), axis=-1)
    index = np.arange(n)
    lam = np.where((prev >= 0) & (nxt < n), (index - prev) / np.maximum(nxt - prev, 1), 0.0)
    lam = np.where(prev < 0, 1.0, lam)
    roll = np.where(good, phi, a + lam * (z - a))
    roll = np.where(np.any(good, axis=-1, keepdims=True), roll, 0.0)
    ys = np.cos(roll)[..., None] * r + np.sin(roll)[..., None] * np.cross(f, r)
    return _frames(f, _perpendicular(ys, f), axis).reshape(*shape[:-1], 4)
