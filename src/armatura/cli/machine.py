"""``armatura machine FILE --script inputs.csv -o out.glb``: drive a state machine."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated

import typer

from armatura.app.machine import run_machine


def machine(
    file: Annotated[Path, typer.Argument(help="Machine definition (.toml or .json).")],
    script: Annotated[Path, typer.Option(help="CSV timeline: time + one column per parameter.")],
    output: Annotated[Path, typer.Option("-o", "--output", help=".glb, .gltf or .bvh")],
    fps: Annotated[float, typer.Option(help="Frame rate of the result.")] = 30.0,
) -> None:
    path, states = run_machine(file, script, output, fps=fps)
    visited = [name for name, _ in itertools.groupby(states)]
    typer.echo(f"{len(states)} frames at {fps:g} fps; states: {' > '.join(visited)}")
    typer.echo(f"wrote {path}")
