"""Blend two whole clips on one skeleton into a new, baked clip (what ``armatura blend`` does)."""

from __future__ import annotations

import math

import numpy as np

from armatura.anim.blend import blend
from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.skeleton.skeleton import Skeleton

__all__ = ["blend_clips"]


def blend_clips(
    skeleton: Skeleton,
    a: Clip,
    b: Clip,
    weight: float,
    *,
    fps: float = 30.0,
    sync: bool = True,
    name: str | None = None,
) -> Clip:
    """``(1 - weight) * a + weight * b`` sampled at ``fps`` into linear tracks.

    With ``sync`` the clips are blended in normalized time: the result lasts
    ``(1 - w) Da + w Db`` and at fraction ``u`` of it shows ``a`` at ``u Da`` and ``b`` at
    ``u Db`` (two takes of the same action stay in step). Without it both play in absolute
    time for the longer duration (the shorter one holds its last frame). Every joint either
    clip animates gets a translation and a rotation track.
    """
    w = float(weight)
    if not (math.isfinite(w) and 0.0 <= w <= 1.0):
        raise ValidationError(f"weight: expected a number in [0, 1], got {weight!r}")
    if not (math.isfinite(fps) and fps > 0):
        raise ValidationError(f"fps: expected a positive frame rate, got {fps!r}")
    da, db = a.end - a.start, b.end - b.start
    duration = (1.0 - w) * da + w * db if sync else max(da, db)
    # keys on the frame grid k / fps, so a BVH written at that rate stores them as they are
    frames = max(math.floor(duration * fps + 1e-9) + 1, 2)
    times = np.arange(frames) / fps
    u = times / duration if duration > 0 else np.zeros(frames)
    ta = a.start + (u * da if sync else times)
    tb = b.start + (u * db if sync else times)
    pose = blend([sample(a, skeleton, ta), sample(b, skeleton, tb)], [1.0 - w, w])
    animated = set(a.targets()) | set(b.targets())
    channels: list[Channel] = []
    for j, joint in enumerate(skeleton.names):
        if joint in animated:
            channels.append(Channel(joint, "translation", Track(times, pose.translation[:, j])))
            channels.append(Channel(joint, "rotation", Track(times, pose.rotation[:, j])))
    return Clip(name or f"{a.name}+{b.name}", tuple(channels))
