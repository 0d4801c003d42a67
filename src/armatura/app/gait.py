"""``armatura gait``: a procedural walk or run, styled by emotion, written as glTF (+ preview)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from armatura.anim.sample import sample
from armatura.app.outputs import PREVIEW_SUFFIXES, all_or_none, check_outputs
from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.limits import MAX_FRAMES, check_max_frames
from armatura.motion import GaitParams, generate_gait, humanoid_skeleton, styled_gait_params
from armatura.motion.mix import parse_mix
from armatura.motion.style import EMOTIONS, Emotion
from armatura.render.preview import write_preview
from armatura.scene.motion_asset import motion_to_asset
from armatura.skeleton.fk import local_to_model

__all__ = ["parse_emotions", "run_gait"]


def parse_emotions(text: str | None) -> dict[str | Emotion, float]:
    """``"sad:0.7+happy:0.2"`` or ``"sad:0.7,happy:0.2"`` (a bare name means intensity 1) to
    ``{name: intensity}``, by the one style-mix parser (:func:`armatura.motion.mix.parse_mix`,
    which the face's emotions read too) over the gait styles' names; intensities in [0, 1]."""
    if not text:
        return {}
    out: dict[str | Emotion, float] = {}
    for name, weight in parse_mix(text, names={n: n for n in EMOTIONS}).items():
        if not (math.isfinite(weight) and 0.0 <= weight <= 1.0):
            raise ValidationError(f"emotion: intensity of {name!r} must be in [0, 1]")
        out[name] = weight
    return out


def run_gait(
    output: str | os.PathLike[str],
    *,
    speed: float,
    emotions: Mapping[str | Emotion, float] | None = None,
    duration: float = 4.0,
    fps: float = 60.0,
    in_place: bool = False,
    height: float = 1.75,
    preview: str | os.PathLike[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_frames: int = MAX_FRAMES,
) -> tuple[Path, float]:
    """Generate the gait on the standard humanoid and write ``output`` (.glb / .gltf, or .bvh
    in meters with the humanoid's channels).

    The character travels at ``speed`` m/s whatever the emotion (the emotion changes stride,
    posture, arm swing and bounce; cadence follows from speed and stride). Returns the path
    and the distance the root travelled. ``duration`` at ``fps`` is at most ``max_frames``
    frames (:data:`~armatura.limits.MAX_FRAMES`).
    """
    max_frames = check_max_frames(max_frames)
    out = Path(output)
    if out.suffix.lower() not in (".glb", ".gltf", ".bvh"):
        raise ValidationError(
            f"{out}: expected a .glb, .gltf or .bvh output, got {out.suffix or '(none)'!r}"
        )
    paths = check_outputs(output=(out, None), preview=(preview, PREVIEW_SUFFIXES))
    if not (math.isfinite(speed) and speed > 0):
        raise ValidationError(f"speed: expected a positive speed in m/s, got {speed}")
    if not (math.isfinite(fps) and fps > 0):
        raise ValidationError(f"fps: expected a positive frame rate, got {fps}")
    skeleton = humanoid_skeleton(height)
    params = GaitParams(speed=speed, in_place=in_place)
    if emotions:
        styled = styled_gait_params(params, emotions)
        params = dataclasses.replace(styled, speed=speed, cadence=None)
    clip = generate_gait(skeleton, params, duration=duration, fps=fps, max_frames=max_frames)
    times = np.arange(0.0, clip.end + 1e-9, 1.0 / fps)
    world = local_to_model(skeleton, sample(clip, skeleton, times))[..., :3, 3]
    travelled = float(np.linalg.norm(world[-1, 0, [0, 2]] - world[0, 0, [0, 2]]))
    with all_or_none(*paths.values()):
        if out.suffix.lower() == ".bvh":
            bvh.write(out, skeleton, clip, frame_time=1.0 / fps)
        else:
            gltf.write(out, motion_to_asset(skeleton, clip), report=lambda _note: None)
        if preview is not None:
            frames = world[:: max(1, round(fps / 30.0))]
            write_preview(
                preview,
                frames,
                skeleton.parents,
                fps=min(fps, 30.0),
                names=skeleton.names,
                progress=progress,
            )
    return out, travelled
