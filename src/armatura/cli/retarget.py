"""``armatura retarget SRC --to TARGET.glb|.bvh -o OUT [--map roles.toml] [--anonymous]``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def retarget(
    source: Annotated[Path, typer.Argument(help="The capture: .bvh, .glb or .gltf.")],
    output: Annotated[Path, typer.Option("-o", "--output", help=".glb, .gltf or .bvh")],
    to: Annotated[
        Path | None, typer.Option("--to", help="The character: .glb, .gltf or .bvh.")
    ] = None,
    anonymous: Annotated[
        bool, typer.Option("--anonymous", help="Onto the neutral body of average proportions.")
    ] = False,
    bone_map: Annotated[
        Path | None,
        typer.Option(
            "--map",
            help='A TOML file naming the target\'s joints by role (\\[roles] head = "Kopf").',
        ),
    ] = None,
    source_map: Annotated[
        Path | None,
        typer.Option("--source-map", help="A TOML file naming the source's joints by role."),
    ] = None,
    contacts: Annotated[
        bool, typer.Option(help="Keep the source's foot and hand contacts planted (IK).")
    ] = True,
    fps: Annotated[
        float | None, typer.Option(help="Key rate (default: the source BVH's, else 30).")
    ] = None,
) -> None:
    from armatura.app.retarget import run_retarget

    run = run_retarget(
        source, output, to=to, anonymous=anonymous, bone_map=bone_map, source_map=source_map,
        contacts=contacts, fps=fps,
    )  # fmt: skip
    typer.echo(
        f"retarget onto {run.target}: {run.frames} frames, root scaled x{run.scale:.4f} "
        "(leg lengths)"
    )
    planted = ", ".join(f"{r} {n}" for r, n in run.contacts.items()) or "none"
    typer.echo(f"contact frames planted: {planted}")
    typer.echo(
        f"foot skating (m/s, lowest toe as ground): source {run.skating_source:.4f}, "
        f"target {run.skating_target:.4f}"
    )
    typer.echo(f"round trip source -> target -> source: MSE / height^2 = {run.round_trip:.3g}")
    if run.gait_kept is not None:
        g = run.gait_kept
        typer.echo(
            f"gait kept (target / source): cadence {g['cadence']:.3f}, stride per leg length "
            f"{g['stride']:.3f}, arm swing {g['arm_swing']:.3f}; trunk lean "
            f"{g['trunk_lean_difference']:+.2f} deg (at the source's foot strikes; cadence "
            f"with the target's own strikes {g['cadence_detected']:.3f})"
        )
    typer.echo(f"wrote {run.output}")
