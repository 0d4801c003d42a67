"""Stick-figure previews of joint motion, rendered with matplotlib (Agg) to GIF or MP4.

The only module that imports matplotlib. Points are projected here with a pinhole camera in
numpy (all frames and joints at once); matplotlib only draws 2-D line collections into one
reused off-screen figure whose static layer (background, ground grid, title) is drawn once.

Conventions (docs/conventions.md): +Y up, right-handed, angles in radians, positions batch-first
``(F, J, 3)`` in any length unit (the camera is framed from the data), ``parents[j] < j`` with
``-1`` for roots. Image sizes are ``(width, height)``; frames come back as ``(F, H, W, 3)``
uint8. Pixel coordinates run right and down, pixel ``(i, j)`` covering ``[i, i+1) x [j, j+1)``.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import imageio.v2 as imageio
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba, to_rgba_array
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray
from PIL import Image

from armatura.errors import ArmaturaWarning, ValidationError

__all__ = ["BACKGROUND", "SUFFIXES", "Camera", "fit_camera", "render_frames", "write_preview"]

Float = NDArray[np.float64]
Progress = Callable[[int, int], None]

SUFFIXES = (".gif", ".mp4")
BACKGROUND = "#f4f4ef"
_GRID, _TRAIL, _SHADOW = "#cfcfc6", "#8a8a80", "#3c3c3c"
_CENTRE, _LEFT, _RIGHT = "#3b3b3b", "#2166ac", "#d6604d"
_DPI = 100.0


# --- camera -----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Camera:
    """A pinhole camera at ``eye`` looking at ``target``; ``fov_y`` is the vertical field of view
    in radians. Validated on construction: finite, ``eye != target``, ``up`` not along the view."""

    eye: Float
    target: Float
    fov_y: float = 0.7
    up: Float = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValidationError(
                    f"camera.{name}: expected 3 finite numbers, got {np.asarray(value).tolist()}"
                )
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.fov_y) and 0.0 < self.fov_y < math.pi):
            raise ValidationError(f"camera.fov_y: expected radians in (0, pi), got {self.fov_y}")
        view = self.target - self.eye
        if np.linalg.norm(view) == 0.0:
            raise ValidationError(f"camera: expected eye != target, got both {self.eye.tolist()}")
        sin = np.linalg.norm(np.cross(view, self.up)) / np.linalg.norm(view)
        if not sin > 1e-6 * np.linalg.norm(self.up):
            raise ValidationError(f"camera.up: expected not parallel to the view, got {self.up}")

    def basis(self) -> tuple[Float, Float, Float]:
        """Unit ``(right, up, forward)`` vectors of the image plane and the viewing direction."""
        forward = (self.target - self.eye) / np.linalg.norm(self.target - self.eye)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        return right, np.cross(right, forward), forward

    def project(self, points: ArrayLike, size: tuple[int, int]) -> tuple[Float, Float]:
        """Pixel coordinates ``(..., 2)`` and depths ``(...)`` of world ``points`` ``(..., 3)``.

        Points at or behind the eye come back as NaN pixels (matplotlib leaves them out)."""
        right, up, forward = self.basis()
        rel = np.asarray(points, dtype=np.float64) - self.eye
        depth = rel @ forward
        width, height = size
        focal = 0.5 * height / math.tan(0.5 * self.fov_y)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(depth > 0.0, focal / depth, np.nan)
        pixels = np.stack(
            [0.5 * width + (rel @ right) * scale, 0.5 * height - (rel @ up) * scale], axis=-1
        )
        return pixels, depth


def fit_camera(
    positions: ArrayLike,
    *,
    size: tuple[int, int] = (480, 480),
    azimuth: float = 0.6,
    elevation: float = 0.33,
    fov_y: float = 0.7,
    margin: float = 0.88,
) -> Camera:
    """The default camera: it looks from the front (+Z) and side (+X, ``azimuth`` radians
    around +Y) and from above (``elevation`` radians) towards the motion, as close as it can
    while every joint of every frame, and its shadow on the ground, lies inside the central
    ``margin`` of the image; the projected motion is centred. The fit is exact: for a fixed
    view direction the constraints are linear in the eye position."""
    points = _check_positions(positions).reshape(-1, 3)
    width, height = _check_size(size)
    if not 0.0 < margin <= 1.0:
        raise ValidationError(f"margin: expected a fraction in (0, 1], got {margin!r}")
    low, high = points.min(axis=0), points.max(axis=0)
    shadows = points.copy()
    shadows[:, 1] = low[1]
    points = np.concatenate([points, shadows])
    direction = np.array(
        [
            math.sin(azimuth) * math.cos(elevation),
            math.sin(elevation),
            math.cos(azimuth) * math.cos(elevation),
        ]
    )
    right, up, forward = Camera(direction, np.zeros(3), fov_y).basis()
    across, rise, along = points @ right, points @ up, points @ forward
    tan_y = margin * math.tan(0.5 * fov_y)
    tan_x = tan_y * width / height
    # In camera axes, eye (a, b, c) sees p when |across - a| <= tan_x (along - c), same for b:
    # c is feasible below the bounds below, and a, b are then the middles of their ranges.
    extent = float(np.linalg.norm(high - low)) or 1.0
    c = min(
        (np.min(across + tan_x * along) - np.max(across - tan_x * along)) / (2.0 * tan_x),
        (np.min(rise + tan_y * along) - np.max(rise - tan_y * along)) / (2.0 * tan_y),
        float(np.min(along)) - 0.05 * extent,
    )
    a = 0.5 * (np.min(across + tan_x * (along - c)) + np.max(across - tan_x * (along - c)))
    b = 0.5 * (np.min(rise + tan_y * (along - c)) + np.max(rise - tan_y * (along - c)))
    eye = a * right + b * up + c * forward
    centre = 0.5 * (low + high)
    return Camera(eye, eye + (float(centre @ forward) - c) * forward, fov_y)


# --- validation -------------------------------------------------------------------------------


def _check_positions(positions: ArrayLike) -> Float:
    try:
        arr = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        kind = type(positions).__name__
        raise ValidationError(f"positions: expected an array of numbers, got {kind}") from exc
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValidationError(f"positions: expected shape (F >= 1, J >= 1, 3), got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        frame, joint, _ = np.argwhere(bad)[0]
        value = arr[frame, joint].tolist()
        raise ValidationError(
            f"positions: expected finite values, got {value} at frame {frame}, joint {joint}"
        )
    return arr


def _check_parents(parents: ArrayLike, joints: int) -> NDArray[np.int32]:
    arr = np.asarray(parents)
    if arr.dtype.kind not in "iu":
        raise ValidationError(f"parents: expected an integer array, got dtype {arr.dtype}")
    if arr.shape != (joints,):
        raise ValidationError(
            f"parents: expected shape ({joints},) to match positions' {joints} joints, "
            f"got {arr.shape}"
        )
    bad = np.flatnonzero((arr < -1) | (arr >= np.arange(joints)))
    if bad.size:
        j = int(bad[0])
        raise ValidationError(
            f"parents[{j}]: expected -1 or a joint index below {j}, got {int(arr[j])}"
        )
    return arr.astype(np.int32)


def _check_size(size: Any) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in size)
        ok = (width, height) == tuple(size) and 8 <= width <= 8192 and 8 <= height <= 8192
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValidationError(f"size: expected (width, height) integers in [8, 8192], got {size!r}")
    return width, height


def _check_names(names: Sequence[str] | None, joints: int) -> tuple[str, ...] | None:
    if names is None:
        return None
    if (
        not isinstance(names, Sequence)
        or isinstance(names, str)
        or not all(isinstance(n, str) for n in names)
    ):
        raise ValidationError(f"names: expected a sequence of {joints} strings, got {names!r}")
    if len(names) != joints:
        raise ValidationError(f"names: expected {joints} names (one per joint), got {len(names)}")
    return tuple(names)


# --- scene ------------------------------------------------------------------------------------

_WORDS = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")


def _side(name: str) -> str:
    """``"left"``, ``"right"`` or ``"centre"`` from a joint name's words: ``LeftArm``,
    ``LHipJoint``, ``hand.L``, ``b_RightLeg01``, ``mixamorig:LeftHand`` (``LowerBack`` is not
    left: the first word is ``Lower``)."""
    for word in _WORDS.findall(name):
        if word.lower() in ("l", "left"):
            return "left"
        if word.lower() in ("r", "right"):
            return "right"
    return "centre"


def _nice_step(span: float) -> float:
    """A 1-2-5 step close to ``span``."""
    power = 10.0 ** math.floor(math.log10(span))
    return power * min((1.0, 2.0, 5.0, 10.0), key=lambda m: abs(math.log(m * power / span)))


def _grid(low: Float, high: Float, ground: float) -> Float:
    """Ground grid segments ``(L, 2, 3)`` on ``y = ground`` around the motion's footprint."""
    span = max(float(high[0] - low[0]), float(high[2] - low[2]), float(high[1] - low[1]), 1e-9)
    step = _nice_step(span / 6.0)
    lo, hi = low[[0, 2]] - 0.3 * span, high[[0, 2]] + 0.3 * span
    xs = np.arange(math.ceil(lo[0] / step), math.floor(hi[0] / step) + 1) * step
    zs = np.arange(math.ceil(lo[1] / step), math.floor(hi[1] / step) + 1) * step
    along_z = [[[x, ground, lo[1]], [x, ground, hi[1]]] for x in xs]
    along_x = [[[lo[0], ground, z], [hi[0], ground, z]] for z in zs]
    return np.array(along_z + along_x, dtype=np.float64).reshape(-1, 2, 3)


