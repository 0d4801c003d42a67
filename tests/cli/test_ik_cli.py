"""``armatura ik`` and ``armatura ik bench``, run as a user runs them (subprocesses)."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from armatura.anim.clip import Clip
from armatura.anim.sample import sample
from armatura.cli.ik import parse_chain, parse_frames, parse_target
from armatura.errors import ValidationError
from armatura.io import bvh, clip_json, gltf
from armatura.skeleton import Skeleton, local_to_model
from assets import TEST_DATA
from cli_run import run_cli as run

ROOT = Path(__file__).resolve().parents[2]
WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
CHAIN = ("LeftShoulder", "LeftElbow", "LeftWrist")  # lhand sits on LeftWrist (zero length)
FRAMES = (0, 10, 20)


def _positions(skeleton: Skeleton, clip: Clip, times: np.ndarray) -> np.ndarray:
    return local_to_model(skeleton, sample(clip, skeleton, times))[..., :3, 3]


@pytest.fixture(scope="module")
def walk() -> bvh.Bvh:
    return bvh.read(WALK)


@pytest.fixture(scope="module")
def target(walk: bvh.Bvh) -> np.ndarray:
    """The wrist at frame 0, moved a tenth of the way toward the shoulder: reachable."""
    names = walk.skeleton.names
    pos = _positions(walk.skeleton, walk.clip, np.zeros(1))[0]
    hand, shoulder = pos[names.index("LeftWrist")], pos[names.index("LeftShoulder")]
    return hand + 0.1 * (shoulder - hand)


def _chain_length(skeleton: Skeleton) -> float:
    lengths = skeleton.bone_lengths()
    return float(sum(lengths[skeleton.names.index(n)] for n in CHAIN[1:]))


def _text(v: np.ndarray) -> str:
    return ",".join(repr(float(x)) for x in v)


def _check_error_line(done: subprocess.CompletedProcess[str], fragment: str) -> None:
    assert done.returncode == 1, (done.stdout, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("armatura: error: "), lines[0]
    assert fragment in lines[0], lines[0]


def test_ik_bench_json_has_every_solver() -> None:
    pytest.importorskip("ikpy")
    done = run("ik", "bench", "--json", "--targets", "50")
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["joints"] == 10 and doc["targets"] == 50
    solvers = [r["solver"] for r in doc["results"]]
    assert solvers == ["fabrik", "ccd", "dls", "ikpy"]
    for row in doc["results"]:
        assert set(row) >= {
            "solver",
            "reached_fraction",
            "max_error",
            "median_iterations",
            "us_per_solve",
        }
        assert 0.0 <= row["reached_fraction"] <= 1.0
        assert math.isfinite(row["max_error"]) and 0.0 <= row["max_error"] < 2.0
        assert 0.0 <= row["median_iterations"] <= 101
        assert 0.0 < row["us_per_solve"] < 1e7
    by_name = {r["solver"]: r for r in doc["results"]}
    # every target is reachable; FABRIK and DLS get (nearly) all of them within tolerance
    assert by_name["fabrik"]["reached_fraction"] >= 0.9
    assert by_name["dls"]["reached_fraction"] >= 0.9
    assert by_name["ikpy"]["reached_fraction"] >= 0.5


def test_ik_bench_table() -> None:
    done = run("ik", "bench", "--targets", "20", "--joints", "4", "--no-ikpy")
    assert done.returncode == 0, done.stderr
    for word in ("fabrik", "ccd", "dls", "4-joint chain", "20 reachable targets"):
        assert word in done.stdout


def test_ik_solve_writes_bvh_with_hand_on_target(
    tmp_path: Path, walk: bvh.Bvh, target: np.ndarray
) -> None:
    out = tmp_path / "reach.bvh"
    frames = ",".join(map(str, FRAMES))
    done = run(
        "ik",
        str(WALK),
        "--chain",
        "LeftShoulder:LeftWrist",
        "--target",
        _text(target),
        "--frames",
        frames,
        "-o",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    rows = [line.split() for line in done.stdout.splitlines() if line.split()[0].isdigit()]
    assert [int(r[0]) for r in rows] == list(FRAMES)
    assert all(r[2] == "yes" for r in rows), done.stdout
    assert "reached 3 of 3 frames" in done.stdout

    back = bvh.read(out)
    assert back.frame_count == walk.frame_count
    assert back.channels == walk.channels
    times = np.arange(walk.frame_count) * walk.frame_time
    after = _positions(back.skeleton, back.clip, times)
    before = _positions(walk.skeleton, walk.clip, times)
    names = walk.skeleton.names
    tolerance = 1e-4 * _chain_length(walk.skeleton)
    hand = names.index("LeftWrist")
    error = np.linalg.norm(after[list(FRAMES), hand] - target, axis=-1)
    assert np.all(error <= tolerance * 1.01 + 1e-6), error
    # the chain's root stays where it was; joints outside the arm never move
    arm = set(walk.skeleton.subtree("LeftElbow"))
    still = [j for j in range(len(names)) if j not in arm]
    np.testing.assert_allclose(after[:, still], before[:, still], atol=1e-4)
    # frames that were not solved are the original motion
    others = [f for f in range(walk.frame_count) if f not in FRAMES]
    np.testing.assert_allclose(after[others], before[others], atol=1e-4)
    assert np.max(np.linalg.norm(after[0, hand] - before[0, hand])) > 10 * tolerance


def test_ik_solve_writes_clip_json(tmp_path: Path, walk: bvh.Bvh, target: np.ndarray) -> None:
    out = tmp_path / "reach.json"
    done = run(
        "ik",
        "solve",
        str(WALK),
        "--chain",
        "LeftShoulder:LeftWrist",
        "--target",
        _text(target),
        "--frames",
        "0",
        "--solver",
        "dls",
        "-o",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    skeleton, clip = clip_json.read(out)
    assert skeleton is not None
    pos = _positions(skeleton, clip, np.zeros(1))[0]
    error = np.linalg.norm(pos[skeleton.names.index("LeftWrist")] - target)
    assert error <= 1e-4 * _chain_length(walk.skeleton) * 1.01


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("--chain", "LeftShoulder:LeftHand", "--target", "1,2,3"), "unknown joint 'LeftHand'"),
        (("--chain", "RightShoulder:LeftWrist", "--target", "1,2,3"), "is not a descendant of"),
        (("--chain", "LeftWrist:LeftShoulder", "--target", "1,2,3"), "is not a descendant of"),
        (("--chain", "LeftShoulder:lhand", "--target", "1,2,3"), "non-zero length"),
        (("--chain", "LeftShoulder", "--target", "1,2,3"), "expected START:END"),
        (("--chain", "LeftShoulder:LeftWrist", "--target", "1,2"), "--target: expected three"),
        (("--chain", "LeftShoulder:LeftWrist", "--target", "a,b,c"), "--target: expected three"),
        (("--chain", "LeftShoulder:LeftWrist", "--target", "nan,0,0"), "--target: expected three"),
        (
            ("--chain", "LeftShoulder:LeftWrist", "--target", "1,2,3", "--frames", "5000"),
            "--frames",
        ),
        (
            ("--chain", "LeftCollar:LeftWrist", "--target", "1,2,3", "--solver", "two_bone"),
            "expected a chain of 3 joints",
        ),
        (("--chain", "LeftShoulder:LeftWrist", "--target", "1,2,3", "-o", "x.gif"), "x.gif"),
    ],
    ids=[
        "unknown-joint",
        "not-descendant",
        "reversed",
        "zero-length-bone",
        "one-joint",
        "two-numbers",
        "not-numbers",
        "nan",
        "frame-range",
        "two-bone-length",
        "output-type",
    ],
)
def test_ik_solve_errors(args: tuple[str, ...], fragment: str, tmp_path: Path) -> None:
    _check_error_line(run("ik", str(WALK), *args, cwd=tmp_path), fragment)


def test_ik_missing_file(tmp_path: Path) -> None:
    done = run("ik", str(tmp_path / "nope.bvh"), "--chain", "a:b", "--target", "1,2,3")
    _check_error_line(done, "nope.bvh")


def test_parse_target() -> None:
    np.testing.assert_array_equal(parse_target(" 1, -2.5 ,3e1"), [1.0, -2.5, 30.0])
    for bad in ("", "1,2,3,4", "inf,0,0", "1;2;3"):
        with pytest.raises(ValidationError, match="--target"):
            parse_target(bad)


def test_parse_frames() -> None:
    np.testing.assert_array_equal(parse_frames("all", 4), [0, 1, 2, 3])
    np.testing.assert_array_equal(parse_frames("3, 1,1", 4), [1, 3])
    for bad in ("-1", "4", "x", ""):
        with pytest.raises(ValidationError, match="--frames"):
            parse_frames(bad, 4)


def test_parse_chain(walk: bvh.Bvh) -> None:
    skeleton = walk.skeleton
    chain = parse_chain("LeftShoulder:LeftWrist", skeleton)
    assert [skeleton.names[j] for j in chain] == list(CHAIN)
    with pytest.raises(ValidationError, match="did you mean 'LeftShoulder'"):
        parse_chain("LeftShouldr:LeftWrist", skeleton)
    with pytest.raises(ValidationError, match="two different joints"):
        parse_chain("lhand:lhand", skeleton)


def test_ik_solve_gltf_to_bvh(tmp_path: Path) -> None:
    """A glTF clip: frame k is the k-th key time; the BVH is the layout `convert` writes."""
    fox = TEST_DATA / "gltf" / "Fox" / "Fox.glb"
    asset = gltf.read(fox)
    skeleton, clip = asset.skeleton, asset.clips[0]
    names = skeleton.names
    pos = _positions(skeleton, clip, np.zeros(1))[0]
    hand, upper = pos[names.index("b_LeftHand_011")], pos[names.index("b_LeftUpperArm_09")]
    goal = hand + 0.1 * (upper - hand)
    out = tmp_path / "fox.bvh"
    done = run(
        "ik",
        str(fox),
        "--chain",
        "b_LeftUpperArm_09:b_LeftHand_011",
        "--target",
        _text(goal),
        "--frames",
        "0,2",
        "-o",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    assert "reached 2 of 2 frames" in done.stdout
    back = bvh.read(out)
    times = np.unique(np.concatenate([c.track.times for c in clip.channels]))
    after = _positions(back.skeleton, back.clip, times[[0, 2]])
    lengths = skeleton.bone_lengths()
    chain_length = sum(lengths[names.index(n)] for n in ("b_LeftForeArm_010", "b_LeftHand_011"))
    error = np.linalg.norm(after[:, back.skeleton.names.index("b_LeftHand_011")] - goal, axis=-1)
    assert np.all(error <= 1e-4 * chain_length * 1.01 + 1e-5), error
