"""``armatura ragdoll``: the fall as GLB (Khronos validator) and BVH, the MJCF export loaded back
into MuJoCo, the push, and the one-line errors."""

from __future__ import annotations

import math
import shutil
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from armatura.anim import sample  # noqa: E402
from armatura.app.ragdoll import parse_hit, parse_push, run_ragdoll  # noqa: E402
from armatura.app.units import read_bvh_in_meters  # noqa: E402
from armatura.errors import ValidationError  # noqa: E402
from armatura.io import bvh, gltf  # noqa: E402
from armatura.physics import ragdoll_from_skeleton  # noqa: E402
from armatura.skeleton import local_to_model  # noqa: E402
from assets import TEST_DATA  # noqa: E402
from cli_run import run_cli  # noqa: E402

HOP = TEST_DATA / "bvh" / "cmu_131_03_start_hop_stop.bvh"


def _hop(tmp_path: Path) -> Path:
    shutil.copy(HOP, tmp_path / "hop.bvh")
    return tmp_path / "hop.bvh"


def test_glb_passes_the_validator_and_bvh_reads_back(tmp_path: Path, gltf_validator: Any) -> None:
    hop = _hop(tmp_path)
    out = tmp_path / "fall.glb"
    report = run_ragdoll(hop, at=2.0, duration=1.0, output=out)
    assert report.written == (out,)
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    asset = gltf.read(out)
    assert asset.clips and math.isclose(asset.clips[0].end, 1.0, abs_tol=1e-3)
    back = tmp_path / "fall.bvh"
    run_ragdoll(hop, at=2.0, duration=1.0, output=back)
    data = bvh.read(back)
    assert data.frame_time == pytest.approx(1 / 120, rel=1e-3)
    assert len(data.skeleton) == len(read_bvh_in_meters(hop)[0].skeleton)


def test_blender_imports_the_fall_where_armatura_reads_it(tmp_path: Path, blender: Any) -> None:
    """Blender's glTF importer shows the baked fall: every joint where armatura's reading of
    the same file puts it (Blender frame = time x 30 fps; Blender's axes are Z up)."""
    out = tmp_path / "fall.glb"
    run_ragdoll(_hop(tmp_path), at=2.0, duration=1.0, output=out)
    asset = gltf.read(out)
    clip, skeleton = asset.clips[0], asset.skeleton
    times = np.array([0.0, 0.25, 0.5, 1.0]).astype(np.float32).astype(np.float64)
    frames = [float(t) * 30 for t in times]
    got = blender.import_gltf([{"path": str(out), "fps": 30, "frames": frames}], tmp_path)
    heads = got[str(out)]["heads"]
    ours = local_to_model(skeleton, sample(clip, skeleton, times))[..., :3, 3]
    names = [n for n in skeleton.names if n in heads[repr(frames[0])]]
    assert len(names) >= len(skeleton) - 1  # every joint is a bone (the armature may not be)
    index = [skeleton.names.index(n) for n in names]
    theirs = np.array([[heads[repr(f)][n] for n in names] for f in frames])
    ours_z_up = np.stack([ours[..., 0], -ours[..., 2], ours[..., 1]], axis=-1)[:, index]
    assert np.abs(theirs - ours_z_up).max() < 1e-4
    assert np.ptp(theirs[:, :, 2]).max() > 0.05  # and it does fall


def test_mjcf_loads_back_with_the_same_bodies_and_joints(tmp_path: Path) -> None:
    hop = _hop(tmp_path)
    report = run_ragdoll(hop, export=tmp_path / "ragdoll.xml")
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "ragdoll.xml"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = ragdoll_from_skeleton(read_bvh_in_meters(hop)[0].skeleton)
    assert model.nbody == spec.body_count + 1  # and the world
    assert model.njnt == report.joints == spec.hinge_body.size + 1 + spec.joint_type.count("ball")
    assert model.opt.gravity[1] == pytest.approx(-9.81) and model.opt.gravity[2] == 0
    assert [model.body(b + 1).name for b in range(spec.body_count)] == list(spec.body_names)


def test_push_moves_the_fall_its_way(tmp_path: Path) -> None:
    hop = _hop(tmp_path)
    plain, pushed = tmp_path / "plain.bvh", tmp_path / "pushed.bvh"
    run_ragdoll(hop, at=2.0, duration=1.0, output=plain)
    run_ragdoll(hop, at=2.0, duration=1.0, output=pushed, pushes=["Chest2:0,0,-600@0"])
    ends = []
    for path in (plain, pushed):
        data = bvh.read(path)
        p = local_to_model(data.skeleton, sample(data.clip, data.skeleton, np.array([1.0])))
        ends.append(p[0, data.skeleton.index("Chest2"), :3, 3])
    assert ends[1][2] < ends[0][2] - 0.1  # shoved towards -Z by 60 N s


def test_parse_push() -> None:
    skeleton = read_bvh_in_meters(HOP)[0].skeleton
    assert parse_push("LeftWrist:0,1.5,-2@0.25", skeleton) == ("LeftWrist", (0, 1.5, -2), 0.25)
    for bad, message in (
        ("Nope:0,0,1@0", "no joint 'Nope'"),
        ("LeftWrist:0,0@0", "three force components"),
        ("LeftWrist:nan,0,0@0", "finite"),
        ("LeftWrist:0,0,0@-1", ">= 0"),
        ("LeftWrist", "JOINT:FX,FY,FZ@TIME"),
    ):
        with pytest.raises(ValidationError, match=message):
            parse_push(bad, skeleton)


