"""``convert --up`` / ``--bvh-positions`` and ``info`` on Z-up and offset BVH files, by the CLI.

The Z-up file is a CMU capture written with Blender's axes (scipy's +90 degree turn about X,
as Blender's own exporter stands a figure along +Z); Blender itself is in
tests/io/test_blender_rigify.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.anim import sample
from armatura.io import bvh, gltf
from armatura.skeleton import local_to_model
from assets import TEST_DATA
from cli_run import run_cli

CMU = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
CMU_TO_METERS = (1.0 / 0.45) * 2.54 / 100.0


def _z_up_text(path: Path) -> str:
    """The CMU file with every OFFSET and the root's positions turned y -> z (its rotation
    channels, about the turned axes, are renamed: Yrotation -> Zrotation, Zrotation -> -Y)."""
    turn = Rotation.from_euler("x", 90, degrees=True)
    out: list[str] = []
    lines = path.read_text().splitlines()
    motion = next(i for i, line in enumerate(lines) if line.strip() == "MOTION")
    for line in lines[:motion]:
        words = line.split()
        if words and words[0] == "OFFSET":
            x, y, z = turn.apply([float(w) for w in words[1:4]])
            line = line[: line.index("OFFSET")] + f"OFFSET {x:.6f} {y:.6f} {z:.6f}"
        out.append(line)
    out += lines[motion : motion + 3]
    data = bvh.read(path)
    times = np.arange(data.frame_count) * data.frame_time
    pose = sample(data.clip, data.skeleton, times)
    rows = []
    for k in range(data.frame_count):
        values = []
        for j, chans in enumerate(data.channels):
            if not chans:
                continue
            r = turn * Rotation.from_quat(pose.rotation[k, j]) * turn.inv()
            if chans[0].endswith("position"):
                values += list(turn.apply(pose.translation[k, j]))
            values += list(np.degrees(r.as_euler("ZYX")))
        rows.append(" ".join(f"{v:.6f}" for v in values))
    header = []
    for line in out:
        if "CHANNELS" in line:
            pad = line[: line.index("CHANNELS")]
            if "Xposition" in line:
                line = (
                    pad + "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
                )
            elif line.split()[1] != "0":
                line = pad + "CHANNELS 3 Zrotation Yrotation Xrotation"
        header.append(line)
    return "\n".join(header + rows) + "\n"


@pytest.fixture(scope="module")
def z_up(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("axes") / "walk_zup.bvh"
    path.write_text(_z_up_text(CMU))
    return path


def _glb_positions(path: Path) -> np.ndarray:
    asset = gltf.read(path)
    clip = asset.clips[0]
    times = np.linspace(0.0, clip.duration, 9)
    model = local_to_model(asset.skeleton, sample(clip, asset.skeleton, times))
    joints = len(bvh.read(CMU).skeleton)  # node j is BVH joint j (a body node follows)
    return model[:, :joints, :3, 3], times


def test_convert_turns_a_z_up_bvh_upright(z_up: Path, tmp_path: Path) -> None:
    out = tmp_path / "walk.glb"
    done = run_cli("convert", str(z_up), str(out))
    assert done.returncode == 0, done.stderr
    assert "note: walk_zup.bvh: Z-up (the rest pose stands along Z): turned to +Y up" in done.stdout
    assert "CMU units" in done.stdout  # the unit rule saw the height along Z
    got, times = _glb_positions(out)
    data = bvh.read(CMU)
    want = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))[..., :3, 3]
    np.testing.assert_allclose(got, want * CMU_TO_METERS, atol=2e-5)


def test_up_names_the_file_axis(z_up: Path, tmp_path: Path) -> None:
    explicit = run_cli("convert", str(z_up), str(tmp_path / "z.glb"), "--up", "z")
    assert explicit.returncode == 0, explicit.stderr
    assert "Z-up (--up z): turned to +Y up" in explicit.stdout
    kept = run_cli("convert", str(z_up), str(tmp_path / "y.glb"), "--up", "y", "--scale", "0.05")
    assert kept.returncode == 0, kept.stderr
    assert "Z-up" not in kept.stdout
    got, _ = _glb_positions(tmp_path / "y.glb")
    head = bvh.read(CMU).skeleton.names.index("Head")
    above = got[0, head] - got[0, 0]  # head relative to the hips: still along Z, as asked
    assert above[2] > 0.3 and abs(above[1]) < 0.1, above


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--up", "x"], "armatura: error: --up: expected 'y' or 'z', got 'x'\n"),
        (["--bvh-positions", "sum"], "armatura: error: --bvh-positions: reading BVH expects"),
    ],
)
def test_bad_axis_options_are_one_line(
    z_up: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "bad.glb"
    done = run_cli("convert", str(z_up), str(out), *args)
    assert done.returncode == 1
    assert done.stderr.startswith(message) and done.stderr.count("\n") == 1, done.stderr
    assert not out.exists()


def test_up_and_positions_do_not_apply_to_gltf_input(tmp_path: Path) -> None:
    fox = TEST_DATA / "gltf" / "Fox" / "Fox.glb"
    done = run_cli("convert", str(fox), str(tmp_path / "f.gltf"), "--up", "z")
    assert done.returncode == 1 and "--up: applies to BVH input only" in done.stderr
    done = run_cli("convert", str(fox), str(tmp_path / "f.gltf"), "--bvh-positions", "add")
    assert done.returncode == 1 and "--bvh-positions: applies to BVH" in done.stderr


def test_info_measures_a_z_up_file_along_z(z_up: Path) -> None:
    done = run_cli("info", str(z_up))
    assert done.returncode == 0, done.stderr
    flat = run_cli("info", str(CMU))
    height = float(flat.stdout.split("rest height ")[1].split()[0])
    assert f"rest height {height:.4g} along Z (Z-up" in done.stdout
    assert "CMU units" in done.stdout


OFFSET_ROOT = """HIERARCHY
ROOT hips
{
 OFFSET 0 90 0
 CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
 JOINT head
 {
  OFFSET 0 60 0
  CHANNELS 3 Zrotation Xrotation Yrotation
  End Site
  {
   OFFSET 0 20 0
  }
 }
}
MOTION
Frames: 2
Frame Time: 0.5
5 90 0 0 0 0 0 0 0
5 95 0 0 0 0 0 0 0
"""


def test_bvh_positions_picks_the_reading(tmp_path: Path) -> None:
    """Blender's importer puts the hips at the position channels (y 90); three.js adds the
    OFFSET (y 180)."""
    src = tmp_path / "offset.bvh"
    src.write_text(OFFSET_ROOT)
    heights = {}
    for mode in ("replace", "add"):
        out = tmp_path / f"{mode}.glb"
        done = run_cli("convert", str(src), str(out), "--bvh-positions", mode, "--scale", "0.01")
        assert done.returncode == 0, done.stderr
        asset = gltf.read(out)
        pose = sample(asset.clips[0], asset.skeleton, [0.0])
        heights[mode] = local_to_model(asset.skeleton, pose)[0, 0, 1, 3]
    assert heights["replace"] == pytest.approx(0.90)
    assert heights["add"] == pytest.approx(1.80)
