"""``armatura clean FILE -o OUT``: a noisy capture filtered, its short gaps filled, from files.

:func:`run_clean` reads a clip (BVH, kept in the file's units and axes, or the clips of a glTF
asset) or a VR trace (CSV or JSON, :mod:`armatura.io.trace_files`) and filters it by
``method``:

- ``butterworth``: zero-phase Butterworth low-pass at ``cutoff`` Hz (default 6), ``order`` 4;
- ``savgol``: Savitzky-Golay over ``window`` seconds (default 0.25), ``order`` 3;
- ``one-euro``: the causal 1€ filter of :mod:`armatura.vr.filters` (``cutoff`` is its
  ``min_cutoff``, default 1 Hz; ``beta`` its speed coefficient, default 0.007), what a live
  application would see.

Rotations are filtered on the rotation group (:mod:`armatura.capture.clean`), positions as
vectors. A clip's tracks keep their key times (:func:`armatura.capture.clean_clip.
filter_clip`); a trace keeps its times and devices. ``fill_gaps`` (seconds) first fills the
trace's invalid runs up to that long (cubic spline for positions, slerp for rotations,
:mod:`armatura.capture.clean_gaps`); the zero-phase filters then need a trace with no invalid
sample left (the one-euro filter holds through gaps). Clips have no gaps (every key is a
value). A BVH goes to BVH (same channel layout and frame time) or glTF; a glTF keeps its
meshes and skins; a trace goes to CSV or JSON. A failed run leaves no file.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from armatura._checks import Float, check_suffix
from armatura.anim.clip import Clip
from armatura.app.outputs import all_or_none, check_outputs
from armatura.capture.clean import (
    butterworth,
    butterworth_quat,
    savitzky_golay,
    savitzky_golay_quat,
)
from armatura.capture.clean_clip import clean_clip, filter_clip
from armatura.capture.clean_gaps import fill_gaps as fill_vectors
from armatura.capture.clean_gaps import fill_gaps_quat
from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.io.trace_files import read_trace, write_trace
from armatura.scene.model import Asset
from armatura.scene.motion_asset import motion_to_asset
from armatura.skeleton import Skeleton
from armatura.vr.filters import one_euro, one_euro_quat
from armatura.vr.trace import Trace

__all__ = ["METHODS", "CleanResult", "run_clean"]

CleanMethod = Literal["butterworth", "savgol", "one-euro"]
METHODS: tuple[str, ...] = ("butterworth", "savgol", "one-euro")
_CLIPS = (".bvh", ".glb", ".gltf")
_TRACES = (".csv", ".json")


@dataclass(frozen=True, slots=True)
class CleanResult:
    """What :func:`run_clean` did: the output, ``"clip"`` or ``"trace"``, the frames (the
    longest track's keys, or the trace's samples), the channels filtered (tracks, or devices x
    2), the method with its settings in words, the samples filled and the gaps left."""

    output: Path
    kind: str
    frames: int
    channels: int
    method: str
    filled: int
    gaps_left: int


def _settings(
    method: str, cutoff: float | None, window: float | None, order: int | None, beta: float
) -> str:
    if method not in METHODS:
        raise ValidationError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if method == "butterworth":
        return f"butterworth, zero-phase, cutoff {cutoff or 6.0:g} Hz, order {order or 4}"
    if method == "savgol":
        return f"savgol, window {window or 0.25:g} s, order {3 if order is None else order}"
    return f"one-euro, min_cutoff {cutoff or 1.0:g} Hz, beta {beta:g}"


def _clip(
    clip: Clip, skeleton: Skeleton, method: str, cutoff: float | None, window: float | None,
    order: int | None, beta: float,
) -> Clip:  # fmt: skip
    if method == "one-euro":
        low = 1.0 if cutoff is None else cutoff

        def vec(v: Float, t: Float) -> Float:
            return one_euro(v, t, min_cutoff=low, beta=beta)

        def rot(q: Float, t: Float) -> Float:
            return one_euro_quat(q, t, min_cutoff=low, beta=beta)

        return filter_clip(clip, skeleton, vectors=vec, rotations=rot)
    return clean_clip(
        clip, skeleton, method=method,  # type: ignore[arg-type]
        cutoff=6.0 if cutoff is None else cutoff, window=0.25 if window is None else window,
        order=order,
    )  # fmt: skip


def _trace(
    trace: Trace, method: str, cutoff: float | None, window: float | None, order: int | None,
    beta: float, gaps: float | None,
) -> tuple[Trace, int, int]:  # fmt: skip
    """The filtered trace, the samples filled and the gaps left."""
    t, positions, rotations, valid = trace.times, trace.positions, trace.rotations, trace.valid
    filled, left = 0, 0
    if gaps is not None:
        moved = fill_vectors(positions, t, max_gap=gaps, valid=valid)
        turned = fill_gaps_quat(rotations, t, max_gap=gaps, valid=valid)
        positions, rotations = moved.values, turned.values
        filled, left = int(moved.filled.sum()), len(moved.left)
        valid = valid | moved.filled
    if method == "one-euro":
        low = 1.0 if cutoff is None else cutoff
        p = one_euro(positions, t, min_cutoff=low, beta=beta, valid=valid)
        q = one_euro_quat(rotations, t, min_cutoff=low, beta=beta, valid=valid)
    else:
        if not valid.all():
            raise ValidationError(
                f"trace: {int((~valid).sum())} device samples are invalid (tracking lost); the "
                f"{method} filter needs every sample: fill them with `fill_gaps` (seconds) or "
                "use the one-euro filter"
            )
        if method == "butterworth":
            fc, n = 6.0 if cutoff is None else cutoff, 4 if order is None else order
            p = butterworth(positions, t, cutoff=fc, order=n)
            q = butterworth_quat(rotations, t, cutoff=fc, order=n)
        else:
            w, n = 0.25 if window is None else window, 3 if order is None else order
            p = savitzky_golay(positions, t, window=w, order=n)
            q = savitzky_golay_quat(rotations, t, window=w, order=n)
    p = np.where(valid[..., None], p, np.nan)
    q = np.where(valid[..., None], q, np.nan)
    return Trace(t, p, q, valid), filled, left


def run_clean(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    method: str = "butterworth",
    cutoff: float | None = None,
    window: float | None = None,
    order: int | None = None,
    beta: float = 0.007,
    fill_gaps: float | None = None,
) -> CleanResult:
    """Filter the clip or trace in ``source`` and write ``output`` (see the module docstring)."""
    words = _settings(method, cutoff, window, order, beta)
    src = Path(source)
    check_suffix(src, _CLIPS + _TRACES, "source")
    is_trace = src.suffix.lower() in _TRACES
    out = check_outputs(output=(output, _TRACES if is_trace else _CLIPS))["output"]
    if is_trace:
        cleaned, filled, left = _trace(
            read_trace(src), method, cutoff, window, order, beta, fill_gaps
        )
        with all_or_none(out):
            write_trace(out, cleaned)
        return CleanResult(out, "trace", len(cleaned), 6, words, filled, left)
    clips: tuple[Clip, ...]
    data: bvh.Bvh | None = None
    asset: Asset | None = None
    if src.suffix.lower() == ".bvh":
        data = bvh.read(src)
        skeleton, clips = data.skeleton, (data.clip,)
    else:
        asset = gltf.read(src)
        skeleton, clips = asset.skeleton, tuple(asset.clips)
    if not clips:
        raise ValidationError(f"{src}: the file has no animations; expected a motion")
    done = tuple(_clip(c, skeleton, method, cutoff, window, order, beta) for c in clips)
    with all_or_none(out):
        if out.suffix.lower() == ".bvh":
            layout = data.channels if data is not None else None
            bvh.write(out, skeleton, done[0], channels=layout,
                      frame_time=data.frame_time if data is not None else None)  # fmt: skip
        elif asset is not None:
            gltf.write(out, dataclasses.replace(asset, clips=done), report=lambda _n: None)
        else:
            gltf.write(out, motion_to_asset(skeleton, done[0]), report=lambda _n: None)
    frames = max(c.track.key_count for clip in done for c in clip.channels)
    channels = sum(c.path in ("translation", "rotation") for clip in done for c in clip.channels)
    return CleanResult(out, "clip", frames, channels, words, 0, 0)
