"""``armatura blend A B --weight W -o OUT``: blend two takes (.bvh, .gltf, .glb) into one."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def blend(
    first: Annotated[Path, typer.Argument(help="First take: .bvh, .gltf or .glb.")],
    second: Annotated[Path, typer.Argument(help="Second take (same joints).")],
    weight: Annotated[float, typer.Option(help="Weight of the second take, 0..1.")],
    output: Annotated[Path, typer.Option("-o", "--output", help=".glb, .gltf or .bvh")],
    fps: Annotated[
        float | None,
        typer.Option(help="Frame rate of the result (default: the first take's, else 30)."),
    ] = None,
    sync: Annotated[
        bool, typer.Option(help="Blend in normalized time (takes of different lengths).")
    ] = True,
    scale: Annotated[
        float | None, typer.Option(help="Length scale for glTF (default: guessed units).")
    ] = None,
) -> None:
    from armatura.app.blend import blend_files

    path, units, duration = blend_files(
        first, second, output, weight=weight, fps=fps, sync=sync, scale=scale
    )
    typer.echo(f"blended {first.name} and {second.name} at weight {weight:g}: {duration:.3f} s")
    if units is not None:
        typer.echo(f"units: {units}")
    typer.echo(f"wrote {path}")
