"""``armatura retarget`` from the command line: the CMU walk onto the Boxing_Toes skeleton, onto
the anonymous body and onto Blender's Rigify human, the results imported back by Blender's own
glTF and BVH importers (where Blender runs) and checked by the Khronos validator; errors."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armatura.anim import sample
from armatura.app.units import CMU_TO_METERS
from armatura.io import bvh
from armatura.io.gltf.reader import read as read_gltf
from armatura.motion.skating import foot_skating
from armatura.skeleton.fk import model_positions
from cli_run import run_cli

DATA = Path(__file__).parents[1] / "data" / "bvh"
WALK = DATA / "cmu_131_01_start_walk_stop.bvh"
BOXING = DATA / "Boxing_Toes.bvh"
FPS = 30


def _figures(stdout: str) -> tuple[float, float, float]:
    """(source skating, target skating, round trip) as the command prints them."""
    skating = re.search(r"source ([\d.]+), target ([\d.]+)", stdout)
    trip = re.search(r"height\^2 = ([\d.eE+-]+)", stdout)
    assert skating and trip, stdout
    return float(skating.group(1)), float(skating.group(2)), float(trip.group(1))


def test_walk_onto_boxing_bvh(tmp_path: Path) -> None:
    out = tmp_path / "walk_box.bvh"
    done = run_cli("retarget", str(WALK), "--to", str(BOXING), "-o", str(out))
    assert done.returncode == 0, done.stderr
    source, target, trip = _figures(done.stdout)
    assert target <= source and trip < 1e-3
    data = bvh.read(out)
    assert data.skeleton.names == bvh.read(BOXING).skeleton.names
    assert data.frame_count == bvh.read(WALK).frame_count


def test_walk_onto_the_anonymous_body(tmp_path: Path, gltf_validator: Any) -> None:
    out = tmp_path / "anon.glb"
    done = run_cli("retarget", str(WALK), "--anonymous", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "gait kept" in done.stdout and "cadence 1.000" in done.stdout
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    asset = read_gltf(out)
    assert "LeftUpperLeg" in asset.skeleton.names and asset.meshes  # a body to see


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((), "give --to"),
        (("--to", str(BOXING), "--anonymous"), "give --to"),
        (("--anonymous", "--map", "roles.toml"), "anonymous body has its own"),
    ],
)
def test_retarget_errors(tmp_path: Path, args: tuple[str, ...], message: str) -> None:
    out = tmp_path / "x.glb"
    done = run_cli("retarget", str(WALK), *args, "-o", str(out))
    assert done.returncode == 1
    assert message in done.stderr and done.stderr.count("\n") == 1
    assert not out.exists()


def test_retarget_bad_output_suffix(tmp_path: Path) -> None:
    done = run_cli("retarget", str(WALK), "--to", str(BOXING), "-o", str(tmp_path / "x.txt"))
    assert done.returncode == 1 and ".txt" in done.stderr
    assert list(tmp_path.iterdir()) == []


def _file_axes(p: np.ndarray) -> np.ndarray:
    """Blender's import frame back to the file's: file (x, y, z) = Blender (x, z, -y)."""
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def test_walk_onto_blenders_rigify_human_plays_in_blender(
    blender: Any, tmp_path: Path, gltf_validator: Any
) -> None:
    """The walk on Blender's Rigify human (rig.glb, Blender's own export): Blender's glTF
    import of the result puts every role bone where armatura's reading of the file does, the
    figure walks (the hips travel), and the skating measure computed from the toe bones
    Blender shows is no more than the source's."""
    folder = blender.make_rigify(tmp_path)
    out = folder / "walk_rigify.glb"
    done = run_cli("retarget", str(WALK), "--to", "rig.glb", "-o", out.name, cwd=folder)
    assert done.returncode == 0, done.stderr
    source, target, trip = _figures(done.stdout)
    assert target <= source and trip < 1e-3
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    asset = read_gltf(out)
    clip = asset.clips[0]
    times = np.arange(int(clip.end * FPS) + 1) / FPS
    frames = [float(t) * FPS for t in times.astype(np.float32)]
    got = blender.import_gltf([{"path": str(out), "fps": FPS, "frames": frames}], tmp_path)
    heads = got[str(out)]["heads"]
    bones = ["spine", "spine.006", "hand.L", "hand.R", "foot.L", "foot.R", "toe.L", "toe.R"]
    theirs = _file_axes(np.array([[heads[repr(f)][b] for b in bones] for f in frames]))
    skeleton = asset.skeleton
    ours = model_positions(skeleton, sample(clip, skeleton, times))
    ours = ours[:, [skeleton.index(b) for b in bones]]
    assert np.abs(theirs - ours).max() < 1e-4
    assert np.ptp(theirs[:, 0, [0, 2]], axis=0).max() > 1.0  # it walks
    seen = foot_skating(theirs[:, -2:], times, ground="lowest")
    assert seen <= source
    # and back, file to file, onto the CMU skeleton: both ways planted, through float32 glTF
    back = folder / "back.bvh"
    done = run_cli("retarget", out.name, "--to", str(WALK), "-o", back.name, cwd=folder)
    assert done.returncode == 0, done.stderr
    original, returned = bvh.read(WALK, scale=CMU_TO_METERS), bvh.read(back)
    steps = np.arange(original.frame_count) * original.frame_time
    assert returned.frame_count == original.frame_count
    a = model_positions(original.skeleton, sample(original.clip, original.skeleton, steps))
    b = model_positions(returned.skeleton, sample(returned.clip, returned.skeleton, steps))
    height = np.ptp(model_positions(original.skeleton)[:, 1])
    assert np.mean(np.sum((a - b) ** 2, axis=-1)) / height**2 < 1e-3


