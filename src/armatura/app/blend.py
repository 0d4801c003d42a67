"""Blend two BVH takes of one skeleton and write the result (``armatura blend``)."""

from __future__ import annotations

import os
from pathlib import Path

from armatura.anim.blend_clips import blend_clips
from armatura.app.units import Units, guess_units
from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.scene.motion_asset import motion_to_asset

__all__ = ["blend_files"]

_SUFFIXES = (".glb", ".gltf", ".bvh")


def blend_files(
    first: str | os.PathLike[str],
    second: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    weight: float,
    fps: float = 30.0,
    sync: bool = True,
    scale: float | None = None,
) -> tuple[Path, Units | None, float]:
    """Blend ``first`` and ``second`` (BVH files with the same joints) by ``weight`` and write
    ``output`` (.glb / .gltf in meters by the unit rule of :func:`~armatura.app.units.guess_units`
    or ``scale``; .bvh in the files' units and channel layout).

    Returns the written path, the units applied (None for BVH) and the result's duration.
    """
    out = Path(output)
    if out.suffix.lower() not in _SUFFIXES:
        raise ValidationError(
            f"{out}: unsupported output type {out.suffix or '(none)'!r}; expected "
            f"{', '.join(_SUFFIXES)}"
        )
    a, b = bvh.read(first), bvh.read(second)
    if a.skeleton.names != b.skeleton.names or list(a.skeleton.parents) != list(b.skeleton.parents):
        raise ValidationError(
            f"{second}: its joint tree differs from {first}'s; blending needs the same skeleton "
            "(retarget one first)"
        )
    clip = blend_clips(a.skeleton, a.clip, b.clip, weight, fps=fps, sync=sync)
    if out.suffix.lower() == ".bvh":
        bvh.write(out, a.skeleton, clip, channels=a.channels, frame_time=1.0 / fps)
        return out, None, clip.duration
    units = guess_units(a.skeleton) if scale is None else Units(float(scale), "--scale")
    asset = motion_to_asset(a.skeleton, clip, scale=units.scale)
    gltf.write(out, asset, report=lambda _note: None)
    return out, units, clip.duration
