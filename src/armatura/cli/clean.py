"""``armatura clean FILE -o OUT [--method butterworth|savgol|one-euro] [--cutoff HZ]
[--window S] [--order N] [--fill-gaps S]``: a noisy capture or VR trace filtered."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def clean(
    source: Annotated[
        Path, typer.Argument(help="A clip (.bvh, .glb, .gltf) or a trace (.csv, .json).")
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="The same kind of file.")],
    method: Annotated[
        str, typer.Option(help="butterworth (zero-phase), savgol, or one-euro (causal).")
    ] = "butterworth",
    cutoff: Annotated[
        float | None,
        typer.Option(help="Hz: Butterworth cutoff (default 6), one-euro min cutoff (default 1)."),
    ] = None,
    window: Annotated[
        float | None, typer.Option(help="Savitzky-Golay window, seconds (default 0.25).")
    ] = None,
    order: Annotated[
        int | None, typer.Option(help="Butterworth order (4) or Savitzky-Golay degree (3).")
    ] = None,
    beta: Annotated[float, typer.Option(help="One-euro speed coefficient.")] = 0.007,
    fill_gaps: Annotated[
        float | None,
        typer.Option("--fill-gaps", help="Fill a trace's tracking gaps up to this many seconds."),
    ] = None,
) -> None:
    from armatura.app.clean import run_clean

    got = run_clean(source, output, method=method, cutoff=cutoff, window=window, order=order,
                    beta=beta, fill_gaps=fill_gaps)  # fmt: skip
    typer.echo(f"clean {got.kind}: {got.frames} frames, {got.channels} channels; {got.method}")
    if fill_gaps is not None:
        typer.echo(f"gaps: {got.filled} samples filled, {got.gaps_left} gaps left (longer than "
                   f"{fill_gaps:g} s or at an end)")  # fmt: skip
    typer.echo(f"wrote {got.output}")
