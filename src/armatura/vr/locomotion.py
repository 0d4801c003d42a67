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
  frame); its phase is ``u = (t - lift-off) / duration``, clipped to 1 on the landing frame,
  so the swing never needs the time of a frame not yet seen. The target is updated during the
  swing (causal: uses only the current frame): the predicted landing position ``desired(t) +
  v(t) * (lift-off + duration - t)``, constant for a constant velocity. The foot moves
  horizontally by the minimum-jerk blend ``s = 10u^3 - 15u^4 + 6u^5`` (Flash & Hogan 1985) from
  lift-off to the target, its yaw likewise toward the heading, and lifts by ``step_height *
  sin^2(pi u)`` (zero vertical velocity at lift-off and landing, apex ``step_height`` at
  mid-swing).

Human gait facts behind the defaults (Perry & Burnfield, *Gait Analysis*, 2010; Whittle, *Gait
Analysis*, 2007): swing is ~40% of a stride, double support ~10% twice per stride, cadence
~1.8-2 steps/s and step length ~0.4 x height at ~1.2-1.4 m/s, foot lift a few centimetres. At
1.2 m/s the defaults give a 0.40 s swing, 0.12 s double support, 1.9 steps/s and 0.63 m steps.

**Gait cues** (optional ``cues=``): at a double-support cue a foot steps once its target is
``cue_threshold`` away, ``cue_double_support`` after the last landing, the foot the pelvis
swayed over since the previous cue first; without one, a walking body's step waits up to
``cue_wait``. On the CMU files, cues from the head bob time the steps to ~0.05 s but pick the
wrong foot about half the time, so they are off by default (see :mod:`armatura.vr.gait_phase`).

Everything is causal (the velocity is zero on the first frame), so
:class:`~armatura.vr.locomotion_steps.LiveSteps` stepping one frame at a time (for
:class:`armatura.vr.live.LiveAvatar`) gives the same plan.

The state machine is inherently sequential in time. The loop runs over step *events*, not frames:
the next step's start is found by a vectorized search over the remaining frames (in doubling
windows), the whole swing window is filled with numpy, then the search continues. One call plans
one avatar; loop over avatars (each call costs a few numpy operations per step). The step
machinery (trigger, foot, swing) is :mod:`armatura.vr.locomotion_steps`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float, finite
from armatura.errors import ValidationError
from armatura.vr.gait_phase import cue_interval
from armatura.vr.locomotion_steps import Plan, choose_foot, stance_side, swing, trigger

__all__ = ["Footsteps", "StepParams", "plan_footsteps", "sit_forward"]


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
    ``lateral_support``: the trigger's distance eases its sideways part by this many times
    the foot's sideways offset each way (1: the pelvis sways over a foot, or as far away into
    a wide stance, without a step; 0: the plain distance; see
    :func:`~armatura.vr.locomotion_steps.step_distance`).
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
    lateral_support: float = 1.0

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


def _shaped(x: ArrayLike, name: str, shape: tuple[int, ...]) -> Float:
    arr = as_float(x, name)
    if arr.shape != shape:
        raise ValidationError(f"{name}: expected shape {shape}, got {arr.shape}")
    return finite(arr, name)