def _clip_near(segments: Float, camera: Camera, near: float) -> Float:
    """Segments ``(L, 2, 3)`` cut to the half-space at least ``near`` in front of the eye."""
    depth = (segments - camera.eye) @ camera.basis()[2]
    keep = (depth > near).any(axis=1)
    segments, depth = segments[keep].copy(), depth[keep]
    for end in (0, 1):
        cut = depth[:, end] <= near
        t = (near - depth[cut, end]) / (depth[cut, 1 - end] - depth[cut, end])
        seg = segments[cut]
        seg[:, end] += t[:, None] * (seg[:, 1 - end] - seg[:, end])
        segments[cut] = seg
    return segments


def _frames(
    positions: Float,
    parents: NDArray[np.int32],
    size: tuple[int, int],
    camera: Camera,
    names: tuple[str, ...] | None,
    title: str | None,
    trail: int,
) -> Iterator[NDArray[np.uint8]]:
    """Yield each frame as an ``(H, W, 3)`` view of the canvas, valid until the next one."""
    width, height = size
    frames, joints, _ = positions.shape
    ground = float(positions[..., 1].min())
    on_ground = positions.copy()
    on_ground[..., 1] = ground
    pixels, depth = camera.project(positions, size)  # (F, J, 2), (F, J)
    shadow_px, _ = camera.project(on_ground, size)
    trail_px = shadow_px[:, 0]  # root path on the ground, (F, 2)

    child = np.flatnonzero(parents >= 0)
    bones = np.stack([pixels[:, child], pixels[:, parents[child]]], axis=2)  # (F, B, 2, 2)
    shadows = np.stack([shadow_px[:, child], shadow_px[:, parents[child]]], axis=2)
    bone_order = np.argsort(-(depth[:, child] + depth[:, parents[child]]), axis=1)
    joint_order = np.argsort(-depth, axis=1)  # far first, near drawn on top
    sides = [_side(n) for n in names] if names else ["centre"] * joints
    palette = {"left": _LEFT, "right": _RIGHT, "centre": _CENTRE}
    joint_rgba = to_rgba_array([palette[s] for s in sides])
    bone_rgba = joint_rgba[child]

    fig = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI, facecolor=BACKGROUND)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(0.0, width)
    ax.set_ylim(height, 0.0)
    pt = 72.0 / _DPI  # points per pixel
    line = max(1.5, min(width, height) / 130.0)
    grid = camera.project(
        _clip_near(
            _grid(positions.min((0, 1)), positions.max((0, 1)), ground),
            camera,
            1e-3 * float(np.ptp(positions)) + 1e-9,
        ),
        size,
    )[0]
    ax.add_collection(LineCollection(list(grid), colors=_GRID, linewidths=0.8, zorder=1))
    if title:
        fig.text(
            0.02,
            0.98,
            title,
            ha="left",
            va="top",
            fontsize=max(6.0, height / 40.0),
            color="#444444",
        )

    def layer(lw: float, color: Any, z: int) -> LineCollection:
        lines = LineCollection(
            [],
            linewidths=lw * pt,
            colors=color,
            capstyle="round",
            joinstyle="round",
            animated=True,
            zorder=z,
        )
        ax.add_collection(lines)
        return lines

    # opaque blends of ground and shadow ink: overlapping bones do not darken into blobs
    soft = layer(3.0 * line, _mix(BACKGROUND, _SHADOW, 0.12), 2)
    hard = layer(1.5 * line, _mix(BACKGROUND, _SHADOW, 0.26), 2)
    path = layer(0.5 * line + 0.5, _TRAIL, 3)
    figure = layer(line, _CENTRE, 4)
    dots = ax.scatter(
        np.zeros(joints),
        np.zeros(joints),
        s=(2.1 * line * pt) ** 2,
        c=joint_rgba,
        edgecolors="none",
        animated=True,
        zorder=5,
    )
    trail_ramp = to_rgba_array([_TRAIL] * max(trail, 1))
    trail_ramp[:, 3] = np.linspace(0.0, 0.9, max(trail, 1))

    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    rgba = np.asarray(canvas.buffer_rgba())
    if rgba.shape[:2] != (height, width):  # figure sizes round; guard against a 1-pixel drift
        raise RuntimeError(f"canvas is {rgba.shape[:2]}, expected {(height, width)}")
    for f in range(frames):
        canvas.restore_region(background)
        soft.set_segments(list(shadows[f]))
        hard.set_segments(list(shadows[f]))
        start = max(0, f - trail)
        steps = np.stack([trail_px[start:f], trail_px[start + 1 : f + 1]], axis=1)
        path.set_segments(list(steps))
        path.set_color(cast(Any, trail_ramp[trail_ramp.shape[0] - len(steps) :]))
        figure.set_segments(list(bones[f, bone_order[f]]))
        figure.set_color(cast(Any, bone_rgba[bone_order[f]]))
        dots.set_offsets(pixels[f, joint_order[f]])
        dots.set_facecolor(joint_rgba[joint_order[f]])
        for artist in (soft, hard, path, figure, dots):
            ax.draw_artist(artist)
        yield np.asarray(canvas.buffer_rgba())[..., :3]


