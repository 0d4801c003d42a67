"""Eye gaze: aiming eye joints, and conversational fixations with saccades between them.

**Aiming** (:func:`look_at`). An eye joint's local rotation (relative to the head, rest pose
aligned with the head) is split as in Fick's coordinates: a yaw ``psi`` about the head's up
axis applied after a pitch ``theta`` about its right axis (``up x forward``, +X by default), so
``q = R(up, psi) R(right, theta)`` takes ``forward`` to the target direction. With +Y up and +Z
forward, a positive yaw looks toward +X (the character's left) and a positive pitch looks
down. Both angles are clamped to :class:`EyeLimits`, the human oculomotor range: about
+-45-55 deg horizontally and +45 / -60 deg vertically at the extremes (Guitton & Volle 1987,
*J. Neurophysiol.* 58:427; Leigh & Zee, *The Neurology of Eye Movements*, 5th ed., ch. 7),
while in natural viewing the eyes stay within about +-35-40 deg, with upgaze shrinking with age
(Chamberlain 1971, *Am. J. Optom.* 48:306: ~25 deg upward excursion above age 60). Defaults:
40 deg horizontally, 25 deg up, 35 deg down. A target behind the head is clamped to the edge
of the range on its own side, never flipped to the front.

**Conversation** (:func:`gaze`). Gaze alternates between bouts of eye contact (fixating the
target) and of aversion. Listeners look at the speaker about 60-75% of the time and speakers
at the listener about 40% (Kendon 1967, *Acta Psychol.* 26:22; Argyle & Cook 1976, *Gaze and
Mutual Gaze*), with gazes of a few seconds and mutual gaze bouts of ~1-3 s; so ``contact``
(default 0.6) is the share of time spent on the target and ``contact_bout`` (default 2 s) the
mean bout. Aversion bouts, of mean ``contact_bout * (1 - contact) / contact`` so that the
shares come out right, are split into fixations of about ``aversion_fixation`` s on points
``aversion`` (8-20 deg) away from the target, sideways or down (Andrist et al. 2014, *HRI*:
aversions in conversation are mostly sideways and downward). Bout durations are
``min_fixation`` plus a gamma of shape ``shape`` (means exact, no draw shorter than
``min_fixation``). Both eyes fixate the same 3-D point, so they converge.

Saccades between fixations follow the main sequence, ``duration = 21 ms + 2.2 ms/deg *
amplitude`` (Carpenter 1988, *Movements of the Eyes*; Baloh et al. 1975, *Neurology* 25:1065),
the amplitude being the larger of the two eyes' changes of gaze direction; the yaw and pitch
move along a minimum-jerk profile (bell-shaped velocity). During a contact fixation the eyes
pursue a moving target.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float, as_quat, as_vec3, broadcast
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["EyeLimits", "Gaze", "gaze", "look_at", "saccade_duration"]

_X, _Y, _Z = np.eye(3)


@dataclass(frozen=True, slots=True)
class EyeLimits:
    """Largest eye rotations in radians: ``horizontal`` either way, ``up`` and ``down``."""

    horizontal: float = float(np.radians(40.0))
    up: float = float(np.radians(25.0))
    down: float = float(np.radians(35.0))

    def __post_init__(self) -> None:
        for name in ("horizontal", "up", "down"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 <= value <= np.pi / 2):
                raise ValidationError(f"{name}: expected an angle in [0, pi/2] rad, got {value}")


def saccade_duration(amplitude: ArrayLike) -> Float:
    """Main-sequence duration in seconds of saccades of ``amplitude`` radians."""
    return 0.021 + 0.0022 * np.degrees(np.abs(as_float(amplitude, "amplitude")))


def _basis(forward: ArrayLike, up: ArrayLike) -> tuple[Float, Float, Float]:
    f = as_vec3(forward, "forward")
    u = as_vec3(up, "up")
    if f.shape != (3,) or u.shape != (3,):
        raise ValidationError(f"forward, up: expected shape (3,), got {f.shape} and {u.shape}")
    if np.linalg.norm(f) == 0:
        raise ValidationError("forward: expected a non-zero vector, got (0, 0, 0)")
    f = f / np.linalg.norm(f)
    u = u - np.dot(u, f) * f  # keep only the part perpendicular to forward
    if np.linalg.norm(u) < 1e-9:
        raise ValidationError(
            f"up: expected a vector not parallel to forward {f.tolist()}, "
            f"got {np.asarray(up).tolist()}"
        )
    u = u / np.linalg.norm(u)
    return f, u, np.cross(u, f)


def _angles(d: Float, basis: tuple[Float, Float, Float], limits: EyeLimits) -> Float:
    """Clamped ``(yaw, pitch)`` ``(..., 2)`` that aim ``forward`` along directions ``d``."""
    f, u, s = basis
    x, y, z = d @ s, d @ u, d @ f
    yaw = np.clip(np.arctan2(x, z), -limits.horizontal, limits.horizontal)
    elevation = np.clip(np.arctan2(y, np.hypot(x, z)), -limits.down, limits.up)
    return np.stack([yaw, -elevation], axis=-1)


def _rotation(angles: Float, basis: tuple[Float, Float, Float]) -> Float:
    _, u, s = basis
    return quat.multiply(
        quat.from_axis_angle(u, angles[..., 0]), quat.from_axis_angle(s, angles[..., 1])
    )


def _direction(angles: Float) -> Float:
    """Gaze direction of ``(yaw, pitch)`` in the default frame (+Z forward, +Y up)."""
    yaw, pitch = angles[..., 0], angles[..., 1]
    return np.stack([np.sin(yaw) * np.cos(pitch), -np.sin(pitch), np.cos(yaw) * np.cos(pitch)], -1)


def look_at(
    eye_positions: ArrayLike,
    targets: ArrayLike,
    *,
    forward: ArrayLike = (0.0, 0.0, 1.0),
    up: ArrayLike = (0.0, 1.0, 0.0),
    limits: EyeLimits | None = None,
    head_rotation: ArrayLike | None = None,
) -> Float:
    """Local eye rotations ``(..., 4)`` aiming each eye's ``forward`` at its target.

    ``eye_positions`` and ``targets`` ``(..., 3)`` broadcast. Without ``head_rotation`` they
    are in head space; with it ``(..., 4)`` they are in the head's parent space and the
    direction is brought into the head's frame first. Yaw and pitch are clamped to ``limits``
    (default :class:`EyeLimits`); a target on the eye itself gives the identity.
    """
    limits = EyeLimits() if limits is None else limits
    if not isinstance(limits, EyeLimits):
        raise ValidationError(f"limits: expected EyeLimits, got {type(limits).__name__}")
    eyes = as_vec3(eye_positions, "eye_positions")
    points = as_vec3(targets, "targets")
    broadcast("look_at", eyes[..., 0], points[..., 0])
    if not (np.all(np.isfinite(eyes)) and np.all(np.isfinite(points))):
        raise ValidationError("look_at: expected finite eye_positions and targets")
    d = points - eyes
    if head_rotation is not None:
        head = as_quat(head_rotation, "head_rotation")
        broadcast("look_at", d[..., 0], head[..., 0])
        d = quat.rotate(quat.conjugate(quat.normalize(head)), d)
    basis = _basis(forward, up)
    return _rotation(_angles(d, basis, limits), basis)


@dataclass(frozen=True, slots=True)
class Gaze:
    """Eye rotations over time, and the fixations they came from.

    ``left`` / ``right`` ``(T, 4)`` are local eye rotations at ``times (T,)``; ``contact (T,)``
    is True where the eyes rest on the target (not mid-saccade). Fixation ``i`` starts with a
    saccade at ``fixation_starts[i]`` lasting ``saccade_durations[i]`` (0 for the first) of
    ``saccade_amplitudes[i]`` radians; ``fixation_points[i]`` is where it looks (for a contact
    fixation the target's position at its start), ``fixation_contact[i]`` whether it is one.
    """

    times: Float
    left: Float
    right: Float
    contact: NDArray[np.bool_]
    fixation_starts: Float
    fixation_points: Float
    fixation_contact: NDArray[np.bool_]
    saccade_durations: Float
    saccade_amplitudes: Float

    def __post_init__(self) -> None:
        times = as_float(self.times, "times")
        n = times.size
        f = np.shape(self.fixation_starts)[0] if np.ndim(self.fixation_starts) else -1
        shapes = {
            "times": ((n,), times.shape),
            "left": ((n, 4), np.shape(self.left)),
            "right": ((n, 4), np.shape(self.right)),
            "contact": ((n,), np.shape(self.contact)),
            "fixation_starts": ((f,), np.shape(self.fixation_starts)),
            "fixation_points": ((f, 3), np.shape(self.fixation_points)),
            "fixation_contact": ((f,), np.shape(self.fixation_contact)),
            "saccade_durations": ((f,), np.shape(self.saccade_durations)),
            "saccade_amplitudes": ((f,), np.shape(self.saccade_amplitudes)),
        }
        for name, (want, got) in shapes.items():
            if want != got:
                raise ValidationError(f"{name}: expected shape {want}, got {got}")
        for name in ("contact", "fixation_contact"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=bool))


def _bouts(span: float, contact: float, rng: np.random.Generator, opts: dict[str, float]) -> Float:
    """``(B, 2)`` rows ``(start, is_contact)`` of alternating bouts covering ``[0, span]``."""
    low, shape = opts["min_fixation"], opts["shape"]
    mean_on = opts["contact_bout"]
    if contact in (0.0, 1.0):
        return np.array([[0.0, contact]])
    mean_off = mean_on * (1.0 - contact) / contact
    if mean_off < 2.0 * low:  # keep aversions drawable: lengthen both bouts in proportion
        mean_off, mean_on = 2.0 * low, 2.0 * low * contact / (1.0 - contact)
    rows, t, on = [], 0.0, bool(rng.random() < contact)
    first = True
    while t < span:  # one draw per bout, not per frame
        mean = mean_on if on else mean_off
        length = low + rng.gamma(shape, (mean - low) / shape)
        if first:  # the clip starts mid-bout
            length, first = max(length * rng.random(), low), False
        rows.append((t, float(on)))
        t, on = t + length, not on
    return np.array(rows)


def _split(bouts: Float, span: float, rng: np.random.Generator, opts: dict[str, float]) -> Float:
    """Fixations ``(F, 2)`` ``(start, is_contact)``: aversion bouts cut into pieces."""
    low, piece = opts["min_fixation"], opts["aversion_fixation"]
    ends = np.append(bouts[1:, 0], max(span, bouts[-1, 0]))
    rows = []
    for (start, on), end in zip(bouts, ends, strict=True):
        length = end - start
        count = 1 if on else max(1, min(round(length / piece), int(length // low)))
        if count == 1:
            rows.append((start, on))
            continue
        shares = rng.dirichlet(np.full(count, 4.0))
        cuts = start + np.cumsum(low + (length - count * low) * shares)[:-1]
        rows.extend((c, on) for c in np.concatenate([[start], cuts]))
    return np.array(rows)


_FRAME = (_Z, _Y, _X)  # forward, up, right of the head in gaze()


def _amplitudes(origin: Float, points_at: Float, eyes: Float, limits: EyeLimits) -> Float:
    """Saccade amplitudes: the larger change of gaze direction of the two eyes (0 first)."""
    end = _angles(points_at[1:, None, :] - eyes, _FRAME, limits)
    cosine = np.clip(np.sum(_direction(origin[1:]) * _direction(end), axis=-1), -1.0, 1.0)
    return np.concatenate([[0.0], np.arccos(cosine).max(axis=-1)])


def _saccades(
    starts: Float,
    on: NDArray[np.bool_],
    away: Float,
    eyes: Float,
    target_at: Callable[[Float], Float],
    limits: EyeLimits,
) -> tuple[Float, Float, Float]:
    """Fixation points at ``starts``, each saccade's starting angles ``(F, 2, 2)`` (zeros for
    the first) and main-sequence durations (0 for the first)."""
    points_at = np.where(on[:, None], target_at(starts), away)
    # saccade i runs from where fixation i-1 looks at starts[i] to where fixation i looks
    before = np.where(on[:-1, None], target_at(starts[1:]), points_at[:-1])
    origin = np.concatenate(
        [np.zeros((1, 2, 2)), _angles(before[:, None, :] - eyes, _FRAME, limits)]
    )
    amplitudes = _amplitudes(origin, points_at, eyes, limits)
    durations = np.concatenate([[0.0], saccade_duration(amplitudes[1:])])
    return points_at, origin, durations


def gaze(
    times: ArrayLike,
    *,
    eye_positions: ArrayLike,
    target: ArrayLike,
    contact: float = 0.6,
    rng: np.random.Generator,
    contact_bout: float = 2.0,
    aversion_fixation: float = 1.0,
    min_fixation: float = 0.3,
    shape: float = 4.0,
    aversion: tuple[float, float] = (float(np.radians(8.0)), float(np.radians(20.0))),
    limits: EyeLimits | None = None,
) -> Gaze:
    """Conversational gaze at ``target`` over ``times`` (see the module docstring).

    ``eye_positions (2, 3)`` are the left then right eye in head space (+Z forward, +Y up);
    ``target`` is ``(3,)`` or ``(T, 3)`` in head space. ``contact`` in [0, 1] is the share of
    time on the target.
    """
    limits = EyeLimits() if limits is None else limits
    if not isinstance(limits, EyeLimits):
        raise ValidationError(f"limits: expected EyeLimits, got {type(limits).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    grid = as_float(times, "times")
    if grid.ndim != 1 or grid.size == 0:
        raise ValidationError(f"times: expected a non-empty shape (T,), got {grid.shape}")
    if not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0):
        raise ValidationError("times: expected finite, strictly increasing times")
    eyes = as_vec3(eye_positions, "eye_positions")
    if eyes.shape != (2, 3) or not np.all(np.isfinite(eyes)):
        raise ValidationError(f"eye_positions: expected finite shape (2, 3), got {eyes.shape}")
    points = as_vec3(target, "target")
    if points.shape not in ((3,), (grid.size, 3)) or not np.all(np.isfinite(points)):
        raise ValidationError(
            f"target: expected finite shape (3,) or (T={grid.size}, 3), got {points.shape}"
        )
    points = np.broadcast_to(points, (grid.size, 3))
    if not (np.isfinite(contact) and 0.0 <= contact <= 1.0):
        raise ValidationError(f"contact: expected a share in [0, 1], got {contact}")
    longest = float(saccade_duration(np.hypot(2 * limits.horizontal, limits.up + limits.down)))
    if not (np.isfinite(min_fixation) and min_fixation > longest):
        raise ValidationError(
            f"min_fixation: expected more than the longest saccade within limits "
            f"({longest:.3f} s), got {min_fixation}"
        )
    for value, name in ((contact_bout, "contact_bout"), (aversion_fixation, "aversion_fixation")):
        if not (np.isfinite(value) and value > min_fixation):
            raise ValidationError(f"{name}: expected more than min_fixation, got {value}")
    if not (np.isfinite(shape) and shape > 0):
        raise ValidationError(f"shape: expected a positive number, got {shape}")
    low_angle, high_angle = (float(a) for a in aversion)
    if not (np.isfinite(high_angle) and 0.0 < low_angle <= high_angle <= np.pi / 2):
        raise ValidationError(f"aversion: expected angles 0 < low <= high <= pi/2, got {aversion}")
    opts = {
        "min_fixation": float(min_fixation),
        "contact_bout": float(contact_bout),
        "aversion_fixation": float(aversion_fixation),
        "shape": float(shape),
    }
    t = grid - grid[0]
    span = float(t[-1])
    fix = _split(_bouts(span, float(contact), rng, opts), span, rng, opts)
    planned, on = fix[:, 0], fix[:, 1] > 0.5
    count = planned.size

    def target_at(when: Float) -> Float:
        return np.stack([np.interp(when, t, points[:, k]) for k in range(3)], axis=-1)

    # aversion points: the target direction from the eyes' midpoint, turned sideways or down
    middle = eyes.mean(axis=0)
    aim = target_at(planned) - middle
    distance = np.maximum(np.linalg.norm(aim, axis=-1), 1e-3)
    magnitude = rng.uniform(low_angle, high_angle, count)
    heading = rng.uniform(-np.pi, 0.0, count)  # 0 right of the target, -pi/2 below, -pi left
    yaw = np.arctan2(aim[:, 0], aim[:, 2]) + magnitude * np.cos(heading)
    elevation = np.arctan2(aim[:, 1], np.hypot(aim[:, 0], aim[:, 2])) + magnitude * np.sin(heading)
    away = middle + distance[:, None] * np.stack(
        [np.sin(yaw) * np.cos(elevation), np.sin(elevation), np.cos(yaw) * np.cos(elevation)], -1
    )
    # a saccade onto the target starts early, so that each contact bout keeps its drawn
    # length on the target (and `contact` its share); other saccades start on time
    _, _, durations = _saccades(planned, on, away, eyes, target_at, limits)
    arrive = planned + np.where(on, 0.0, durations)
    starts = np.where(on, planned - durations, planned)
    starts[1:] = np.maximum(starts[1:], arrive[:-1])
    points_at, origin, durations = _saccades(starts, on, away, eyes, target_at, limits)

    index = np.searchsorted(starts, t, side="right") - 1
    looked = np.where(on[index][:, None], points, points_at[index])  # (T, 3)
    now = _angles(looked[:, None, :] - eyes, _FRAME, limits)  # (T, 2 eyes, 2 angles)
    u = np.clip((t - starts[index]) / np.maximum(durations[index], 1e-12), 0.0, 1.0)
    u = np.where(durations[index] > 0, u, 1.0)
    s = (u**3 * (10.0 - 15.0 * u + 6.0 * u * u))[:, None, None]  # minimum jerk
    rotations = _rotation(origin[index] + s * (now - origin[index]), _FRAME)
    arrived = t >= starts[index] + durations[index]
    return Gaze(
        times=grid,
        left=rotations[:, 0],
        right=rotations[:, 1],
        contact=on[index] & arrived,
        fixation_starts=starts + grid[0],
        fixation_points=points_at,
        fixation_contact=on,
        saccade_durations=durations,
        saccade_amplitudes=_amplitudes(origin, points_at, eyes, limits),
    )
