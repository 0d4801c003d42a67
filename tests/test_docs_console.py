"""Every ```console block in docs/ and the README runs, and prints what the page shows.

A block is a list of ``$ armatura ...`` commands (``\\`` continues a line), each followed by
the lines it prints. The commands of a block run in order, as a user runs them (a subprocess),
in a fresh folder holding the files the pages name: ``walk.bvh`` (the bundled CMU walk),
``hop.bvh``, every BVH of ``tests/data/bvh`` by its name, ``Fox.glb``, ``locomotion.toml``, and
every file a page defines in a fenced block whose info string names it
(```` ```csv inputs.csv ````). Each shown line must match a printed line (stdout or stderr), in
order; ``...`` in a shown line stands for any text. So a figure quoted in the guide is the
figure the command prints today.
"""

from __future__ import annotations

import re
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from assets import TEST_DATA
from cli_run import run_cli

ROOT = Path(__file__).resolve().parents[1]
PAGES = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]
SEEDS = {
    "walk.bvh": ROOT / "src" / "armatura" / "data" / "walk.bvh",
    "hop.bvh": TEST_DATA / "bvh" / "cmu_131_03_start_hop_stop.bvh",
    **{p.name: p for p in sorted((TEST_DATA / "bvh").glob("*.bvh"))},
    "Fox.glb": TEST_DATA / "gltf" / "Fox" / "Fox.glb",
    "locomotion.toml": ROOT / "src" / "armatura" / "data" / "locomotion.toml",
}


@dataclass(frozen=True)
class Command:
    line: int
    args: tuple[str, ...]
    shown: tuple[str, ...]


def _commands(block: str, first_line: int) -> list[Command]:
    out: list[Command] = []
    lines = block.split("\n")
    k = 0
    while k < len(lines):
        text = lines[k]
        if not text.startswith("$ "):
            k += 1
            continue
        start = k
        command = text[2:]
        while command.endswith("\\"):
            k += 1
            command = command[:-1] + " " + lines[k].strip()
        k += 1
        shown = []
        while k < len(lines) and not lines[k].startswith("$ "):
            if lines[k].strip():
                shown.append(lines[k].rstrip())
            k += 1
        args = shlex.split(command)
        assert args[0] == "armatura", f"line {first_line + start}: not an armatura command"
        out.append(Command(first_line + start, tuple(args[1:]), tuple(shown)))
    return out


def _blocks() -> list[object]:
    params: list[object] = []
    for page in PAGES:
        text = page.read_text()
        files = dict(re.findall(r"^```\w+ ([\w.-]+)\n(.*?)^```", text, re.S | re.M))
        for match in re.finditer(r"^```console\n(.*?)^```", text, re.S | re.M):
            first = text.count("\n", 0, match.start()) + 2
            commands = _commands(match.group(1), first)
            params.append(pytest.param(page.name, commands, files, id=f"{page.name}:{first}"))
    return params


def _pattern(shown: str) -> re.Pattern[str]:
    parts = [re.escape(p) for p in shown.strip().split("...")]
    return re.compile(r"\s*" + ".*".join(parts) + r"\s*")


def _check(command: Command, printed: list[str], where: str) -> None:
    k = 0
    for shown in command.shown:
        pattern = _pattern(shown)
        while k < len(printed) and not pattern.fullmatch(printed[k]):
            k += 1
        assert k < len(printed), (
            f"{where}: `armatura {' '.join(command.args)}` did not print {shown!r}; "
            "it printed:\n" + "\n".join(printed)
        )
        k += 1


def test_pages_have_console_blocks() -> None:
    assert len(_blocks()) >= 10


@pytest.mark.parametrize(("page", "commands", "files"), _blocks())
def test_console_block(
    page: str, commands: list[Command], files: dict[str, str], tmp_path: Path
) -> None:
    for name, source in SEEDS.items():
        shutil.copy(source, tmp_path / name)
    for name, content in files.items():
        (tmp_path / name).write_text(content)
    for command in commands:
        done = run_cli(*command.args, cwd=tmp_path)
        where = f"{page}:{command.line}"
        assert done.returncode == 0, f"{where}: exit {done.returncode}\n{done.stderr[-2000:]}"
        printed = (done.stdout + "\n" + done.stderr).splitlines()
        _check(command, printed, where)
