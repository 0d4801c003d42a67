"""The one rule for "what units is this motion in, which way is up", and the one CMU constant.

**Up.** A BVH whose rest pose stands along Z (Blender's exporter writes Z-up; see
:mod:`armatura.scene.up_axis`) is turned to +Y up before anything else, with a note; ``--up
y|z`` names the file's axis instead of detecting it.

**Units.** A skeleton's rest height ``h`` (the extent of its rest joints along up, as
``armatura info`` shows) picks the first matching row: ``1 <= h <= 2.5`` meters (x1);
``15 <= h <= 40`` CMU cgspeed units, inches / 0.45 (x :data:`CMU_TO_METERS`);
``40 < h <= 100`` inches (x0.0254); ``100 < h <= 250`` centimeters (x0.01); anything else is
left unscaled, with a note asking for a scale. Only the application layer guesses units and
axes; the library takes ``scale=`` and :func:`~armatura.scene.up_axis.to_y_up`.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Literal

import numpy as np

from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.scene.motion_asset import scale_motion
from armatura.scene.up_axis import UP_AXES, detect_up, to_y_up
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.skeleton import Skeleton

__all__ = [
    "CMU_TO_METERS",
    "Units",
    "file_up",
    "guess_units",
    "read_bvh_in_meters",
    "rest_height",
    "units_hint",
    "upright",
]

#: CMU cgspeed BVH units to meters: the conversion scaled inches by 1/0.45.
CMU_TO_METERS = (1.0 / 0.45) * 2.54 / 100.0

_RULES = (
    (1.0, 2.5, 1.0, "meters"),
    (15.0, 40.0, CMU_TO_METERS, "CMU units: inches/0.45 -> m"),
    (40.0, 100.0, 0.0254, "inches -> m"),
    (100.0, 250.0, 0.01, "centimeters -> m"),
)


@dataclass(frozen=True, slots=True)
class Units:
    """The length scale applied, and why: ``str(units)`` reads ``scale 0.056444 (...)``."""

    scale: float
    reason: str

    def __str__(self) -> str:
        return f"scale {self.scale:.6g} ({self.reason})"


def rest_height(skeleton: Skeleton, up: str = "y") -> float:
    """The extent of the rest joints along ``up`` (``"y"`` or ``"z"``) in the skeleton's own
    units (0 for no joints)."""
    heights = local_to_model(skeleton)[:, "xyz".index(up), 3]
    return float(np.ptp(heights)) if heights.size else 0.0


def file_up(skeleton: Skeleton, up: str | None) -> Literal["y", "z"]:
    """The file's up axis: ``up`` (``"y"`` or ``"z"``, as ``--up`` gives it) or, for None,
    :func:`~armatura.scene.up_axis.detect_up` of the rest pose."""
    if up is None:
        return detect_up(skeleton)
    if up not in UP_AXES:
        raise ValidationError(f"up: expected 'y' or 'z', got {up!r}")
    return "z" if up == "z" else "y"


def upright(
    data: bvh.Bvh, where: str, up: str | None = None
) -> tuple[bvh.Bvh, Literal["y", "z"], str | None]:
    """``data`` turned to +Y up when its file is Z-up (:func:`file_up`), the file's axis, and
    the note that says so (None when nothing was turned)."""
    axis = file_up(data.skeleton, up)
    if axis == "y":
        return data, axis, None
    skeleton, clip = to_y_up(data.skeleton, data.clip)
    assert clip is not None
    how = "--up z" if up is not None else "the rest pose stands along Z"
    note = f"{where}: Z-up ({how}): turned to +Y up, (x, y, z) -> (x, z, -y); --up y keeps it"
    return dataclasses.replace(data, skeleton=skeleton, clip=clip), axis, note


def units_hint(height: float) -> str:
    """The rule's name for a rest height: ``"CMU units: inches/0.45 -> m"``, or ``"unknown"``."""
    for low, high, _scale, what in _RULES:
        if low <= height <= high:  # the first matching rule
            return what
    return "unknown"


def guess_units(skeleton: Skeleton) -> Units:
    """The scale to meters for a skeleton, by the rule in the module docstring."""
    height = rest_height(skeleton)
    for low, high, scale, what in _RULES:
        if low <= height <= high:
            return Units(scale, f"{what}; rest height {height:.4g}")
    return Units(1.0, f"units unknown, rest height {height:.4g}: left as they are; use --scale")


def read_bvh_in_meters(
    path: str | os.PathLike[str],
    *,
    scale: float | None = None,
    up: str | None = None,
    notes: list[str] | None = None,
) -> tuple[bvh.Bvh, Units]:
    """A BVH read once, turned +Y up (:func:`upright`; its note appended to ``notes``) and
    scaled to meters: by ``scale`` when given, else by the rule."""
    data, _, note = upright(bvh.read(path), os.fspath(path), up)
    if note is not None and notes is not None:
        notes.append(note)
    units = guess_units(data.skeleton) if scale is None else Units(float(scale), "--scale")
    if units.scale == 1.0:
        return data, units
    skeleton, clip = scale_motion(data.skeleton, data.clip, units.scale)
    return dataclasses.replace(data, skeleton=skeleton, clip=clip), units
