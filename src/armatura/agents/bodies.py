"""Crowd bodies: agents' ground-plane trajectories drive walk cycles of one skeleton.

A few in-place walk cycles are generated once per call with :func:`armatura.motion.generate_gait`
at ``reference_speeds`` (each exactly one period long, so it loops), plus the standing rest pose.
Per agent and frame, all as ``(T, N)`` arrays:

1. **Smoothing.** Velocities are averaged twice over a centred window of ``smoothing`` seconds
   (a triangular kernel twice as wide; exact for non-uniform times: differences of the running
   integral), so a sudden stop or turn blends over about ``2 smoothing`` seconds.
2. **Heading** = ``atan2(vx, vz)`` of the smoothed velocity (0 faces +Z, positive turns +Z toward
   +X); below ``stop_speed`` the last heading is held (an agent still from frame 0 takes its first
   moving heading, or 0); the unwrapped angle is smoothed again, so turns never snap.
3. **Cadence.** Alexander's dynamic similarity (Alexander 1984, "The gaits of bipedal and
   quadrupedal animals"): agent ``n`` of scale ``s`` (its height over ``skeleton_height``) and leg
   ``sL`` walks at speed ``v`` with the stride ``2.3 sL (v^2 / g sL)^0.3``, the rule of
   :class:`armatura.motion.GaitParams`, i.e. the reference skeleton's gait at the Froude-equivalent
   speed ``u = v / sqrt(s)``. Cadence (steps/s) is ``2 v / stride`` (above the fastest reference
   speed, ``2 v / (s stride_top)``, so the feet still do not slide); the phase, in cycles, is the
   running integral of ``cadence / 2``, starting at a golden-ratio offset per agent.
4. **Pose** = blend (:func:`armatura.anim.blend`) of the two reference cycles bracketing ``u``,
   each sampled (:func:`armatura.anim.sample`) at the phase, linear in speed between them; between
   ``stop_speed`` and the slowest cycle it fades from the standing pose along a smoothstep, so an
   agent at rest holds the rest pose exactly (identical frames).
5. **Root**: the hips at the agent's position, ``position + R(heading) (s hips_cycle)``, rotated
   by the heading.

Vectorized over agents and frames; Python loops run over reference cycles and chunks of agents
(bounding the temporaries). Units: meters, seconds, radians; 2-D vectors are ``(x, z)``, +Y up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.anim.blend import blend
from armatura.anim.clip import Clip
from armatura.anim.sample import sample
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.motion.gait import generate_gait
from armatura.motion.gait_params import GaitParams
from armatura.motion.humanoid import find_chain, humanoid_skeleton
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["CrowdBodies", "crowd_bodies", "stride_length"]

_G = 9.81
_GOLDEN = 0.6180339887498949
_LEGS = (  # (left, right) hip names and ankle names, as armatura.motion.gait detects them
    (("LeftUpperLeg", "LeftLowerLeg", "LeftFoot"), ("RightUpperLeg", "RightLowerLeg", "RightFoot")),
    (("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg", "RightFoot")),
    (("LeftHip", "LeftKnee", "LeftAnkle"), ("RightHip", "RightKnee", "RightAnkle")),
    (("LThigh", "LShin", "LFoot"), ("RThigh", "RShin", "RFoot")),
)
_CHUNK = 65536  # (frame, agent) samples posed at once


@dataclass(frozen=True, slots=True)
class CrowdBodies:
    """Animated bodies of ``N`` agents over ``T`` frames (see the module docstring).

    Agent ``n`` is ``skeleton`` scaled by ``scales[n]`` about its root. ``root_translation
    (T, N, 3)`` is the root joint in world space; ``rotations (T, N, J, 4)`` are local joint
    rotations, the root's including the heading. ``positions (T, N, 2)`` are the input
    trajectories, ``speeds (T, N)`` the smoothed speeds, ``phases (T, N)`` the cycle phases.

    Why not a :class:`~armatura.skeleton.Pose` of batch ``(T, N)``: a Pose would also hold
    ``translation`` and ``scale (T, N, J, 3)``, where everything but the root row is the
    rest offsets scaled per agent, the same in every frame. For a crowd (1,000 agents, 600
    frames, 21 joints: rotations 100 MB) that adds 150 MB of repeated data and a finiteness
    check over all of it per construction, and :func:`~armatura.agents.asset.crowd_asset`
    reads the root and the rotations apart anyway. So the bodies keep the two arrays that
    vary, and :meth:`pose` builds one agent's Pose ``(T, J)`` on demand.
    """

    times: Float
    positions: Float
    headings: Float
    speeds: Float
    phases: Float
    scales: Float
    root_translation: Float
    rotations: Float
    skeleton: Skeleton

    def __post_init__(self) -> None:
        if not isinstance(self.skeleton, Skeleton):
            raise ValidationError(f"skeleton: expected a Skeleton, got {type(self.skeleton)}")
        t = np.shape(self.times)[0] if np.ndim(self.times) == 1 else -1
        n = np.shape(self.scales)[0] if np.ndim(self.scales) == 1 else -1
        want = {
            "times": (t,),
            "positions": (t, n, 2),
            "headings": (t, n),
            "speeds": (t, n),
            "phases": (t, n),
            "scales": (n,),
            "root_translation": (t, n, 3),
            "rotations": (t, n, len(self.skeleton), 4),
        }
        for name, shape in want.items():
            value = as_float(getattr(self, name), name)
            if value.shape != shape or min(shape) < 1:
                raise ValidationError(f"{name}: expected shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
            object.__setattr__(self, name, value)

    @property
    def frame_count(self) -> int:
        return int(self.times.shape[0])

    @property
    def agent_count(self) -> int:
        return int(self.scales.shape[0])

    def pose(self, agent: int) -> Pose:
        """World-placed local TRS ``(T, J, .)`` of one agent: offsets scaled, root in world space
        (so ``local_to_model(bodies.skeleton, bodies.pose(n))`` gives its world matrices)."""
        if not 0 <= agent < self.agent_count:
            raise ValidationError(f"agent: expected 0..{self.agent_count - 1}, got {agent}")
        shape = (self.frame_count, len(self.skeleton), 3)
        translation = np.broadcast_to(self.skeleton.rest.translation * self.scales[agent], shape)
        translation = translation.copy()
        roots = self.skeleton.roots
        translation[:, roots[0]] = self.root_translation[:, agent]
        scale = np.broadcast_to(self.skeleton.rest.scale, shape).copy()
        return Pose(translation, self.rotations[:, agent], scale)


def stride_length(speed: ArrayLike, leg_length: ArrayLike) -> Float:
    """Alexander's stride (m per cycle, two steps): ``2.3 L (v^2 / g L)^0.3`` (0 at rest)."""
    v = np.maximum(np.asarray(speed, dtype=np.float64), 0.0)
    leg = np.asarray(leg_length, dtype=np.float64)
    return np.asarray(2.3 * leg * (v * v / (_G * leg)) ** 0.3, dtype=np.float64)


