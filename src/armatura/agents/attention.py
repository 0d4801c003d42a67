"""Where agents look: head + eye look-at within limits, and eye contact with the player.

**Look-at.** A target's direction in the body frame (body yaw ``atan2(vx, vz)``, +Z forward,
+Y up) gives a gaze yaw ``atan2(x, z)`` and pitch ``atan2(y, hypot(x, z))`` (positive: left of
+Z towards +X, and up). The split follows the eye-head coordination literature: small gaze
shifts are made by the eyes alone, larger ones recruit the head, which then takes about all of
the amplitude beyond an eye-only range (Stahl 1999, Exp. Brain Res. 126:41-54; Guitton & Volle
1987, J. Neurophysiol. 58:427-459). So the head turns by the gaze angle less ``eye_only``
(15 deg), up to ``head_yaw`` 70 deg / ``head_pitch`` 30 deg (inside the active cervical range of
healthy adults, about 70-80 deg of rotation each way; Youdas et al. 1992, Phys. Ther.
72:770-780), and the eyes cover what remains, measured in the head's own frame, up to
``eye_yaw`` / ``eye_pitch`` 35 deg (the eyes can reach about 50 deg but seldom leave the
central 30-35 deg when the head is free). A target outside head + eye range clamps: head and
eyes rest at their limits on the side the target was last seen, so a target circling behind
the agent does not flip the head from one shoulder to the other; ``on_target`` is False.
The optional ``head_speed`` (rad/s) rate-limits the head; the eyes make up the lag.

**Eye contact.** In conversation people look at each other for a share of the time, in bouts
of a few seconds separated by glances away (Argyle & Cook 1976, *Gaze and Mutual Gaze*: each
partner looks at the other about 60 % of the time, individual glances around 3 s, mutual gaze
around 1.5 s). Strangers look less: by default 30 % with 1.5 s bouts. :func:`eye_contact_schedule`
is an alternating renewal process with gamma-distributed bout and glance-away durations, whose
long-run share is ``bout / (bout + glance_away)``. Passers-by practise Goffman's *civil
inattention* (1963, *Behavior in Public Places*): they look at each other up to about eight
feet (2.4 m) and then cast their eyes down as they pass; :func:`eye_contact` drops contact for a
walking agent nearer than ``passing_distance``, and for a player beyond ``social_distance`` or
outside head + eye reach. Without contact an agent looks at its speaker, if any, or ahead along
its path. Conventions: see ``docs/conventions.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float
from armatura.errors import ValidationError

__all__ = [
    "Look",
    "LookLimits",
    "eye_contact",
    "eye_contact_schedule",
    "gaze_targets",
    "headings_from_velocities",
    "look",
]

Bool = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class LookLimits:
    """Angle limits in radians (see the module docstring); ``head_speed`` in rad/s or None."""

    head_yaw: float = math.radians(70.0)
    head_pitch: float = math.radians(30.0)
    eye_yaw: float = math.radians(35.0)
    eye_pitch: float = math.radians(35.0)
    eye_only: float = math.radians(15.0)
    head_speed: float | None = None

    def __post_init__(self) -> None:
        for name in ("head_yaw", "head_pitch", "eye_yaw", "eye_pitch", "eye_only"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= math.pi:
                raise ValidationError(f"{name}: expected an angle in [0, pi] radians, got {v!r}")
        if self.eye_only > min(self.eye_yaw, self.eye_pitch):
            raise ValidationError(f"eye_only: expected <= the eye limits, got {self.eye_only}")
        s = self.head_speed
        if s is not None and (not isinstance(s, int | float) or not math.isfinite(s) or s <= 0):
            raise ValidationError(f"head_speed: expected None or a rate > 0 rad/s, got {s!r}")


@dataclass(frozen=True, slots=True)
class Look:
    """``(T, N)`` head yaw/pitch relative to the body, eye yaw/pitch relative to the head
    (radians), and ``on_target``: the eyes reach the target."""

    head_yaw: Float
    head_pitch: Float
    eye_yaw: Float
    eye_pitch: Float
    on_target: Bool


def _times(times: ArrayLike) -> Float:
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError(f"times: expected finite increasing seconds (T,), got {t.shape}")
    return t


def _points(value: ArrayLike, name: str, lead: tuple[int, ...], height: float) -> Float:
    """``(*lead, 2)`` ground (x, z) lifted to ``height``, or ``(*lead, 3)`` as given."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape[:-1] != lead or a.shape[-1:] not in ((2,), (3,)) or not np.all(np.isfinite(a)):
        raise ValidationError(f"{name}: expected finite {(*lead, '2 or 3')}, got {a.shape}")
    if a.shape[-1] == 3:
        return a
    return np.stack([a[..., 0], np.full(lead, height), a[..., 1]], axis=-1)


