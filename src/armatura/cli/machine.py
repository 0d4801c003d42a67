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
    max_frames: Annotated[
        int | None,
        typer.Option(
            help="Most frames of the result (default 1,000,000: armatura.limits.MAX_FRAMES)."
        ),
    ] = None,
) -> None:
    from armatura.app.machine import run_machine
    from armatura.limits import MAX_FRAMES

    cap = MAX_FRAMES if max_frames is None else max_frames

    if example:
        if file is not None or script is not None:
            raise typer.BadParameter("--example runs the shipped ladder: no FILE or --script")
        path, states = run_machine("locomotion", None, output, fps=fps, max_frames=cap)
    else:
        if file is None or script is None:
            raise typer.BadParameter("give FILE and --script (or --example)")
        path, states = run_machine(file, script, output, fps=fps, max_frames=cap)
    visited = [name for name, _ in itertools.groupby(states)]
    typer.echo(f"{len(states)} frames at {fps:g} fps; states: {' > '.join(visited)}")
    typer.echo(f"wrote {path}")
