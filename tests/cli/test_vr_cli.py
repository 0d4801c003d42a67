"""``armatura vr trace | solve | eval`` on the real CMU captures; outputs read back
independently (csv, the BVH ground truth, the Khronos validator)."""

from __future__ import annotations

import csv
import json
import re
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


def _figures(path: Path, scale: float) -> dict[str, float]:
    """The baseline's MPJPE (the first pose carried by the head) and the capture's largest
    per-frame joint step, straight from the BVH's forward kinematics (no armatura.vr)."""
    names, truth = _truth(path, scale)
    joints = [j for j, n in enumerate(names) if not n.endswith("_End")]
    legs = [names.index(f"{side}{part}") for side in ("Left", "Right")
            for part in ("Hip", "Knee", "Ankle", "Toe")]  # fmt: skip
    head = names.index("Head")
    carried = truth[:1] + (truth[:, head] - truth[0, head])[:, None]
    error = np.linalg.norm(carried - truth, axis=-1)
    steps = np.linalg.norm(np.diff(truth[:, joints], axis=0), axis=-1)
    return {
        "mpjpe_cm": 100 * float(error[:, joints].mean()),
        "legs_mpjpe_cm": 100 * float(error[:, legs].mean()),
        "truth_max_step_cm": 100 * float(steps.max()),
    }


@pytest.fixture(scope="module")
def walk_json() -> dict[str, Any]:
    done = run_cli("vr", "eval", str(WALK), "--json", "--scale", str(CMU_TO_METERS))
    assert done.returncode == 0, done.stderr
    got: dict[str, Any] = json.loads(done.stdout)
    return got


def test_eval_json_beside_the_baseline_on_the_walk(walk_json: dict[str, Any]) -> None:
    got = walk_json
    keys = ("frames", "mpjpe_cm", "upper_mpjpe_cm", "lower_mpjpe_cm", "legs_mpjpe_cm",
            "pelvis_mpjpe_cm", "rotation_error_deg", "hand_error_mm", "jitter_ratio",
            "max_step_cm", "truth_max_step_cm", "jumps", "below_floor_cm", "stance_width_cm",
            "truth_stance_width_cm", "knee_flexion_deg", "truth_knee_flexion_deg",
            "spine_tilt_deg", "truth_spine_tilt_deg", "avatar_frames_per_s")  # fmt: skip
    base = got["baseline"]
    for key in keys:
        assert key in got and key in base, key
    assert "baseline" not in base
    assert got["frames"] == base["frames"] == 994 and got["finite"] is True
    want = _figures(WALK, CMU_TO_METERS)
    assert base["mpjpe_cm"] == pytest.approx(want["mpjpe_cm"], abs=1e-4)
    assert base["legs_mpjpe_cm"] == pytest.approx(want["legs_mpjpe_cm"], abs=1e-4)
    assert got["truth_max_step_cm"] == pytest.approx(want["truth_max_step_cm"], abs=1e-4)
    assert base["truth_max_step_cm"] == got["truth_max_step_cm"]
    # the targets the solver meets today (docs/vr.md has every figure)
    assert got["hand_error_mm"] < 1.0 < base["hand_error_mm"]
    assert got["upper_mpjpe_cm"] < 5.0 < base["upper_mpjpe_cm"]
    assert got["mpjpe_cm"] < base["mpjpe_cm"]


def test_eval_table_is_the_json(walk_json: dict[str, Any]) -> None:
    done = run_cli("vr", "eval", str(WALK), "--scale", str(CMU_TO_METERS))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[1].split() == ["figure", "solve", "baseline", "capture"]
    rows = {}
    for line in lines[2:]:
        match = re.fullmatch(r"(\S.*?)\s{2,}(-?[\d.]+(?:\s+-?[\d.]+)*)", line)
        if match:
            rows[match.group(1)] = [float(v) for v in match.group(2).split()]
    got, base = walk_json, walk_json["baseline"]
    checks = {
        "MPJPE, all joints (cm)": ("mpjpe_cm", None),
        "MPJPE, legs (cm)": ("legs_mpjpe_cm", None),
        "MPJPE, pelvis (cm)": ("pelvis_mpjpe_cm", None),
        "hand error (mm)": ("hand_error_mm", None),
        "largest joint step (cm/frame)": ("max_step_cm", "truth_max_step_cm"),
        "jumps (> capture's step + 5 cm)": ("jumps", None),
        "stance width (cm)": ("stance_width_cm", "truth_stance_width_cm"),
        "knee flexion (deg)": ("knee_flexion_deg", "truth_knee_flexion_deg"),
        "spine tilt (deg)": ("spine_tilt_deg", "truth_spine_tilt_deg"),
    }
    assert len(rows) == 17
    for label, (key, truth) in checks.items():
        row = rows[label]
        assert row[0] == pytest.approx(got[key], abs=0.006), label
        assert row[1] == pytest.approx(base[key], abs=0.006), label
        if truth is not None:
            assert len(row) == 3 and row[2] == pytest.approx(got[truth], abs=0.006), label
    assert rows["jumps (> capture's step + 5 cm)"][2] == 0
    assert "avatar-frames/s" in done.stdout and "baseline: the capture's first pose" in done.stdout


def test_eval_with_dropout_stays_finite() -> None:
    done = run_cli("vr", "eval", str(WALK), "--json", "--dropout", "0.2", "--seed", "3")
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["finite"] is True and got["dropped_share"] == pytest.approx(0.2, abs=0.02)
    print(f"\nwalk, 20% dropout: jumps {got['jumps']}, largest step {got['max_step_cm']} cm "
          f"(capture {got['truth_max_step_cm']})")  # fmt: skip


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
