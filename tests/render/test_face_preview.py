"""Tests for armatura.render.face_preview: frames of the procedural head, files, validation.

Pictures are judged by their pixels only (dark pixels in the lower half of the image, blue iris
pixels), never by the renderer's internals; files are read back with imageio.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.face.head import Head, procedural_head
from armatura.render.face_preview import face_camera, render_face, write_face_preview

SIZE = (96, 96)


@pytest.fixture(scope="module")
def head() -> Head:
    return procedural_head(resolution=56)


def pose(head: Head, frames: int = 1, **weights: float) -> np.ndarray:
    w = np.zeros((frames, len(head.target_names)))
    for name, value in weights.items():
        w[:, head.target_names.index(name)] = value
    return w


def frame(head: Head, eyes: np.ndarray | None = None, **weights: float) -> np.ndarray:
    return next(render_face(head, pose(head, **weights), eyes, size=(160, 160)))


def dark(image: np.ndarray) -> np.ndarray:
    return image.astype(int).max(axis=-1) < 70


def blue(image: np.ndarray) -> np.ndarray:
    rgb = image.astype(int)
    return (rgb[..., 2] > rgb[..., 0] + 40) & (rgb[..., 2] > rgb[..., 1] + 10)


def test_frames_shape_and_dtype(head: Head) -> None:
    frames = list(render_face(head, pose(head, 3), size=(64, 48)))
    assert len(frames) == 3
    assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)


def test_the_head_is_drawn_in_the_middle(head: Head) -> None:
    image = frame(head)
    background = np.all(image == image[0, 0], axis=-1)
    assert background[:, :8].all() and background[:, -8:].all()
    assert (~background[30:100, 55:105]).all()


def test_jaw_open_shows_a_dark_mouth(head: Head) -> None:
    lower = slice(80, 160)  # the lower half of the picture: mouth and chin
    rest = dark(frame(head)[lower]).sum()
    opened = dark(frame(head, jawOpen=1.0)[lower]).sum()
    assert opened > rest + 60


def test_blink_covers_the_irises(head: Head) -> None:
    rest = blue(frame(head)).sum()
    closed = blue(frame(head, eyeBlinkLeft=1.0, eyeBlinkRight=1.0)).sum()
    assert rest > 40
    assert closed < 0.1 * rest


def test_eye_rotation_moves_the_irises(head: Head) -> None:
    turn = np.zeros((1, 2, 4))
    turn[..., 1], turn[..., 3] = np.sin(0.2), np.cos(0.2)  # 0.4 rad about +Y: towards +X
    ahead, turned = blue(frame(head)), blue(frame(head, turn))
    shift = np.argwhere(turned)[:, 1].mean() - np.argwhere(ahead)[:, 1].mean()
    assert shift > 2.0  # +X is to the right of the picture from this camera


def test_frames_differ_when_weights_change(head: Head) -> None:
    w = pose(head, 4)
    w[:, head.target_names.index("viseme_aa")] = np.linspace(0.0, 1.0, 4)
    frames = list(render_face(head, w, size=SIZE))
    assert len({f.tobytes() for f in frames}) == 4


def test_progress_is_called_per_frame(head: Head) -> None:
    calls: list[tuple[int, int]] = []
    list(render_face(head, pose(head, 3), size=SIZE, progress=lambda d, t: calls.append((d, t))))
    assert calls == [(1, 3), (2, 3), (3, 3)]


def test_custom_camera(head: Head) -> None:
    cam = face_camera(head, azimuth=-0.5)
    image = next(render_face(head, pose(head), size=SIZE, camera=cam))
    assert image.shape == (96, 96, 3)


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_write_and_read_back(head: Head, tmp_path: Path, suffix: str) -> None:
    w = pose(head, 5)
    w[:, head.target_names.index("jawOpen")] = np.linspace(0.0, 1.0, 5)
    path = write_face_preview(tmp_path / f"face{suffix}", head, w, fps=10.0, size=(64, 64))
    assert path.exists()
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 5
    assert frames.shape[1:3] == (64, 64)


def test_mp4_rounds_odd_sizes_up(head: Head, tmp_path: Path) -> None:
    path = write_face_preview(tmp_path / "odd.mp4", head, pose(head, 2), fps=10.0, size=(63, 47))
    assert iio.imread(path, index=None).shape[1:3] == (48, 64)


# --- validation ---------------------------------------------------------------------------------


def test_bad_weights_shape(head: Head) -> None:
    with pytest.raises(ValidationError, match=r"weights: expected shape \(F >= 1, 67\)"):
        render_face(head, np.zeros((2, 5)))
    with pytest.raises(ValidationError, match="weights: expected shape"):
        render_face(head, np.zeros(67))


def test_non_finite_weights(head: Head) -> None:
    w = pose(head)
    w[0, 3] = np.nan
    with pytest.raises(ValidationError, match="weights: expected finite"):
        render_face(head, w)


def test_bad_eye_rotation_shape(head: Head) -> None:
    with pytest.raises(ValidationError, match=r"eye_rotations: expected shape \(2, 2, 4\)"):
        render_face(head, pose(head, 2), np.zeros((2, 4)))


def test_zero_eye_rotation(head: Head) -> None:
    with pytest.raises(ValidationError, match="eye_rotations: expected finite non-zero"):
        render_face(head, pose(head), np.zeros((1, 2, 4)))


def test_bad_head_camera_size(head: Head) -> None:
    with pytest.raises(ValidationError, match="head: expected a Head"):
        render_face("head", pose(head))  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="camera: expected a Camera"):
        render_face(head, pose(head), camera="front")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="size: expected"):
        render_face(head, pose(head), size=(4, 4))


def test_bad_suffix(head: Head, tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match=r"path: expected a suffix in \.gif, \.mp4"):
        write_face_preview(tmp_path / "face.avi", head, pose(head))
    assert not list(tmp_path.iterdir())


def test_bad_fps_and_directory(head: Head, tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="fps: expected a positive"):
        write_face_preview(tmp_path / "f.gif", head, pose(head), fps=0.0)
    with pytest.raises(ValidationError, match="path: expected an existing directory"):
        write_face_preview(tmp_path / "no" / "f.gif", head, pose(head))


def test_failed_write_leaves_no_file(head: Head, tmp_path: Path) -> None:
    with pytest.raises(ValidationError):
        write_face_preview(tmp_path / "f.gif", head, np.zeros((1, 3)))
    assert not list(tmp_path.iterdir())
