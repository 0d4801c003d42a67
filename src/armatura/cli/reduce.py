"""``armatura reduce FILE --tolerance T -o OUT``: fewer keys, within a world-space tolerance.

The job is :mod:`armatura.app.reduce`; this module parses the flags, shows a progress bar once
the work takes a moment, and prints the summary line.
"""

from __future__ import annotations

import time
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress, TaskID

_QUIET_S = 0.5  # no progress bar for reductions quicker than this


class Fit(StrEnum):
    linear = "linear"
    cubicspline = "cubicspline"


class _LateProgress:
    """A rich progress bar on stderr (a terminal only) that shows once the work takes a moment."""

    def __init__(self, console: Console | None = None) -> None:
        from rich.console import Console

        self.start = time.perf_counter()
        self.console = Console(stderr=True) if console is None else console
        self.bar: tuple[Progress, TaskID] | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        from rich.progress import Progress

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


def reduce(
    file: Annotated[Path, typer.Argument(help="A .bvh, .gltf or .glb motion file.")],
    tolerance: Annotated[
        float,
        typer.Option(
            "--tolerance",
            help="Largest world-space error, in file units times --scale "
            "(CMU files with --scale 0.056444: meters; glTF: meters).",
        ),
    ],
    out: Annotated[
        Path,
        typer.Option(
            "-o", "--out", help="Output: .json (sparse keys) or .bvh (resampled at the frame rate)."
        ),
    ],
    scale: Annotated[
        float, typer.Option(help="Multiply BVH lengths by this (CMU to meters: 0.056444).")
    ] = 1.0,
    interpolation: Annotated[Fit, typer.Option(help="Interpolation of the reduced keys.")] = (
        Fit.linear
    ),
    clip: Annotated[
        str | None, typer.Option("--clip", help="glTF: clip name or index (default: the first).")
    ] = None,
) -> None:
    from armatura.app.reduce import reduce_file

    progress = _LateProgress()
    try:
        result = reduce_file(
            file, out, tolerance=tolerance, scale=scale, interpolation=interpolation.value,
            clip=clip, progress=progress,
        )  # fmt: skip
    finally:
        progress.close()
    typer.echo(result.summary())
