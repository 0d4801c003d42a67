"""Pose blending: ``armatura.anim.blend.blend`` of 4 layers against a per-frame Python loop.

The input is 4 random poses of ``T`` frames on a 60-joint skeleton and per-frame weights
``(T, 4)`` summing to one. The peer is the loop a user writes first: for each frame, the same
maths with numpy on that frame's ``(4, J, .)`` arrays (weighted sums of translations and
scales; quaternions flipped into the heaviest layer's hemisphere, summed and normalized). It is
timed on fewer frames and extrapolated linearly to ``T`` (the row says how many were timed).
The row's note gives both throughputs in frames per second.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from _timing import Case, Config, Row, best_of, max_abs
from armatura.anim.blend import blend
from armatura.skeleton import Pose

__all__ = ["cases"]

GROUP = "blend"
JOINTS = 60
LAYERS = 4
Float = NDArray[np.float64]


def random_pose(rng: np.random.Generator, frames: int) -> Pose:
    rotation = rng.normal(size=(frames, JOINTS, 4))
    rotation /= np.linalg.norm(rotation, axis=-1, keepdims=True)
    return Pose(
        rng.normal(size=(frames, JOINTS, 3)),
        rotation,
        rng.uniform(0.5, 2.0, size=(frames, JOINTS, 3)),
    )


def _flat(pose: Pose) -> Float:
    return np.concatenate([pose.translation, pose.rotation, pose.scale], axis=-1)


def loop_blend(poses: list[Pose], weights: Float, frames: int) -> Float:
    """Per-frame numpy: ``(frames, J, 10)`` of translation, rotation, scale."""
    t = np.stack([p.translation for p in poses], axis=1)  # (T, N, J, 3)
    r = np.stack([p.rotation for p in poses], axis=1)
    s = np.stack([p.scale for p in poses], axis=1)
    out = np.empty((frames, JOINTS, 10))
    for f in range(frames):
        w = weights[f]
        ref = r[f, int(np.argmax(w))]
        q = np.zeros((JOINTS, 4))
        for k in range(len(poses)):
            sign = np.where(np.sum(r[f, k] * ref, axis=-1) < 0, -1.0, 1.0)[:, None]
            q += w[k] * sign * r[f, k]
        out[f, :, :3] = np.tensordot(w, t[f], axes=1)
        out[f, :, 3:7] = q / np.linalg.norm(q, axis=-1, keepdims=True)
        out[f, :, 7:] = np.tensordot(w, s[f], axes=1)
    return out


def _blend(config: Config) -> list[Row]:
    rng = config.rng()
    frames = 1_000 if config.quick else 10_000
    loop_frames = 100 if config.quick else 1_000
    poses = [random_pose(rng, frames) for _ in range(LAYERS)]
    weights = rng.uniform(0.0, 1.0, size=(frames, LAYERS))
    weights /= weights.sum(axis=1, keepdims=True)
    mine = best_of(lambda: _flat(blend(poses, weights)), config)
    theirs = best_of(lambda: loop_blend(poses, weights, loop_frames), config)
    scale = frames / loop_frames
    peer_s = theirs.seconds * scale
    note = (
        f"timed {loop_frames} frames, x{scale:g} to {frames}; "
        f"ours {frames / mine.seconds:,.0f} frames/s, loop {frames / peer_s:,.0f} frames/s"
    )
    return [
        Row(
            GROUP,
            f"blend {LAYERS} layers {frames}x{JOINTS}",
            "python loop, numpy per frame",
            mine.seconds,
            peer_s,
            max_abs(mine.result[:loop_frames], theirs.result),
            note,
            (mine.runs, theirs.runs),
        )
    ]


def cases(config: Config) -> list[Case]:
    return [Case(GROUP, "blend", _blend)]