def _angles(d: Float) -> tuple[Float, Float]:
    return np.arctan2(d[..., 0], d[..., 2]), np.arctan2(d[..., 1], np.hypot(d[..., 0], d[..., 2]))


def _rot_y(d: Float, angle: Float) -> Float:
    """Rotate ``d (..., 3)`` by ``-angle`` about +Y: world to a frame yawed by ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([d[..., 0] * c - d[..., 2] * s, d[..., 1], d[..., 0] * s + d[..., 2] * c], -1)


def _split(angle: Float, eye_only: float, limit: float) -> Float:
    return np.clip(np.sign(angle) * np.maximum(np.abs(angle) - eye_only, 0.0), -limit, limit)


def look(
    times: ArrayLike,
    positions: ArrayLike,
    headings: ArrayLike,
    targets: ArrayLike,
    *,
    limits: LookLimits | None = None,
    eye_height: float = 1.6,
) -> Look:
    """Head and eye angles for agents at ``positions (T, N, 2)`` (eyes at ``eye_height``) or
    ``(T, N, 3)`` (the eyes), facing ``headings (T, N)``, looking at ``targets (T, N, 3)``
    (a NaN target: look ahead, ``on_target`` False)."""
    lim = LookLimits() if limits is None else limits
    t = _times(times)
    h = np.asarray(headings, dtype=np.float64)
    if h.ndim != 2 or h.shape[0] != t.size or not np.all(np.isfinite(h)):
        raise ValidationError(f"headings: expected finite (T, N) with T={t.size}, got {h.shape}")
    eyes = _points(positions, "positions", h.shape, eye_height)
    tg = np.asarray(targets, dtype=np.float64)
    if tg.shape != (*h.shape, 3) or np.any(np.isinf(tg)):
        raise ValidationError(f"targets: expected (T, N, 3) = {(*h.shape, 3)}, got {tg.shape}")
    body = _rot_y(tg - eyes, h)
    valid = np.all(np.isfinite(body), axis=-1) & (
        np.linalg.norm(np.nan_to_num(body), axis=-1) > 1e-9
    )
    body = np.where(valid[..., None], body, [0.0, 0.0, 1.0])
    yaw, pitch = _angles(body)
    out = np.abs(yaw) > lim.head_yaw + lim.eye_yaw
    side = np.where(yaw < 0, -1.0, 1.0)
    seen = np.where(~out & valid, np.arange(t.size)[:, None], -1)
    last = np.maximum.accumulate(seen, axis=0)  # last frame the target was within reach
    held = np.take_along_axis(side, np.maximum(last, 0), axis=0)
    side = np.where(out & (last >= 0), held, side)
    yaw = np.where(out, side * np.abs(yaw), yaw)
    head_yaw = _split(yaw, lim.eye_only, lim.head_yaw)
    head_pitch = _split(pitch, lim.eye_only, lim.head_pitch)
    if lim.head_speed is not None and t.size > 1:
        step = lim.head_speed * np.diff(t)
        for k in range(1, t.size):  # a loop over frames, vectorized over agents
            for a in (head_yaw, head_pitch):
                a[k] = a[k - 1] + np.clip(a[k] - a[k - 1], -step[k - 1], step[k - 1])
    local = _rot_y(body, head_yaw)
    c, s = np.cos(head_pitch), np.sin(head_pitch)
    local = np.stack([local[..., 0], local[..., 1] * c - local[..., 2] * s,
                      local[..., 1] * s + local[..., 2] * c], axis=-1)  # fmt: skip
    eye_yaw, eye_pitch = _angles(local)
    reached = (np.abs(eye_yaw) <= lim.eye_yaw + 1e-12) & (
        np.abs(eye_pitch) <= lim.eye_pitch + 1e-12
    )
    eye_yaw = np.where(out, side * lim.eye_yaw, np.clip(eye_yaw, -lim.eye_yaw, lim.eye_yaw))
    eye_pitch = np.clip(eye_pitch, -lim.eye_pitch, lim.eye_pitch)
    return Look(head_yaw, head_pitch, eye_yaw, eye_pitch, valid & ~out & reached)


def eye_contact_schedule(
    times: ArrayLike,
    count: int,
    *,
    share: float | None = 0.3,
    rng: np.random.Generator,
    bout: float = 1.5,
    glance_away: float | None = None,
    shape: float = 2.0,
) -> Bool:
    """``(T, N)``: when each of ``count`` agents wants eye contact with the player.

    Bouts of contact (mean ``bout`` s) alternate with glances away (mean ``glance_away`` s,
    default ``bout * (1 - share) / share``; give ``share=None`` to set it directly), both
    gamma-distributed with shape ``shape`` (coefficient of variation ``1 / sqrt(shape)``).
    Each agent's process starts from a random phase, independent of the others."""
    t = _times(times)
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 0:
        raise ValidationError(f"count: expected an integer >= 0, got {count!r}")
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng: expected a numpy Generator, got {type(rng).__name__}")
    for name, v in (("bout", bout), ("shape", shape)):
        if not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise ValidationError(f"{name}: expected a number > 0, got {v!r}")
    if (share is None) == (glance_away is None):
        raise ValidationError("share, glance_away: give exactly one of them")
    if share is not None:
        if not isinstance(share, int | float) or not 0 <= share <= 1:
            raise ValidationError(f"share: expected a fraction in [0, 1], got {share!r}")
        if share in (0, 1):
            return np.full((t.size, count), bool(share))
        away = bout * (1.0 - share) / share
    else:
        if (
            not isinstance(glance_away, int | float)
            or not math.isfinite(glance_away)
            or glance_away <= 0
        ):
            raise ValidationError(f"glance_away: expected a number > 0, got {glance_away!r}")
        away = float(glance_away)
    cycle = bout + away
    burn = 5.0 * cycle  # start well before times[0], so the process is near stationary there
    tau = t - t[0] + burn
    first = rng.random(count) < bout / cycle  # True: the first interval is a bout
    pairs = math.ceil(tau[-1] / cycle * 1.3) + 8
    durations = np.zeros((count, 0))
    while durations.shape[1] == 0 or (count and durations.sum(axis=1).min() <= tau[-1]):
        j = np.arange(durations.shape[1], durations.shape[1] + 2 * pairs)
        contact = (j % 2 == 0)[None, :] == first[:, None]
        scale = np.where(contact, bout, away) / shape
        durations = np.concatenate([durations, rng.gamma(shape, scale)], axis=1)
    ends = np.cumsum(durations, axis=1)  # (N, M) interval end times
    if count == 0:
        return np.zeros((t.size, 0), dtype=bool)
    span = ends[:, -1].max() + 1.0
    offset = span * np.arange(count)
    flat = (ends + offset[:, None]).ravel()
    k = np.searchsorted(flat, tau[None, :] + offset[:, None], side="right")
    k -= (ends.shape[1] * np.arange(count))[:, None]
    return ((k % 2 == 0) == first[:, None]).T