def render_frames(
    positions: ArrayLike,
    parents: ArrayLike,
    *,
    size: tuple[int, int] = (480, 480),
    camera: Camera | None = None,
    names: Sequence[str] | None = None,
    title: str | None = None,
    trail: int = 60,
    progress: Progress | None = None,
) -> NDArray[np.uint8]:
    """Render ``positions`` ``(F, J, 3)`` as a stick figure: ``(F, H, W, 3)`` uint8 frames.

    Each joint is joined to ``parents[j]`` (``-1``: a root). ``camera`` defaults to
    :func:`fit_camera`. With ``names``, left joints (``Left...``, ``L...``, ``...L``) and right
    ones get their own colours. The ground grid lies at the lowest height of the whole motion,
    with the bones' shadows and the last ``trail`` frames of joint 0's path drawn on it.
    ``progress(done, total)`` is called after each frame."""
    args = _check_all(positions, parents, size, camera, names, trail, progress)
    pos, par, wh, cam, nm = args
    out = np.empty((pos.shape[0], wh[1], wh[0], 3), dtype=np.uint8)
    for f, frame in enumerate(_frames(pos, par, wh, cam, nm, title, trail)):
        out[f] = frame
        if progress is not None:
            progress(f + 1, pos.shape[0])
    return out


def _check_all(
    positions: ArrayLike,
    parents: ArrayLike,
    size: Any,
    camera: Camera | None,
    names: Sequence[str] | None,
    trail: int,
    progress: Progress | None,
) -> tuple[Float, NDArray[np.int32], tuple[int, int], Camera, tuple[str, ...] | None]:
    pos = _check_positions(positions)
    par = _check_parents(parents, pos.shape[1])
    wh = _check_size(size)
    if camera is not None and not isinstance(camera, Camera):
        raise ValidationError(f"camera: expected a Camera or None, got {type(camera).__name__}")
    if not isinstance(trail, int | np.integer) or isinstance(trail, bool) or trail < 0:
        raise ValidationError(f"trail: expected a frame count >= 0, got {trail!r}")
    if progress is not None and not callable(progress):
        raise ValidationError(f"progress: expected a callable or None, got {progress!r}")
    cam = camera if camera is not None else fit_camera(pos, size=wh)
    return pos, par, wh, cam, _check_names(names, pos.shape[1])


