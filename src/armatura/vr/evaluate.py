"""How well the three-point solver recovers a whole body: motion capture as ground truth.

:func:`evaluate` takes a captured motion (a skeleton in meters and its model-space joint
matrices over time), derives the headset and controller trace a VR user wearing that body would
produce (:func:`armatura.vr.simulate.trace_from_motion`: device offsets, optional noise,
latency and dropouts), calibrates the avatar from the capture's own skeleton, solves
(:func:`armatura.vr.solver.solve`, the same offsets undone) and compares every joint with the
capture:

- **MPJPE** (mean per-joint position error) in cm over all joints, the upper body (spine, neck,
  head, clavicles, arms, hands) and the lower body (pelvis, hips, legs, feet). End-site leaves
  (``*_End``) are not joints and are left out.
- **Rotation error**: the mean angle between solved and captured model-space joint rotations.
- **Hand error** (mm): solved against captured wrist position on the frames where both
  controllers track and the target is within reach (``AvatarPose.hand_reached``).
- **Jitter ratio**: mean jerk magnitude (third finite difference of joint positions) of the
  solve over that of the capture; 1 is as smooth as the capture.
- **Largest joint step** (cm per frame) of the solve, against the capture's, and the largest
  frame-to-frame change of the elbow and knee angles (flips show as jumps).
- **Speed**: avatar-frames solved per second (one call, wall clock).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton import Skeleton
from armatura.vr.rig import AvatarRig, rig_from_skeleton
from armatura.vr.simulate import DeviceOffsets, trace_from_motion
from armatura.vr.smoothing import Smoothing, smooth_trace
from armatura.vr.solver import AvatarPose, SolverParams, solve
from armatura.vr.trace import Trace

__all__ = ["Evaluation", "body_parts", "evaluate", "score"]


@dataclass(frozen=True, slots=True)
class Evaluation:
    """The figures of one evaluation (see the module docstring); :meth:`as_json` gives the keys
    ``armatura vr eval --json`` prints."""

    frames: int
    mpjpe_cm: float
    upper_mpjpe_cm: float
    lower_mpjpe_cm: float
    rotation_error_deg: float
    hand_error_mm: float
    hand_error_max_mm: float
    reachable_share: float
    jitter_ratio: float
    max_step_cm: float
    truth_max_step_cm: float
    elbow_step_deg: float
    truth_elbow_step_deg: float
    knee_step_deg: float
    truth_knee_step_deg: float
    dropped_share: float
    finite: bool
    avatar_frames_per_s: float

    def as_json(self) -> dict[str, float | int | bool]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def body_parts(rig: AvatarRig) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``(upper, lower)`` joint indices: lower is the pelvis, the joints between it and the
    thighs, and the legs' subtrees; upper is every other joint; end sites are in neither."""
    skeleton = rig.skeleton
    lower = {rig.pelvis}
    for limb in rig.limbs:
        lower.update(int(j) for j in skeleton.subtree(limb.thigh))
        j = int(skeleton.parents[limb.thigh])
        while j >= 0 and j != rig.pelvis:
            lower.add(j)
            j = int(skeleton.parents[j])
    joints = [j for j, n in enumerate(skeleton.names) if not n.endswith("_End")]
    low = np.array(sorted(j for j in joints if j in lower), dtype=np.intp)
    up = np.array(sorted(j for j in joints if j not in lower), dtype=np.intp)
    return up, low


def _angle_at(world: Float, a: int, b: int, c: int) -> Float:
    """The angle at joint ``b`` between the bones to ``a`` and ``c`` (T,), radians."""
    u = world[:, a, :3, 3] - world[:, b, :3, 3]
    v = world[:, c, :3, 3] - world[:, b, :3, 3]
    cos = np.sum(u * v, axis=-1) / np.maximum(
        np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1), 1e-12
    )
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _max_step(angles: Float) -> float:
    return float(np.degrees(np.max(np.abs(np.diff(angles, axis=0))))) if len(angles) > 1 else 0.0


def _jerk(positions: Float, times: Float) -> float:
    if positions.shape[0] < 4:
        return 0.0
    dt = float(np.median(np.diff(times)))
    jerk = np.diff(positions, n=3, axis=0) / dt**3
    return float(np.mean(np.linalg.norm(jerk, axis=-1)))


