"""Curve plots of one joint of a loaded motion file: its channels, angles in its own order.

The glue between a file's joint layout (here BVH: :class:`~armatura.io.bvh.Bvh` names each
joint's channels in file order) and :func:`armatura.render.curves.plot_channels`.
"""

from __future__ import annotations

import difflib
import os
from pathlib import Path

from armatura.errors import ValidationError
from armatura.io.bvh import Bvh
from armatura.io.bvh.writer import euler_order as pad_order
from armatura.render.curves import plot_channels

__all__ = ["plot_bvh_joint"]


def plot_bvh_joint(
    path: str | os.PathLike[str],
    motion: Bvh,
    joint: str,
    *,
    start: float | None = None,
    end: float | None = None,
    size: tuple[int, int] = (900, 600),
    title: str | None = None,
) -> Path:
    """:func:`plot_channels` for joint ``joint`` of a loaded BVH file: its translation and
    rotation channels, angles in the joint's own channel order (``Zrotation Xrotation
    Yrotation`` plots z, x, y). Unknown joints and End Sites raise ValidationError."""
    names = motion.skeleton.names
    if joint not in names:
        near = difflib.get_close_matches(joint, names, n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        try:
            motion.skeleton.index(joint)
        except ValidationError as exc:
            raise ValidationError(f"{exc}{hint}") from None
    j = names.index(joint)
    if motion.end_site[j]:
        parent = names[int(motion.skeleton.parents[j])]
        raise ValidationError(
            f"joint {joint!r} is a BVH End Site and has no channels; try its parent {parent!r}"
        )
    group = [c for c in motion.clip.channels if c.target == joint]
    if not group:
        raise ValidationError(
            f"joint {joint!r} has no animated channels ({motion.frame_count} frames)"
        )
    axes = "".join(c[0].lower() for c in motion.channels[j] if c.endswith("rotation"))
    order = pad_order(axes) if axes else None
    return plot_channels(
        path,
        group,
        euler_order=order,
        start=start,
        end=end,
        size=size,
        title=title if title is not None else f"{joint} ({motion.clip.name})",
    )
