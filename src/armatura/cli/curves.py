"""``armatura curves FILE --joint NAME``: a PNG plot of one joint's animation curves."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer

from armatura.io import bvh
from armatura.render.joint_curves import plot_bvh_joint


def curves(
    file: Annotated[Path, typer.Argument(help="A .bvh motion file.")],
    joint: Annotated[str, typer.Option("--joint", help="Joint name (see `armatura info`).")],
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="PNG to write (default: <file stem>_<joint>.png, here)."
        ),
    ] = None,
    start: Annotated[float | None, typer.Option(help="First time shown, in seconds.")] = None,
    end: Annotated[float | None, typer.Option(help="Last time shown, in seconds.")] = None,
) -> None:
    """Plot ``joint``'s channels of ``file`` over time; print the path written."""
    safe = re.sub(r"[^\w.-]+", "_", joint)  # a joint name as a file name
    default = Path(f"{file.stem}_{safe}.png")
    written = plot_bvh_joint(output or default, bvh.read(file), joint, start=start, end=end)
    typer.echo(f"wrote {written}")
