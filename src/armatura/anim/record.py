"""Poses sampled over time back into a clip: the inverse of :func:`armatura.anim.sample`.

:func:`record` keys every joint's translation and rotation at each of ``times`` (LINEAR, so
sampling the clip at those times gives the poses back exactly and slerps between them). Solvers
and generators that produce poses frame by frame (the VR avatar, a state machine's output)
hand their result to the writers this way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import as_float
from armatura.anim.clip import Channel, Clip
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["record"]


def record(name: str, skeleton: Skeleton, times: ArrayLike, pose: Pose) -> Clip:
    """A clip keying ``pose`` (``(T, J, .)``) at ``times (T,)`` for every joint of
    ``skeleton``; a single pose becomes a clip 1 ms long that holds it."""
    t = as_float(times, "times").reshape(-1)
    j = len(skeleton)
    if pose.rotation.shape != (t.size, j, 4) or pose.translation.shape != (t.size, j, 3):
        raise ValidationError(
            f"pose: expected ({t.size}, {j}, .) arrays (one per time and joint), "
            f"got {pose.rotation.shape}"
        )
    translation, rotation = pose.translation, pose.rotation
    if t.size == 1:
        t = np.array([t[0], t[0] + 1e-3])
        translation = np.concatenate([translation, translation])
        rotation = np.concatenate([rotation, rotation])
    channels = []
    for k, joint in enumerate(skeleton.names):
        channels.append(Channel(joint, "translation", Track(t, translation[:, k])))
        channels.append(Channel(joint, "rotation", Track(t, rotation[:, k])))
    return Clip(name, tuple(channels))