# --- writers ----------------------------------------------------------------------------------


def write_preview(
    path: str | os.PathLike[str],
    positions: ArrayLike,
    parents: ArrayLike,
    *,
    fps: float = 30.0,
    size: tuple[int, int] = (480, 480),
    camera: Camera | None = None,
    names: Sequence[str] | None = None,
    title: str | None = None,
    trail: int = 60,
    progress: Progress | None = None,
) -> Path:
    """Render as :func:`render_frames` does and write ``path``: ``.gif`` (looping forever) or
    ``.mp4`` (H.264, yuv420p; an odd width or height is rounded up to even). Frames stream to
    the encoder; the file appears only when complete (temporary file, then ``os.replace``).

    GIF delays are whole centiseconds: they alternate (e.g. 30, 30, 40 ms at 30 fps) so the
    playback rate is exact on average, and identical consecutive frames merge into one."""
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
    wh = _check_size(size)
    if suffix == ".mp4":
        wh = (wh[0] + wh[0] % 2, wh[1] + wh[1] % 2)
    elif rate > 50.0:
        warnings.warn(
            f"fps: GIF players slow delays under 20 ms; {fps} fps plays slower, "
            "use .mp4 or fps <= 50",
            ArmaturaWarning,
            stacklevel=2,
        )
    pos, par, wh, cam, nm = _check_all(positions, parents, wh, camera, names, trail, progress)
    total = pos.shape[0]

    def frames() -> Iterator[NDArray[np.uint8]]:
        for f, frame in enumerate(_frames(pos, par, wh, cam, nm, title, trail)):
            yield frame
            if progress is not None:
                progress(f + 1, total)

    temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.tmp{suffix}")
    try:
        _ENCODERS[suffix](temporary, frames(), rate)
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)
    return target


