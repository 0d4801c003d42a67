"""``armatura machine FILE --script inputs.csv -o out.glb``: drive a state machine.

``FILE`` may be ``locomotion``, the shipped ladder; ``--example`` runs the shipped ladder over
the example timeline of docs/statemachine.md (no file needed).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated

import typer


def machine(
    output: Annotated[Path, typer.Option("-o", "--output", help=".glb, .gltf or .bvh")],
    file: Annotated[
        Path | None,
        typer.Argument(
            help="Machine definition (.toml or .json), or 'locomotion' (the shipped ladder)."
        ),
    ] = None,
    script: Annotated[
        Path | None,
        typer.Option(help="CSV timeline: time + one column per parameter."),
    ] = None,
    fps: Annotated[float, typer.Option(help="Frame rate of the result.")] = 30.0,
    example: Annotated[
        bool,
        typer.Option(
            "--example", help="The shipped ladder over the example timeline (no files needed)."
        ),
    ] = False,
) -> None:
    from armatura.app.machine import run_machine

    if example:
        if file is not None or script is not None:
            raise typer.BadParameter("--example runs the shipped ladder: no FILE or --script")
        path, states = run_machine("locomotion", None, output, fps=fps)
    else:
        if file is None or script is None:
            raise typer.BadParameter("give FILE and --script (or --example)")
        path, states = run_machine(file, script, output, fps=fps)
    visited = [name for name, _ in itertools.groupby(states)]
    typer.echo(f"{len(states)} frames at {fps:g} fps; states: {' > '.join(visited)}")
    typer.echo(f"wrote {path}")
