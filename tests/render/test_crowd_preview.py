"""Tests for armatura.render.crowd_preview: top-down crowd frames, GIF / MP4, validation.

The framing is recomputed here from the documented rule (box of discs, player ring and
obstacles, + 0.5 m, one scale fitting the image, centred) to find where the player must appear.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.render.crowd_preview import render_crowd_frames, write_crowd_preview

SIZE = (160, 120)


def red_mask(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., k].astype(int) for k in range(3))
    return (r > 170) & (g < 90) & (b < 90)


def agent_mask(frame: np.ndarray) -> np.ndarray:  # the discs' fill, #5b8cc8
    return np.all(np.abs(frame.astype(int) - [0x5B, 0x8C, 0xC8]) < 12, axis=-1)


def scene(frames: int = 6, agents: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(frames) / 30.0
    pos = np.zeros((frames, agents, 2))
    pos[..., 0] = np.linspace(-3.0, 3.0, agents)
    pos[..., 1] = 2.0
    return t, pos, np.full(agents, 0.3)


def test_player_drawn_where_it_is() -> None:
    t, pos, radii = scene()
    player = np.stack([np.linspace(-2.0, 2.0, 6), np.full(6, -2.0)], -1)
    obstacle = np.array([[4.0, -1.0], [5.0, -1.0], [5.0, 0.0], [4.0, 0.0]])
    frames = list(
        render_crowd_frames(t, pos, radii, player=player, obstacles=[obstacle], size=SIZE)
    )
    # the rule: x from -3.3 (discs) to 5 (obstacle), z from -3.2 (player ring) to 2.3 (discs)
    lo = np.array([-3.3, -3.2]) - 0.5
    hi = np.array([5.0, 2.3]) + 0.5
    centre, scale = 0.5 * (lo + hi), min(SIZE[0] / (hi - lo)[0], SIZE[1] / (hi - lo)[1])
    xs = []
    for f, frame in enumerate(frames):
        rows, cols = np.nonzero(red_mask(frame))
        assert rows.size > 10
        col = SIZE[0] / 2 + (player[f, 0] - centre[0]) * scale
        row = SIZE[1] / 2 - (player[f, 1] - centre[1]) * scale
        assert cols.mean() + 0.5 == pytest.approx(col, abs=1.0)
        assert rows.mean() + 0.5 == pytest.approx(row, abs=1.0)
        xs.append(cols.mean())
    assert np.all(np.diff(xs) > 0)  # moving +x is moving right on screen


def test_agent_pixels_grow_with_agents() -> None:
    counts = []
    corner = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]])
    fixed = [corner - 5.0, corner + 5.0]  # tiny obstacles fix the framing for every count
    for n in (1, 2, 4):
        t, pos, radii = scene(frames=1, agents=4)
        visible = pos.copy()
        visible[:, n:] = np.nan  # absent agents are not drawn
        frame = next(render_crowd_frames(t, visible, radii + 0.2, obstacles=fixed, size=(240, 240)))
        counts.append(int(agent_mask(frame).sum()))
    assert counts[0] > 20
    assert counts[1] == pytest.approx(2 * counts[0], rel=0.1)
    assert counts[2] == pytest.approx(4 * counts[0], rel=0.1)


def test_gaze_line_green_when_looking() -> None:
    t, pos, radii = scene(frames=2, agents=1)
    gaze = np.full((2, 1), np.pi)  # looking toward -Z
    looking = np.array([[True], [False]])
    a, b = render_crowd_frames(t, pos, radii, gaze_yaw=gaze, looking=looking, size=SIZE)

    def green(frame: np.ndarray) -> int:
        r, g, bl = (frame[..., k].astype(int) for k in range(3))
        return int(((g - r > 40) & (g - bl > 30)).sum())

    assert green(a) > 5 and green(b) == 0


def test_heading_tick_changes_with_heading() -> None:
    t, pos, radii = scene(frames=2, agents=1)
    a, b = render_crowd_frames(t, pos, radii, headings=np.array([[0.0], [np.pi / 2]]), size=SIZE)
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_file_frame_counts(tmp_path: Path, suffix: str) -> None:
    t, pos, radii = scene(frames=9)
    pos[..., 1] += np.linspace(0.0, 1.0, 9)[:, None]  # every frame differs
    seen: list[tuple[int, int]] = []
    out = write_crowd_preview(
        tmp_path / f"crowd{suffix}",
        t,
        pos,
        radii,
        size=(81, 60),
        title="crowd",
        progress=lambda d, n: seen.append((d, n)),
    )
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 9
    assert seen[-1] == (9, 9)
    if suffix == ".mp4":
        assert frames.shape[1:3] == (60, 82)  # odd width rounded up to even


def test_rejects_bad_input(tmp_path: Path) -> None:
    t, pos, radii = scene()
    with pytest.raises(ValidationError, match="path"):
        write_crowd_preview(tmp_path / "crowd.avi", t, pos, radii)
    with pytest.raises(ValidationError, match="positions"):
        write_crowd_preview(tmp_path / "crowd.gif", t, pos[..., :1], radii)
    with pytest.raises(ValidationError, match="radii"):
        write_crowd_preview(tmp_path / "crowd.gif", t, pos, radii[:2])
    with pytest.raises(ValidationError, match="player"):
        write_crowd_preview(tmp_path / "crowd.gif", t, pos, radii, player=np.zeros((2, 2)))
    with pytest.raises(ValidationError, match="looking"):
        render_crowd_frames(t, pos, radii, looking=np.zeros(pos.shape[:2], bool))
    with pytest.raises(ValidationError, match="obstacles"):
        render_crowd_frames(t, pos, radii, obstacles=[np.zeros((2, 2))])
    inf = pos.copy()
    inf[0, 0, 0] = np.inf
    with pytest.raises(ValidationError, match="positions"):
        render_crowd_frames(t, inf, radii)
    with pytest.raises(ValidationError, match="fps"):
        write_crowd_preview(tmp_path / "crowd.gif", t, pos, radii, fps=0)
    with pytest.raises(ValidationError, match="times"):
        render_crowd_frames(t[::-1], pos, radii)
    assert not list(tmp_path.iterdir())


def test_all_agents_absent_still_renders() -> None:
    t, pos, radii = scene(frames=2)
    frames = list(render_crowd_frames(t, np.full_like(pos, np.nan), radii, size=SIZE))
    assert len(frames) == 2 and agent_mask(frames[0]).sum() == 0