def _leg_length(skeleton: Skeleton) -> tuple[float, tuple[tuple[int, ...], ...]]:
    legs = (
        find_chain(skeleton, [row[0] for row in _LEGS]),
        find_chain(skeleton, [row[1] for row in _LEGS]),
    )
    y = local_to_model(skeleton)[:, 1, 3]
    drops = [y[c[0]] - min(y[j] for j in skeleton.subtree(c[2])) for c in legs]
    return float(np.mean(drops)), legs


def _windowed(times: Float, values: Float, width: float) -> Float:
    """Centred moving average over ``width`` s along axis 0 (clipped at the ends)."""
    if times.size < 2 or width <= 0.0:
        return values.copy()
    dt = np.diff(times).reshape(-1, *([1] * (values.ndim - 1)))
    integral = np.concatenate(
        [np.zeros_like(values[:1]), np.cumsum(0.5 * (values[1:] + values[:-1]) * dt, axis=0)]
    )

    def at(x: Float) -> Float:
        i = np.clip(np.searchsorted(times, x, side="right") - 1, 0, times.size - 2)
        f = ((x - times[i]) / (times[i + 1] - times[i])).reshape(dt.shape[0] + 1, *dt.shape[1:])
        return np.asarray(integral[i] + f * (integral[i + 1] - integral[i]), dtype=np.float64)

    lo = np.maximum(times - 0.5 * width, times[0])
    hi = np.minimum(times + 0.5 * width, times[-1])
    span = (hi - lo).reshape(-1, *([1] * (values.ndim - 1)))
    return np.asarray((at(hi) - at(lo)) / span, dtype=np.float64)


