"""``armatura curves FILE --joint NAME``: a PNG plot of one joint's animation curves."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def curves(
    file: Annotated[Path, typer.Argument(help="A .bvh, .gltf or .glb motion file.")],
    joint: Annotated[str, typer.Option("--joint", help="Joint name (see `armatura info`).")],
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="PNG to write (default: <file stem>_<joint>.png, here)."
        ),
    ] = None,
    start: Annotated[float | None, typer.Option(help="First time shown, in seconds.")] = None,
    end: Annotated[float | None, typer.Option(help="Last time shown, in seconds.")] = None,
    clip: Annotated[
        str | None, typer.Option("--clip", help="glTF: clip name or index (default: the first).")
    ] = None,
) -> None:
    """Plot ``joint``'s channels of ``file`` over time; print the path written."""
    from armatura.app.curves import plot_curves

    written = plot_curves(file, joint, output=output, start=start, end=end, clip=clip)
    typer.echo(f"wrote {written}")
