"""The one rule for "what units is this motion in", and the one CMU constant.

A skeleton's rest height ``h`` (the Y extent of its rest joints, as ``armatura info`` shows)
picks the first matching row: ``1 <= h <= 2.5`` meters (x1); ``15 <= h <= 40`` CMU cgspeed
units, inches / 0.45 (x :data:`CMU_TO_METERS`); ``40 < h <= 100`` inches (x0.0254);
``100 < h <= 250`` centimeters (x0.01); anything else is left unscaled, with a note asking
for a scale. Only the application layer guesses units; the library takes ``scale=``.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from armatura.io import bvh
from armatura.scene.motion_asset import scale_motion
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.skeleton import Skeleton

__all__ = [
    "CMU_TO_METERS",
    "Units",
    "guess_units",
    "read_bvh_in_meters",
    "rest_height",
    "units_hint",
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


def rest_height(skeleton: Skeleton) -> float:
    """The Y extent of the rest joints in the skeleton's own units (0 for no joints)."""
    heights = local_to_model(skeleton)[:, 1, 3]
    return float(np.ptp(heights)) if heights.size else 0.0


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
    path: str | os.PathLike[str], *, scale: float | None = None
) -> tuple[bvh.Bvh, Units]:
    """A BVH read once and scaled to meters: by ``scale`` when given, else by the rule."""
    data = bvh.read(path)
    units = guess_units(data.skeleton) if scale is None else Units(float(scale), "--scale")
    if units.scale == 1.0:
        return data, units
    skeleton, clip = scale_motion(data.skeleton, data.clip, units.scale)
    return dataclasses.replace(data, skeleton=skeleton, clip=clip), units
