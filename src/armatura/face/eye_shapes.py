"""Eye gaze as ARKit ``eyeLook*`` blendshape weights, for faces without eye joints.

ARKit spells an eye's direction as four weights per eye: ``eyeLookIn`` / ``eyeLookOut``
(toward / away from the nose) and ``eyeLookUp`` / ``eyeLookDown``, each 1 at the eye's full
excursion. From an eye rotation (local to the head, the eye looking along +Z at rest) we take
the gaze direction ``d = q (0, 0, 1)``, its yaw ``atan2(d_x, d_z)`` (positive toward +X, the
character's left) and pitch ``atan2(d_y, hypot(d_x, d_z))`` (positive up), and divide by the
full-scale angles. For the left eye (on +X) a positive yaw looks out; for the right eye, in.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import as_float, as_quat
from armatura.errors import ValidationError
from armatura.face.tracks import FaceTracks
from armatura.math import quat

__all__ = ["FULL_SCALE", "eye_look_tracks"]

#: Full-scale angles (radians) of the eyeLook shapes: horizontal, up, down. About the range of
#: comfortable eye rotation before the head turns (Guitton & Volle 1987: +-30 deg or so).
FULL_SCALE = (np.radians(30.0), np.radians(25.0), np.radians(30.0))


def eye_look_tracks(
    times: ArrayLike,
    left: ArrayLike,
    right: ArrayLike,
    *,
    full_scale: tuple[float, float, float] = FULL_SCALE,
) -> FaceTracks:
    """ARKit ``eyeLook{In,Out,Up,Down}{Left,Right}`` tracks from eye rotations ``(T, 4)``."""
    t = as_float(times, "times").reshape(-1)
    qs = {"Left": as_quat(left, "left"), "Right": as_quat(right, "right")}
    for side, q in qs.items():
        if q.shape != (t.size, 4):
            raise ValidationError(f"{side.lower()}: expected shape (T={t.size}, 4), got {q.shape}")
    horizontal, up, down = (float(a) for a in full_scale)
    if not all(np.isfinite(a) and a > 0 for a in (horizontal, up, down)):
        raise ValidationError(f"full_scale: expected three positive angles, got {full_scale}")
    names: list[str] = []
    columns: list[np.ndarray] = []
    for side, q in qs.items():
        d = quat.rotate(quat.normalize(q), np.array([0.0, 0.0, 1.0]))
        yaw = np.arctan2(d[:, 0], d[:, 2])
        pitch = np.arctan2(d[:, 1], np.hypot(d[:, 0], d[:, 2]))
        outward = yaw if side == "Left" else -yaw
        for name, value in (
            ("eyeLookOut", outward / horizontal),
            ("eyeLookIn", -outward / horizontal),
            ("eyeLookUp", pitch / up),
            ("eyeLookDown", -pitch / down),
        ):
            names.append(name + side)
            columns.append(np.clip(value, 0.0, 1.0))
    return FaceTracks(t, tuple(names), np.stack(columns, axis=1))
