"""``armatura markers simulate | solve``: optical markers from a capture (C3D), and a
skeleton's motion solved from labelled markers."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from armatura.cli._command import Command

app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    help="Optical markers: simulate them from a capture, solve a skeleton from them.",
)


@app.command("simulate", cls=Command, help="The markers of a BVH capture, as a .c3d file.")
def simulate(
    source: Annotated[Path, typer.Argument(help="A .bvh motion capture.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="markers.c3d")],
    noise: Annotated[float, typer.Option(help="Noise standard deviation, meters.")] = 0.005,
    gaps: Annotated[float, typer.Option(help="Fraction of samples lost (occlusions).")] = 0.1,
    swaps: Annotated[int, typer.Option(help="Number of label swaps.")] = 0,
    seed: Annotated[int, typer.Option(help="Seed of the noise, gaps and swaps.")] = 0,
) -> None:
    from armatura.app.markers import run_simulate

    got = run_simulate(source, output, noise=noise, gaps=gaps, swaps=swaps, seed=seed)
    typer.echo(f"{got.markers} markers x {got.frames} frames at {got.rate:g} Hz; "
               f"{got.lost:.1%} of samples lost")  # fmt: skip
    typer.echo(f"wrote {got.output}")


@app.command("solve", cls=Command, help="Solve a skeleton's motion from a .c3d; write BVH.")
def solve(
    source: Annotated[Path, typer.Argument(help="Labelled markers: a .c3d file.")],
    skeleton: Annotated[Path, typer.Option("--skeleton", help="The skeleton: a .bvh file.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="The motion: a .bvh file.")],
    limits: Annotated[bool, typer.Option(help="Project onto the humanoid joint limits.")] = False,
    reject: Annotated[
        float, typer.Option(help="Drop samples this far (m) from the solution: swapped labels.")
    ] = 0.05,
) -> None:
    from armatura.app.markers import run_solve

    got = run_solve(source, skeleton, output, limits=limits, reject=reject)
    if got.missing:
        typer.echo(f"markers absent from the file: {', '.join(got.missing)}")
    typer.echo(f"{got.frames} frames from {got.used} markers; skeleton scaled by "
               f"{got.scale:.4f} from the static trial")  # fmt: skip
    if got.rejected:
        typer.echo(f"{got.rejected} samples rejected as outliers (over {reject * 100:g} cm)")
    verdict = "within" if got.within_guidance else "OUTSIDE"
    typer.echo(f"marker residuals: max {got.max * 100:.2f} cm, RMS {got.rms * 100:.2f} cm "
               f"({verdict} OpenSim's guidance: max < 4 cm, RMS < 2 cm)")  # fmt: skip
    typer.echo(f"wrote {got.output}")
