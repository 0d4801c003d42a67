"""``armatura reduce FILE --tolerance T -o OUT``: fewer keys, within a world-space tolerance.

The tolerance is in the motion's length unit after ``scale`` (default 1: the file's units;
for CMU files ``scale=0.056444`` makes lengths, and so the tolerance, meters; glTF is in
meters). ``OUT`` is ``.json`` (armatura-clip, the one format here that keeps sparse keys) or
``.bvh`` (resampled at the file's frame rate from the reduced clip, since BVH cannot store
sparse keys). The input is a ``.bvh``, ``.gltf`` or ``.glb`` (its first clip, or ``clip``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from armatura.anim.reduce import Progress, Reduction, reduce_clip
from armatura.app.motion_file import read_motion, write_motion
from armatura.app.units import rest_height, units_hint
from armatura.errors import ParseError, ValidationError
from armatura.io import clip_json

__all__ = ["OUTPUTS", "ReduceResult", "reduce_file"]

#: The outputs that hold a reduced clip.
OUTPUTS = (".json", ".bvh")


@dataclass(frozen=True, slots=True)
class ReduceResult:
    """What :func:`reduce_file` did: the reduction, the figures it was made with, and where
    it was written; :meth:`summary` is the line ``armatura reduce`` prints."""

    source: Path
    output: Path
    reduction: Reduction
    tolerance: float
    interpolation: str
    scale: float
    height: float  # rest height, in the length unit after ``scale``
    resampled_fps: float | None  # BVH output: the rate the reduced clip was resampled at
    gltf: bool = False  # the source was glTF (meters by the specification)

    def summary(self) -> str:
        r = self.reduction
        units = "file units" if self.scale == 1.0 else f"file units x {self.scale:g}"
        hint = "glTF: meters" if self.gltf else units_hint(self.height)
        note = ""
        if self.resampled_fps is not None:
            note = (
                f" (BVH cannot store sparse keys: resampled at {self.resampled_fps:g} fps from "
                "the reduced clip; write .json to keep them)"
            )
        return (
            f"{self.source.name}: keys {r.keys_before} -> {r.keys_after} "
            f"({r.ratio:.2f}x fewer, {self.interpolation}), max error {r.max_error:.3g} "
            f"<= {self.tolerance:g} ({units}, {hint}); wrote "
            f"{self.output}{note}"
        )


def _check_tolerance(value: float) -> float:
    if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
        raise ValidationError(
            f"tolerance: expected a positive finite length (in file units times `scale`), "
            f"got {value}"
        )
    return float(value)


def reduce_file(
    file: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    tolerance: float,
    scale: float = 1.0,
    interpolation: Literal["linear", "cubicspline"] = "linear",
    clip: str | int | None = None,
    progress: Progress | None = None,
) -> ReduceResult:
    """Reduce the keys of ``file`` to ``tolerance`` and write ``output`` (see the module
    docstring); ``progress(stage, done, total)`` reports the work."""
    tol = _check_tolerance(tolerance)
    out = Path(output)
    if out.suffix.lower() not in OUTPUTS:
        raise ParseError(
            out, f"unsupported output type {out.suffix or '(none)'!r}; expected .json or .bvh"
        )
    motion = read_motion(file, clip=clip, scale=scale)
    result = reduce_clip(
        motion.clip, motion.skeleton, tolerance=tol, interpolation=interpolation,
        progress=progress,
    )  # fmt: skip
    rate: float | None = None
    if out.suffix.lower() == ".json":
        clip_json.write(out, result.clip, motion.skeleton)
    else:
        rate = motion.fps or 30.0
        write_motion(out, motion, result.clip, fps=rate)
    height = rest_height(motion.skeleton)
    return ReduceResult(
        Path(file), out, result, tol, interpolation, scale, height, rate, motion.asset is not None
    )
