"""Frames to files: a stream of ``(H, W, 3)`` uint8 frames written as a looping GIF or an MP4.

Every preview (stick figures, faces, meshes, crowds) ends here: the path, frame rate and size
are checked, odd MP4 sizes are rounded up to even (H.264 with yuv420p needs them), a GIF above
50 fps warns (players slow delays under 20 ms), and the file appears only when complete
(:func:`armatura.render.encode.replacing`: a temporary file, then ``os.replace``).
"""

from __future__ import annotations

import functools
import math
import os
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armatura._checks import check_size
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.render import encode

__all__ = ["SUFFIXES", "Encoder", "write_frames"]

SUFFIXES = (".gif", ".mp4")
Encoder = Callable[[Path, Iterator[NDArray[np.uint8]], float], None]


def write_frames(
    path: str | os.PathLike[str],
    render: Callable[[tuple[int, int]], Iterator[NDArray[np.uint8]]],
    *,
    fps: float,
    size: tuple[int, int],
    inks: Sequence[str] = (),
    encoders: Mapping[str, Encoder] | None = None,
) -> Path:
    """Write the frames ``render(size)`` yields to ``path``: ``.gif`` (looping, palette from
    ``inks``) or ``.mp4`` (H.264, yuv420p; odd sizes are rounded up to even). Frames stream to
    the encoder; the file appears only when complete (temporary file, then ``os.replace``).
    A GIF above 50 fps warns: players slow delays under 20 ms. ``encoders`` replaces the
    encoder per suffix (``(path, frames, fps) -> None``)."""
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
    elif rate > 50.0:
        warnings.warn(
            f"fps: GIF players slow delays under 20 ms; {fps} fps plays slower, "
            "use .mp4 or fps <= 50",
            ArmaturaWarning,
            stacklevel=3,
        )
    frames = render(wh)
    chosen: Mapping[str, Encoder] = encoders if encoders is not None else {
        ".gif": functools.partial(encode.write_gif, inks=tuple(inks)),
        ".mp4": encode.write_mp4,
    }  # fmt: skip
    with encode.replacing(target) as temporary:
        chosen[suffix](temporary, frames, rate)
    return target
