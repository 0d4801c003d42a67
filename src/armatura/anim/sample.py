"""Sample a clip on a skeleton: poses of every joint at every requested time, in one call."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import as_float
from armatura.anim.clip import Clip
from armatura.anim.interp import Extrapolation, evaluate, wrap_time
from armatura.anim.track import locate
from armatura.errors import ValidationError
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["sample", "sample_weights"]


def sample(
    clip: Clip,
    skeleton: Skeleton,
    times: ArrayLike,
    *,
    extrapolation: Extrapolation = "clamp",
    strict: bool = True,
) -> Pose:
    """Local poses ``(*times.shape, J, .)``; joints the clip does not animate keep their rest TRS.

    Times outside ``[clip.start, clip.end]`` extrapolate by ``extrapolation`` (clamp, linear,
    loop, pingpong, cycle_offset; see :mod:`armatura.anim.interp`), every track cycling with
    the clip's period. With
    ``strict``, a channel whose target is not a joint of ``skeleton`` is an error; otherwise it
    is skipped. ``weights`` channels are ignored here (see the morph module).
    """
    t = as_float(times, "times")
    span = (clip.start, clip.end)
    wrapped = wrap_time(t, *span, extrapolation)
    shape = t.shape
    pose = skeleton.rest.broadcast_to(shape)
    arrays = {"translation": pose.translation, "rotation": pose.rotation, "scale": pose.scale}
    lookup = {n: j for j, n in enumerate(skeleton.names)}
    searches: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for c in clip.channels:
        if c.path == "weights":
            continue
        j = lookup.get(c.target)
        if j is None:
            if strict:
                raise ValidationError(
                    f"clip {clip.name!r}: channel target {c.target!r} is not a joint of the "
                    "skeleton"
                )
            continue
        key = id(c.track.times)
        if key not in searches:
            searches[key] = locate(c.track.times, wrapped)
        arrays[c.path][..., j, :] = evaluate(
            c.track,
            t,
            rotation=c.path == "rotation",
            extrapolation=extrapolation,
            span=span,
            located=searches[key],
        )
    return Pose(arrays["translation"], arrays["rotation"], arrays["scale"])


def sample_weights(
    clip: Clip, times: ArrayLike, *, extrapolation: Extrapolation = "clamp"
) -> dict[str, np.ndarray]:
    """Morph-target weights ``{target: (*times.shape, W)}`` of every ``weights`` channel.

    Times extrapolate like :func:`sample` (every track cycling with the clip's period).
    """
    t = as_float(times, "times")
    span = (clip.start, clip.end)
    return {
        c.target: evaluate(c.track, t, extrapolation=extrapolation, span=span)
        for c in clip.channels
        if c.path == "weights"
    }
