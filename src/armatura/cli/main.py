"""Entry point: the typer app, and the one place that turns ArmaturaError into ``exit 1``.

Start-up stays light: the command modules import typer only; each imports its job
(:mod:`armatura.app`) inside the command function, so ``armatura --help`` and ``armatura info``
load neither matplotlib, nor scipy.signal, nor the face (``tests/cli/test_startup.py``).
"""

from __future__ import annotations

import sys
import warnings
from typing import Any, TextIO

import typer

from armatura.cli import (
    blend,
    convert,
    crowd,
    curves,
    demo,
    gait,
    ik,
    info,
    lipsync,
    machine,
    reduce,
    sample,
    vr,
)
from armatura.cli._command import Command
from armatura.errors import ArmaturaError

app = typer.Typer(
    name="armatura",
    help="Character motion generation for VR and games.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
_COMMANDS = (
    ("info", info.info, "Show a BVH or glTF file's node tree, clips, frames, duration, units."),
    ("sample", sample.sample, "Sample a clip at given times; print node transforms as JSON."),
    ("reduce", reduce.reduce, "Drop keys within a world-space tolerance; write .json or .bvh."),
    ("demo", demo.demo, "Run the main job on bundled data: write a GIF and an MP4 preview."),
    ("blend", blend.blend, "Blend two takes of one skeleton; write .glb, .gltf or .bvh."),
    ("gait", gait.gait, "Generate a procedural walk or run (with emotion); write the motion."),
    ("machine", machine.machine, "Drive a state machine by a CSV timeline; write the motion."),
    ("curves", curves.curves, "Plot one joint's animation curves over time to a PNG."),
    ("convert", convert.convert, "Convert BVH <-> glTF/GLB; print units, joints, clips, drops."),
    (
        "lipsync",
        lipsync.lipsync,
        "Make a face speak text, timings or audio; write glTF (+ preview).",
    ),
    ("crowd", crowd.crowd, "Run a crowd scene or scenario; write glTF, a preview and CSV."),
)
for _name, _function, _help in _COMMANDS:
    app.command(_name, help=_help, cls=Command)(_function)
app.add_typer(ik.app, name="ik", help="Solve IK on a motion file; compare the IK solvers.")
app.add_typer(
    vr.app, name="vr", help="The VR avatar: full body from a headset and two controllers."
)


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """A warning as one line, ``armatura: warning: ...``, without the source line."""
    text = " ".join(str(message).split())
    (sys.stderr if file is None else file).write(f"armatura: warning: {text}\n")


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; ArmaturaError becomes one line on stderr and exit code 1; warnings print
    as one line each."""
    shown: Any = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        app(args=argv, prog_name="armatura")
    except ArmaturaError as exc:
        sys.stderr.write(f"armatura: error: {exc}\n")
        sys.exit(1)
    finally:
        warnings.showwarning = shown


if __name__ == "__main__":  # pragma: no cover
    main()
