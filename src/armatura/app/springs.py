"""``armatura springs``: spring bones (hair, tails) simulated on a motion file and baked.

Reads a ``.bvh`` (turned +Y up when it stands along Z and scaled to meters, as the VR jobs do:
gravity points down -Y and radii are meters) or a ``.glb`` / ``.gltf`` (its first clip, or
``clip``), swings the chains ``ROOT:TIP`` against the colliders ``JOINT:RADIUS[:TO]`` (a
sphere on ``JOINT``, or a capsule from ``JOINT`` to the rest position of ``TO``), keys every
swung joint at ``fps`` (default: the file's frame rate, else 30) and writes the motion with
those rotations in place of the file's (the rest of the animation unchanged), with an optional
preview of the result. A failed run leaves no output (:func:`~armatura.app.outputs.all_or_none`).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armatura.anim.sample import sample
from armatura.app.motion_file import MOTION_SUFFIXES, MotionFile, read_motion, write_motion
from armatura.app.outputs import PREVIEW_SUFFIXES, all_or_none, check_outputs
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.limits import MAX_FRAMES, check_max_frames
from armatura.math import transform
from armatura.physics.springs import Collider, SpringChain, spring_rig
from armatura.physics.springs_step import bake_springs
from armatura.render.preview import write_preview
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.skeleton import Skeleton

__all__ = ["SpringsRun", "parse_chain", "parse_collider", "run_springs"]


@dataclass(frozen=True, slots=True)
class SpringsRun:
    """What :func:`run_springs` did: outputs, frames keyed at ``fps``, swung joints, the most
    sub-steps of one frame and the tail positions left inside a collider (bones within one)."""

    output: Path
    preview: Path | None
    frames: int
    fps: float
    joints: tuple[str, ...]
    substeps: int
    inside: int


def _splits(text: str, skeleton: Skeleton) -> list[tuple[str, str]]:
    """Every ``a:b`` reading of ``text`` whose ``a`` is a joint (joint names may hold ``:``)."""
    parts = text.split(":")
    return [
        (":".join(parts[:i]), ":".join(parts[i:]))
        for i in range(1, len(parts))
        if ":".join(parts[:i]) in skeleton.names
    ]


def parse_chain(text: str, skeleton: Skeleton) -> tuple[str, str]:
    """``ROOT:TIP`` as two joint names of ``skeleton``."""
    for root, tip in _splits(text, skeleton):
        if tip in skeleton.names:
            return root, tip
    if ":" not in text:
        raise ValidationError(f"chain {text!r}: expected ROOT:TIP, two joint names")
    name = next((tip for _, tip in _splits(text, skeleton)), text.split(":")[0])
    try:
        skeleton.index(name)
    except ValidationError as exc:
        raise ValidationError(f"chain {text!r}: {exc}") from None
    raise ValidationError(f"chain {text!r}: expected ROOT:TIP, two joint names")


def parse_collider(text: str, skeleton: Skeleton) -> Collider:
    """``JOINT:RADIUS`` (a sphere on the joint) or ``JOINT:RADIUS:TO`` (a capsule from the
    joint to the rest position of joint ``TO``), radius in meters."""
    for joint, rest in _splits(text, skeleton):
        radius_text, _, to = rest.partition(":")
        try:
            radius = float(radius_text)
        except ValueError:
            continue
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValidationError(
                f"collider {text!r}: radius: expected a number >= 0 (meters), got {radius_text}"
            )
        if not to:
            return Collider(joint, radius)
        rest_model = local_to_model(skeleton)
        local = (
            transform.inverse(rest_model[skeleton.index(joint)]) @ rest_model[skeleton.index(to)]
        )
        return Collider(joint, radius, tail=local[:3, 3])
    name = text.split(":")[0]
    if name not in skeleton.names:
        try:
            skeleton.index(name)
        except ValidationError as exc:
            raise ValidationError(f"collider {text!r}: {exc}") from None
    raise ValidationError(f"collider {text!r}: expected JOINT:RADIUS[:TO_JOINT]")


def _load(path: Path, clip: str | int | None, scale: float | None) -> MotionFile:
    if path.suffix.lower() != ".bvh":
        return read_motion(path, clip=clip)
    if clip is not None and str(clip) != "0":
        raise ValidationError(f"clip: a BVH file has one clip, 0; got {clip!r}")
    data, _ = read_bvh_in_meters(path, scale=scale)
    return MotionFile(path, data.skeleton, data.clip, data.frame_time, bvh_data=data)


def run_springs(
    file: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    chains: Sequence[str],
    colliders: Sequence[str] = (),
    stiffness: float = 1.0,
    drag: float = 0.4,
    gravity: float = 1.0,
    hit_radius: float = 0.02,
    center: str | None = None,
    fps: float | None = None,
    clip: str | int | None = None,
    scale: float | None = None,
    preview: str | os.PathLike[str] | None = None,
    max_frames: int = MAX_FRAMES,
) -> SpringsRun:
    """Simulate and write (see the module doc); ``gravity`` is VRM's gravity power along -Y,
    ``center`` the joint whose motion the chains' inertia ignores."""
    max_frames = check_max_frames(max_frames)
    paths = check_outputs(output=(output, MOTION_SUFFIXES), preview=(preview, PREVIEW_SUFFIXES))
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise ValidationError(f"fps: expected a positive frame rate, got {fps}")
    if not chains:
        raise ValidationError("chain: expected at least one ROOT:TIP")
    for name, value, high in (
        ("stiffness", stiffness, math.inf), ("drag", drag, 1.0), ("gravity", gravity, math.inf),
        ("hit_radius", hit_radius, math.inf),
    ):  # fmt: skip
        if not (math.isfinite(value) and 0.0 <= value <= high):
            span = "in [0, 1]" if high == 1.0 else ">= 0"
            raise ValidationError(f"{name}: expected a number {span}, got {value}")
    motion = _load(Path(file), clip, scale)
    skeleton = motion.skeleton
    if center is not None and center not in skeleton.names:
        try:
            skeleton.index(center)
        except ValidationError as exc:
            raise ValidationError(f"center: {exc}") from None
    parsed = [parse_chain(text, skeleton) for text in chains]
    spring_chains = [
        SpringChain(root, tip, stiffness=stiffness, drag=drag, gravity_power=gravity,
                    hit_radius=hit_radius, center=center)
        for root, tip in parsed
    ]  # fmt: skip
    rig = spring_rig(skeleton, spring_chains, [parse_collider(c, skeleton) for c in colliders])
    rate = fps if fps is not None else (motion.fps or 30.0)
    start, end = motion.clip.start, motion.clip.end
    count = math.floor((end - start) * rate + 1e-6) + 1
    if count > max_frames:
        raise ValidationError(f"fps: {count} frames at {rate:g} fps; at most {max_frames}")
    times = start + np.arange(max(count, 2)) / rate
    baked, result = bake_springs(rig, motion.clip, times)
    inside = int(result.inside.sum())
    if inside:
        joints = sorted({rig.link_names[i] for i in np.flatnonzero(result.inside.any(axis=0))})
        warnings.warn(
            f"{inside} tail positions of {', '.join(joints)} lie inside a collider: the "
            "joint itself is within it (make the collider smaller or move it)",
            ArmaturaWarning,
            stacklevel=2,
        )
    out = paths["output"]
    with all_or_none(*paths.values()):
        write_motion(out, motion, baked, fps=rate, scale=1.0 if motion.asset is None else None)
        if preview is not None:
            shown = times[:: max(1, round(rate / 30.0))]
            model = local_to_model(skeleton, sample(baked, skeleton, shown))[..., :3, 3]
            write_preview(
                preview, model, skeleton.parents, fps=min(rate, 30.0), names=skeleton.names
            )
    return SpringsRun(
        out, paths.get("preview"), times.size, rate, rig.link_names,
        int(result.substeps.max()), inside,
    )  # fmt: skip
