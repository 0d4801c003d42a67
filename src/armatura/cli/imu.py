"""``armatura imu simulate | fuse``: a headset's IMU readings from a capture, and the head's
orientation fused from them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from armatura.cli._command import Command

app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    help="Head-tracker IMU: simulate readings from a capture, fuse them into a head trace.",
)


@app.command("simulate", cls=Command, help="The IMU readings of a BVH capture's head (imu.csv).")
def simulate(
    source: Annotated[Path, typer.Argument(help="A .bvh motion capture.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="imu.csv")],
    rate: Annotated[float, typer.Option(help="IMU sample rate, Hz.")] = 500.0,
    duration: Annotated[
        float, typer.Option(help="Seconds of readings (the capture played back and forth).")
    ] = 60.0,
    seed: Annotated[int, typer.Option(help="Seed of the noise and drift.")] = 0,
) -> None:
    from armatura.app.imu import run_simulate

    got = run_simulate(source, output, rate=rate, duration=duration, seed=seed)
    typer.echo(f"head joint {got.head}: {got.frames} capture frames -> {got.samples} IMU "
               f"samples at {got.rate:g} Hz over {got.duration:g} s")  # fmt: skip
    typer.echo(f"wrote {got.output}")


@app.command(
    "fuse", cls=Command, help="Fuse imu.csv into the head's orientation; write a VR trace."
)
def fuse(
    source: Annotated[Path, typer.Argument(help="IMU readings: imu.csv.")],
    output: Annotated[Path, typer.Option("-o", "--output", help=".csv or .json trace")],
    predict: Annotated[float, typer.Option(help="Predict this many seconds ahead.")] = 0.0,
    fps: Annotated[float, typer.Option(help="Trace sample rate, Hz.")] = 90.0,
) -> None:
    from armatura.app.imu import HEAD_POSITION, run_fuse

    got = run_fuse(source, output, predict_ahead=predict, fps=fps)
    bias = ", ".join(f"{v:.4f}" for v in got.bias)
    typer.echo(f"{got.samples} IMU samples -> {got.frames} head samples; predicted "
               f"{predict * 1000:g} ms ahead")  # fmt: skip
    typer.echo(f"gyro bias learnt ({bias}) rad/s; tilt corrected on {got.tilt:.0%}, yaw on "
               f"{got.yaw:.0%} of samples")  # fmt: skip
    where = ", ".join(f"{v:g}" for v in HEAD_POSITION)
    typer.echo(f"head held at ({where}) m; hands invalid")
    typer.echo(f"wrote {got.output}")
