"""``armatura curves``, run as a user runs it: a subprocess, exit codes, stdout and stderr."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from PIL import Image

from assets import TEST_DATA
from cli_run import run_cli

ROOT = Path(__file__).resolve().parents[2]
WALK = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return run_cli("curves", *args, cwd=cwd)


def assert_one_line_error(result: subprocess.CompletedProcess[str], *words: str) -> None:
    assert result.returncode == 1, result.stderr
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("armatura: error: ")
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0]


def test_curves_default_output_in_current_directory(tmp_path: Path) -> None:
    result = run(str(WALK), "--joint", "LeftKnee", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout == "wrote cmu_131_01_start_walk_stop_LeftKnee.png\n"
    assert [p.name for p in tmp_path.iterdir()] == ["cmu_131_01_start_walk_stop_LeftKnee.png"]
    with Image.open(tmp_path / "cmu_131_01_start_walk_stop_LeftKnee.png") as image:
        assert (image.format, image.size) == ("PNG", (900, 600))


def test_curves_output_and_time_span(tmp_path: Path) -> None:
    out = tmp_path / "hips.png"
    result = run(
        str(WALK), "--joint", "Hips", "-o", str(out), "--start", "1", "--end", "2.5", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"wrote {out}\n"
    with Image.open(out) as image:
        assert image.format == "PNG"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--joint", "LeftKnees"], ["'LeftKnees' not found", "Hips", "LeftKnee"]),
        (["--joint", "LeftToe_End"], ["End Site", "LeftToe"]),
        (["--joint", "LeftKnee", "-o", "knee.jpg"], [".png", "'.jpg'"]),
        (["--joint", "LeftKnee", "--start", "3", "--end", "2"], ["start < end"]),
    ],
    ids=["unknown joint", "end site", "bad suffix", "empty span"],
)
def test_curves_errors(tmp_path: Path, args: list[str], words: list[str]) -> None:
    assert_one_line_error(run(str(WALK), *args, cwd=tmp_path), *words)
    assert list(tmp_path.iterdir()) == []


def test_curves_missing_file(tmp_path: Path) -> None:
    result = run(str(tmp_path / "nope.bvh"), "--joint", "Hips", cwd=tmp_path)
    assert_one_line_error(result, "nope.bvh", "no such file")


def test_curves_usage_error_exits_2(tmp_path: Path) -> None:
    result = run(str(WALK), cwd=tmp_path)  # --joint is required
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