def score(
    rig: AvatarRig, truth: Float, pose: AvatarPose, trace: Trace, seconds: float
) -> Evaluation:
    """Compare the solved ``pose`` with the captured model-space matrices ``truth (T, J, 4, 4)``."""
    world = pose.model
    if truth.shape != world.shape:
        raise ValidationError(f"truth: expected shape {world.shape}, got {truth.shape}")
    upper, lower = body_parts(rig)
    joints = np.concatenate([upper, lower])
    error = np.linalg.norm(world[:, :, :3, 3] - truth[:, :, :3, 3], axis=-1)  # (T, J)
    q_solved = quat.from_matrix(world[:, joints, :3, :3])
    q_truth = quat.from_matrix(truth[:, joints, :3, :3])
    hands = [rig.left.hand, rig.right.hand]
    tracked = trace.valid[:, 1:3] & pose.hand_reached
    hand = error[:, hands][tracked] if np.any(tracked) else np.zeros(1)
    steps = np.linalg.norm(np.diff(world[:, joints, :3, 3], axis=0), axis=-1)
    truth_steps = np.linalg.norm(np.diff(truth[:, joints, :3, 3], axis=0), axis=-1)
    elbows = [(limb.upper_arm, limb.forearm, limb.hand) for limb in rig.limbs]
    knees = [(limb.thigh, limb.shin, limb.foot) for limb in rig.limbs]

    def angle_steps(triples: list[tuple[int, int, int]], m: Float) -> float:
        return max(_max_step(_angle_at(m, *t)) for t in triples)

    truth_jerk = _jerk(truth[:, joints, :3, 3], pose.times)
    frames = int(world.shape[0])
    return Evaluation(
        frames=frames,
        mpjpe_cm=100 * float(error[:, joints].mean()),
        upper_mpjpe_cm=100 * float(error[:, upper].mean()),
        lower_mpjpe_cm=100 * float(error[:, lower].mean()),
        rotation_error_deg=float(np.degrees(quat.angle_between(q_solved, q_truth).mean())),
        hand_error_mm=1000 * float(hand.mean()),
        hand_error_max_mm=1000 * float(hand.max()),
        reachable_share=float(np.mean(pose.hand_reached)),
        jitter_ratio=_jerk(world[:, joints, :3, 3], pose.times) / max(truth_jerk, 1e-12),
        max_step_cm=100 * float(steps.max(initial=0.0)),
        truth_max_step_cm=100 * float(truth_steps.max(initial=0.0)),
        elbow_step_deg=angle_steps(elbows, world),
        truth_elbow_step_deg=angle_steps(elbows, truth),
        knee_step_deg=angle_steps(knees, world),
        truth_knee_step_deg=angle_steps(knees, truth),
        dropped_share=float(1.0 - trace.valid[:, 1:3].mean()),
        finite=bool(np.all(np.isfinite(world))),
        avatar_frames_per_s=frames / max(seconds, 1e-9),
    )


def evaluate(
    skeleton: Skeleton,
    world: ArrayLike,
    times: ArrayLike,
    *,
    offsets: DeviceOffsets | None = None,
    noise: float = 0.0,
    rotation_noise: float = 0.0,
    latency: float = 0.0,
    dropout: float = 0.0,
    burst: float = 0.3,
    smoothing: Smoothing | None = None,
    params: SolverParams | None = None,
    rng: np.random.Generator | None = None,
) -> tuple[Evaluation, AvatarPose, Trace]:
    """Simulate the trace of the captured ``world (T, J, 4, 4)`` (meters) at ``times (T,)``,
    solve it on ``skeleton`` and score the result (see the module docstring). ``smoothing``
    one-euro filters the trace first (default: only when there is noise)."""
    truth = as_float(world, "world", (4, 4))
    t = as_float(times, "times").reshape(-1)
    if truth.shape != (t.size, len(skeleton), 4, 4):
        raise ValidationError(
            f"world: expected shape ({t.size}, {len(skeleton)}, 4, 4), got {truth.shape}"
        )
    rig = rig_from_skeleton(skeleton)
    offsets = DeviceOffsets() if offsets is None else offsets
    trace = trace_from_motion(
        skeleton, truth, t, offsets=offsets, noise=noise, rotation_noise=rotation_noise,
        latency=latency, dropout=dropout, burst=burst,
        rng=rng if rng is not None else np.random.default_rng(0),
    )  # fmt: skip
    if smoothing is None and (noise > 0 or rotation_noise > 0):
        smoothing = Smoothing()
    seen = smooth_trace(trace, smoothing) if smoothing is not None else trace
    start = time.perf_counter()
    pose = solve(rig, seen, offsets=offsets, params=params or SolverParams())
    seconds = time.perf_counter() - start
    return score(rig, truth, pose, trace, seconds), pose, trace
