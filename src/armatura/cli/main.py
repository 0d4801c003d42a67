"""Entry point: the typer app, and the one place that turns ArmaturaError into ``exit 1``."""

from __future__ import annotations

import sys

import typer

from armatura.cli import blend, crowd, demo, gait, ik, info, lipsync, machine, reduce, sample, vr
from armatura.cli.convert import convert
from armatura.cli.curves import curves
from armatura.errors import ArmaturaError

app = typer.Typer(
    name="armatura",
    help="Character motion generation for VR and games.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("info", help="Show a BVH or glTF file's node tree, clips, frames, duration, units.")(
    info.info
)
app.command("sample", help="Sample a clip at given times; print node transforms as JSON.")(
    sample.sample
)
app.command("reduce", help="Drop keys within a world-space tolerance; write .json or .bvh.")(
    reduce.reduce
)
app.command("demo", help="Run the main job on bundled data: write a GIF and an MP4 preview.")(
    demo.demo
)
app.command("blend", help="Blend two BVH takes of one skeleton; write .glb, .gltf or .bvh.")(
    blend.blend
)
app.command("gait", help="Generate a procedural walk or run (with emotion); write glTF.")(gait.gait)
app.command("machine", help="Drive a state machine by a CSV timeline; write the motion.")(
    machine.machine
)
app.command("curves", help="Plot one joint's animation curves over time to a PNG.")(curves)
app.command("convert", help="Convert BVH <-> glTF/GLB; print units, joints, clips, drops.")(convert)
app.command("lipsync", help="Make a face speak text, timings or audio; write glTF (+ preview).")(
    lipsync.lipsync
)
app.command("crowd", help="Run a crowd scene or scenario; write glTF, a preview and CSV.")(
    crowd.crowd
)
app.add_typer(ik.app, name="ik", help="Solve IK on a motion file; compare the IK solvers.")
app.add_typer(
    vr.app, name="vr", help="The VR avatar: full body from a headset and two controllers."
)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; ArmaturaError becomes one line on stderr and exit code 1."""
    try:
        app(args=argv, prog_name="armatura")
    except ArmaturaError as exc:
        sys.stderr.write(f"armatura: error: {exc}\n")
        sys.exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()
