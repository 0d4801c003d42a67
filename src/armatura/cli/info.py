"""``armatura info FILE`` (or ``--example``, the bundled CMU walk): BVH: the joint tree, frames,
frame rate, duration and units; glTF: the node tree, meshes, skins and clips."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from rich.console import Console

_SECONDS = ("duration",)


def _human(key: str, value: Any) -> str:
    """A figure as people read it: seconds to the millisecond (``duration: 1.958 s``)."""
    if key in _SECONDS:
        return f"{round(float(value), 3):.10g} s"
    return str(value)


def _bvh(d: dict[str, Any], console: Console) -> None:
    from rich.tree import Tree

    nodes: list[Tree] = []
    root = Tree(f"[bold]{d['asset']}[/bold]")
    for joint in d["joints"]:
        label = joint["name"] + (" [dim](end site)[/dim]" if joint["end_site"] else "")
        if joint["channels"]:
            label += f" [dim]{' '.join(joint['channels'])}[/dim]"
        parent = root if joint["parent"] < 0 else nodes[joint["parent"]]
        nodes.append(parent.add(label))
    console.print(root)
    for key in ("format", "joints_count", "end_sites", "frames", "frame_rate", "duration", "units"):
        console.print(f"{key.replace('_count', '')}: {_human(key, d[key])}")


def _gltf(d: dict[str, Any], console: Console) -> None:
    from rich.markup import escape
    from rich.tree import Tree

    root = Tree(f"[bold]{escape(d['asset'])}[/bold]")
    branches: dict[int, Tree] = {}
    pending = list(d["nodes"])
    while pending:  # parents may come after their children in glTF order
        rest = []
        for node in pending:
            parent = node["parent"]
            if parent >= 0 and parent not in branches:
                rest.append(node)
                continue
            label = f"{node['index']} {escape(node['name']) or '[dim](unnamed)[/dim]'}"
            if node["mesh"] is not None:
                label += f" [dim]mesh {node['mesh']}[/dim]"
            if node["skin"] is not None:
                label += f" [dim]skin {node['skin']}[/dim]"
            branches[node["index"]] = (root if parent < 0 else branches[parent]).add(label)
        if len(rest) == len(pending):  # cannot happen for a file the reader accepted
            break
        pending = rest
    console.print(root)
    console.print(f"format: {d['format']}")
    console.print(f"nodes: {len(d['nodes'])}")
    for mesh in d["meshes"]:
        vertices = ", ".join(str(p["vertices"]) for p in mesh["primitives"])
        line = f"mesh {mesh['index']} {escape(mesh['name'])!r}: {len(mesh['primitives'])} "
        line += f"primitive(s), vertices {vertices}, morph targets {mesh['targets']}"
        console.print(line)
    for skin in d["skins"]:
        console.print(
            f"skin {skin['index']} {escape(skin['name'])!r}: {len(skin['joints'])} joints, "
            f"skeleton {skin['skeleton']}"
        )
    for clip in d["clips"]:
        console.print(
            f"clip {clip['index']} {escape(clip['name'])!r}: {clip['duration']:.6g} s, "
            f"{clip['channels']} channels"
        )
    if not d["clips"]:
        console.print("clips: none (sample shows the rest pose)")
    console.print(f"units: {d['units']}")


def info(
    file: Annotated[
        Path | None, typer.Argument(help="A .bvh, .gltf or .glb file (or give --example).")
    ] = None,
    example: Annotated[
        bool, typer.Option("--example", help="Show the bundled CMU walk (walk.bvh).")
    ] = False,
) -> None:
    from rich.console import Console

    from armatura.app.bundled import bundled_motion
    from armatura.app.report import describe

    if (file is None) == (not example):
        raise typer.BadParameter("give a FILE or --example (one of them)")
    d = describe(bundled_motion() if file is None else file)
    console = Console()
    if d["format"] == "BVH":
        _bvh(d, console)
    else:
        _gltf(d, console)
