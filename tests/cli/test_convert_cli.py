"""``armatura convert``: what it prints, the files it writes, and its errors (one line, exit 1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armatura.cli.main import main
from armatura.io import bvh
from armatura.io.gltf.reader import read
from assets import TEST_DATA
from cli_run import run_cli

ROOT = Path(__file__).resolve().parents[2]
SHARED = TEST_DATA
WALK = SHARED / "bvh" / "cmu_131_01_start_walk_stop.bvh"
FOX = SHARED / "gltf" / "Fox" / "Fox.glb"


def convert(*args: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run ``armatura convert ARGS`` in this process: ``(exit code, stdout, stderr)``."""
    code = 0
    try:
        main(["convert", *args])
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_bvh_to_glb_states_units_joints_body_and_clip(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = convert(str(WALK), str(tmp_path / "walk.glb"), capsys=capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == f"{WALK.name} -> {tmp_path / 'walk.glb'} (BVH -> GLB)"
    assert lines[1] == "units: scale 0.0564444 (CMU units: inches/0.45 -> m; rest height 24.27)"
    assert lines[2] == "joints: 38 (7 End Sites)"
    assert lines[3].startswith("body: generated capsules, 1350 vertices")
    assert lines[4] == "clip 'cmu_131_01_start_walk_stop': 8.27497 s, 994 frames"
    assert lines[5] == "dropped: nothing"
    assert read(tmp_path / "walk.glb").skins[0].joints.size == 38


def test_scale_and_no_body(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "walk.gltf"
    code, out, err = convert(str(WALK), str(target), "--scale", "0.01", "--no-body", capsys=capsys)
    assert code == 0, err
    assert "units: scale 0.01 (--scale)" in out and "body:" not in out
    asset = read(target)
    assert not asset.meshes and asset.node_count == 38


def test_glb_to_bvh_with_clip_fps_and_drops(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "fox.bvh"
    code, out, err = convert(
        str(FOX), str(target), "--clip", "Run", "--fps", "30", "--from", "nodes", capsys=capsys
    )
    assert code == 0, err
    assert "units: scale 1 (glTF meters -> BVH meters)" in out
    assert "clip 'Run'" in out and "note: clips not written (BVH holds one; --clip picks)" in out
    assert "note: meshes, skin weights and morph targets not carried" in out
    data = bvh.read(target)
    assert len(data.skeleton) == 26 and np.isclose(1.0 / data.frame_time, 30.0)


def test_bvh_round_trip_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert convert(str(WALK), str(tmp_path / "w.glb"), capsys=capsys)[0] == 0
    code, out, err = convert(str(tmp_path / "w.glb"), str(tmp_path / "w.bvh"), capsys=capsys)
    assert code == 0, err
    assert "joints: 38 (7 End Sites)" in out
    assert bvh.read(tmp_path / "w.bvh").frame_count == 994


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.bvh", "x.glb"], "no such file"),
        (["WALK", "x.obj"], "unsupported file type '.obj'"),
        (["WALK", "x.glb", "--scale", "-2"], "--scale: expected a positive finite number"),
        (["WALK", "x.glb", "--clip", "run"], "--clip: no clip 'run'"),
        (["FOX", "x.bvh", "--from", "bones"], "--from: expected skin or nodes"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    paths = {"WALK": str(WALK), "FOX": str(FOX)}
    argv = [
        paths.get(a, str(tmp_path / a) if a.endswith((".bvh", ".glb", ".obj")) else a) for a in args
    ]
    code, out, err = convert(*argv, capsys=capsys)
    assert code == 1 and out == ""
    assert err.startswith("armatura: error: ") and err.count("\n") == 1 and message in err


def test_runs_as_a_command(tmp_path: Path) -> None:
    done = run_cli("convert", str(WALK), str(tmp_path / "w.glb"))
    assert done.returncode == 0, done.stderr
    assert "scale 0.0564444" in done.stdout and (tmp_path / "w.glb").exists()
