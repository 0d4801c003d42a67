"""``armatura machine``: the shipped ladder and a machine over real BVH clips, driven by a CSV
timeline; the output checked by the validator and by re-reading it."""

from __future__ import annotations

import itertools
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armatura.anim import sample
from armatura.app.machine import run_machine
from armatura.errors import ParseError
from armatura.io import bvh
from assets import TEST_DATA
from cli_run import run_cli

ROOT = Path(__file__).resolve().parents[2]
LADDER = ROOT / "src" / "armatura" / "data" / "locomotion.toml"
DATA = TEST_DATA / "bvh"

SCRIPT = """time,speed,crouch
0,0,false
1,1.4,false
3,3.0,false
5,6.0,false
7,1.0,false
8,0,true
9.5,0,false
10,0,false
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_ladder_from_a_timeline_passes_the_validator(tmp_path: Path, gltf_validator: Any) -> None:
    out = tmp_path / "m.glb"
    done = run_cli(
        "machine", str(LADDER), "--script", str(write(tmp_path, "s.csv", SCRIPT)), "-o", str(out)
    )
    assert done.returncode == 0, done.stderr
    assert "states: idle > walk > run > sprint > run > walk > crouch > idle" in done.stdout
    assert "301 frames at 30 fps" in done.stdout
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []


def test_machine_over_bvh_clips(tmp_path: Path) -> None:
    # clips are BVH files beside the machine file (a machine file names nothing outside its folder)
    (tmp_path / "clips").mkdir()
    shutil.copy(DATA / "cmu_131_01_start_walk_stop.bvh", tmp_path / "clips" / "walk.bvh")
    shutil.copy(DATA / "cmu_131_03_start_hop_stop.bvh", tmp_path / "hop.bvh")
    machine = """initial = "walk"
[parameters]
hop = false
[clips]
walk = "clips/walk.bvh"
hop = "hop.bvh"
[states.walk]
clip = "walk"
[states.hop]
clip = "hop"
[[transitions]]
from = "walk"
to = "hop"
conditions = "hop"
duration = 0.3
[[transitions]]
from = "hop"
to = "walk"
conditions = "not hop"
duration = 0.3
"""
    path = write(tmp_path, "m.toml", machine)
    script = write(tmp_path, "s.csv", "time,hop\n0,false\n1,true\n2,false\n3,false\n")
    out, states = run_machine(path, script, tmp_path / "m.bvh", fps=30)
    assert [k for k, _ in itertools.groupby(states)] == ["walk", "hop", "walk"]
    data = bvh.read(out)
    assert data.frame_count == 91 and len(data.skeleton) == 38
    # the root moves continuously (no jump larger than a crossfade allows) across transitions
    times = np.arange(data.frame_count) * data.frame_time
    root = sample(data.clip, data.skeleton, times).translation[:, 0]
    assert np.abs(np.diff(root, axis=0)).max() < 2.0  # file units per frame at 30 fps


@pytest.mark.parametrize(
    ("script", "needle"),
    [
        ("speed,time\n0,0\n", "s.csv:1: expected a header line starting with 'time'"),
        ("time,speed\n0,fast\n", "s.csv:2: speed: expected a number or true/false"),
        ("time,speed\n0\n", "s.csv:2: expected 2 values, got 1"),
        ("time,speed\n1,0\n0,1\n", "s.csv:3: time 0.0 is before the previous row's"),
        ("time,jump\n0,1\n", "s.csv:1: unknown parameter 'jump'"),
    ],
)
def test_bad_scripts_are_one_line_errors(tmp_path: Path, script: str, needle: str) -> None:
    done = run_cli(
        "machine",
        str(LADDER),
        "--script",
        str(write(tmp_path, "s.csv", script)),
        "-o",
        str(tmp_path / "m.glb"),
    )
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and needle in done.stderr, done.stderr
    assert not (tmp_path / "m.glb").exists()


def test_missing_machine_and_bad_output(tmp_path: Path) -> None:
    script = str(write(tmp_path, "s.csv", SCRIPT))
    missing = run_cli("machine", str(tmp_path / "no.toml"), "--script", script, "-o", "x.glb")
    assert missing.returncode == 1 and "no.toml: no such file" in missing.stderr
    bad = run_cli("machine", str(LADDER), "--script", script, "-o", str(tmp_path / "x.fbx"))
    assert bad.returncode == 1 and "expected a .glb, .gltf or .bvh output" in bad.stderr


def test_emotion_column_styles_the_machine_over_time(tmp_path: Path) -> None:
    from armatura.skeleton import local_to_model

    script = write(tmp_path, "s.csv", "time,speed,sad\n0,1.4,0\n2,1.4,1\n4,1.4,1\n")
    out, _ = run_machine(LADDER, script, tmp_path / "m.bvh", fps=30)
    data = bvh.read(out)
    times = np.arange(data.frame_count) * data.frame_time
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))[..., :3, 3]
    head = world[:, data.skeleton.index("Head"), 1] - world[:, data.skeleton.index("Hips"), 1]
    neutral, sad = head[(times > 0.5) & (times < 1.9)].mean(), head[times > 2.5].mean()
    assert sad < neutral - 0.01  # a sad head hangs lower relative to the hips
    bad = write(tmp_path, "b.csv", "time,sad,afraid\n0,0.8,0.5\n")
    with pytest.raises(ParseError, match="sum to more than 1"):
        run_machine(LADDER, bad, tmp_path / "x.bvh")
