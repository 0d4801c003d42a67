"""``armatura ragdoll FILE --at T [--duration S] [--push JOINT:FX,FY,FZ@TIME] [--active]
[--hit JOINT:IX,IY,IZ@TIME] -o OUT.glb|.bvh [--preview OUT.mp4]``; ``armatura ragdoll FILE
--export ragdoll.xml``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer


def ragdoll(
    file: Annotated[Path, typer.Argument(help="A .bvh, .glb or .gltf motion of a humanoid.")],
    at: Annotated[
        float | None, typer.Option(help="Seconds into the motion where the figure goes limp.")
    ] = None,
    duration: Annotated[float, typer.Option(help="Seconds to simulate.")] = 5.0,
    push: Annotated[
        list[str] | None,
        typer.Option(help="JOINT:FX,FY,FZ@TIME: newtons on the joint for 0.1 s (repeatable)."),
    ] = None,
    active: Annotated[
        bool, typer.Option(help="Follow the motion with joint servos and body pins from --at.")
    ] = False,
    hit: Annotated[
        list[str] | None,
        typer.Option(help="JOINT:IX,IY,IZ@TIME: an impulse in N s on that body (--active)."),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help=".glb, .gltf or .bvh (meters)")
    ] = None,
    preview: Annotated[Path | None, typer.Option(help="Also write a .gif or .mp4.")] = None,
    export: Annotated[Path | None, typer.Option(help="Write the MuJoCo model (MJCF .xml).")] = None,
    mass: Annotated[float, typer.Option(help="Total body mass in kg.")] = 75.0,
) -> None:
    from armatura.app.ragdoll import run_ragdoll

    report = run_ragdoll(
        file, at=at, duration=duration, pushes=push or (), active=active, hits=hit or (),
        output=output, preview=preview, export=export, mass=mass,
    )  # fmt: skip
    for note in report.notes:
        typer.echo(f"note: {note}")
    typer.echo(f"ragdoll: {report.bodies} bodies, {report.joints} joints")
    if report.timestep is not None:
        settled = (
            "did not settle" if report.settled is None else f"settled at {report.settled:.2f} s"
        )
        if active:
            settled = "active (servos and pins)"
        typer.echo(
            f"simulated {duration:g} s at {1 / report.timestep:.0f} Hz: {settled}, lowest point "
            f"{100 * (report.lowest or 0.0):.1f} cm"
        )
    if report.joint_error is not None and report.root_error is not None:
        typer.echo(
            f"followed the motion: joints {math.degrees(report.joint_error):.1f} deg off on "
            f"average, root within {100 * report.root_error:.1f} cm"
        )
    for path in report.written:
        typer.echo(f"wrote {path}")
