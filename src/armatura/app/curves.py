"""``armatura curves FILE --joint NAME``: one joint's animation curves as a PNG.

BVH: the joint's channels, rotations as Euler angles in its own channel order
(:func:`armatura.render.joint_curves.plot_bvh_joint`). glTF / GLB: the joint's node tracks of
one clip (``clip``: name or index, default the first), rotations as the quaternion components
``x, y, z, w`` that glTF stores, lengths in meters.
"""

from __future__ import annotations

import difflib
import os
import re
from pathlib import Path

from armatura.app.motion_file import read_motion
from armatura.errors import ValidationError
from armatura.render.curves import plot_channels
from armatura.render.joint_curves import plot_bvh_joint

__all__ = ["default_output", "plot_curves"]


def default_output(file: str | os.PathLike[str], joint: str) -> Path:
    """``<file stem>_<joint>.png`` in the current folder (the joint name made file-safe)."""
    safe = re.sub(r"[^\w.-]+", "_", joint)
    return Path(f"{Path(file).stem}_{safe}.png")


def plot_curves(
    file: str | os.PathLike[str],
    joint: str,
    *,
    output: str | os.PathLike[str] | None = None,
    start: float | None = None,
    end: float | None = None,
    clip: str | int | None = None,
) -> Path:
    """Plot ``joint``'s curves of ``file`` to ``output`` (default :func:`default_output`)."""
    target = Path(output) if output is not None else default_output(file, joint)
    motion = read_motion(file, clip=clip)
    if motion.bvh_data is not None:
        return plot_bvh_joint(target, motion.bvh_data, joint, start=start, end=end)
    names = motion.skeleton.names
    if joint not in names:
        near = difflib.get_close_matches(joint, names, n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        raise ValidationError(f"joint: {joint!r} not found in {Path(file).name}{hint}")
    group = [c for c in motion.clip.channels if c.target == joint and c.path != "weights"]
    if not group:
        raise ValidationError(f"joint {joint!r} has no animated channels in {motion.clip.name!r}")
    return plot_channels(
        target, group, start=start, end=end, title=f"{joint} ({motion.clip.name})",
        length_unit="m",
    )  # fmt: skip