def headings_from_velocities(velocities: ArrayLike, *, min_speed: float = 0.1) -> Float:
    """``(T, N)`` body yaw ``atan2(vx, vz)`` from ``velocities (T, N, 2 | 3)``; below
    ``min_speed`` the last heading is kept (0, facing +Z, before any motion)."""
    v = np.asarray(velocities, dtype=np.float64)
    if v.ndim != 3 or v.shape[-1] not in (2, 3) or not np.all(np.isfinite(v)):
        raise ValidationError(f"velocities: expected finite (T, N, 2 or 3), got {v.shape}")
    vx, vz = v[..., 0], v[..., -1]
    moving = np.hypot(vx, vz) >= min_speed
    yaw = np.where(moving, np.arctan2(vx, vz), 0.0)
    last = np.maximum.accumulate(np.where(moving, np.arange(v.shape[0])[:, None], -1), axis=0)
    return np.where(last >= 0, np.take_along_axis(yaw, np.maximum(last, 0), axis=0), 0.0)


def _headings(headings: ArrayLike | None, v: Float, min_speed: float) -> Float:
    if headings is None:
        return headings_from_velocities(v, min_speed=min_speed)
    h = np.asarray(headings, dtype=np.float64)
    if h.shape != v.shape[:2] or not np.all(np.isfinite(h)):
        raise ValidationError(f"headings: expected finite {v.shape[:2]}, got {h.shape}")
    return h