def _encode_gif(path: Path, frames: Iterator[NDArray[np.uint8]], fps: float) -> None:
    """One shared palette (from the first frame and the drawing colours), loop forever."""
    images: list[Image.Image] = []
    palette: Image.Image | None = None
    for frame in frames:
        image = Image.fromarray(frame)
        if palette is None:
            palette = _gif_palette(frame)
        images.append(image.quantize(palette=palette, dither=Image.Dither.NONE))
    ticks = np.round(np.arange(len(images) + 1) * 100.0 / fps)  # centiseconds since start
    durations = [int(10 * d) for d in np.maximum(np.diff(ticks), 1)]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=durations,
        loop=0,
        optimize=False,
    )


def _gif_palette(frame: NDArray[np.uint8]) -> Image.Image:
    """A 256-colour palette covering ``frame`` and every blend of background and ink."""
    inks = to_rgba_array([BACKGROUND, _GRID, _TRAIL, _SHADOW, _CENTRE, _LEFT, _RIGHT])[:, :3]
    alpha = np.linspace(0.0, 1.0, 32)[:, None, None]
    ramps = (255 * ((1 - alpha) * inks[0] + alpha * inks[None, 1:])).round().astype(np.uint8)
    sample = np.concatenate([frame.reshape(-1, 3), np.repeat(ramps.reshape(-1, 3), 64, axis=0)])
    return Image.fromarray(sample[None]).quantize(256, method=Image.Quantize.MEDIANCUT)


def _encode_mp4(path: Path, frames: Iterator[NDArray[np.uint8]], fps: float) -> None:
    """H.264 in yuv420p through imageio's ffmpeg plugin (frames already have even sizes).

    imageio's writer does not close on an exception (its ``__exit__`` leaves that to garbage
    collection, and ffmpeg would go on writing after the caller removed the file), so it is
    closed here on every path; ffmpeg has exited when this returns or raises."""
    options = ["-crf", "20", "-movflags", "+faststart"]
    writer = imageio.get_writer(
        path,
        format="FFMPEG",
        mode="I",
        fps=fps,
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=2,
        quality=None,
        output_params=options,
        ffmpeg_log_level="error",
    )
    try:
        for frame in frames:
            writer.append_data(frame)
    except BaseException:
        with contextlib.suppress(Exception):  # keep the first error, not one from closing
            writer.close()
        raise
    writer.close()


_ENCODERS: dict[str, Callable[[Path, Iterator[NDArray[np.uint8]], float], None]] = {
    ".gif": _encode_gif,
    ".mp4": _encode_mp4,
}


def _mix(a: str, b: str, t: float) -> tuple[float, float, float]:
    """Colour ``t`` of the way from ``a`` to ``b``."""
    rgb = (1.0 - t) * np.array(to_rgba(a)[:3]) + t * np.array(to_rgba(b)[:3])
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))
