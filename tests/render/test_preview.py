"""Tests for armatura.render.preview: stick-figure frames, GIF/MP4 writing, validation."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from armatura.errors import ArmaturaError, ArmaturaWarning, ValidationError
from armatura.render import preview
from armatura.render.preview import (
    BACKGROUND,
    SUFFIXES,
    Camera,
    fit_camera,
    render_frames,
    write_preview,
)

SIZE = (64, 48)  # (width, height)
PARENTS = np.array([-1, 0, 1], dtype=np.int32)
BG = np.array([int(BACKGROUND[i : i + 2], 16) for i in (1, 3, 5)])


def swinging_chain(frames: int = 12, travel: float = 0.0) -> np.ndarray:
    """A 3-joint chain (root, knee, foot) whose tip swings while the root moves along +Z."""
    t = np.linspace(0.0, 2.0 * np.pi, frames, endpoint=False)
    pos = np.zeros((frames, 3, 3))
    pos[:, 0] = [0.0, 1.0, 0.0]
    pos[:, 1] = [0.0, 0.5, 0.0]
    pos[:, 2, 0] = 0.5 * np.sin(t)
    pos[:, 2, 1] = 0.5 - 0.5 * np.cos(0.5 * t)
    pos[:, :, 2] += np.linspace(0.0, travel, frames)[:, None]
    return pos


def distinct_frames(frames: np.ndarray) -> int:
    return len({f.tobytes() for f in frames})


# --- render_frames ------------------------------------------------------------------------------


def test_render_frames_shape_and_dtype() -> None:
    frames = render_frames(swinging_chain(), PARENTS, size=SIZE)
    assert frames.shape == (12, 48, 64, 3)
    assert frames.dtype == np.uint8


def test_render_frames_figure_moves() -> None:
    frames = render_frames(swinging_chain(), PARENTS, size=SIZE)
    assert distinct_frames(frames) == len(frames)


def test_joint_pixels_are_not_background() -> None:
    pos = swinging_chain()
    size = (96, 80)
    frames = render_frames(pos, PARENTS, size=size)
    pixels, _ = fit_camera(pos, size=size).project(pos, size)
    for f in (0, 5):
        for x, y in pixels[f]:
            ink = frames[f, int(y), int(x)].astype(int)
            assert np.abs(ink - BG).max() > 40, (f, x, y, ink)


def test_static_figure_renders_identical_frames() -> None:
    pos = np.repeat(swinging_chain()[:1], 4, axis=0)
    frames = render_frames(pos, PARENTS, size=SIZE, trail=0)
    assert distinct_frames(frames) == 1


def test_fit_camera_keeps_travelling_motion_in_view() -> None:
    pos = swinging_chain(frames=30, travel=5.0)
    for size in ((64, 48), (48, 64)):
        pixels, depth = fit_camera(pos, size=size).project(pos, size)
        shadow = pos.copy()
        shadow[..., 1] = pos[..., 1].min()
        shadow_px, _ = fit_camera(pos, size=size).project(shadow, size)
        assert np.all(depth > 0)
        for px in (pixels, shadow_px):
            assert (
                np.all(px >= 0) and np.all(px[..., 0] <= size[0]) and np.all(px[..., 1] <= size[1])
            )


def test_fit_camera_single_point() -> None:
    camera = fit_camera(np.zeros((2, 1, 3)), size=SIZE)
    pixels, depth = camera.project(np.zeros(3), SIZE)
    np.testing.assert_allclose(pixels, [32.0, 24.0], atol=1e-9)
    assert depth > 0


def test_camera_looks_from_front_side_above() -> None:
    camera = fit_camera(swinging_chain(), size=SIZE)
    centre = swinging_chain().reshape(-1, 3).mean(axis=0)
    offset = camera.eye - centre
    assert offset[1] > 0 and offset[2] > 0 and offset[0] > 0  # above, in front (+Z), to the side


def test_progress_called_per_frame() -> None:
    calls: list[tuple[int, int]] = []
    render_frames(
        swinging_chain(frames=5), PARENTS, size=SIZE, progress=lambda d, t: calls.append((d, t))
    )
    assert calls == [(1, 5), (2, 5), (3, 5), (4, 5), (5, 5)]


def test_explicit_camera_and_names_and_title() -> None:
    camera = Camera(np.array([0.0, 1.0, 4.0]), np.array([0.0, 0.5, 0.0]))
    frames = render_frames(
        swinging_chain(frames=3),
        PARENTS,
        size=SIZE,
        camera=camera,
        names=["Hips", "LeftKnee", "RightFoot"],
        title="swing",
    )
    assert frames.shape == (3, 48, 64, 3)


def test_points_behind_camera_are_skipped() -> None:
    camera = Camera(np.array([0.0, 0.5, 0.2]), np.array([0.0, 0.5, 1.0]))  # chain is behind it
    frames = render_frames(swinging_chain(frames=2), PARENTS, size=SIZE, camera=camera)
    assert frames.shape == (2, 48, 64, 3)


@pytest.mark.parametrize(
    ("name", "side"),
    [
        ("LeftUpLeg", "left"),
        ("LHipJoint", "left"),
        ("LThumb", "left"),
        ("hand.L", "left"),
        ("mixamorig:LeftHand", "left"),
        ("b_LeftUpperArm_09", "left"),
        ("RightFoot", "right"),
        ("RHipJoint", "right"),
        ("hand_r", "right"),
        ("LowerBack", "centre"),
        ("Root", "centre"),
        ("Hips", "centre"),
    ],
)
def test_side_from_name(name: str, side: str) -> None:
    assert preview._side(name) == side


# --- write_preview ------------------------------------------------------------------------------


def test_write_gif_roundtrip(tmp_path: Path) -> None:
    path = write_preview(tmp_path / "swing.gif", swinging_chain(), PARENTS, fps=30.0, size=SIZE)
    assert path == tmp_path / "swing.gif"
    frames = iio.imread(path, index=None)
    assert frames.shape[:3] == (12, 48, 64)
    assert distinct_frames(frames) == 12
    meta = iio.immeta(path)
    assert meta["loop"] == 0
    durations = [iio.immeta(path, index=i)["duration"] for i in range(12)]
    assert set(durations) <= {30, 40}
    assert abs(np.mean(durations) - 1000.0 / 30.0) < 1.0
    assert list(tmp_path.iterdir()) == [path]


def test_write_mp4_roundtrip(tmp_path: Path) -> None:
    path = write_preview(tmp_path / "swing.mp4", swinging_chain(), PARENTS, fps=24.0, size=SIZE)
    frames = iio.imread(path, plugin="FFMPEG", index=None)
    assert frames.shape == (12, 48, 64, 3)
    assert distinct_frames(frames) == 12
    assert iio.immeta(path, plugin="FFMPEG")["fps"] == pytest.approx(24.0)
    assert list(tmp_path.iterdir()) == [path]


def test_write_mp4_rounds_odd_size_up_to_even(tmp_path: Path) -> None:
    path = write_preview(tmp_path / "odd.MP4", swinging_chain(frames=3), PARENTS, size=(63, 47))
    assert iio.imread(path, plugin="FFMPEG", index=None).shape == (3, 48, 64, 3)


@pytest.mark.parametrize("name", ["swing.png", "swing.avi", "swing"])
def test_write_bad_suffix(tmp_path: Path, name: str) -> None:
    with pytest.raises(ValidationError, match=r"\.gif, \.mp4") as info:
        write_preview(tmp_path / name, swinging_chain(), PARENTS, size=SIZE)
    assert (Path(name).suffix or "(none)") in str(info.value)
    assert SUFFIXES == (".gif", ".mp4")
    assert list(tmp_path.iterdir()) == []


def test_write_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="directory"):
        write_preview(tmp_path / "nope" / "a.gif", swinging_chain(), PARENTS, size=SIZE)


@pytest.mark.parametrize("fps", [0.0, -1.0, float("nan"), float("inf")])
def test_write_bad_fps(tmp_path: Path, fps: float) -> None:
    with pytest.raises(ValidationError, match="fps"):
        write_preview(tmp_path / "a.gif", swinging_chain(), PARENTS, fps=fps, size=SIZE)


def test_write_gif_fast_fps_warns(tmp_path: Path) -> None:
    with pytest.warns(ArmaturaWarning, match="20 ms"):
        write_preview(tmp_path / "a.gif", swinging_chain(frames=2), PARENTS, fps=60, size=SIZE)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_failed_encoder_leaves_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, suffix: str
) -> None:
    def broken(path: Path, frames: object, fps: float) -> None:
        path.write_bytes(b"half a file")
        raise OSError("encoder died")

    monkeypatch.setitem(preview._ENCODERS, suffix, broken)
    with pytest.raises(ArmaturaError, match=r"cannot write the file \(encoder died\)"):
        write_preview(tmp_path / f"a{suffix}", swinging_chain(), PARENTS, size=SIZE)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_failure_mid_stream_keeps_previous_file(tmp_path: Path, suffix: str) -> None:
    target = tmp_path / f"a{suffix}"
    target.write_bytes(b"the good one")

    def fail(done: int, total: int) -> None:
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_preview(target, swinging_chain(), PARENTS, size=SIZE, progress=fail)
    assert list(tmp_path.iterdir()) == [target]
    assert target.read_bytes() == b"the good one"


# --- validation -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "shape", [(12, 3), (12, 3, 2), (12, 3, 3, 1), (0, 3, 3), (4, 0, 3)], ids=str
)
def test_positions_bad_shape(shape: tuple[int, ...]) -> None:
    with pytest.raises(
        ValidationError, match=r"positions: expected shape .*got " + re.escape(str(shape))
    ):
        render_frames(np.zeros(shape), PARENTS, size=SIZE)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_positions_not_finite(bad: float) -> None:
    pos = swinging_chain()
    pos[4, 2, 1] = bad
    with pytest.raises(ValidationError, match=r"finite.*frame 4, joint 2"):
        render_frames(pos, PARENTS, size=SIZE)


def test_positions_not_numbers() -> None:
    with pytest.raises(ValidationError, match="array of numbers"):
        render_frames([["a"]], PARENTS, size=SIZE)


def test_nan_rejected_by_writer_before_any_file(tmp_path: Path) -> None:
    pos = swinging_chain()
    pos[0, 0, 0] = np.nan
    with pytest.raises(ValidationError, match="finite"):
        write_preview(tmp_path / "a.mp4", pos, PARENTS, size=SIZE)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("parents", "message"),
    [
        ([-1, 0], r"expected shape \(3,\) .*got \(2,\)"),
        ([[-1, 0, 1]], r"expected shape \(3,\) .*got \(1, 3\)"),
        ([-1.0, 0.0, 1.0], "integer array, got dtype float64"),
        ([-1, 0, 5], r"parents\[2\]: expected -1 or a joint index below 2, got 5"),
        ([-1, 1, 0], r"parents\[1\]: expected -1 or a joint index below 1, got 1"),
        ([-1, 0, -2], r"parents\[2\]: .*got -2"),
    ],
)
def test_parents_invalid(parents: list[object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        render_frames(swinging_chain(), np.array(parents), size=SIZE)


@pytest.mark.parametrize("size", [(0, 48), (64,), (64.5, 48), "64x48", (5, 5), None])
def test_size_invalid(size: object) -> None:
    with pytest.raises(ValidationError, match="size: expected"):
        render_frames(swinging_chain(), PARENTS, size=size)  # type: ignore[arg-type]


def test_names_invalid() -> None:
    with pytest.raises(ValidationError, match="expected 3 names"):
        render_frames(swinging_chain(), PARENTS, size=SIZE, names=["a", "b"])
    with pytest.raises(ValidationError, match="sequence of 3 strings"):
        render_frames(swinging_chain(), PARENTS, size=SIZE, names="abc")


def test_other_arguments_invalid() -> None:
    with pytest.raises(ValidationError, match="camera: expected a Camera"):
        render_frames(swinging_chain(), PARENTS, size=SIZE, camera="front")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="trail"):
        render_frames(swinging_chain(), PARENTS, size=SIZE, trail=-1)
    with pytest.raises(ValidationError, match="progress"):
        render_frames(swinging_chain(), PARENTS, size=SIZE, progress=3)  # type: ignore[arg-type]


def test_fit_camera_bad_margin() -> None:
    with pytest.raises(ValidationError, match="margin"):
        fit_camera(swinging_chain(), size=SIZE, margin=0.0)


def test_camera_invalid() -> None:
    with pytest.raises(ValidationError, match="eye != target"):
        Camera(np.zeros(3), np.zeros(3))
    with pytest.raises(ValidationError, match="parallel"):
        Camera(np.zeros(3), np.array([0.0, 2.0, 0.0]))
    with pytest.raises(ValidationError, match="fov_y"):
        Camera(np.zeros(3), np.ones(3), fov_y=4.0)
    with pytest.raises(ValidationError, match=r"camera\.eye"):
        Camera(np.array([np.nan, 0.0, 0.0]), np.ones(3))


def test_importing_render_package_does_not_import_matplotlib() -> None:
    code = "import sys, armatura.render as r; assert 'matplotlib' not in sys.modules; r.Camera"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
