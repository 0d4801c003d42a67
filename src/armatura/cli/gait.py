"""``armatura gait --speed 1.4 --emotion sad:0.7 -o walk.glb [--preview walk.mp4]``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def gait(
    output: Annotated[Path, typer.Option("-o", "--output", help=".glb, .gltf or .bvh")],
    speed: Annotated[float, typer.Option(help="Travel speed in m/s (above 2.2: a run).")] = 1.4,
    emotion: Annotated[
        str | None,
        typer.Option(help="NAME[:INTENSITY][+NAME:INTENSITY] (or ','): sad, angry, happy, afraid."),
    ] = None,
    duration: Annotated[float, typer.Option(help="Seconds of motion.")] = 4.0,
    fps: Annotated[float, typer.Option(help="Key rate.")] = 60.0,
    in_place: Annotated[bool, typer.Option("--in-place", help="No root travel.")] = False,
    preview: Annotated[Path | None, typer.Option(help="Also write a .gif or .mp4.")] = None,
    max_frames: Annotated[
        int | None,
        typer.Option(
            help="Most frames of the result (default 1,000,000: armatura.limits.MAX_FRAMES)."
        ),
    ] = None,
) -> None:
    from armatura.app.gait import parse_emotions, run_gait
    from armatura.limits import MAX_FRAMES

    path, travelled = run_gait(
        output,
        speed=speed,
        emotions=parse_emotions(emotion),
        duration=duration,
        fps=fps,
        in_place=in_place,
        preview=preview,
        max_frames=MAX_FRAMES if max_frames is None else max_frames,
    )
    typer.echo(f"gait at {speed:g} m/s for {duration:g} s: root travelled {travelled:.3f} m")
    typer.echo(f"wrote {path}")
    if preview is not None:
        typer.echo(f"wrote {preview}")