def _held_headings(velocity: Float, speed: Float, stop_speed: float) -> Float:
    """Yaw of ``velocity (T, N, 2)``, held from the last moving frame (first one before)."""
    yaw = np.arctan2(velocity[..., 0], velocity[..., 1])
    moving = speed > stop_speed
    frames = np.arange(speed.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(moving, frames, -1), axis=0)
    first = np.where(moving.any(axis=0), np.argmax(moving, axis=0), -1)
    source = np.where(last >= 0, last, first[None, :])
    held = np.take_along_axis(yaw, np.maximum(source, 0), axis=0)
    return np.where(source >= 0, held, 0.0)


def _cycles(
    skeleton: Skeleton,
    speeds: Sequence[float],
    leg: float,
    legs: tuple[tuple[int, ...], ...],
    keys: int,
) -> list[Clip]:
    clips = []
    for v in speeds:
        stride = float(stride_length(v, leg))
        period = stride / v
        params = GaitParams(speed=v, stride_length=stride, in_place=True)
        clips.append(
            generate_gait(
                skeleton, params, duration=period, fps=keys / period, leg_chains=legs, name=f"v{v}"
            )
        )
    return clips


def _check_inputs(
    times: ArrayLike, positions: ArrayLike, velocities: ArrayLike
) -> tuple[Float, Float, Float]:
    t = as_float(times, "times")
    if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError(f"times: expected increasing finite seconds (T,), got {t.shape}")
    p = as_float(positions, "positions")
    v = as_float(velocities, "velocities")
    for name, arr in (("positions", p), ("velocities", v)):
        if arr.ndim != 3 or arr.shape[0] != t.size or arr.shape[2] != 2 or arr.shape[1] < 1:
            raise ValidationError(f"{name}: expected shape (T={t.size}, N, 2), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    if v.shape != p.shape:
        raise ValidationError(f"velocities: expected shape {p.shape}, got {v.shape}")
    return t, p, v


def _check_options(
    skeleton: Skeleton | None,
    heights: ArrayLike | None,
    skeleton_height: float | None,
    count: int,
    reference_speeds: Sequence[float],
    smoothing: float,
    stop_speed: float,
) -> tuple[Skeleton, Float, Float]:
    if skeleton is not None and not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    if skeleton is None and skeleton_height is None:
        skeleton_height = 1.75
    sk = skeleton if skeleton is not None else humanoid_skeleton(float(skeleton_height or 1.75))
    scales = np.ones(count)
    if heights is not None:
        h = as_float(heights, "heights")
        if h.shape != (count,) or not np.all(np.isfinite(h)) or np.any(h <= 0):
            raise ValidationError(f"heights: expected ({count},) positive meters, got {h.shape}")
        if skeleton_height is None:
            raise ValidationError("skeleton_height: expected the skeleton's height with heights")
        scales = h / float(skeleton_height)
    if skeleton_height is not None and not (np.isfinite(skeleton_height) and skeleton_height > 0):
        raise ValidationError(f"skeleton_height: expected positive meters, got {skeleton_height}")
    ref = np.asarray(reference_speeds, dtype=np.float64)
    if ref.ndim != 1 or ref.size < 1 or not np.all(np.isfinite(ref)) or np.any(np.diff(ref) <= 0):
        raise ValidationError(f"reference_speeds: expected increasing speeds, got {ref}")
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise ValidationError(f"smoothing: expected seconds >= 0, got {smoothing}")
    if not (np.isfinite(stop_speed) and 0 <= stop_speed < ref[0]):
        raise ValidationError(f"stop_speed: expected 0 <= stop_speed < {ref[0]}, got {stop_speed}")
    return sk, scales, ref


def crowd_bodies(
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    *,
    skeleton: Skeleton | None = None,
    heights: ArrayLike | None = None,
    skeleton_height: float | None = None,
    reference_speeds: Sequence[float] = (0.6, 1.2, 1.8),
    smoothing: float = 0.3,
    stop_speed: float = 0.05,
    keys_per_cycle: int = 48,
) -> CrowdBodies:
    """Walk-cycle bodies for trajectories ``positions`` / ``velocities (T, N, 2)`` at ``times``.

    ``skeleton`` defaults to :func:`armatura.motion.humanoid_skeleton` of ``skeleton_height``
    (1.75 m); ``heights (N,)`` in meters scale each agent by ``heights / skeleton_height``
    (which a custom skeleton must then state). ``reference_speeds`` (m/s, increasing, positive)
    are the generated cycles; ``smoothing`` the velocity / heading box window (s, applied
    twice); below ``stop_speed`` (m/s) an agent stands. See the module docstring for the model.
    """
    t, p, v = _check_inputs(times, positions, velocities)
    frames, count = p.shape[:2]
    sk, scales, ref = _check_options(
        skeleton, heights, skeleton_height, count, reference_speeds, smoothing, stop_speed
    )
    if ref[0] <= 0:
        raise ValidationError(f"reference_speeds: expected positive speeds, got {ref}")
    if isinstance(keys_per_cycle, bool) or not 4 <= int(keys_per_cycle) <= 1000:
        raise ValidationError(f"keys_per_cycle: expected 4..1000, got {keys_per_cycle}")
    leg, legs = _leg_length(sk)
    clips = _cycles(sk, [float(s) for s in ref], leg, legs, int(keys_per_cycle))

    smooth_v = _windowed(t, _windowed(t, v, smoothing), smoothing)
    speed = np.hypot(smooth_v[..., 0], smooth_v[..., 1])
    raw = np.unwrap(_held_headings(smooth_v, speed, stop_speed), axis=0)
    headings = _windowed(t, _windowed(t, raw, smoothing), smoothing)

    u = speed / np.sqrt(scales)  # Froude-equivalent speed on the reference skeleton
    stride = scales * stride_length(np.minimum(u, ref[-1]), leg)
    rate = np.divide(speed, stride, out=np.zeros_like(speed), where=stride > 0)  # cycles / s
    step = np.concatenate(
        [np.zeros((1, count)), 0.5 * (rate[1:] + rate[:-1]) * np.diff(t)[:, None]]
    )
    phases = np.cumsum(step, axis=0) + (np.arange(count) * _GOLDEN) % 1.0

    knots = np.concatenate([[stop_speed], ref])
    x = np.interp(u, knots, np.arange(knots.size, dtype=np.float64))
    lower = np.minimum(np.floor(x).astype(np.intp), knots.size - 1)
    f = x - lower
    f = np.where(lower == 0, f * f * (3.0 - 2.0 * f), f)  # fade in from standing
    weights = np.zeros((frames, count, knots.size))
    np.put_along_axis(weights, lower[..., None], (1.0 - f)[..., None], axis=-1)
    upper = np.minimum(lower + 1, knots.size - 1)
    np.put_along_axis(weights, upper[..., None], np.where(upper > lower, f, 1.0)[..., None], -1)

    root = int(sk.roots[0])
    yaw_q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), headings)  # (T, N, 4)
    root_translation = np.empty((frames, count, 3))
    rotations = np.empty((frames, count, len(sk), 4))
    stand = sk.rest
    block = max(1, _CHUNK // frames)
    for a in range(0, count, block):  # chunks of agents bound the temporaries
        b = min(count, a + block)
        cycle = phases[:, a:b] % 1.0
        poses = [stand.broadcast_to((frames, b - a))]
        poses += [sample(c, sk, cycle * c.end) for c in clips]
        mixed = blend(poses, weights[:, a:b])
        local = scales[a:b, None] * mixed.translation[..., root, :]
        ground = np.stack([p[:, a:b, 0], np.zeros((frames, b - a)), p[:, a:b, 1]], axis=-1)
        root_translation[:, a:b] = ground + quat.rotate(yaw_q[:, a:b], local)
        rotations[:, a:b] = mixed.rotation
        rotations[:, a:b, root] = quat.multiply(yaw_q[:, a:b], mixed.rotation[..., root, :])
    return CrowdBodies(t, p, headings, speed, phases, scales, root_translation, rotations, sk)
