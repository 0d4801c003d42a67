"""Root motion: split a clip's root trajectory into ground-plane travel + yaw and an in-place clip.

Conventions: see ``docs/conventions.md`` (+Y up, quaternions x, y, z, w). The root's local
transform is its model-space transform (a root has no parent). Yaw is the twist of the root
rotation about +Y (:func:`armatura.math.quat.swing_twist`), unwrapped so it has no 2 pi jumps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton.skeleton import Skeleton

__all__ = ["RootMotion", "apply_root_motion", "extract_root_motion", "remove_root_motion"]

_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True, slots=True)
class RootMotion:
    """Ground-plane travel of the root: ``times (T,)``, ``translation (T, 3)`` with ``y == 0``
    and unwrapped ``yaw (T,)`` (radians about +Y)."""

    times: Float
    translation: Float
    yaw: Float

    def __post_init__(self) -> None:
        t = as_float(self.times, "times")
        p = as_float(self.translation, "translation")
        y = as_float(self.yaw, "yaw")
        if t.ndim != 1 or y.shape != t.shape:
            raise ValidationError(
                f"root motion: expected times (T,) and yaw (T,), got {t.shape} and {y.shape}"
            )
        if p.shape == (t.shape[0], 2):
            p = np.stack([p[:, 0], np.zeros_like(p[:, 0]), p[:, 1]], axis=-1)
        if p.shape != (t.shape[0], 3):
            raise ValidationError(
                f"translation: expected shape ({t.shape[0]}, 2) or ({t.shape[0]}, 3), got {p.shape}"
            )
        p = p.copy()
        p[:, 1] = 0.0
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "translation", p)
        object.__setattr__(self, "yaw", y)

    @classmethod
    def from_path(
        cls, times: ArrayLike, positions: ArrayLike, yaw: ArrayLike | None = None
    ) -> RootMotion:
        """A path of ground positions ``(T, 2)`` (x, z) or ``(T, 3)``; without ``yaw`` the
        character faces along the path (+Z forward, heading from the finite-difference tangent).
        """
        p = as_float(positions, "positions")
        if p.ndim != 2 or p.shape[-1] not in (2, 3) or p.shape[0] < 2:
            raise ValidationError(f"positions: expected shape (T, 2) or (T, 3), got {p.shape}")
        if yaw is None:
            x, z = (p[:, 0], p[:, 1]) if p.shape[-1] == 2 else (p[:, 0], p[:, 2])
            dx, dz = np.gradient(x), np.gradient(z)
            yaw = np.unwrap(np.arctan2(dx, dz))
        return cls(np.asarray(times, dtype=np.float64), p, np.asarray(yaw, dtype=np.float64))

    def rotation(self) -> Float:
        """The yaw as quaternions ``(T, 4)``."""
        return quat.from_axis_angle(_UP, self.yaw)


def _root(skeleton: Skeleton, root: int | str | None) -> int:
    if root is None:
        return int(skeleton.roots[0])
    return skeleton.resolve(root)


def _times(clip: Clip, skeleton: Skeleton, j: int, times: ArrayLike | None) -> Float:
    if times is not None:
        t = as_float(times, "times")
        if t.ndim != 1:
            raise ValidationError(f"times: expected shape (T,), got {t.shape}")
        return t
    name = skeleton.names[j]
    keys = [c.track.times for c in clip.channels if c.target == name and c.path != "weights"]
    if not keys:
        raise ValidationError(
            f"clip {clip.name!r}: root joint {name!r} is not animated; pass times"
        )
    return np.unique(np.concatenate(keys))


def _root_trs(clip: Clip, skeleton: Skeleton, j: int, t: Float) -> tuple[Float, Float]:
    pose = sample(clip, skeleton, t, strict=False)
    return pose.translation[:, j], pose.rotation[:, j]


def extract_root_motion(
    clip: Clip, skeleton: Skeleton, *, root: int | str | None = None, times: ArrayLike | None = None
) -> RootMotion:
    """The root's ground translation and unwrapped yaw at ``times`` (default: its key times)."""
    j = _root(skeleton, root)
    t = _times(clip, skeleton, j, times)
    translation, rotation = _root_trs(clip, skeleton, j, t)
    _, twist = quat.swing_twist(rotation, _UP)
    yaw = np.unwrap(2.0 * np.arctan2(twist[:, 1], twist[:, 3]))
    return RootMotion(t, translation, yaw)


def _replace_root(clip: Clip, name: str, t: Float, translation: Float, rotation: Float) -> Clip:
    kept = tuple(
        c for c in clip.channels if not (c.target == name and c.path in ("translation", "rotation"))
    )
    new = (
        Channel(name, "translation", Track(t, translation)),
        Channel(name, "rotation", Track(t, quat.normalize(rotation))),
    )
    return Clip(clip.name, new + kept)


def remove_root_motion(
    clip: Clip,
    skeleton: Skeleton,
    *,
    root: int | str | None = None,
    times: ArrayLike | None = None,
    motion: RootMotion | None = None,
) -> Clip:
    """The clip in place: the root's ground travel and yaw removed, height and pitch/roll kept.

    The root's channels are rebaked as linear keys at ``motion.times`` (default: extracted with
    :func:`extract_root_motion`); other channels are unchanged.
    """
    j = _root(skeleton, root)
    m = extract_root_motion(clip, skeleton, root=j, times=times) if motion is None else motion
    translation, rotation = _root_trs(clip, skeleton, j, m.times)
    inverse = quat.conjugate(m.rotation())
    local_t = quat.rotate(inverse, translation - m.translation)
    local_r = quat.multiply(inverse, rotation)
    return _replace_root(clip, skeleton.names[j], m.times, local_t, local_r)


def apply_root_motion(
    clip: Clip, skeleton: Skeleton, motion: RootMotion, *, root: int | str | None = None
) -> Clip:
    """Put ``motion`` (ground travel + yaw, e.g. :meth:`RootMotion.from_path`) back on the root
    of an in-place clip, rebaking the root's channels at ``motion.times``."""
    j = _root(skeleton, root)
    translation, rotation = _root_trs(clip, skeleton, j, motion.times)
    yaw = motion.rotation()
    model_t = motion.translation + quat.rotate(yaw, translation)
    model_r = quat.multiply(yaw, rotation)
    return _replace_root(clip, skeleton.names[j], motion.times, model_t, model_r)
