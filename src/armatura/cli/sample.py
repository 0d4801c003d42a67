"""``armatura sample FILE --at T1,T2,...``: joint (node) transforms at given times, as JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal

import typer

from armatura.errors import ValidationError


def parse_times(text: str) -> list[float]:
    """``"0.5,1,2.25"`` to floats; a clear error for anything else."""
    out: list[float] = []
    for part in text.split(","):
        part = part.strip()
        try:
            value = float(part)
        except ValueError:
            raise ValidationError(f"--at: expected comma-separated seconds, got {part!r}") from None
        if value != value or value in (float("inf"), float("-inf")):
            raise ValidationError(f"--at: expected finite seconds, got {part!r}")
        out.append(value)
    return out


def parse_vertices(text: str) -> Literal["all"] | list[int]:
    """``"all"`` or ``"0,5,9"`` (vertex indices >= 0); a clear error for anything else."""
    if text.strip().lower() == "all":
        return "all"
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit():
            raise ValidationError(
                f"--vertices: expected 'all' or comma-separated vertex indices >= 0, got {part!r}"
            )
        out.append(int(part))
    return out


def sample(
    file: Annotated[Path, typer.Argument(help="A .bvh, .gltf or .glb file.")],
    times: Annotated[str, typer.Option("--at", help="Comma-separated times in seconds.")],
    clip: Annotated[
        str | None,
        typer.Option(
            "--clip",
            help="Clip name or index (default: the first; a glTF file without animations "
            "samples its rest pose).",
        ),
    ] = None,
    vertices: Annotated[
        str | None,
        typer.Option(
            "--vertices",
            help="glTF: 'all' or comma-separated vertex indices; adds the world positions of "
            "those vertices of every skinned or morphed primitive.",
        ),
    ] = None,
    indent: Annotated[int | None, typer.Option(help="Pretty-print with this indent.")] = None,
) -> None:
    from armatura.app.report import sample_report

    report = sample_report(
        file,
        times=parse_times(times),
        clip=clip,
        vertices=None if vertices is None else parse_vertices(vertices),
    )
    typer.echo(json.dumps(report, indent=indent, allow_nan=False))