def eye_contact(
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    player: ArrayLike,
    schedule: ArrayLike,
    *,
    eye_height: float = 1.6,
    social_distance: float = 4.0,
    passing_distance: float = 2.4,
    limits: LookLimits | None = None,
    min_speed: float = 0.1,
    headings: ArrayLike | None = None,
) -> Bool:
    """``(T, N)``: the ``schedule`` gated by the situation: the player within
    ``social_distance`` (m, ground plane), within head + eye yaw reach of the body, and not
    a passer-by's civil inattention (walking at ``min_speed`` or more, nearer than
    ``passing_distance``). ``headings (T, N)`` default to :func:`headings_from_velocities`."""
    lim = LookLimits() if limits is None else limits
    t = _times(times)
    v = np.asarray(velocities, dtype=np.float64)
    if v.ndim != 3 or v.shape[0] != t.size:
        raise ValidationError(f"velocities: expected (T, N, 2 or 3) with T={t.size}, got {v.shape}")
    lead = v.shape[:2]
    eyes = _points(positions, "positions", lead, eye_height)
    head = _points(player, "player", (t.size,), eye_height)
    sched = np.asarray(schedule)
    if sched.shape != lead or sched.dtype != np.bool_:
        raise ValidationError(
            f"schedule: expected a bool array {lead}, got {sched.dtype} {sched.shape}"
        )
    body = _headings(headings, v, min_speed)
    yaw, _ = _angles(_rot_y(head[:, None, :] - eyes, body))
    dist = np.hypot(head[:, None, 0] - eyes[..., 0], head[:, None, 2] - eyes[..., 2])
    walking = np.hypot(v[..., 0], v[..., -1]) >= min_speed
    passing = walking & (dist < passing_distance)
    return (
        sched & (dist <= social_distance) & (np.abs(yaw) <= lim.head_yaw + lim.eye_yaw) & ~passing
    )


def gaze_targets(
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    player: ArrayLike,
    schedule: ArrayLike,
    *,
    eye_height: float = 1.6,
    speakers: ArrayLike | None = None,
    lookahead: float = 3.0,
    social_distance: float = 4.0,
    passing_distance: float = 2.4,
    limits: LookLimits | None = None,
    min_speed: float = 0.1,
    headings: ArrayLike | None = None,
) -> Float:
    """``(T, N, 3)`` look-at points: the player's eyes while :func:`eye_contact` holds (the
    gating keywords are its), else the eyes of agent ``speakers[t, n]`` (``(T, N)`` ints, -1:
    none), else a point ``lookahead`` m ahead along the agent's heading at eye height."""
    v = np.asarray(velocities, dtype=np.float64)
    contact = eye_contact(
        times, positions, v, player, schedule, eye_height=eye_height,
        social_distance=social_distance, passing_distance=passing_distance, limits=limits,
        min_speed=min_speed, headings=headings,
    )  # fmt: skip
    eyes = _points(positions, "positions", v.shape[:2], eye_height)
    head = _points(player, "player", (v.shape[0],), eye_height)
    yaw = _headings(headings, v, min_speed)
    ahead = eyes + lookahead * np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)
    out = np.where(contact[..., None], head[:, None, :], ahead)
    if speakers is not None:
        sp = np.asarray(speakers)
        n = v.shape[1]
        if sp.shape != v.shape[:2] or not np.issubdtype(sp.dtype, np.integer) or np.any(sp >= n):
            raise ValidationError(f"speakers: expected ints in [-1, {n}) of shape {v.shape[:2]}")
        other = np.take_along_axis(eyes, np.maximum(sp, 0)[..., None], axis=1)
        use = (sp >= 0) & ~contact & (sp != np.arange(n))
        out = np.where(use[..., None], other, out)
    return out
