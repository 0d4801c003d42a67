"""``armatura ik FILE --chain A:B --target x,y,z [-o OUT]`` and ``armatura ik bench``.

``armatura ik FILE ...`` is short for ``armatura ik solve FILE ...`` (a file literally named
``bench`` needs the long form). ``solve`` samples the motion at the chosen frames (BVH: frame
``k`` at ``k * frame_time``; glTF: the ``k``-th distinct key time of the first clip, or the
rest pose at 0 s when there is none), solves the chain toward the target (model space, file
units) at each of them, and writes the whole motion, sampled at every frame, with the solved
joints' rotations replaced at those frames. ``bench`` runs :mod:`armatura.app.ik_bench`.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

from armatura._checks import Float
from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.app.convert import asset_to_bvh
from armatura.app.ik_bench import Comparison, compare
from armatura.errors import ParseError, ValidationError
from armatura.ik.ccd import ccd
from armatura.ik.fabrik import fabrik
from armatura.ik.jacobian import dls
from armatura.ik.limits import Limits
from armatura.ik.presets import humanoid_limits
from armatura.ik.result import IKResult
from armatura.ik.two_bone import two_bone
from armatura.io import bvh, clip_json, gltf
from armatura.scene.model import Asset
from armatura.skeleton import Pose, Skeleton

_OUTPUTS = (".bvh", ".json")
_GLTF = (".gltf", ".glb")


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


@dataclass(frozen=True, slots=True)
class _Motion:
    skeleton: Skeleton
    clip: Clip
    times: Float
    channels: tuple[tuple[str, ...], ...] | None
    frame_time: float | None
    asset: Asset | None = None


def _load(file: Path) -> _Motion:
    suffix = file.suffix.lower()
    if suffix == ".bvh":
        data = bvh.read(file)
        times = np.arange(data.frame_count, dtype=np.float64) * data.frame_time
        return _Motion(data.skeleton, data.clip, times, data.channels, data.frame_time)
    if suffix in _GLTF:
        asset = gltf.read(file)
        clip = asset.clips[0] if asset.clips else Clip(asset.name or file.stem, ())
        keys = [c.track.times for c in clip.channels if c.path != "weights"]
        times = np.unique(np.concatenate(keys)) if keys else np.zeros(1)
        times = np.asarray(times, dtype=np.float64)
        return _Motion(asset.skeleton, clip, times, None, None, asset)
    raise ParseError(
        file, f"unsupported file type {file.suffix or '(none)'!r}; expected .bvh, .gltf or .glb"
    )


def parse_target(text: str) -> Float:
    """``"x,y,z"`` to a finite ``(3,)`` array."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValidationError(f"--target: expected three finite numbers x,y,z, got {text!r}")
    return np.array(values)


def parse_frames(text: str, count: int) -> np.ndarray:
    """``"all"`` or ``"0,10,20"`` (frame indices in ``[0, count)``), sorted, without repeats."""
    if text.strip().lower() == "all":
        return np.arange(count)
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit():
            raise ValidationError(
                f"--frames: expected 'all' or comma-separated frame numbers >= 0, got {part!r}"
            )
        if int(part) >= count:
            raise ValidationError(
                f"--frames: frame {part} is out of range (the motion has {count} frames, "
                f"0 to {count - 1})"
            )
        out.append(int(part))
    return np.unique(np.array(out, dtype=np.intp))


def _joint(skeleton: Skeleton, name: str) -> int:
    if name in skeleton.names:
        return skeleton.names.index(name)
    near = difflib.get_close_matches(name, skeleton.names, n=3)
    hint = f"; did you mean {', '.join(repr(n) for n in near)}?" if near else ""
    raise ValidationError(
        f"--chain: unknown joint {name!r}{hint} (`armatura info FILE` lists the joints)"
    )


def parse_chain(text: str, skeleton: Skeleton) -> list[int]:
    """``"Start:End"`` to the joint indices from Start down to its descendant End."""
    parts = [p.strip() for p in text.split(":")]
    if len(parts) != 2 or not all(parts):
        raise ValidationError(f"--chain: expected START:END (two joint names), got {text!r}")
    start, end = (_joint(skeleton, p) for p in parts)
    if start == end:
        raise ValidationError(f"--chain: expected two different joints, got {text!r}")
    if start not in skeleton.ancestors(end):
        raise ValidationError(
            f"--chain: {parts[1]!r} is not a descendant of {parts[0]!r} (the chain runs from a "
            "joint down to one below it)"
        )
    return skeleton.chain(start, end)


