"""BVH (Biovision Hierarchy) motion capture files: :func:`read` and :func:`write`.

``skeleton, clip = bvh.read(path)`` unpacks the :class:`Bvh` result (its ``__iter__`` yields
the skeleton and the clip); keep the whole object for the channel layout, the frame time and
the End Site flags.

What a loaded file becomes:

- **Joints.** The :class:`~armatura.skeleton.Skeleton` holds every ``ROOT`` / ``JOINT`` *and*
  every ``End Site`` in depth-first file order. End Sites are ordinary leaf joints named
  ``f"{parent}_End"`` (``_2``, ``_3``, ... appended if that name is taken) and flagged in
  ``Bvh.end_site``. Several ``ROOT`` hierarchies in one file give several roots. Joint names
  made of several words are joined with single spaces.
- **Rest pose.** translation = ``OFFSET * scale``, identity rotation, unit scale.
- **Units.** Unchanged (BVH files are often centimetres or inches) unless ``scale=`` is given;
  ``scale`` multiplies every offset and position. Angles are read as degrees, times in seconds.
- **Clip.** Named after the file stem; frame ``k`` is at ``k * frame_time`` seconds.
  Per joint with rotation channels: a ``'rotation'`` channel (``linear``, i.e. slerp) of unit
  quaternions, the rotation channels taken in their file order as *intrinsic* rotations, so
  ``Zrotation Xrotation Yrotation`` is ``q = qz(a) * qx(b) * qy(c)``; one, two or three
  rotation channels in any order. Per joint with position channels: a ``'translation'``
  channel. **Position channels replace OFFSET**, as Blender's importer reads them (and as
  Blender's exporter and most capture tools write them): the translation is ``position values
  * scale``, an axis without a position channel is 0. ``positions="add"`` reads them as
  three.js's BVHLoader does: ``(OFFSET + position values) * scale``, an axis without a position
  channel keeping its OFFSET. The two agree whenever such a joint's OFFSET is zero (CMU files;
  every file :func:`write` makes). Joints without channels get no channel.
  ``Bvh.channels`` lists each joint's channel names in file order (normalized to
  ``Xposition`` ... ``Zrotation``; empty for End Sites).
- **Tolerated.** CRLF or LF line ends, tabs, blank lines, trailing whitespace, a UTF-8 byte
  order mark, any capitalization of keywords and channel names (``End Site`` / ``End site``),
  any spacing in ``Frames:`` and ``Frame Time:``, braces written against words.
- **Extra motion lines.** When more frame lines follow than ``Frames:`` declares, the declared
  number is read and an :class:`~armatura.errors.ArmaturaWarning` names the file, the declared
  count and the ignored lines (three.js does the same; Blender reads every line).
  ``Bvh.frame_time`` is the value written in the file (``.0083333``, not ``1/120``).
- **Errors.** Broken input raises :class:`~armatura.errors.ParseError` with the file path, the
  1-based line and, where meaningful, the column: ``walk.bvh:12:5: expected OFFSET, got
  OFSET``. Fewer frame lines than ``Frames:`` declares is an error (checked against the lines
  present before anything is allocated), as are short or long frame lines, NaN / inf or
  non-numeric values, unknown keywords or channel names, duplicate channels, a ``JOINT``
  without ``CHANNELS``, a ``CHANNELS`` count that disagrees with its names, unbalanced braces,
  bytes that are not UTF-8, and a missing, zero or negative ``Frame Time`` (or one outside
  ``armatura.limits.MIN_FRAME_TIME`` .. ``MAX_DURATION``). ``OFFSET`` must
  come first in a joint and ``CHANNELS`` second; one frame per line. A missing file or a
  directory is a ParseError too.

The MOTION block is parsed in one vectorized pass (see :mod:`armatura.io.bvh.motion`), so a
10 000-frame file reads in a fraction of a second. Conventions: docs/conventions.md.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from armatura._checks import positive
from armatura.anim.clip import Channel, Clip
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.io.bvh.hierarchy import Header, parse_header
from armatura.io.bvh.motion import parse_motion
from armatura.io.bvh.writer import euler_order, write
from armatura.io.files import read_bytes
from armatura.math.euler import from_euler
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["POSITIONS", "Bvh", "read", "write"]

POSITIONS = ("replace", "add")  # how position channels combine with OFFSET (module docstring)


@dataclass(frozen=True, slots=True)
class Bvh:
    """A loaded BVH file. ``skeleton, clip = bvh`` unpacks the two main parts.

    ``channels[j]`` are joint ``j``'s channel names in file order (empty for End Sites),
    ``end_site[j]`` tells End Sites apart, ``frame_time`` is the file's value in seconds and
    ``frame_count`` the number of frames read.
    """

    skeleton: Skeleton
    clip: Clip
    channels: tuple[tuple[str, ...], ...]
    frame_time: float
    end_site: tuple[bool, ...]
    frame_count: int

    def __post_init__(self) -> None:
        count = len(self.skeleton)
        channels = tuple(tuple(c) for c in self.channels)
        end_site = tuple(bool(e) for e in self.end_site)
        if len(channels) != count or len(end_site) != count:
            raise ValidationError(
                f"Bvh: expected channels and end_site for {count} joints, got {len(channels)} "
                f"and {len(end_site)}"
            )
        if not (
            isinstance(self.frame_time, int | float)
            and math.isfinite(self.frame_time)
            and self.frame_time > 0
        ):
            raise ValidationError(f"frame_time: expected a positive number, got {self.frame_time}")
        if not isinstance(self.frame_count, int) or self.frame_count < 0:
            raise ValidationError(f"frame_count: expected >= 0, got {self.frame_count}")
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "end_site", end_site)

    def __iter__(self) -> Iterator[Skeleton | Clip]:
        yield self.skeleton
        yield self.clip


def _channels(
    header: Header, values: NDArray[np.float64], scale: float, add: bool
) -> tuple[Channel, ...]:
    frames = values.shape[0]
    if frames == 0:
        return ()
    # one array shared by every track, so sampling does one interval search for all of them
    times = np.asarray(np.arange(frames) * header.frame_time, dtype=np.float64)
    translations: dict[int, NDArray[np.float64]] = {}
    by_order: dict[str, list[tuple[int, list[int]]]] = {}  # Euler order -> (joint, columns)
    column = 0
    for j, chans in enumerate(header.channels):
        cols = range(column, column + len(chans))
        column += len(chans)
        pos = [
            ("xyz".index(c[0].lower()), k)
            for c, k in zip(chans, cols, strict=True)
            if c.endswith("position")
        ]
        rot = [k for c, k in zip(chans, cols, strict=True) if c.endswith("rotation")]
        if pos:
            start = header.offsets[j] if add else np.zeros(3)
            translation = np.repeat(start[None], frames, axis=0)
            for axis, k in pos:
                translation[:, axis] += values[:, k]
            translations[j] = translation * scale
        if rot:
            axes = "".join(chans[k - cols.start][0].lower() for k in rot)
            by_order.setdefault(euler_order(axes), []).append((j, rot))
    # every joint with the same rotation order converts in one batched call
    rotations: dict[int, NDArray[np.float64]] = {}
    for order, joints in by_order.items():
        angles = np.zeros((frames, len(joints), 3))
        for i, (_, rot) in enumerate(joints):
            angles[:, i, : len(rot)] = values[:, rot]
        quats = from_euler(np.radians(angles), order)
        for i, (j, _) in enumerate(joints):
            rotations[j] = quats[:, i]
    out: list[Channel] = []
    for j, target in enumerate(header.names):
        if j in translations:
            out.append(Channel(target, "translation", Track(times, translations[j])))
        if j in rotations:
            out.append(Channel(target, "rotation", Track(times, rotations[j])))
    return tuple(out)


def read(
    path: str | os.PathLike[str],
    *,
    scale: float = 1.0,
    positions: Literal["replace", "add"] = "replace",
) -> Bvh:
    """Load a BVH file: skeleton (End Sites included), clip and channel layout.

    ``skeleton, clip = read(path)`` works (see :class:`Bvh`). ``scale`` (a positive finite
    number) multiplies offsets and positions; units are the file's otherwise. ``positions``:
    ``"replace"`` (Blender's reading: position channels are the joint's local translation) or
    ``"add"`` (three.js's: they are added to its OFFSET). Broken files raise
    :class:`~armatura.errors.ParseError`; more frame lines than declared warn with
    :class:`~armatura.errors.ArmaturaWarning`. The module docstring states the full semantics.
    """
    factor = positive(scale, "scale")
    if positions not in POSITIONS:
        raise ValidationError(
            f"positions: expected {' or '.join(map(repr, POSITIONS))}, got {positions!r}"
        )
    data = read_bytes(path, "a BVH file")
    where = os.fspath(path)
    header = parse_header(data, where)
    channel_count = sum(len(c) for c in header.channels)
    values = parse_motion(
        data,
        header.data_start,
        header.data_line,
        channel_count,
        header.frame_count,
        header.frames_line,
        where,
    )
    rest = Pose.from_arrays(header.offsets * factor)
    skeleton = Skeleton(header.names, np.asarray(header.parents, dtype=np.int32), rest)
    clip = Clip(Path(where).stem, _channels(header, values, factor, positions == "add"))
    return Bvh(
        skeleton=skeleton,
        clip=clip,
        channels=header.channels,
        frame_time=header.frame_time,
        end_site=header.end_site,
        frame_count=int(values.shape[0]),
    )