def test_walk_onto_boxing_plays_in_blender(blender: Any, tmp_path: Path) -> None:
    """Blender's BVH import of the walk on the Boxing_Toes skeleton puts every joint where
    armatura's reading of the file does (file frame k on Blender frame 1 + k), and the
    skating of the toes Blender shows is no more than the source's."""
    out = tmp_path / "walk_box.bvh"
    done = run_cli("retarget", str(WALK), "--to", str(BOXING), "-o", str(out), "--fps", "30")
    assert done.returncode == 0, done.stderr
    source = _figures(done.stdout)[0]
    got = blender.import_bvh([{"path": str(out)}], tmp_path)[str(out)]
    data = bvh.read(out)
    times = np.arange(data.frame_count) * data.frame_time
    names = [n for n in data.skeleton.names if n in got["bones"]]
    assert {"Hips", "LeftToes", "RightToes", "Head"} <= set(names)
    first, last = got["frame_range"]
    assert (first, last - first + 1) == (1, data.frame_count)
    heads = got["heads"]
    theirs = _file_axes(
        np.array([[heads[repr(float(first + k))][n] for n in names] for k in range(times.size)])
    )
    ours = model_positions(data.skeleton, sample(data.clip, data.skeleton, times))
    ours = ours[:, [data.skeleton.index(n) for n in names]]
    assert np.abs(theirs - ours).max() < 1e-4
    toes = [names.index("LeftToes"), names.index("RightToes")]
    assert foot_skating(theirs[:, toes], times, ground="lowest") <= source


def test_retarget_with_a_roles_file(tmp_path: Path) -> None:
    """``--map`` names target roles by hand; a name that is no joint is a one-line error."""
    roles = tmp_path / "roles.toml"
    roles.write_text('[roles]\nhead = "Head"\nleftHand = "LeftWrist"\n')
    out = tmp_path / "walk_box.bvh"
    done = run_cli("retarget", str(WALK), "--to", str(BOXING), "--map", str(roles), "-o", str(out))
    assert done.returncode == 0, done.stderr
    roles.write_text('[roles]\nhead = "Kopf"\n')
    out.unlink()
    done = run_cli("retarget", str(WALK), "--to", str(BOXING), "--map", str(roles), "-o", str(out))
    assert done.returncode == 1 and "Kopf" in done.stderr and not out.exists()
