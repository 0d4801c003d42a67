"""``armatura info FILE``: the joint tree, frames, frame rate, duration and units."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.tree import Tree

from armatura.io.report import describe


def info(file: Annotated[Path, typer.Argument(help="A .bvh motion file.")]) -> None:
    d = describe(file)
    console = Console()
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
        console.print(f"{key.replace('_count', '')}: {d[key]}")
