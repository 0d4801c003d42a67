"""Procedural stepping: where the avatar's feet are when only the head and hands are tracked.

A VR headset and two controllers say nothing about the feet, so the legs follow the pelvis by a
small footstep state machine in the spirit of Final IK VRIK's built-in locomotion
(http://www.root-motion.com/finalikdox/html/page16.html) and of "procedural foot placement" in
games: feet stay planted until the body has moved away from them, then step.

Model (world frame, +Y up, heading = yaw about +Y, 0 facing +Z):

- **Desired feet.** The body wants foot ``f`` at ``pelvis_h + R(heading) @ ankle_offsets[f]
  + v * lead``: the pelvis's horizontal position, the ankle's rest offset turned by the heading,
  and a prediction along the horizontal pelvis velocity ``v``, ``lead = prediction * (swing +
  double support)`` seconds ahead (half a step period by default), so that a foot lands about half
  a step length in front of the pelvis as in human walking.
- **Trigger.** A planted foot steps when its desired position is farther than
  ``distance_threshold`` from where it stands, or the heading differs from the foot's yaw by more
  than ``angle_threshold``; only while the other foot is planted and at least ``double_support``
  seconds after the last landing (never both feet in the air). When both feet qualify, feet
  alternate; the very first step goes to the foot farther from its target (largest of
  distance / threshold and angle / threshold). Because the support centre (the midpoint of the
  planted feet) is the mean of the two feet, each foot within the threshold keeps the support
  centre within the threshold of the body's: a body standing still settles with at most one step
  per foot and then never steps again; a crouch (the pelvis dropping) moves nothing horizontally
  and keeps the feet planted.
- **Swing.** ``duration = clip(swing_duration - swing_speedup * speed, min_swing_duration,
  swing_duration)``: faster walking, quicker steps. The step lasts from its start frame to the
  first frame at least ``duration`` later (frame-quantized, so the foot lands exactly on a
  frame). The target is updated during the swing (causal: uses only the current frame): the
  predicted landing position ``desired(t) + v(t) * (landing time - t)``, constant for a constant
  velocity. The foot moves horizontally by the minimum-jerk blend ``s = 10u^3 - 15u^4 + 6u^5``
  (Flash & Hogan 1985) from lift-off to the target, its yaw likewise toward the heading, and
  lifts by ``step_height * sin^2(pi u)`` (zero vertical velocity at lift-off and landing, apex
  ``step_height`` at mid-swing).

Human gait facts behind the defaults (Perry & Burnfield, *Gait Analysis*, 2010; Whittle, *Gait
Analysis*, 2007): swing is ~40% of a stride, double support ~10% twice per stride, cadence
~1.8-2 steps/s and step length ~0.4 x height at ~1.2-1.4 m/s, foot lift a few centimetres. At
1.2 m/s the defaults give a 0.40 s swing, 0.12 s double support, 1.9 steps/s and 0.63 m steps.

**Gait cues** (optional ``cues=``): at a double-support cue a foot steps once its target is
``cue_threshold`` away, ``cue_double_support`` after the last landing, the foot the pelvis
swayed over since the previous cue first; without one, a walking body's step waits up to
``cue_wait``. On the CMU files, cues from the head bob time the steps to ~0.05 s but pick the
wrong foot about half the time, so they are off by default (see :mod:`armatura.vr.gait_phase`).

The state machine is inherently sequential in time. The loop runs over step *events*, not frames:
the next step's start is found by a vectorized search over the remaining frames (in doubling
windows), the whole swing window is filled with numpy, then the search continues. One call plans
one avatar; loop over avatars (each call costs a few numpy operations per step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.vr.gait_phase import cue_interval

__all__ = ["Footsteps", "StepParams", "plan_footsteps"]

#: frames scanned by the first window of the next-step search (doubles until a step is found)
_SEARCH_WINDOW = 64


@dataclass(frozen=True, slots=True)
class StepParams:
    """Footstep thresholds and timing (meters, seconds, radians).

    ``distance_threshold``: a foot steps when its desired position is this far away (0.12 m);
    ``angle_threshold``: or when the heading has turned this much from the foot (35 deg);
    ``swing_duration``: step duration at standstill (0.5 s); ``swing_speedup``: seconds shorter
    per m/s of pelvis speed (0.08); ``min_swing_duration``: the clamp (0.3 s);
    ``double_support``: least time with both feet down between steps (0.12 s);
    ``step_height``: apex of the ankle's lift (0.08 m); ``prediction``: how far ahead the
    desired feet look, as a fraction of the step period ``swing + double_support`` (0.5);
    ``velocity_window``: the trailing window of the pelvis velocity estimate (0.2 s).
    Gait cues (:mod:`armatura.vr.gait_phase`): at a cue a foot steps once its desired
    position is ``cue_threshold`` away (0.05 m), ``cue_double_support`` after the last landing
    (0.03 s); while walking (a cue within the last ``cue_window``, 1.2 s) a step without a cue
    waits ``cue_wait`` (0.25 s) past the usual double support for one.
    """

    distance_threshold: float = 0.12
    angle_threshold: float = math.radians(35.0)
    swing_duration: float = 0.5
    swing_speedup: float = 0.08
    min_swing_duration: float = 0.3
    double_support: float = 0.12
    step_height: float = 0.08
    prediction: float = 0.5
    velocity_window: float = 0.2
    cue_threshold: float = 0.05
    cue_double_support: float = 0.03
    cue_wait: float = 0.25
    cue_window: float = 1.2

    def __post_init__(self) -> None:
        for name in StepParams.__slots__:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValidationError(f"{name}: expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValidationError(f"{name}: expected a finite number >= 0, got {value}")
            object.__setattr__(self, name, float(value))
        for name in ("distance_threshold", "angle_threshold", "min_swing_duration"):
            if getattr(self, name) <= 0:
                raise ValidationError(f"{name}: expected > 0, got {getattr(self, name)}")
        if self.swing_duration < self.min_swing_duration:
            raise ValidationError(
                f"swing_duration: expected >= min_swing_duration {self.min_swing_duration}, "
                f"got {self.swing_duration}"
            )

    def duration(self, speed: ArrayLike) -> Float:
        """Swing duration (s) at horizontal pelvis ``speed`` (m/s)."""
        value = self.swing_duration - self.swing_speedup * np.asarray(speed, dtype=np.float64)
        return np.clip(value, self.min_swing_duration, self.swing_duration)


@dataclass(frozen=True, slots=True)
class Footsteps:
    """Planned feet: ``positions (T, 2, 3)`` ankle positions in world space (0 = left,
    1 = right), ``forward (T, 2, 3)`` unit horizontal foot directions, ``planted (T, 2)`` bool,
    at ``times (T,)``."""

    times: Float
    positions: Float
    forward: Float
    planted: np.ndarray

    def __post_init__(self) -> None:
        times = as_float(self.times, "times")
        if times.ndim != 1:
            raise ValidationError(f"times: expected shape (T,), got {times.shape}")
        count = times.shape[0]
        positions = as_float(self.positions, "positions")
        forward = as_float(self.forward, "forward")
        planted = np.asarray(self.planted)
        for name, arr, want in (
            ("positions", positions, (count, 2, 3)),
            ("forward", forward, (count, 2, 3)),
            ("planted", planted, (count, 2)),
        ):
            if arr.shape != want:
                raise ValidationError(f"{name}: expected shape {want}, got {arr.shape}")
        if planted.dtype != np.bool_:
            raise ValidationError(f"planted: expected a bool array, got {planted.dtype}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "forward", forward)
        object.__setattr__(self, "planted", planted)


def _finite(arr: Float, name: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite values, got NaN or infinity")


def _shaped(x: ArrayLike, name: str, shape: tuple[int, ...]) -> Float:
    arr = as_float(x, name)
    if arr.shape != shape:
        raise ValidationError(f"{name}: expected shape {shape}, got {arr.shape}")
    _finite(arr, name)
    return arr


def _scalar(x: object, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise ValidationError(f"{name}: expected a finite number, got {x!r}")
    value = float(x)
    if not math.isfinite(value):
        raise ValidationError(f"{name}: expected a finite number, got {value}")
    return value


def _trailing_velocity(times: Float, pelvis_h: Float, window: float) -> Float:
    """Causal horizontal velocity ``(T, 2)``: displacement over the trailing ``window``."""
    if times.shape[0] < 2:
        return np.zeros_like(pelvis_h)
    back = np.maximum(times - window, times[0])
    past = np.stack([np.interp(back, times, pelvis_h[:, a]) for a in range(2)], axis=-1)
    span = times - back
    span[0] = times[1] - times[0]  # the first frame looks forward one frame
    past[0] = pelvis_h[0]
    moved = pelvis_h - past
    moved[0] = pelvis_h[1] - pelvis_h[0]
    return moved / span[:, None]


def _stance_side(
    pelvis_h: Float, sin: float, cos: float, ox: Float, prev: int, k: int, least: float = 0.005
) -> int:
    """The foot the body swayed over since the previous cue (the stance foot, which trails
    now and lifts next), or -1 when unknown. Between two double supports the pelvis sways
    toward the stance foot (Perry & Burnfield 2010): the largest sideways departure of its
    path from the chord between the cues, on the heading's x axis, signed as ``ox``."""
    if prev < 0 or k - prev < 3:
        return -1
    path = pelvis_h[prev : k + 1] - pelvis_h[prev]
    side = path[:, 0] * cos - path[:, 1] * sin
    bulge = side - np.linspace(0.0, side[-1], side.size)
    peak = float(bulge[np.argmax(np.abs(bulge))])
    if abs(peak) < least:
        return -1
    match = np.flatnonzero(np.sign(ox) == np.sign(peak))
    return int(match[0]) if match.size == 1 else -1


