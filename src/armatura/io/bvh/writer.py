"""BVH writer (internal; the public entry point is :func:`armatura.io.bvh.write`)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from armatura.anim.clip import Clip
from armatura.anim.sample import sample
from armatura.errors import ValidationError
from armatura.io.bvh.tokens import canonical_channel
from armatura.io.files import write_bytes
from armatura.math import quat
from armatura.math.euler import as_euler, from_euler
from armatura.skeleton.skeleton import Skeleton

__all__ = ["WRITE_POSITIONS", "euler_order", "write"]

WRITE_POSITIONS = ("portable", "replace", "add")  # see write()

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")
_ROTATION_TOLERANCE = 1e-6  # radians a joint's rotation may differ from what its channels hold
_MAX_FRAMES = 10_000_000
_LARGEST = 1e40  # keeps every written number short enough for the reader's token limit


def euler_order(axes: str) -> str:
    """A valid 3-letter intrinsic order that starts with ``axes`` (1 to 3 distinct letters).

    The padding letters carry zero angles, so ``from_euler`` of the padded order equals the
    product of the rotations of ``axes`` alone.
    """
    return axes + "".join(a for a in "xyz" if a not in axes)


def _layout(
    skeleton: Skeleton, clip: Clip, channels: Sequence[Sequence[str]] | None
) -> tuple[tuple[tuple[str, ...], ...], tuple[bool, ...]]:
    """Channels per joint and which joints are written as End Sites."""
    parents = skeleton.parents
    count = len(skeleton)
    leaf = np.ones(count, dtype=bool)
    leaf[parents[parents >= 0]] = False
    if channels is None:
        animated = {c.target for c in clip.channels if c.path != "weights"}
        out: list[tuple[str, ...]] = []
        ends: list[bool] = []
        for j, name in enumerate(skeleton.names):
            end = bool(parents[j] >= 0 and leaf[j] and name not in animated)
            ends.append(end)
            out.append(() if end else ROOT_CHANNELS if parents[j] < 0 else JOINT_CHANNELS)
        return tuple(out), tuple(ends)
    if isinstance(channels, str) or len(channels) != count:
        got = "a string" if isinstance(channels, str) else f"{len(channels)} entries"
        raise ValidationError(f"channels: expected {count} entries (one per joint), got {got}")
    result: list[tuple[str, ...]] = []
    for j, names in enumerate(channels):
        if isinstance(names, str):
            names = names.split()
        canon: list[str] = []
        for n in names:
            c = canonical_channel(n) if isinstance(n, str) else None
            if c is None:
                raise ValidationError(
                    f"channels: joint {skeleton.names[j]!r} has unknown channel {n!r}"
                )
            if c in canon:
                raise ValidationError(f"channels: joint {skeleton.names[j]!r} lists {c} twice")
            canon.append(c)
        result.append(tuple(canon))
    ends_given = tuple(bool(parents[j] >= 0 and leaf[j] and not result[j]) for j in range(count))
    return tuple(result), ends_given


def _fmt(x: float) -> str:
    return np.format_float_positional(x, unique=True, trim="0")


def _offsets(
    skeleton: Skeleton, channels: tuple[tuple[str, ...], ...], positions: str
) -> NDArray[np.float64]:
    """The OFFSET written per joint: the rest translation, zero on joints with position
    channels when ``positions="portable"``."""
    offsets = np.array(skeleton.rest.translation, dtype=np.float64)
    if positions == "portable":
        moving = [any(c.endswith("position") for c in chans) for chans in channels]
        offsets[np.asarray(moving, dtype=bool)] = 0.0
    return offsets


def _hierarchy_text(
    skeleton: Skeleton,
    channels: tuple[tuple[str, ...], ...],
    ends: tuple[bool, ...],
    offsets: NDArray[np.float64],
) -> list[str]:
    out = ["HIERARCHY"]
    parents = skeleton.parents
    open_joints: list[int] = []
    for j, name in enumerate(skeleton.names):
        while open_joints and open_joints[-1] != parents[j]:
            open_joints.pop()
            out.append("\t" * len(open_joints) + "}")
        pad = "\t" * len(open_joints)
        head = "End Site" if ends[j] else ("ROOT " if parents[j] < 0 else "JOINT ") + name
        out += [pad + head, pad + "{", pad + "\tOFFSET " + " ".join(_fmt(v) for v in offsets[j])]
        if not ends[j]:
            out.append(
                pad + f"\tCHANNELS {len(channels[j])}" + "".join(" " + c for c in channels[j])
            )
        open_joints.append(j)
    while open_joints:
        open_joints.pop()
        out.append("\t" * len(open_joints) + "}")
    return out


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi


def _angles(rotation: NDArray[np.float64], axes: str) -> NDArray[np.float64]:
    """Angles ``(F, 3)`` about ``euler_order(axes)`` whose first ``len(axes)`` reproduce
    ``rotation`` when it is expressible with those axes alone (the rest are zero)."""
    angles = np.zeros((rotation.shape[0], 3))
    if len(axes) == 1:
        angles[:, 0] = _wrap(2.0 * np.arctan2(rotation[:, "xyz".index(axes)], rotation[:, 3]))
    elif axes:
        angles = as_euler(rotation, euler_order(axes))
        if len(axes) == 2:
            # a Tait-Bryan triplet (a, b, c) equals (a + pi, pi - b, c + pi): take the one
            # whose third angle (the padding) is near zero
            flip = np.abs(angles[:, 2]) > 0.5 * np.pi
            alternate = angles[flip] + np.array([np.pi, 0.0, np.pi])
            alternate[:, 1] = np.pi - angles[flip, 1]
            angles[flip] = _wrap(alternate)
            angles[:, 2] = 0.0
    return angles


def _columns(
    skeleton: Skeleton,
    clip: Clip,
    channels: tuple[tuple[str, ...], ...],
    ends: tuple[bool, ...],
    times: NDArray[np.float64],
    precision: int,
    offsets: NDArray[np.float64],
    add: bool,
) -> NDArray[np.float64]:
    """Motion values ``(frames, channels)``; raises where the layout cannot hold the motion.

    ``add``: position values are ``translation - OFFSET`` (three.js's reading); otherwise they
    are the translation itself and an axis without a position channel must stay at 0 when the
    joint has any (Blender's reading), at its OFFSET when it has none."""
    pose = sample(clip, skeleton, times)
    tolerance = 10.0 ** (-precision)
    animated = {(c.target, c.path) for c in clip.channels}
    columns: list[NDArray[np.float64]] = []
    for j, (name, chans) in enumerate(zip(skeleton.names, channels, strict=True)):
        kept = [("xyz".index(c[0].lower())) for c in chans if c.endswith("position")]
        dropped = [a for a in range(3) if a not in kept]
        position = pose.translation[:, j] - (offsets[j] if add or not kept else 0.0)
        lost = np.abs(position[:, dropped])
        limit = tolerance + 1e-12 * np.abs(pose.translation[:, j, dropped])
        if np.any(lost > limit):
            where = "its OFFSET" if add or not kept else "0 (a joint with position channels)"
            raise ValidationError(
                f"channels: joint {name!r} moves away from {where} along an axis it has no "
                f"position channel for (by up to {float(lost.max()):.3g}); add position "
                "channels for it"
            )
        axes = "".join(c[0].lower() for c in chans if c.endswith("rotation"))
        angles = np.zeros((times.size, 3))
        # an End Site's rest rotation and scale move nothing; animated ones would be lost
        if not ends[j] or (name, "rotation") in animated:
            rotation = pose.rotation[:, j]
            angles = _angles(rotation, axes)
            if len(axes) < 3:
                error = quat.angle_between(rotation, from_euler(angles, euler_order(axes)))
                if np.any(error > _ROTATION_TOLERANCE):
                    what = " ".join(c for c in chans if c.endswith("rotation")) or "none"
                    raise ValidationError(
                        f"channels: joint {name!r} rotates in a way its rotation channels "
                        f"({what}) cannot express (off by up to {float(error.max()):.3g} rad)"
                    )
        if not ends[j] or (name, "scale") in animated:
            if np.any(np.abs(pose.scale[:, j] - 1.0) > tolerance):
                raise ValidationError(f"clip: joint {name!r} is scaled, which BVH cannot express")
        degrees = np.degrees(angles)
        rot_index = 0
        for c in chans:
            if c.endswith("position"):
                columns.append(position[:, "xyz".index(c[0].lower())])
            else:
                columns.append(degrees[:, rot_index])
                rot_index += 1
    if not columns:
        return np.empty((times.size, 0))
    values = np.stack(columns, axis=-1)
    if np.any(np.abs(values) >= _LARGEST):
        raise ValidationError(
            f"clip: expected channel values below {_LARGEST:g} in magnitude, got "
            f"{float(np.abs(values).max()):.3g}"
        )
    return values


def _frame_time(clip: Clip, frame_time: float | None) -> float:
    if frame_time is None:
        for c in clip.channels:
            if c.track.key_count > 1:
                return float(c.track.times[1] - c.track.times[0])
        return 1.0 / 30.0
    if isinstance(frame_time, bool) or not isinstance(frame_time, int | float | np.floating):
        raise ValidationError(f"frame_time: expected a number of seconds, got {frame_time!r}")
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise ValidationError(f"frame_time: expected a positive finite number, got {frame_time}")
    return float(frame_time)


def write(
    path: str | os.PathLike[str],
    skeleton: Skeleton,
    clip: Clip,
    *,
    channels: Sequence[Sequence[str]] | None = None,
    frame_time: float | None = None,
    precision: int = 6,
    positions: Literal["portable", "replace", "add"] = "portable",
) -> None:
    """Write ``clip`` on ``skeleton`` as a BVH file, sampled every ``frame_time`` seconds.

    Frames run from ``clip.start`` to ``clip.end`` (frame ``k`` at ``clip.start + k *
    frame_time``; reading the file back puts frame ``k`` at ``k * frame_time``).
    ``frame_time`` defaults to the key spacing of the clip's first track with two or more keys,
    or 1/30 s. ``channels=None`` gives root joints ``Xposition Yposition Zposition Zrotation
    Yrotation Xrotation``, other joints ``Zrotation Yrotation Xrotation``, and makes leaf
    joints the clip does not animate End Sites. Given ``channels`` (one sequence of names per
    joint, e.g. ``Bvh.channels``) reproduce that layout exactly; a non-root leaf with no
    channels is written as an End Site (its name is then not stored in the file).

    OFFSET is the rest translation (written exactly). Position channels, by ``positions``:
    ``"portable"`` (the default) writes OFFSET 0 on every joint that has position channels and
    the full translation as their values, so Blender's importer (which takes position channels
    as the local translation) and three.js's BVHLoader (which adds them to OFFSET) read the
    same motion; ``"replace"`` keeps the rest OFFSET and writes the full translation (Blender's
    own exporter does this; three.js then reads the joint OFFSET too far); ``"add"`` keeps the
    rest OFFSET and writes ``translation - OFFSET`` (for three.js-style readers; Blender then
    reads the joint without its OFFSET). Read a file back with the matching ``read(...,
    positions=)``: ``"replace"`` for the first two. Rotation values are the intrinsic Euler
    angles in the joint's channel order, in degrees, with ``precision`` decimals. A motion the
    layout cannot hold (translation along an axis without a position channel, rotation about
    axes without rotation channels, any scale; End Sites are exempt from rotation and scale) is
    a ValidationError, raised before anything is written. The file is written to a temporary
    file in the same directory and renamed over ``path``, so a failure never leaves half a
    file.
    """
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    if not isinstance(clip, Clip):
        raise ValidationError(f"clip: expected a Clip, got {type(clip).__name__}")
    if positions not in WRITE_POSITIONS:
        raise ValidationError(
            f"positions: expected {' or '.join(map(repr, WRITE_POSITIONS))}, got {positions!r}"
        )
    if isinstance(precision, bool) or not isinstance(precision, int) or not 0 <= precision <= 17:
        raise ValidationError(f"precision: expected an integer from 0 to 17, got {precision!r}")
    for j, name in enumerate(skeleton.names):
        if any(ch.isspace() or ch in "{}" for ch in name):
            raise ValidationError(
                f"skeleton: joint {j} name {name!r} contains whitespace or braces, which BVH "
                "joint names cannot hold"
            )
    step = _frame_time(clip, frame_time)
    layout, ends = _layout(skeleton, clip, channels)
    count = math.floor((clip.end - clip.start) / step + 1e-6) + 1
    if count > _MAX_FRAMES:
        raise ValidationError(
            f"frame_time: {step} s over the clip's {clip.end - clip.start} s gives {count} "
            f"frames, expected at most {_MAX_FRAMES}"
        )
    times = np.asarray(clip.start + np.arange(count) * step, dtype=np.float64)
    offsets = _offsets(skeleton, layout, positions)
    values = _columns(skeleton, clip, layout, ends, times, precision, offsets, positions == "add")

    lines = _hierarchy_text(skeleton, layout, ends, offsets)
    lines += ["MOTION", f"Frames: {count}", f"Frame Time: {_fmt(step)}"]
    text = "\n".join(lines) + "\n"
    if values.shape[1]:
        row = " ".join([f"%.{precision}f"] * values.shape[1])
        text += ("\n".join([row] * count) % tuple(values.ravel().tolist())) + "\n"
    payload = text.encode("utf-8")

    write_bytes(path, payload)
