"""``armatura reduce``: run as a user runs it, and its errors through the main wrapper."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from armatura.anim import sample
from armatura.cli import reduce as reduce_command
from armatura.cli.main import main
from armatura.io import bvh, clip_json
from armatura.skeleton import local_to_model
from assets import TEST_DATA
from cli_run import run_cli as run

ROOT = Path(__file__).resolve().parents[2]
WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
SCALE = "0.056444"


def joint_positions(path: Path, clip: object | None = None, scale: float = 1.0) -> np.ndarray:
    data = bvh.read(path, scale=scale)
    times = np.arange(data.frame_count) * data.frame_time
    return local_to_model(data.skeleton, sample(clip or data.clip, data.skeleton, times))[
        ..., :3, 3
    ]


def test_reduce_to_json_keeps_sparse_keys_within_tolerance(tmp_path: Path) -> None:
    out = tmp_path / "walk.json"
    result = run("reduce", str(WALK), "--tolerance", "0.001", "--scale", SCALE, "-o", str(out))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1
    assert "keys 31808 -> " in lines[0] and "max error" in lines[0] and "x 0.056444" in lines[0]
    assert result.stderr == ""
    skeleton, clip = clip_json.read(out)
    original = bvh.read(WALK, scale=float(SCALE))
    assert skeleton is not None and skeleton.names == original.skeleton.names
    assert sum(c.track.key_count for c in clip.channels) < 31808 / 2
    reduced = joint_positions(WALK, clip, float(SCALE))
    reference = joint_positions(WALK, None, float(SCALE))
    assert np.linalg.norm(reduced - reference, axis=-1).max() <= 1e-3


def test_reduce_to_bvh_resamples_at_the_frame_rate(tmp_path: Path) -> None:
    out = tmp_path / "walk.bvh"
    result = run(
        "reduce", str(WALK), "--tolerance", "0.001", "--scale", SCALE, "-o", str(out),
        "--interpolation", "cubicspline",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "BVH cannot store sparse keys" in result.stdout and "120 fps" in result.stdout
    written = bvh.read(out)  # already in meters
    original = bvh.read(WALK, scale=float(SCALE))
    assert written.frame_count == original.frame_count
    assert written.frame_time == original.frame_time
    error = np.linalg.norm(
        joint_positions(out) - joint_positions(WALK, None, float(SCALE)), axis=-1
    )
    assert error.max() <= 1e-3 + 2e-6  # plus the 6 decimals BVH keeps


def test_file_units_without_scale(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["reduce", str(WALK), "--tolerance", "0.05", "-o", str(tmp_path / "w.json")])
    assert info.value.code == 0
    assert "(file units" in capsys.readouterr().out


@pytest.mark.parametrize("tolerance", ["0", "-0.1", "nan", "inf"])
def test_bad_tolerance(tmp_path: Path, capsys: pytest.CaptureFixture[str], tolerance: str) -> None:
    out = tmp_path / "w.json"
    with pytest.raises(SystemExit) as info:
        main(["reduce", str(WALK), "--tolerance", tolerance, "-o", str(out)])
    assert info.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("armatura: error: --tolerance") and err.count("\n") == 1
    assert not out.exists()


def test_unsupported_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["reduce", str(WALK), "--tolerance", "0.1", "-o", str(tmp_path / "w.gltf")])
    assert info.value.code == 1
    assert "unsupported output type '.gltf'" in capsys.readouterr().err


def test_broken_bvh(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "broken.bvh"
    path.write_text("HIERARCHY\nROOT Hips\n{\n  OFSET 0 0 0\n")
    with pytest.raises(SystemExit) as info:
        main(["reduce", str(path), "--tolerance", "0.1", "-o", str(tmp_path / "w.json")])
    assert info.value.code == 1
    assert f"{path}:4:" in capsys.readouterr().err


def test_not_a_bvh(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "walk.json"
    path.write_text("{}")
    with pytest.raises(SystemExit) as info:
        main(["reduce", str(path), "--tolerance", "0.1", "-o", str(tmp_path / "w.json")])
    assert info.value.code == 1
    assert "expected .bvh" in capsys.readouterr().err


def test_bad_scale(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(
            [
                "reduce",
                str(WALK),
                "--tolerance",
                "1",
                "--scale",
                "-2",
                "-o",
                str(tmp_path / "w.json"),
            ]
        )
    assert info.value.code == 1
    assert "scale" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args",
    [["--tolerance", "0.1", "--interpolation", "step"], ["--tolerance", "x"], []],
    ids=["interpolation", "tolerance_not_a_number", "tolerance_missing"],
)
def test_usage_errors_exit_2(tmp_path: Path, args: list[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["reduce", str(WALK), *args, "-o", str(tmp_path / "w.json")])
    assert info.value.code == 2


def test_progress_bar_shows_after_a_moment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(reduce_command, "_QUIET_S", 0.0)
    terminal = Console(file=io.StringIO(), force_terminal=True)
    progress = reduce_command._LateProgress(terminal)
    progress("decimating", 1, 4)
    progress("verifying", 2, 12)
    assert progress.bar is not None
    bar, _ = progress.bar
    assert bar.tasks[0].description == "verifying" and bar.tasks[0].completed == 2
    progress.close()


def test_no_progress_bar_off_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(reduce_command, "_QUIET_S", 0.0)
    progress = reduce_command._LateProgress(Console(file=io.StringIO(), force_terminal=False))
    progress("decimating", 1, 4)
    assert progress.bar is None


def test_no_progress_bar_for_quick_work() -> None:
    progress = reduce_command._LateProgress()
    progress("decimating", 1, 4)
    assert progress.bar is None
    progress.close()
