"""Previews of a morphing face: the procedural head (or any :class:`~armatura.face.head.Head`)
driven by morph-target weights and eye rotations, drawn flat-shaded, GIF or MP4 out.

Per frame, in numpy: the morph deltas are applied (``(M,) @ (M, 3V)``), each eyeball's vertices
turn about its joint centre by its eye rotation, triangles facing away from the camera are culled
(3-D test against the eye point), the rest sorted back to front by mean depth (painter's
algorithm) and shaded flat (Lambert: ambient plus a key light from the upper left front, on the
vertex colours). matplotlib (through :mod:`armatura.render._mpl`) only fills one
``PolyCollection`` per frame in a reused off-screen figure; :mod:`armatura.render.encode` writes
the files. Painter's sorting is exact for this mostly convex mesh but can misorder the few
interpenetrating triangles (e.g. the tongue sliding past the lips).

Conventions (docs/conventions.md): meters, +Y up, the face looks toward +Z; quaternions x, y, z,
w; image sizes ``(width, height)``; frames ``(H, W, 3)`` uint8.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura.errors import ValidationError
from armatura.face.head import REGION_COLORS, Head
from armatura.math import quat
from armatura.render import encode
from armatura.render._checks import check_size
from armatura.render._mpl import PolyCollection, agg_figure, canvas_rgb
from armatura.render.camera import Camera
from armatura.render.preview import BACKGROUND, SUFFIXES

__all__ = ["face_camera", "render_face", "write_face_preview"]

Progress = Callable[[int, int], None]
Float = NDArray[np.float64]

_LIGHT = np.array([-0.45, 0.55, 0.7]) / np.linalg.norm([-0.45, 0.55, 0.7])
_AMBIENT, _DIFFUSE = 0.38, 0.68
_INKS = (BACKGROUND, *REGION_COLORS.values())


def face_camera(
    head: Head, *, azimuth: float = 0.35, elevation: float = 0.08, fov_y: float = 0.45
) -> Camera:
    """A camera from the front, ``azimuth`` radians towards the character's left (+X) and
    ``elevation`` above, framing the head and neck (its bounding sphere fills ~90% of the image
    height)."""
    low, high = head.positions.min(axis=0), head.positions.max(axis=0)
    centre = 0.5 * (low + high)
    radius = 0.5 * float(np.linalg.norm(high - low)) * 0.78
    direction = np.array(
        [
            math.sin(azimuth) * math.cos(elevation),
            math.sin(elevation),
            math.cos(azimuth) * math.cos(elevation),
        ]
    )
    distance = radius / math.sin(0.5 * fov_y) / 0.92
    return Camera(centre + distance * direction, centre, fov_y)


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


def _frames(
    head: Head,
    weights: Float,
    rotations: Float | None,
    size: tuple[int, int],
    camera: Camera,
    title: str | None,
    progress: Progress | None,
) -> Iterator[NDArray[np.uint8]]:
    width, height = size
    tri = head.triangles
    n_vertices = head.positions.shape[0]
    deltas = head.target_positions.reshape(len(head.target_names), -1)
    eyes = [np.flatnonzero(head.joints[:, 0] == j) for j in (1, 2)]
    centres = head.joint_translations[1:3]
    colors = head.vertex_colors[tri].mean(axis=1)  # (T, 3)
    forward = camera.basis()[2]
    skin = head.joints[tri[:, 0], 0] == 0  # the eyeballs lie inside the skin: drawn first

    fig, canvas = agg_figure(size, facecolor=BACKGROUND)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(0.0, width)
    ax.set_ylim(height, 0.0)
    polys = PolyCollection(
        [], closed=True, edgecolors="face", linewidths=0.35, antialiaseds=True, animated=True
    )
    ax.add_collection(polys)
    if title:
        fig.text(0.02, 0.98, title, ha="left", va="top", fontsize=max(6.0, height / 40.0))
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    total = weights.shape[0]
    for f in range(total):
        pos = head.positions + (weights[f] @ deltas).reshape(n_vertices, 3)
        if rotations is not None:
            for k in (0, 1):
                rel = pos[eyes[k]] - centres[k]
                pos[eyes[k]] = centres[k] + quat.rotate(rotations[f, k], rel)
        a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
        normal = np.cross(b - a, c - a)
        facing = np.einsum("ij,ij->i", normal, camera.eye - a) > 0.0
        keep = np.flatnonzero(facing)
        depth = ((a[keep] + b[keep] + c[keep]) @ forward) / 3.0
        keep = keep[np.lexsort((-depth, skin[keep]))]  # eyeballs first, then far to near
        n = normal[keep]
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        shade = _AMBIENT + _DIFFUSE * np.clip(n @ _LIGHT, 0.0, None)
        rgb = np.clip(colors[keep] * shade[:, None], 0.0, 1.0)
        pixels, _ = camera.project(pos, size)
        canvas.restore_region(background)
        polys.set_verts(cast(Any, pixels[tri[keep]]))  # (N, 3, 2): one array, no list
        polys.set_facecolor(rgb)
        polys.set_edgecolor(rgb)
        ax.draw_artist(polys)
        yield canvas_rgb(canvas, size).copy()
        if progress is not None:
            progress(f + 1, total)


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
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValidationError(
            f"path: expected a suffix in {', '.join(SUFFIXES)}, got {target.suffix or '(none)'!r}"
        )
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValidationError(f"fps: expected a positive finite number, got {fps!r}")
    if not target.parent.is_dir():
        raise ValidationError(f"path: expected an existing directory, got {target.parent}")
    wh = check_size(size)
    if suffix == ".mp4":
        wh = (wh[0] + wh[0] % 2, wh[1] + wh[1] % 2)
    frames = render_face(
        head, weights, eye_rotations, size=wh, camera=camera, title=title, progress=progress
    )
    with encode.replacing(target) as temporary:
        _ENCODERS[suffix](temporary, frames, rate)
    return target


#: Encoders by suffix, each ``(path, frames, fps) -> None``.
_ENCODERS: dict[str, Callable[[Path, Iterator[NDArray[np.uint8]], float], None]] = {
    ".gif": functools.partial(encode.write_gif, inks=_INKS),
    ".mp4": encode.write_mp4,
}