def _scalar(x: object, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise ValidationError(f"{name}: expected a finite number, got {x!r}")
    value = float(x)
    if not math.isfinite(value):
        raise ValidationError(f"{name}: expected a finite number, got {value}")
    return value


def _trailing_velocity(times: Float, pelvis_h: Float, window: float) -> Float:
    """Causal horizontal velocity ``(T, 2)``: displacement over the trailing ``window`` (since
    the first frame while shorter; zero on the first frame, which has no past)."""
    if times.shape[0] < 2:
        return np.zeros_like(pelvis_h)
    back = np.maximum(times - window, times[0])
    past = np.stack([np.interp(back, times, pelvis_h[:, a]) for a in range(2)], axis=-1)
    span = times - back
    moved = pelvis_h - past
    ok = span > 0.0
    return np.where(ok[:, None], moved / np.where(ok, span, 1.0)[:, None], 0.0)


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
    hip_height: float = 0.0,
    least_reach: float = 0.0,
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
    ``least_reach`` (m, default 0: off) keeps the desired feet that far from the hip joints
    (``hip_height`` above the pelvis, negative below): as the hips come down within it of
    the planted ankles' height (a deep squat, sitting on the floor), the feet move forward
    along the heading by :func:`sit_forward`, so the legs never fold onto themselves.

    Loops over step events, not frames (inherently sequential in time); each event does a
    vectorized search for the next step (the trigger) and fills its swing with numpy.
    Steps: validate; the desired feet and the step timing; then per step the trigger, the
    foot, the swing; then the planted frames after the last step.
    """
    t, p, yaw, offsets, ground, vel, cue = _inputs(
        times, pelvis, heading, ankle_offsets, ankle_height, floor, params, velocity, cues
    )
    pelvis_h = p[:, [0, 2]]
    sin, cos = np.sin(yaw), np.cos(yaw)
    timing = _timing(t, vel, cue, params)
    desired = _desired(pelvis_h, sin, cos, offsets, vel, timing.lead)
    if least_reach > 0.0:
        ahead = sit_forward(p[:, 1] + _scalar(hip_height, "hip_height") - ground, least_reach)
        desired[..., 0] += (sin * ahead)[:, None]
        desired[..., 1] += (cos * ahead)[:, None]
    count = t.shape[0]
    if initial_positions is None:
        planted_at = desired[0].copy()
    else:
        planted_at = _shaped(initial_positions, "initial_positions", (2, 3))[:, [0, 2]].copy()
    plan = Plan.start(count, planted_at, yaw[0])
    start = 0  # first frame where the next step may begin
    gate = t[0]  # time from which a step may start without a cue
    while start < count:
        k, over = trigger(t, desired, yaw, cue, timing.walking, plan, start, gate, params,
                          offsets[:, 0])  # fmt: skip
        if k < 0:
            break
        sway = -1
        if cue[k]:
            sway = stance_side(pelvis_h, sin[k], cos[k], offsets[:, 0], timing.prev_cue[k], k)
        foot = choose_foot(over, sway, plan.last_foot)
        land, t1 = swing(plan, foot, k, t, desired, vel, yaw, timing.swing[k], params)
        if land >= count:
            break
        gate = t1 + params.double_support
        start = int(np.searchsorted(t, t1 + params.cue_double_support - 1e-12, side="left"))
        start = max(start, land + 1)
    return _footsteps(plan, t, ground)


def _inputs(
    times: ArrayLike,
    pelvis: ArrayLike,
    heading: ArrayLike,
    ankle_offsets: ArrayLike,
    ankle_height: float,
    floor: float,
    params: StepParams,
    velocity: ArrayLike | None,
    cues: ArrayLike | None,
) -> tuple[Float, Float, Float, Float, float, Float, NDArray[np.bool_]]:
    """Validate: times, pelvis, heading, offsets, the planted ankle height, the horizontal
    pelvis velocity ``(T, 2)`` (given or the trailing estimate) and the cues."""
    if not isinstance(params, StepParams):
        raise ValidationError(f"params: expected StepParams, got {type(params).__name__}")
    t = as_float(times, "times")
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValidationError(f"times: expected shape (T,) with T >= 1, got {t.shape}")
    finite(t, "times")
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
    if velocity is None:
        vel = _trailing_velocity(t, p[:, [0, 2]], params.velocity_window)
    else:
        vel = _shaped(velocity, "velocity", (count, 3))[:, [0, 2]]
    if cues is None:
        cue = np.zeros(count, dtype=bool)
    else:
        cue = np.asarray(cues)
        if cue.shape != (count,) or cue.dtype != np.bool_:
            raise ValidationError(f"cues: expected a bool array of shape ({count},), got "
                                  f"{cue.dtype} {cue.shape}")  # fmt: skip
    return t, p, yaw, offsets, ground, vel, cue


class _Timing(NamedTuple):
    """Per frame: the swing duration, whether walking (cues time the steps), the previous
    cue (-1: none recent) and how far ahead the desired feet look (s)."""

    swing: Float
    walking: NDArray[np.bool_]
    prev_cue: NDArray[np.intp]
    lead: Float


def _timing(t: Float, vel: Float, cue: NDArray[np.bool_], params: StepParams) -> _Timing:
    """Swing durations and lead times; while walking the step period is the interval between
    cues, and the swing fills the rest of it."""
    count = t.shape[0]
    speed = np.hypot(vel[:, 0], vel[:, 1])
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
    return _Timing(swing, walking, prev_cue, lead)


def _desired(
    pelvis_h: Float, sin: Float, cos: Float, offsets: Float, vel: Float, lead: Float
) -> Float:
    """Desired ankle floor positions ``(T, 2 feet, 2 = x, z)``, all frames at once."""
    count = pelvis_h.shape[0]
    ox, oz = offsets[:, 0], offsets[:, 2]
    base = np.empty((count, 2, 2))
    base[..., 0] = pelvis_h[:, None, 0] + cos[:, None] * ox + sin[:, None] * oz
    base[..., 1] = pelvis_h[:, None, 1] - sin[:, None] * ox + cos[:, None] * oz
    return np.asarray(base + (vel * lead[:, None])[:, None, :], dtype=np.float64)


def sit_forward(height: ArrayLike, least_reach: float) -> Float:
    """How far forward ``(T,)`` the feet stand of hips ``height`` above the planted ankles so
    that the hip-ankle distance is at least ``least_reach``: ``sqrt(least^2 - h^2)`` for
    ``0 <= h < least`` (``least`` below the ankles), 0 above."""
    h = np.clip(np.asarray(height, dtype=np.float64), 0.0, least_reach)
    return np.asarray(np.sqrt(least_reach * least_reach - h * h), dtype=np.float64)


def _footsteps(plan: Plan, t: Float, ground: float) -> Footsteps:
    """Fill each foot's planted frames after its last step; the :class:`Footsteps`."""
    count = t.shape[0]
    for foot in range(2):
        plan.horizontal[plan.written[foot] :, foot] = plan.planted_at[foot]
        plan.yaw[plan.written[foot] :, foot] = plan.foot_yaw[foot]
    positions = np.empty((count, 2, 3))
    positions[..., 0] = plan.horizontal[..., 0]
    positions[..., 1] = ground + plan.lift
    positions[..., 2] = plan.horizontal[..., 1]
    forward = np.zeros((count, 2, 3))
    forward[..., 0] = np.sin(plan.yaw)
    forward[..., 2] = np.cos(plan.yaw)
    return Footsteps(t, positions, forward, plan.planted)
