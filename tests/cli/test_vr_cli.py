"""``armatura vr trace | solve | eval`` on the real CMU captures; outputs read back
independently (csv, the BVH ground truth, the Khronos validator)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armatura.anim import sample
from armatura.io import bvh
from armatura.skeleton import local_to_model
from assets import TEST_DATA
from cli_run import run_cli

DATA = TEST_DATA / "bvh"
WALK = DATA / "cmu_131_01_start_walk_stop.bvh"
CMU_TO_METERS = 0.056444  # CMU's units: inches / 0.45 (their documentation)


def _truth(path: Path, scale: float) -> tuple[list[str], np.ndarray]:
    data = bvh.read(path, scale=scale)
    times = np.arange(data.frame_count) * data.frame_time
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))
    return list(data.skeleton.names), world[:, :, :3, 3]


@pytest.fixture(scope="module")
def traced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("vr") / "walk.csv"
    done = run_cli("vr", "trace", str(WALK), "-o", str(out), "--dropout", "0.2")
    assert done.returncode == 0, done.stderr
    assert "20% of controller samples lost" in done.stdout
    return out


def test_trace_csv_format(traced: Path) -> None:
    with traced.open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "device", "x", "y", "z", "qx", "qy", "qz", "qw", "valid"]
    body = rows[1:]
    assert len(body) == 3 * 994 and {r[1] for r in body} == {"head", "left", "right"}
    valid = {d: [r[9] in ("1", "true") for r in body if r[1] == d] for d in ("left", "right")}
    assert all(r[9] in ("1", "true") for r in body if r[1] == "head")
    for d in ("left", "right"):
        assert np.mean(valid[d]) == pytest.approx(0.8, abs=0.03)
    names, truth = _truth(WALK, CMU_TO_METERS)
    head = np.array([[float(v) for v in r[2:5]] for r in body if r[1] == "head"])
    # the headset sits a few cm from the head joint (DeviceOffsets: 6 cm up, 9 cm forward)
    distance = np.linalg.norm(head - truth[:, names.index("Head")], axis=-1)
    np.testing.assert_allclose(distance, np.hypot(0.06, 0.09), atol=2e-3)


def test_solve_on_the_captures_own_skeleton_puts_the_wrists_on_the_truth(
    traced: Path, tmp_path: Path
) -> None:
    out = tmp_path / "solved.bvh"
    done = run_cli("vr", "solve", str(traced), "--avatar", str(WALK), "--no-smooth",
                   "-o", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    names, truth = _truth(WALK, CMU_TO_METERS)
    got_names, got = _truth(out, 1.0)
    assert got_names == names and got.shape == truth.shape
    with traced.open(newline="") as f:
        rows = list(csv.DictReader(f))
    for side, joint in (("left", "LeftWrist"), ("right", "RightWrist")):
        valid = np.array([r["valid"] in ("1", "true") for r in rows if r["device"] == side])
        error = np.linalg.norm(got[:, names.index(joint)] - truth[:, names.index(joint)], axis=-1)
        # tracked frames, past the 0.3 s blend back after each dropout
        settled = valid & np.convolve(~valid, np.ones(40), "full")[: valid.size].astype(bool) == 0
        assert np.median(error[settled]) < 1e-3
    head = names.index("Head")
    np.testing.assert_allclose(got[:, head], truth[:, head], atol=1e-4)


def test_solve_builtin_avatar_to_glb(traced: Path, tmp_path: Path, gltf_validator: Any) -> None:
    out, preview = tmp_path / "avatar.glb", tmp_path / "avatar.mp4"
    done = run_cli("vr", "solve", str(traced), "-o", str(out), "--preview", str(preview))
    assert done.returncode == 0, done.stderr
    assert "built-in humanoid" in done.stdout
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    import imageio.v3 as iio

    assert len(iio.imread(preview)) == 994 // 4 + 1  # 120 Hz trace shown at 30 fps


def test_eval_json_meets_the_issue_targets_on_the_walk() -> None:
    done = run_cli("vr", "eval", str(WALK), "--json")
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    for key in ("frames", "mpjpe_cm", "upper_mpjpe_cm", "lower_mpjpe_cm", "rotation_error_deg",
                "hand_error_mm", "jitter_ratio", "avatar_frames_per_s"):  # fmt: skip
        assert key in got
    assert got["frames"] == 994 and got["finite"] is True
    assert got["hand_error_mm"] < 1.0
    assert got["upper_mpjpe_cm"] < 5.0
    assert got["mpjpe_cm"] < 10.0
    assert got["jitter_ratio"] < 1.5


def test_eval_with_dropout_stays_finite() -> None:
    done = run_cli("vr", "eval", str(WALK), "--json", "--dropout", "0.2", "--seed", "3")
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["finite"] is True and got["dropped_share"] == pytest.approx(0.2, abs=0.02)
    assert got["max_step_cm"] <= got["truth_max_step_cm"] + 5.0


def test_eval_text_summary() -> None:
    done = run_cli("vr", "eval", str(WALK), "--noise", "0.002")
    assert done.returncode == 0, done.stderr
    assert "MPJPE" in done.stdout and "avatar-frames/s" in done.stdout


def _error(*args: str) -> str:
    done = run_cli("vr", *args)
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert (
        len(lines) == 1
        and lines[0].startswith("armatura: error: ")
        and "Traceback" not in done.stderr
    )
    return lines[0]


def test_vr_errors(tmp_path: Path) -> None:
    broken = tmp_path / "broken.csv"
    broken.write_text(
        "time,device,x,y,z,qx,qy,qz,qw\n0,head,0,1.6,0,0,0,0,1\n0.1,nose,0,1,0,0,0,0,1\n"
    )
    assert "broken.csv:3" in _error("solve", str(broken), "-o", str(tmp_path / "a.glb"))
    assert not (tmp_path / "a.glb").exists()
    assert "expected a .csv or .json" in _error("trace", str(WALK), "-o", str(tmp_path / "t.txt"))
    assert "expected a .bvh" in _error("eval", str(broken))
    assert "missing.bvh" in _error("eval", str(tmp_path / "missing.bvh"))


def test_solve_drives_a_users_gltf_avatar(
    traced: Path, tmp_path: Path, gltf_validator: Any
) -> None:
    avatar, out = tmp_path / "avatar.glb", tmp_path / "driven.glb"
    assert run_cli("gait", "-o", str(avatar), "--duration", "1").returncode == 0
    done = run_cli("vr", "solve", str(traced), "--avatar", str(avatar), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "avatar: avatar.glb" in done.stdout
    from armatura.io.gltf.reader import read

    got = read(out)
    assert len(got.meshes) == 1 and len(got.skins) == 1  # the avatar's own body is kept
    assert got.clips[0].name == "vr" and got.clips[0].duration == pytest.approx(993 / 120, abs=1e-3)
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
