"""Blend two takes of one skeleton and write the result (``armatura blend``)."""

from __future__ import annotations

import math
import os
from pathlib import Path

from armatura.anim.blend_clips import blend_clips
from armatura.app.motion_file import check_output, read_motion, write_motion
from armatura.app.outputs import check_outputs
from armatura.app.units import Units
from armatura.errors import ValidationError

__all__ = ["blend_files"]


def blend_files(
    first: str | os.PathLike[str],
    second: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    weight: float,
    fps: float | None = None,
    sync: bool = True,
    scale: float | None = None,
) -> tuple[Path, Units | None, float]:
    """Blend ``first`` and ``second`` (.bvh, .gltf or .glb files with the same joints; the
    first clip of each) by ``weight`` and write ``output`` (see
    :func:`~armatura.app.motion_file.write_motion`: .glb / .gltf in meters, .bvh in the first
    file's units and channel layout) at ``fps`` (default: the first file's frame rate, else 30).

    Returns the written path, the units applied (None for BVH) and the result's duration.
    """
    out = check_output(output)
    check_outputs(output=(out, None))
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise ValidationError(f"fps: expected a positive frame rate, got {fps}")
    a, b = read_motion(first), read_motion(second)
    if a.skeleton.names != b.skeleton.names or list(a.skeleton.parents) != list(b.skeleton.parents):
        raise ValidationError(
            f"{second}: its joint tree differs from {first}'s; blending needs the same skeleton "
            "(retarget one first)"
        )
    rate = fps if fps is not None else (a.fps or 30.0)
    clip = blend_clips(a.skeleton, a.clip, b.clip, weight, fps=rate, sync=sync)
    path, units, _notes = write_motion(out, a, clip, fps=rate, scale=scale)
    return path, units, clip.duration
