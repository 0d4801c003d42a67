"""``armatura blend`` and ``armatura gait``: real files out, checked by re-reading them and by
the Khronos validator."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from armatura.anim import sample
from armatura.io import bvh
from armatura.skeleton import local_to_model
from assets import TEST_DATA
from cli_run import run_cli

DATA = TEST_DATA / "bvh"
WALK = DATA / "cmu_131_01_start_walk_stop.bvh"
HOP = DATA / "cmu_131_03_start_hop_stop.bvh"
BOXING = DATA / "Boxing_Toes.bvh"


def world(path: Path, times: np.ndarray) -> np.ndarray:
    data = bvh.read(path)
    return local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))[..., :3, 3]


def test_blend_weight_zero_is_the_first_take(tmp_path: Path) -> None:
    out = tmp_path / "b.bvh"
    done = run_cli("blend", str(WALK), str(HOP), "--weight", "0", "-o", str(out), "--fps", "30")
    assert done.returncode == 0, done.stderr
    got = bvh.read(out)
    times = np.arange(got.frame_count) * got.frame_time
    np.testing.assert_allclose(world(out, times), world(WALK, times), atol=2e-5)


def test_blend_halfway_between_two_takes(tmp_path: Path) -> None:
    out = tmp_path / "b.bvh"
    done = run_cli("blend", str(WALK), str(WALK), "--weight", "0.5", "-o", str(out))
    assert done.returncode == 0, done.stderr
    times = np.array([0.0, 1.0, 4.0])
    np.testing.assert_allclose(world(out, times), world(WALK, times), atol=2e-5)


def test_blend_to_glb_passes_the_validator(tmp_path: Path, gltf_validator: Any) -> None:
    out = tmp_path / "b.glb"
    done = run_cli("blend", str(WALK), str(HOP), "--weight", "0.3", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "units: scale 0.0564444" in done.stdout
    report = gltf_validator.reports([out])[out]
    assert gltf_validator.problems(report) == []


def test_blend_different_skeletons_is_one_line_error(tmp_path: Path) -> None:
    done = run_cli(
        "blend", str(WALK), str(BOXING), "--weight", "0.3", "-o", str(tmp_path / "x.glb")
    )
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("armatura: error: ") and "joint tree differs" in last
    assert "Traceback" not in done.stderr and not (tmp_path / "x.glb").exists()


def test_gait_travels_at_the_requested_speed(tmp_path: Path, gltf_validator: Any) -> None:
    out, preview = tmp_path / "walk.glb", tmp_path / "walk.gif"
    done = run_cli(
        "gait",
        "--speed",
        "1.4",
        "--emotion",
        "sad:0.7",
        "--duration",
        "3",
        "-o",
        str(out),
        "--preview",
        str(preview),
    )
    assert done.returncode == 0, done.stderr
    travelled = float(re.search(r"root travelled ([0-9.]+) m", done.stdout).group(1))  # type: ignore[union-attr]
    assert abs(travelled - 1.4 * 3) <= 0.01 * 1.4 * 3
    assert gltf_validator.problems(gltf_validator.reports([out])[out]) == []
    assert preview.stat().st_size > 0


def test_gait_in_place_and_bad_emotion(tmp_path: Path) -> None:
    done = run_cli("gait", "--in-place", "--duration", "2", "-o", str(tmp_path / "w.glb"))
    assert done.returncode == 0, done.stderr
    travelled = float(re.search(r"root travelled ([0-9.]+) m", done.stdout).group(1))  # type: ignore[union-attr]
    assert travelled < 0.05
    bad = run_cli("gait", "--emotion", "bored:0.5", "-o", str(tmp_path / "x.glb"))
    assert bad.returncode == 1
    assert bad.stderr.startswith("armatura: error: --emotion: unknown emotion 'bored'")
