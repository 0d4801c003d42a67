"""``armatura ik FILE --chain A:B --target x,y,z [-o OUT]`` and ``armatura ik bench``.

``armatura ik FILE ...`` is short for ``armatura ik solve FILE ...`` (a file literally named
``bench`` needs the long form). The jobs are :func:`armatura.app.ik.solve_file` and
:mod:`armatura.app.ik_bench`; this module parses the flags and prints.
"""

from __future__ import annotations

import json
import math
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from typer.core import TyperGroup

from armatura.cli._command import Command, in_flags
from armatura.errors import ValidationError

if TYPE_CHECKING:
    import numpy as np
    from rich.table import Table

    from armatura._checks import Float
    from armatura.app.ik_bench import Comparison
    from armatura.skeleton import Skeleton


class _SolveByDefault(TyperGroup):
    """``armatura ik ARGS`` means ``armatura ik solve ARGS`` unless ARGS name a command."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:  # Any: click or typer._click
        if args and args[0] not in self.commands and args[0] not in ctx.help_option_names:
            args = ["solve", *args]
        return super().parse_args(ctx, args)


app = typer.Typer(
    cls=_SolveByDefault,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    help="Inverse kinematics on a motion file (armatura ik FILE ...), or compare the solvers "
    "(armatura ik bench).",
)


class SolverName(StrEnum):
    fabrik = "fabrik"
    ccd = "ccd"
    dls = "dls"
    two_bone = "two_bone"


class LimitsName(StrEnum):
    human = "human"
    none = "none"


def _flagged(exc: ValidationError, flag: str) -> ValidationError:
    return ValidationError(in_flags(str(exc), {flag.removeprefix("--"): flag}))


def parse_target(text: str) -> Float:
    """``"x,y,z"`` to a finite ``(3,)`` array."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValidationError(f"--target: expected three finite numbers x,y,z, got {text!r}")
    import numpy as np  # loaded with the command, not with --help

    return np.array(values)


def parse_frames(text: str, count: int) -> np.ndarray:
    """``"all"`` or ``"0,10,20"`` (frame indices in ``[0, count)``), sorted, without repeats."""
    from armatura.app.ik import pick_frames

    try:
        return pick_frames(text, count)
    except ValidationError as exc:
        raise _flagged(exc, "--frames") from None


def parse_chain(text: str, skeleton: Skeleton) -> list[int]:
    """``"Start:End"`` to the joint indices from Start down to its descendant End."""
    from armatura.app.ik import parse_chain as chain_of

    try:
        return chain_of(text, skeleton)
    except ValidationError as exc:
        raise _flagged(exc, "--chain") from None


@app.command(
    "solve", cls=Command, help="Solve a chain toward a target at some frames; write the motion."
)
def solve(
    file: Annotated[Path, typer.Argument(help="A .bvh, .gltf or .glb file.")],
    chain: Annotated[
        str, typer.Option("--chain", help="START:END joint names, e.g. LeftShoulder:LeftWrist.")
    ],
    target: Annotated[
        str, typer.Option("--target", help="x,y,z in model space, in the file's units.")
    ],
    frames: Annotated[
        str, typer.Option("--frames", help="'all' or comma-separated frame numbers (from 0).")
    ] = "all",
    solver: Annotated[SolverName, typer.Option(help="The IK solver.")] = SolverName.fabrik,
    limits: Annotated[
        LimitsName, typer.Option(help="human: armatura.ik.presets.humanoid_limits; none.")
    ] = LimitsName.none,
    out: Annotated[
        Path | None,
        typer.Option("-o", "--out", help="Write the motion: .bvh (the file's channels) or .json."),
    ] = None,
) -> None:
    from armatura.app.ik import solve_file

    goal = parse_target(target)
    done = solve_file(
        file, chain=chain, target=goal, frames=frames, solver=solver.value,
        limits=limits.value, output=out,
    )  # fmt: skip
    typer.echo(f"chain {' > '.join(done.chain)}; solver {done.solver}; limits {done.limits}")
    typer.echo(f"{'frame':>7} {'time (s)':>9} {'reached':>8} {'error':>10} {'iterations':>10}")
    result = done.result
    for k, f in enumerate(done.frames):
        typer.echo(
            f"{int(f):7d} {float(done.times[k]):9.4f} "
            f"{'yes' if result.reached[k] else 'no':>8} {float(result.error[k]):10.3g} "
            f"{int(result.iterations[k]):10d}"
        )
    for note in done.notes:
        typer.echo(f"note: {note}")
    summary = f"reached {done.reached} of {len(done.frames)} frames"
    if done.output is not None:
        summary += f"; wrote {done.output}"
    typer.echo(summary)


def _table(comparison: Comparison) -> Table:
    from rich.table import Table

    problem = comparison.setup
    table = Table(
        title=f"IK on a {problem.joints}-joint chain, {len(problem.targets):,} reachable "
        f"targets, tolerance {problem.tolerance:.0e} (chain length {problem.length:g})"
    )
    for column in ("solver", "reached", "max error", "median iterations", "us/solve"):
        table.add_column(column, justify="left" if column == "solver" else "right")
    peer = comparison.row("ikpy")
    if peer is not None:
        table.add_column("ikpy / ours", justify="right")
    table.add_column("targets", justify="right")
    for row in comparison.rows:
        cells = [
            row.solver,
            f"{row.reached_fraction:.1%}",
            f"{row.max_error:.2e}",
            "-" if row.median_iterations is None else f"{row.median_iterations:g}",
            f"{row.us_per_solve:,.1f}",
        ]
        if peer is not None:
            cells.append(f"{peer.us_per_solve / row.us_per_solve:,.0f}x")
        cells.append(f"{row.targets:,}")
        table.add_row(*cells)
    return table


@app.command(
    "bench",
    cls=Command,
    help="Compare fabrik, ccd, dls (and ikpy) on one chain and one target set.",
)
def bench(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    targets: Annotated[int, typer.Option(min=1, help="Random reachable targets.")] = 1000,
    joints: Annotated[int, typer.Option(min=2, help="Joints in the chain (incl. the tip).")] = 10,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the targets.")] = 0,
    ikpy: Annotated[
        bool | None,
        typer.Option(
            "--ikpy/--no-ikpy", help="Run the ikpy row (default: when ikpy is installed)."
        ),
    ] = None,
    ikpy_targets: Annotated[
        int, typer.Option(min=1, help="Targets ikpy is timed on (one call per target).")
    ] = 100,
) -> None:
    from rich.console import Console

    from armatura.app.ik_bench import compare

    comparison = compare(joints, targets, seed, ikpy=ikpy, ikpy_targets=ikpy_targets)
    if as_json:
        typer.echo(json.dumps(comparison.as_json(), allow_nan=False))
        return
    console = Console()
    console.print(_table(comparison))
    for row in comparison.rows:
        if row.note:
            console.print(f"{row.solver}: {row.note}", highlight=False)
    if ikpy is None and comparison.row("ikpy") is None:
        console.print("ikpy not installed: pip install 'armatura[bench]' to add its row")
