"""Image files from RGB frames: GIF (Pillow), MP4 (imageio + ffmpeg), PNG (Pillow).

The only module that imports imageio and Pillow. Frames are ``(H, W, 3)`` uint8 arrays, as the
drawing modules make them; the encoders write exactly the path they are given, and
:func:`replacing` makes a write atomic: callers encode into a temporary file next to the target,
which is renamed over the target (``os.replace``) only once complete, so a failed or interrupted
run never leaves half a file over a good one.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageColor

from armatura.io.files import replacing

__all__ = ["replacing", "write_gif", "write_mp4", "write_png"]

Frame = NDArray[np.uint8]


def write_png(path: str | os.PathLike[str], image: Frame) -> Path:
    """Write one ``(H, W, 3)`` uint8 image as a PNG, atomically (see :func:`replacing`)."""
    target = Path(path)
    with replacing(target) as temporary:
        Image.fromarray(np.ascontiguousarray(image)).save(temporary, format="PNG", optimize=True)
    return target


def write_gif(path: Path, frames: Iterable[Frame], fps: float, *, inks: Sequence[str] = ()) -> None:
    """Loop forever; one shared palette from the first frame and the blends of ``inks[0]`` (the
    background, ``#rrggbb``) with each other ink, so anti-aliased edges keep their colours.

    GIF delays are whole centiseconds: they alternate (e.g. 30, 30, 40 ms at 30 fps) so the
    playback rate is exact on average."""
    images: list[Image.Image] = []
    palette: Image.Image | None = None
    for frame in frames:
        image = Image.fromarray(frame)
        if palette is None:
            palette = _gif_palette(frame, inks)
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


def _gif_palette(frame: Frame, inks: Sequence[str]) -> Image.Image:
    """A 256-colour palette covering ``frame`` and every blend of background and ink."""
    sample = frame.reshape(-1, 3)
    if len(inks) > 1:
        rgb = np.array([ImageColor.getrgb(ink)[:3] for ink in inks], dtype=np.float64) / 255.0
        alpha = np.linspace(0.0, 1.0, 32)[:, None, None]
        ramps = (255 * ((1 - alpha) * rgb[0] + alpha * rgb[None, 1:])).round().astype(np.uint8)
        sample = np.concatenate([sample, np.repeat(ramps.reshape(-1, 3), 64, axis=0)])
    return Image.fromarray(sample[None]).quantize(256, method=Image.Quantize.MEDIANCUT)


def write_mp4(path: Path, frames: Iterable[Frame], fps: float) -> None:
    """H.264 in yuv420p through imageio's ffmpeg plugin (frames must have even sizes).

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