def _wrap(angle: Float) -> Float:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def plan_footsteps(
    times: ArrayLike,
    pelvis: ArrayLike,
    heading: ArrayLike,
    *,
    ankle_offsets: ArrayLike,
    ankle_height: float,
    floor: float = 0.0,
    params: StepParams = StepParams(),
    velocity: ArrayLike | None = None,
    initial_positions: ArrayLike | None = None,
    cues: ArrayLike | None = None,
) -> Footsteps:
    """Plan both feet for a pelvis trajectory (see the module docstring for the model).

    ``times (T,)`` strictly increasing seconds; ``pelvis (T, 3)`` world hips positions;
    ``heading (T,)`` yaw radians about +Y (0 faces +Z, positive turns +Z toward +X);
    ``ankle_offsets (2, 3)`` the left and right ankle rest positions relative to the pelvis in
    the heading frame (x sideways, z forward; y ignored); planted ankles stand at
    ``floor + ankle_height``. ``velocity (T, 3)`` replaces the default causal pelvis velocity
    (the trailing ``params.velocity_window`` difference; y ignored). ``initial_positions
    (2, 3)`` are the ankles' starting floor positions (y ignored; default: the desired
    positions of the first frame), facing the first heading. ``cues (T,)`` bool marks the
    frames where a step may start early (double support), e.g.
    :func:`~armatura.vr.gait_phase.bob_cues` of the pelvis height and speed; default none (the
    distance and angle triggers alone). While walking (a cue within ``cue_window``) the swing
    fills the cue period less ``double_support`` and the feet lead by ``prediction`` x period.

    Loops over step events, not frames (inherently sequential in time); each event does a
    vectorized search for the next step and fills its swing with numpy.
    """
    if not isinstance(params, StepParams):
        raise ValidationError(f"params: expected StepParams, got {type(params).__name__}")
    t = as_float(times, "times")
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValidationError(f"times: expected shape (T,) with T >= 1, got {t.shape}")
    _finite(t, "times")
    if np.any(np.diff(t) <= 0):
        bad = int(np.argmax(np.diff(t) <= 0)) + 1
        raise ValidationError(
            f"times: expected strictly increasing values, got {t[bad]} after {t[bad - 1]} "
            f"at index {bad}"
        )
    count = t.shape[0]
    p = _shaped(pelvis, "pelvis", (count, 3))
    yaw = _shaped(heading, "heading", (count,))
    offsets = _shaped(ankle_offsets, "ankle_offsets", (2, 3))
    height = _scalar(ankle_height, "ankle_height")
    ground = _scalar(floor, "floor") + height
    pelvis_h = p[:, [0, 2]]
    if velocity is None:
        vel = _trailing_velocity(t, pelvis_h, params.velocity_window)
    else:
        vel = _shaped(velocity, "velocity", (count, 3))[:, [0, 2]]

    # desired ankle floor positions (T, 2 feet, 2 = x, z), all frames at once
    sin, cos = np.sin(yaw), np.cos(yaw)
    ox, oz = offsets[:, 0], offsets[:, 2]
    base = np.empty((count, 2, 2))
    base[..., 0] = pelvis_h[:, None, 0] + cos[:, None] * ox + sin[:, None] * oz
    base[..., 1] = pelvis_h[:, None, 1] - sin[:, None] * ox + cos[:, None] * oz
    speed = np.hypot(vel[:, 0], vel[:, 1])
    if cues is None:
        cue = np.zeros(count, dtype=bool)
    else:
        cue = np.asarray(cues)
        if cue.shape != (count,) or cue.dtype != np.bool_:
            raise ValidationError(f"cues: expected a bool array of shape ({count},), got "
                                  f"{cue.dtype} {cue.shape}")  # fmt: skip
    # while walking the step period is the interval between cues: swing the rest of it
    period = cue_interval(t, cue)
    swing = params.duration(speed)
    last_cue = np.maximum.accumulate(np.where(cue, np.arange(count), -1))
    prev_cue = np.full(count, -1)
    prev_cue[1:] = last_cue[:-1]
    prev_cue = np.where(t - t[np.maximum(prev_cue, 0)] <= 2.0 * params.swing_duration, prev_cue, -1)
    walking = (last_cue >= 0) & (t - t[np.maximum(last_cue, 0)] <= params.cue_window)
    walking &= np.isfinite(period) & (period < 2.0 * params.swing_duration)
    fit = np.clip(np.nan_to_num(period) - params.double_support, params.min_swing_duration, swing)
    swing = np.where(walking, fit, swing)
    lead = params.prediction * np.where(walking, period, swing + params.double_support)
    desired = base + (vel * lead[:, None])[:, None, :]

    if initial_positions is None:
        planted_at = desired[0].copy()
    else:
        planted_at = _shaped(initial_positions, "initial_positions", (2, 3))[:, [0, 2]].copy()
    foot_yaw = np.array([yaw[0], yaw[0]])

    out_h = np.empty((count, 2, 2))
    out_yaw = np.empty((count, 2))
    lift = np.zeros((count, 2))
    planted = np.ones((count, 2), dtype=bool)
    written = [0, 0]  # frames [0, written[f]) of foot f are filled
    last_foot = -1
    start = 0  # first frame where the next step may begin
    d_thr, a_thr = params.distance_threshold, params.angle_threshold
    c_thr = max(params.cue_threshold, 1e-12)

    gate = t[0]  # time from which a step may start without a cue
    while start < count:
        # vectorized search of the first frame >= start where a foot must step: past a
        # threshold after the double support (while walking, only once no cue came for
        # cue_wait), or at a cue past the smaller cue threshold
        found, over = -1, np.zeros(2)
        lo, window = start, _SEARCH_WINDOW
        while lo < count and found < 0:
            hi = min(count, lo + window)
            dist = np.linalg.norm(desired[lo:hi] - planted_at, axis=-1)
            turn = np.abs(_wrap(yaw[lo:hi, None] - foot_yaw))
            score = np.maximum(dist / d_thr, turn / a_thr)  # (n, 2)
            near = np.maximum(dist / c_thr, turn / a_thr)
            wait = np.where(walking[lo:hi], gate + params.cue_wait, gate)
            plain = np.any(score > 1.0, axis=1) & (t[lo:hi] >= wait - 1e-12)
            cued = cue[lo:hi] & np.any(near > 1.0, axis=1)
            hits = np.flatnonzero(plain | cued)
            if hits.size:
                found = lo + int(hits[0])
                over = np.where(cued[hits[0]], near[hits[0]], score[hits[0]])
            lo, window = hi, window * 2
        if found < 0:
            break
        k = found
        sway = _stance_side(pelvis_h, sin[k], cos[k], ox, prev_cue[k], k) if cue[k] else -1
        if over[0] > 1.0 and over[1] > 1.0:
            if sway >= 0:
                foot = sway
            else:
                foot = 1 - last_foot if last_foot >= 0 else int(np.argmax(over))
        else:
            foot = 0 if over[0] > 1.0 else 1
        # fill the planted frames of this foot up to and including the lift-off frame
        out_h[written[foot] : k + 1, foot] = planted_at[foot]
        out_yaw[written[foot] : k + 1, foot] = foot_yaw[foot]
        t0 = t[k]
        land = int(np.searchsorted(t, t0 + swing[k] - 1e-12, side="left"))
        t1 = t[land] if land < count else t0 + swing[k]
        stop = min(land, count - 1)
        seg = slice(k, stop + 1)
        u = (t[seg] - t0) / (t1 - t0)
        blend = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        ahead = np.maximum(t1 - t[seg], 0.0)
        target = desired[seg, foot] + vel[seg] * ahead[:, None]
        out_h[seg, foot] = planted_at[foot] + blend[:, None] * (target - planted_at[foot])
        out_yaw[seg, foot] = foot_yaw[foot] + blend * _wrap(yaw[seg] - foot_yaw[foot])
        lift[seg, foot] = params.step_height * np.sin(np.pi * u) ** 2
        planted[k + 1 : stop + 1, foot] = False
        if land >= count:
            written[foot] = count
            break
        planted[land, foot] = True
        lift[land, foot] = 0.0
        planted_at[foot] = out_h[land, foot]
        foot_yaw[foot] = out_yaw[land, foot]
        written[foot] = land + 1
        last_foot = foot
        gate = t1 + params.double_support
        start = int(np.searchsorted(t, t1 + params.cue_double_support - 1e-12, side="left"))
        start = max(start, land + 1)

    for foot in range(2):
        out_h[written[foot] :, foot] = planted_at[foot]
        out_yaw[written[foot] :, foot] = foot_yaw[foot]
    positions = np.empty((count, 2, 3))
    positions[..., 0] = out_h[..., 0]
    positions[..., 1] = ground + lift
    positions[..., 2] = out_h[..., 1]
    forward = np.zeros((count, 2, 3))
    forward[..., 0] = np.sin(out_yaw)
    forward[..., 2] = np.cos(out_yaw)
    return Footsteps(t, positions, forward, planted)