def _human_limits(skeleton: Skeleton, chain: list[int]) -> tuple[Limits, str]:
    """The humanoid presets as per-joint Limits, and which joints of the chain got one."""
    table = humanoid_limits(skeleton)
    named = [f"{skeleton.names[j]} {table[j].kind}" for j in chain[:-1] if j in table]
    note = ", ".join(named) if named else "no joint of the chain matches a preset: free"
    return Limits.from_joints([table.get(j) for j in range(len(skeleton))]), note


def _solve(
    solver: SolverName,
    skeleton: Skeleton,
    pose: Pose,
    chain: list[int],
    target: Float,
    limits: Limits | None,
) -> IKResult:
    if solver is SolverName.two_bone:
        if len(chain) != 3:
            names = ", ".join(skeleton.names[j] for j in chain)
            raise ValidationError(
                f"--solver two_bone: expected a chain of 3 joints (root, middle, end), got "
                f"{len(chain)}: {names}"
            )
        return two_bone(skeleton, pose, chain, target, limits=limits)
    solvers: dict[SolverName, Callable[..., IKResult]] = {
        SolverName.fabrik: fabrik,
        SolverName.ccd: ccd,
        SolverName.dls: dls,
    }
    return solvers[solver](skeleton, pose, chain, target, limits=limits)


def _solved_clip(motion: _Motion, frames: np.ndarray, chain: list[int], result: IKResult) -> Clip:
    """The motion sampled at every frame, the chain's rotations replaced at ``frames``."""
    full = sample(motion.clip, motion.skeleton, motion.times)
    rotation = full.rotation.copy()
    rotation[np.ix_(frames, np.array(chain[:-1], dtype=np.intp))] = result.rotations_local
    arrays = {"translation": full.translation, "rotation": rotation, "scale": full.scale}
    index = {n: j for j, n in enumerate(motion.skeleton.names)}
    channels = []
    animated = set()
    for c in motion.clip.channels:
        if c.path == "weights" or c.target not in index:
            channels.append(c)
            continue
        animated.add((index[c.target], c.path))
        values = arrays[c.path][:, index[c.target]]
        channels.append(Channel(c.target, c.path, Track(motion.times, values)))
    for j in chain[:-1]:
        if (j, "rotation") not in animated:
            track = Track(motion.times, rotation[:, j])
            channels.append(Channel(motion.skeleton.names[j], "rotation", track))
    return Clip(motion.clip.name, tuple(channels))


@app.command("solve", help="Solve a chain toward a target at some frames; write the motion.")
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
    goal = parse_target(target)
    if out is not None and out.suffix.lower() not in _OUTPUTS:
        raise ParseError(
            out, f"unsupported output type {out.suffix or '(none)'!r}; expected .bvh or .json"
        )
    motion = _load(file)
    joints = parse_chain(chain, motion.skeleton)
    picked = parse_frames(frames, len(motion.times))
    pose = sample(motion.clip, motion.skeleton, motion.times[picked])
    bounds, which = None, "none"
    if limits is LimitsName.human:
        bounds, which = _human_limits(motion.skeleton, joints)
        which = f"human ({which})"
    result = _solve(solver, motion.skeleton, pose, joints, goal, bounds)
    names = " > ".join(motion.skeleton.names[j] for j in joints)
    typer.echo(f"chain {names}; solver {solver.value}; limits {which}")
    typer.echo(f"{'frame':>7} {'time (s)':>9} {'reached':>8} {'error':>10} {'iterations':>10}")
    for k, f in enumerate(picked):
        typer.echo(
            f"{int(f):7d} {float(motion.times[f]):9.4f} "
            f"{'yes' if result.reached[k] else 'no':>8} {float(result.error[k]):10.3g} "
            f"{int(result.iterations[k]):10d}"
        )
    summary = f"reached {int(np.sum(result.reached))} of {len(picked)} frames"
    if out is not None:
        clip = _solved_clip(motion, picked, joints, result)
        if out.suffix.lower() == ".json":
            clip_json.write(out, clip, motion.skeleton)
        elif motion.asset is None:
            bvh.write(
                out, motion.skeleton, clip, channels=motion.channels, frame_time=motion.frame_time
            )
        else:  # glTF to BVH: the layout `armatura convert` writes
            export = asset_to_bvh(replace(motion.asset, clips=(clip,)))
            for note in export.notes:
                typer.echo(f"note: {note}")
            bvh.write(
                out,
                export.skeleton,
                export.clip,
                channels=export.channels,
                frame_time=export.frame_time,
            )
        summary += f"; wrote {out}"
    typer.echo(summary)


def _table(comparison: Comparison) -> Table:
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


@app.command("bench", help="Compare fabrik, ccd, dls (and ikpy) on one chain and one target set.")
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