def test_cli_ragdoll_prints_and_errors(tmp_path: Path) -> None:
    hop = _hop(tmp_path)
    done = run_cli("ragdoll", str(hop), "--at", "2", "--duration", "0.5", "-o", "f.bvh",
                   cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "ragdoll: 19 bodies, 37 joints" in done.stdout and "wrote f.bvh" in done.stdout
    for args, message in (
        (["--at", "2", "--push", "Nope:0,0,1@0", "-o", "x.glb"], "no joint 'Nope'"),
        (["--at", "nan", "-o", "x.glb"], "--at: expected a finite time"),
        (["-o", "x.glb"], "--at: expected --at T"),
        (["--at", "99", "-o", "x.glb"], "within the clip"),
    ):
        done = run_cli("ragdoll", str(hop), *args, cwd=tmp_path)
        assert done.returncode == 1
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], done.stderr
        assert not (tmp_path / "x.glb").exists()


def test_a_start_inside_the_floor_is_lifted_with_a_note(tmp_path: Path) -> None:
    hop = _hop(tmp_path)
    sunk = tmp_path / "sunk.bvh"
    text = hop.read_text().splitlines()
    start = text.index("MOTION") + 3
    for k in range(start, len(text)):  # every frame 10 cm (1.77 CMU units) lower
        values = text[k].split()
        values[1] = f"{float(values[1]) - 1.77:.4f}"
        text[k] = " ".join(values)
    sunk.write_text("\n".join(text) + "\n")
    done = run_cli("ragdoll", "sunk.bvh", "--at", "2", "--duration", "0.3", "-o", "f.glb",
                   cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "cm into the floor: lifted" in done.stdout


def test_gltf_in_and_a_rig_it_cannot_read(tmp_path: Path) -> None:
    hop = _hop(tmp_path)
    first = tmp_path / "fall.glb"
    run_ragdoll(hop, at=2.0, duration=0.5, output=first)
    again = run_ragdoll(first, at=0.5, duration=0.5, output=tmp_path / "again.glb")
    assert again.bodies == 19 and again.lowest is not None and again.lowest > -0.01
    shutil.copy(TEST_DATA / "gltf" / "Fox" / "Fox.glb", tmp_path / "Fox.glb")
    done = run_cli("ragdoll", "Fox.glb", "--at", "0", "-o", "x.glb", cwd=tmp_path)
    assert done.returncode == 1
    assert "cannot rig this skeleton as a humanoid" in done.stderr.strip().splitlines()[0]
    assert not (tmp_path / "x.glb").exists()


WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"


def test_active_follows_the_walk_and_a_hit_knocks_the_arm(tmp_path: Path) -> None:
    shutil.copy(WALK, tmp_path / "walk.bvh")
    done = run_cli("ragdoll", "walk.bvh", "--at", "4", "--duration", "1.5", "--active",
                   "-o", "plain.bvh", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "followed the motion: joints" in done.stdout and "wrote plain.bvh" in done.stdout
    report = run_ragdoll(tmp_path / "walk.bvh", at=4.0, duration=1.5, active=True,
                         hits=["LeftElbow:-5,0,0@0.5"], output=tmp_path / "hit.bvh")  # fmt: skip
    assert report.joint_error is not None and report.root_error is not None
    assert report.root_error < 0.05
    source = read_bvh_in_meters(WALK)[0]
    times = np.arange(0, 1.5, 1 / 60)
    ends = {}
    for name in ("plain", "hit"):
        data = bvh.read(tmp_path / f"{name}.bvh")
        model = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))
        ends[name] = model[:, data.skeleton.index("LeftWrist"), :3, 3]
        want = local_to_model(source.skeleton, sample(source.clip, source.skeleton, 4.0 + times))
        assert np.linalg.norm(model[:, 0, :3, 3] - want[:, 0, :3, 3], axis=-1).max() < 0.05
    off = np.linalg.norm(ends["hit"] - ends["plain"], axis=-1)
    assert off[times < 0.49].max() < 1e-4 and off[(times > 0.5) & (times < 0.7)].max() > 0.05


def test_hit_errors(tmp_path: Path) -> None:
    walk = shutil.copy(WALK, tmp_path / "walk.bvh")
    skeleton = read_bvh_in_meters(WALK)[0].skeleton
    assert parse_hit("LeftElbow:0,0,5@1", skeleton) == ("LeftElbow", (0, 0, 5), 1.0)
    done = run_cli("ragdoll", "walk.bvh", "--at", "4", "--hit", "LeftElbow:0,0,5@0", "-o",
                   "x.glb", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--hit: needs --active" in lines[0], done.stderr
    for hits, duration, message in (
        (["LeftElbow:0,5@0"], 1.0, "three impulse components"),
        (["Tail:0,0,5@0"], 1.0, "no joint 'Tail'"),
        (["LeftElbow:0,0,5@2"], 0.5, "within the 0.5 s"),
    ):
        with pytest.raises(ValidationError, match=message):
            run_ragdoll(walk, at=4.0, duration=duration, active=True, hits=hits,
                        output=tmp_path / "x.glb")  # fmt: skip
    assert not (tmp_path / "x.glb").exists()
