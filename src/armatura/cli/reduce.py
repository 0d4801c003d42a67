"""``armatura reduce FILE --tolerance T -o OUT``: fewer keys, within a world-space tolerance.

The tolerance is in the motion's length unit after ``--scale`` (default 1: the file's units;
for CMU files ``--scale 0.056444`` makes lengths, and so the tolerance, meters). ``OUT`` is
``.json`` (armatura-clip, the one format here that keeps sparse keys) or ``.bvh`` (resampled
at the file's frame rate from the reduced clip, since BVH cannot store sparse keys).
"""

from __future__ import annotations

import math
import time
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress, TaskID

from armatura.anim.reduce import reduce_clip
from armatura.app.units import units_hint
from armatura.errors import ParseError, ValidationError
from armatura.io import bvh, clip_json
from armatura.skeleton.fk import model_positions

_OUTPUTS = (".json", ".bvh")
_QUIET_S = 0.5  # no progress bar for reductions quicker than this


class Fit(StrEnum):
    linear = "linear"
    cubicspline = "cubicspline"


class _LateProgress:
    """A rich progress bar on stderr (a terminal only) that shows once the work takes a moment."""

    def __init__(self, console: Console | None = None) -> None:
        self.start = time.perf_counter()
        self.console = Console(stderr=True) if console is None else console
        self.bar: tuple[Progress, TaskID] | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if self.bar is None:
            if time.perf_counter() - self.start < _QUIET_S or not self.console.is_terminal:
                return
            bar = Progress(console=self.console, transient=True)
            bar.start()
            self.bar = (bar, bar.add_task(stage, total=total))
        self.bar[0].update(self.bar[1], description=stage, completed=done, total=total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar[0].stop()


def _check_tolerance(value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ValidationError(
            f"--tolerance: expected a positive finite length (in file units times --scale), "
            f"got {value}"
        )
    return value


def reduce(
    file: Annotated[Path, typer.Argument(help="A .bvh motion file.")],
    tolerance: Annotated[
        float,
        typer.Option(
            "--tolerance",
            help="Largest world-space error, in file units times --scale "
            "(CMU files with --scale 0.056444: meters).",
        ),
    ],
    out: Annotated[
        Path,
        typer.Option(
            "-o", "--out", help="Output: .json (sparse keys) or .bvh (resampled at the frame rate)."
        ),
    ],
    scale: Annotated[
        float, typer.Option(help="Multiply lengths by this (CMU to meters: 0.056444).")
    ] = 1.0,
    interpolation: Annotated[Fit, typer.Option(help="Interpolation of the reduced keys.")] = (
        Fit.linear
    ),
) -> None:
    tol = _check_tolerance(tolerance)
    suffix = out.suffix.lower()
    if suffix not in _OUTPUTS:
        raise ParseError(
            out, f"unsupported output type {out.suffix or '(none)'!r}; expected .json or .bvh"
        )
    if file.suffix.lower() != ".bvh":
        raise ParseError(file, f"unsupported file type {file.suffix or '(none)'!r}; expected .bvh")
    data = bvh.read(file, scale=scale)
    progress = _LateProgress()
    try:
        result = reduce_clip(
            data.clip,
            data.skeleton,
            tolerance=tol,
            interpolation=interpolation.value,
            progress=progress,
        )
    finally:
        progress.close()
    if suffix == ".json":
        clip_json.write(out, result.clip, data.skeleton)
        note = ""
    else:
        bvh.write(
            out, data.skeleton, result.clip, channels=data.channels, frame_time=data.frame_time
        )
        note = (
            f" (BVH cannot store sparse keys: resampled at {1 / data.frame_time:g} fps from "
            "the reduced clip; write .json to keep them)"
        )
    height = float(np.ptp(model_positions(data.skeleton)[:, 1])) if len(data.skeleton) else 0.0
    units = "file units" if scale == 1.0 else f"file units x {scale:g}"
    typer.echo(
        f"{file.name}: keys {result.keys_before} -> {result.keys_after} "
        f"({result.ratio:.2f}x fewer, {interpolation.value}), max error {result.max_error:.3g} "
        f"<= {tol:g} ({units}, {units_hint(height)}); wrote {out}{note}"
    )
