"""Which way is up in a motion file, and turning a Z-up motion to armatura's +Y up.

Blender, 3ds Max and many capture tools work Z-up; Blender's BVH exporter writes its own axes,
so a figure exported from Blender stands along +Z in the file. glTF and armatura are +Y up
(docs/conventions.md).

- :func:`detect_up`: ``"z"`` when the rest pose's extent along Z is more than
  :data:`Z_UP_RATIO` times its extent along Y (a standing figure is far taller than deep; a
  T-pose's arm span lies along X and does not count), else ``"y"``. A figure whose rest pose is
  longer along Z than twice its height while Y-up (a long quadruped, a snake) reads as Z-up:
  pass the axis yourself then.
- :func:`to_y_up`: the change of basis from Z-up to Y-up that Blender's glTF exporter uses,
  ``(x, y, z) -> (x, z, -y)`` (a -90 degree turn about X; Z-up's front, -Y, becomes +Z).
  Every rest and key translation is turned, every rotation conjugated (``r q r^-1``) and every
  scale's Y and Z swapped, so each joint keeps its local axes aligned with the new world axes
  and model-space positions turn as a whole: ``model_positions(to_y_up(s, c)) == R @
  model_positions(s, c)``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from armatura._checks import Float
from armatura.anim.clip import Channel, Clip
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["UP_AXES", "Z_UP_RATIO", "detect_up", "rest_extents", "to_y_up"]

UP_AXES = ("y", "z")
#: a rest pose more than this many times as long along Z as along Y is taken as Z-up
Z_UP_RATIO = 2.0

_SWAP = [0, 2, 1]  # a scale's components after the turn


def _turn(v: Float) -> Float:
    """``(x, y, z, ...) -> (x, z, -y, ...)``: a vector turned -90 degrees about X, or a
    quaternion ``(x, y, z, w)`` conjugated by that turn (its vector part turns, w stays)."""
    out = np.array(v, dtype=np.float64)
    out[..., 1] = v[..., 2]
    out[..., 2] = -v[..., 1]
    return out


def rest_extents(skeleton: Skeleton) -> Float:
    """The extent ``(3,)`` of the rest joints' model-space positions along X, Y and Z."""
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    if len(skeleton) == 0:
        return np.zeros(3)
    positions = local_to_model(skeleton)[:, :3, 3]
    return np.asarray(np.ptp(positions, axis=0), dtype=np.float64)


def detect_up(skeleton: Skeleton) -> Literal["y", "z"]:
    """``"z"`` when the rest pose stands along Z (see the module docstring), else ``"y"``."""
    extent = rest_extents(skeleton)
    return "z" if extent[2] > Z_UP_RATIO * extent[1] else "y"


def _turn_values(path: str, track: Track) -> Track:
    values = track.values
    if path in ("translation", "rotation"):  # linear in the values: tangents turn alike
        turned = _turn(values)
    elif path == "scale":
        turned = values[..., _SWAP]
    else:  # morph weights have no direction
        return track
    return Track(
        track.times, turned, interpolation=track.interpolation, handles=None, easing=track.easing
    )


def to_y_up(skeleton: Skeleton, clip: Clip | None = None) -> tuple[Skeleton, Clip | None]:
    """``skeleton`` and ``clip`` of a Z-up motion turned to +Y up (see the module docstring).

    Bezier tracks (whose handles pair each component with its own times) cannot be turned
    component-wise: they raise a ValidationError; resample them first.
    """
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    if clip is not None and not isinstance(clip, Clip):
        raise ValidationError(f"clip: expected a Clip, got {type(clip).__name__}")
    rest = skeleton.rest
    pose = Pose(_turn(rest.translation), _turn(rest.rotation), rest.scale[..., _SWAP])
    turned = Skeleton(skeleton.names, skeleton.parents, pose)
    if clip is None:
        return turned, None
    channels = []
    for c in clip.channels:
        if c.track.interpolation == "bezier" and c.path != "weights":
            raise ValidationError(
                f"clip: {c.target!r} {c.path} is a bezier track, which cannot be turned to +Y up "
                "component by component; resample it first"
            )
        channels.append(Channel(c.target, c.path, _turn_values(c.path, c.track)))
    return turned, Clip(clip.name, tuple(channels))
