"""Bone map files (``[roles]`` in TOML) and ``armatura vr solve --map``."""

from __future__ import annotations

from pathlib import Path

import pytest

from armatura.anim import Channel, Clip
from armatura.errors import ParseError
from armatura.io import bvh
from armatura.io.bone_map_file import read_bone_map
from armatura.motion import humanoid_skeleton
from armatura.skeleton import Skeleton
from cli_run import run_cli

WALK = Path(__file__).parents[1] / "data" / "bvh" / "cmu_131_01_start_walk_stop.bvh"


def write(tmp_path: Path, text: str, name: str = "map.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_roles_are_read_and_checked_against_the_avatar(tmp_path: Path) -> None:
    path = write(tmp_path, '# a rig\n[roles]\nhead = "Head"\nleftHand = "LeftHand"\n')
    names = humanoid_skeleton().names
    assert read_bone_map(path, names) == {"head": "Head", "leftHand": "LeftHand"}
    assert read_bone_map(path) == {"head": "Head", "leftHand": "LeftHand"}


@pytest.mark.parametrize(
    ("text", "pointer", "words"),
    [
        ('[roles]\nhead = "Kopf"\n', "/roles/head", "no joint named 'Kopf' in the avatar"),
        ('[roles]\nhand = "Head"\n', "/roles/hand", "unknown role 'hand'; expected one of hips"),
        ("[roles]\nhead = 3\n", "/roles/head", "expected a joint name (a string), got int"),
        ('head = "Head"\n', None, "expected a [roles] table (role = joint name), got nothing"),
        ('roles = "Head"\n', None, "expected a [roles] table (role = joint name), got str"),
        ("[roles\n", None, "malformed TOML"),
        ("", None, "a TOML bone map"),
    ],
)
def test_bad_files(tmp_path: Path, text: str, pointer: str | None, words: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ParseError) as caught:
        read_bone_map(path, humanoid_skeleton().names)
    err = caught.value
    assert err.pointer == pointer and words in err.message, str(err)
    assert "\n" not in str(err)


def test_nested_too_deeply_and_not_utf8(tmp_path: Path) -> None:
    deep = write(tmp_path, "[roles]\nhead = " + "[" * 200 + "]" * 200 + "\n")
    with pytest.raises(ParseError, match="nest"):
        read_bone_map(deep)
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'[roles]\nhead = "\xff"\n')
    with pytest.raises(ParseError, match="UTF-8"):
        read_bone_map(bad)


def renamed_avatar(tmp_path: Path) -> Path:
    """The CMU walk's skeleton with its head and wrists renamed past guessing."""
    data = bvh.read(WALK)
    rename = {"Head": "Kopf", "LeftWrist": "PoignetG", "RightWrist": "PoignetD", "lhand": "MainG",
              "rhand": "MainD"}  # fmt: skip
    s = data.skeleton
    skeleton = Skeleton(tuple(rename.get(n, n) for n in s.names), s.parents, s.rest)
    clip = data.clip
    channels = [Channel(rename.get(c.target, c.target), c.path, c.track) for c in clip.channels]
    out = tmp_path / "kopf.bvh"
    bvh.write(out, skeleton, Clip(clip.name, tuple(channels)), frame_time=data.frame_time)
    return out


def test_vr_solve_map_names_the_roles_it_cannot_find(tmp_path: Path) -> None:
    avatar = renamed_avatar(tmp_path)
    trace = tmp_path / "t.csv"
    assert run_cli("vr", "trace", str(WALK), "-o", str(trace)).returncode == 0
    lines = trace.read_text().splitlines(keepends=True)
    trace.write_text("".join(lines[: 1 + 3 * 120]))  # the first second is enough here
    out = tmp_path / "o.bvh"
    done = run_cli("vr", "solve", str(trace), "--avatar", str(avatar), "-o", str(out))
    assert done.returncode == 1 and not out.exists()
    line = done.stderr.strip()
    assert line.startswith(f"armatura: error: {avatar}: bone map: no joint for head"), line
    assert "leftHand" in line and "rightHand" in line and "--map" in line and "\n" not in line
    assert "hips" not in line  # found once the head is
    roles = write(
        tmp_path, '[roles]\nhead = "Kopf"\nleftHand = "PoignetG"\nrightHand = "PoignetD"\n'
    )
    done = run_cli("vr", "solve", str(trace), "--avatar", str(avatar), "--map", str(roles),
                   "-o", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert out.exists() and "avatar: kopf.bvh" in done.stdout
    wrong = write(tmp_path, '[roles]\nhead = "Head"\n', "wrong.toml")
    done = run_cli("vr", "solve", str(trace), "--avatar", str(avatar), "--map", str(wrong),
                   "-o", str(tmp_path / "p.bvh"))  # fmt: skip
    assert done.stderr.strip() == (
        f"armatura: error: {wrong}:/roles/head: no joint named 'Head' in the avatar"
    )
    done = run_cli("vr", "solve", str(trace), "--map", str(roles), "-o", str(tmp_path / "q.bvh"))
    assert "--map names the roles of an avatar's joints: give --avatar" in done.stderr
