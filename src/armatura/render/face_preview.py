"""Previews of a morphing face: the procedural head (or any :class:`~armatura.face.head.Head`)
driven by morph-target weights and eye rotations, drawn flat-shaded, GIF or MP4 out.

Per frame, in numpy: the morph deltas are applied (``(M,) @ (M, 3V)``) and each eyeball's
vertices turn about its joint centre by its eye rotation; :mod:`armatura.render.mesh_preview`
culls, sorts (eyeballs first, as they sit inside the skin), shades and draws, and writes the
file.

Conventions (docs/conventions.md): meters, +Y up, the face looks toward +Z; quaternions x, y, z,
w; image sizes ``(width, height)``; frames ``(H, W, 3)`` uint8.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, check_size
from armatura.errors import ValidationError
from armatura.face.head import REGION_COLORS, Head
from armatura.math import quat
from armatura.render.camera import Camera
from armatura.render.mesh_preview import framing_camera, mesh_frames
from armatura.render.preview import BACKGROUND
from armatura.render.video import write_frames

__all__ = ["face_camera", "render_face", "write_face_preview"]

Progress = Callable[[int, int], None]

_INKS = (BACKGROUND, *REGION_COLORS.values())


def face_camera(
    head: Head, *, azimuth: float = 0.35, elevation: float = 0.08, fov_y: float = 0.45
) -> Camera:
    """A camera from the front, ``azimuth`` radians towards the character's left (+X) and
    ``elevation`` above, framing the head and neck (its bounding sphere fills ~90% of the image
    height)."""
    return framing_camera(head.positions, azimuth=azimuth, elevation=elevation, fov_y=fov_y)


def _check(
    head: Any, weights: ArrayLike, eye_rotations: ArrayLike | None, progress: Any
) -> tuple[Float, Float | None]:
    if not isinstance(head, Head):
        raise ValidationError(f"head: expected a Head, got {type(head).__name__}")
    m = len(head.target_names)
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"weights: expected an array of numbers, got {weights!r}") from exc
    if w.ndim != 2 or w.shape[1] != m or w.shape[0] < 1:
        raise ValidationError(
            f"weights: expected shape (F >= 1, {m}) (one weight per target), got {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        raise ValidationError("weights: expected finite numbers, got NaN or inf")
    rot = None
    if eye_rotations is not None:
        try:
            rot = np.asarray(eye_rotations, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValidationError("eye_rotations: expected an array of numbers") from exc
        if rot.shape != (w.shape[0], 2, 4):
            raise ValidationError(
                f"eye_rotations: expected shape ({w.shape[0]}, 2, 4) (left, right quaternions "
                f"per frame), got {rot.shape}"
            )
        norm = np.linalg.norm(rot, axis=-1)
        if not np.all(np.isfinite(norm)) or np.any(norm < 1e-9):
            raise ValidationError("eye_rotations: expected finite non-zero quaternions")
        rot = rot / norm[..., None]
    if progress is not None and not callable(progress):
        raise ValidationError(f"progress: expected a callable or None, got {progress!r}")
    return w, rot


def render_face(
    head: Head,
    weights: ArrayLike,
    eye_rotations: ArrayLike | None = None,
    *,
    size: tuple[int, int] = (320, 320),
    camera: Camera | None = None,
    title: str | None = None,
    progress: Progress | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """Frames ``(H, W, 3)`` uint8 of ``head`` under ``weights (F, M)`` (one per target of
    ``head.target_names``) and ``eye_rotations (F, 2, 4)`` (left, right eye joint rotations,
    x, y, z, w; ``None``: looking ahead). Arguments are checked now; frames are drawn lazily,
    each an array of its own. ``camera`` defaults to :func:`face_camera`; ``progress(done,
    total)`` is called after each frame."""
    w, rot = _check(head, weights, eye_rotations, progress)
    wh = check_size(size)
    if camera is not None and not isinstance(camera, Camera):
        raise ValidationError(f"camera: expected a Camera or None, got {type(camera).__name__}")
    cam = camera if camera is not None else face_camera(head)
    return _frames(head, w, rot, wh, cam, title, progress)


def _positions(head: Head, weights: Float, rotations: Float | None) -> Iterator[Float]:
    """The morphed (and eye-turned) vertex positions of each frame."""
    n_vertices = head.positions.shape[0]
    deltas = head.target_positions.reshape(len(head.target_names), -1)
    eyes = [np.flatnonzero(head.joints[:, 0] == j) for j in (1, 2)]
    centres = head.joint_translations[1:3]
    for f in range(weights.shape[0]):
        pos = head.positions + (weights[f] @ deltas).reshape(n_vertices, 3)
        if rotations is not None:
            for k in (0, 1):
                rel = pos[eyes[k]] - centres[k]
                pos[eyes[k]] = centres[k] + quat.rotate(rotations[f, k], rel)
        yield pos


def _frames(
    head: Head,
    weights: Float,
    rotations: Float | None,
    size: tuple[int, int],
    camera: Camera,
    title: str | None,
    progress: Progress | None,
) -> Iterator[NDArray[np.uint8]]:
    tri = head.triangles
    return mesh_frames(
        _positions(head, weights, rotations),
        tri,
        head.vertex_colors,
        total=weights.shape[0],
        size=size,
        camera=camera,
        first=head.joints[tri[:, 0], 0] != 0,  # the eyeballs lie inside the skin: drawn first
        title=title,
        progress=progress,
    )


def write_face_preview(
    path: str | os.PathLike[str],
    head: Head,
    weights: ArrayLike,
    eye_rotations: ArrayLike | None = None,
    *,
    fps: float = 30.0,
    size: tuple[int, int] = (320, 320),
    camera: Camera | None = None,
    title: str | None = None,
    progress: Progress | None = None,
) -> Path:
    """Render as :func:`render_face` does and write ``path``: ``.gif`` (looping) or ``.mp4``
    (H.264, yuv420p; odd sizes are rounded up to even). Frames stream to the encoder; the file
    appears only when complete (temporary file, then ``os.replace``)."""
    return write_frames(
        path,
        lambda wh: render_face(
            head, weights, eye_rotations, size=wh, camera=camera, title=title, progress=progress
        ),
        fps=fps,
        size=size,
        inks=_INKS,
    )
