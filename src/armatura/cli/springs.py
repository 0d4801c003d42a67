"""``armatura springs FILE --chain ROOT:TIP [--collider JOINT:RADIUS ...] -o OUT.glb``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def springs(
    file: Annotated[Path, typer.Argument(help="Motion: .bvh, .glb or .gltf.")],
    output: Annotated[Path, typer.Option("-o", "--output", help=".glb, .gltf or .bvh")],
    chain: Annotated[
        list[str], typer.Option(help="ROOT:TIP joints swung as a spring chain (repeat).")
    ],
    collider: Annotated[
        list[str] | None,
        typer.Option(help="JOINT:RADIUS sphere, or JOINT:RADIUS:TO capsule, meters (repeat)."),
    ] = None,
    stiffness: Annotated[float, typer.Option(help="Pull back to the animation, >= 0.")] = 1.0,
    drag: Annotated[float, typer.Option(help="Share of the velocity lost per frame, 0..1.")] = 0.4,
    gravity: Annotated[float, typer.Option(help="Gravity power along -Y, >= 0.")] = 1.0,
    hit_radius: Annotated[float, typer.Option(help="Radius of each tail, meters.")] = 0.02,
    center: Annotated[
        str | None, typer.Option(help="Joint whose motion the inertia ignores (e.g. Head).")
    ] = None,
    fps: Annotated[
        float | None, typer.Option(help="Key rate (default: the file's, else 30).")
    ] = None,
    clip: Annotated[str | None, typer.Option(help="glTF clip name or index.")] = None,
    scale: Annotated[
        float | None, typer.Option(help="BVH length scale to meters (default: guessed).")
    ] = None,
    preview: Annotated[Path | None, typer.Option(help="Also write a .gif or .mp4.")] = None,
) -> None:
    from armatura.app.springs import run_springs

    run = run_springs(
        file, output, chains=chain, colliders=collider or (), stiffness=stiffness, drag=drag,
        gravity=gravity, hit_radius=hit_radius, center=center, fps=fps, clip=clip, scale=scale,
        preview=preview,
    )  # fmt: skip
    typer.echo(
        f"springs: {len(run.joints)} joints swung over {run.frames} frames at {run.fps:g} fps "
        f"(at most {run.substeps} collision sub-steps per frame)"
    )
    typer.echo(f"wrote {run.output}")
    if run.preview is not None:
        typer.echo(f"wrote {run.preview}")
